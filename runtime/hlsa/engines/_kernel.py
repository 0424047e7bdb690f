"""The vectorised episode kernel behind `simulate`: its cost follows the work.

One `Engine` runs one episode for every replica. Each replica's task is
derived step by step: at each step every active replica is at some
nonterminal; its production is sampled from its own p (gathered from the
`[S, P, N]` array at `(s*P + production)*N + replica`), the terminals of the
chosen productions are executed position by position (actions sampled from
the replica's own q, outcomes drawn from the simulator's true
reliabilities), and R and its weight are updated in execution order. After
the task, each replica's executed primitives and used conflicting
nonterminals are learned from in closed form (`_learn`). Every operation
works on the gathered (replica, choice) pairs: a step costs what its
replicas do there (their alternatives, their executions), never the size of
the machine.

Random numbers (what makes a seed reproduce a run): the replicas of one
believed state run together, states in order, in column order (`_regroup`:
replica order until some replica changes state). At each step the engine draws,
from the learners' stream, one uniform per active replica for the choice of
production (when some nonterminal present has several), then one per active
replica for each (alternative index, position) of the present nonterminals'
alternatives whose primitive has several actions; from the simulator's
stream, one per active replica for each (alternative index, position) that
holds a terminal; a replica uses the row of its own alternative and position.
When all replicas are at the same nonterminal at every step (as in the
paper's machine), this is exactly the draw of the engine this one replaced,
so seeds give the same runs as before.

Against any other `BatchEnvironment` the engine asks the environment for the
outcomes, once per position of each step, with the flat action ids chosen by
every replica that executes there.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..backends.base import BatchEnvironment
from ..errors import BackendError, DerivationLimitError, OptionsError
from ..learning.coverage import cycle_note
from ..learning.detectors import DETECTORS
from ..learning.detectors.page_hinkley import scale
from ..learning.moments import limit_note
from ..learning.options import Options
from ..learning.state import LearningState
from ..model.layout import Layout
from ..simulation.simulator import BatchSimulator
from . import _learn
from ._episode import Episode
from ._group import Group
from ._learn import by_value
from ._sampled import Sample
from ._stack import StackDerivation
from ._tables import Tables

if TYPE_CHECKING:
    from ._metrics import Metrics
    from ._record import Recorder

__all__ = ["Engine", "TraceRow", "listener_nbytes"]

#: Renormalise a state's distributions after this many episodes in it: each closed-form
#: update adds at most a few ulps to |sum - 1|, so the sums stay within 1e-13 of 1.
RENORMALISE_EVERY = 64


@dataclass
class TraceRow:
    """What one traced replica did in one episode (flat ids)."""

    task: list[int] = field(default_factory=list)
    derivation: list[int] = field(default_factory=list)
    executions: list[tuple[int, bool]] = field(default_factory=list)


class Engine:
    """Runs episodes for all replicas of a `LearningState` against a batch environment."""

    def __init__(self, lay: Layout, command: int, opt: Options, st: LearningState,
                 rng: np.random.Generator, env: BatchSimulator | BatchEnvironment,
                 recorder: _learn.Listener | None = None) -> None:
        self.lay, self.c, self.opt, self.st, self.rng, self.env = lay, command, opt, st, rng, env
        self.tab = Tables(lay)
        #: the built-in simulator, whose true reliabilities the engine draws outcomes from
        self.sim = env if isinstance(env, BatchSimulator) else None
        self.simulated = self.sim is not None
        self.abort = opt.on_failure == "abort"
        self.learn = _learn.Learning(lay, opt, st, self.tab, recorder, command)
        #: do the automata choose by sampling p and q (else: a sampling scheme's draw decides)
        self.sampling = not self.learn.scheme.samples
        #: conditioned estimates (None: one estimate per action)
        self.cond = self.learn.cond
        #: keep a log of the episode (for schemes that learn use by use, whole tasks, or
        #: conditioned estimates: those learn step by step)
        self.log = self.learn.scheme.sequential or self.learn.by_task or self.cond is not None
        self.detector = DETECTORS.of(opt)
        self.detect = self.detector.active
        #: the detector watches prediction errors, not outcomes
        self.errors = self.detect and self.detector.errors()
        #: ... scaled by the weight of the estimate that predicted each
        self.scaled = self.errors and self.detector.scaled()
        if self.detect and st.detector is None:
            raise OptionsError("the change detector needs a learning state with its "
                               "statistics (LearningState.with_detector())")
        self.limit = opt.max_derivation
        self.trace: dict[int, TraceRow] = {}
        self.t = 0
        self.N = st.n_replicas
        #: the engine's column order: column j holds replica perm[j]; inv[i] is replica i's
        #: column. Replicas believing the same state are kept in contiguous columns
        #: (`_regroup`); outside the engine every array is in replica order (`finish`,
        #: `snapshot`, `beliefs`).
        self.perm = np.arange(self.N, dtype=np.int64)
        self.inv = np.arange(self.N, dtype=np.int64)
        self.identity = True
        self.since = [0] * lay.n_states    # episodes in each state since its renormalisation
        self.last: list[Episode] = []
        self.start = lay.command_start[command]
        if self.sim is not None:
            self._rel = np.ascontiguousarray(self.sim.scenario.reliability, dtype=np.float64)
        #: dependent outcomes of the built-in simulator's scenario (None: independent)
        self.dep = self.sim.dependence if self.sim is not None else None
        #: measure what each replica ran (its true J), for the regret: set by `simulate`
        #: to the [S, A] true reliabilities when the environment tells them
        self.measure: np.ndarray | None = None
        #: a context-free command's derivation, with a stack per replica (None: regular)
        self.stack = StackDerivation(self) if lay.command_context_free[command] else None

    def working_nbytes(self) -> int:
        """Bytes of the arrays the engine keeps beside the learning state (caches, pending
        flags, scratch tables; the listeners' sums, caches and masks), for all replicas."""
        return self.learn.working_nbytes() + listener_nbytes(_listeners(self.learn.listener))

    def attach(self, recorder: Recorder | None, metrics: Metrics | None) -> None:
        """Let the recorder and the metrics hear every change, as it happens."""
        self.learn.listener = recorder if metrics is None else _learn.Listeners(recorder,
                                                                               metrics)

    def record_metrics(self, t: int, metrics: Metrics) -> None:
        """Write episode t's row of the metrics (at the optimum, preference, regret)."""
        env = self.env
        true = getattr(env, "true_state", None)
        true = None if true is None else self.columns(np.asarray(true, dtype=np.int64))
        metrics.record(t, true, getattr(env, "shared_state", None), self.run_costs(),
                       [(ep.s, ep.group.sl) for ep in self.last])

    def finish(self) -> None:
        """Renormalise what is pending and put every replica back in its own column (the
        state is then complete)."""
        for s in range(self.lay.n_states):
            self.learn.renormalise(s)
        if not self.identity:
            for a in self._replica_arrays():
                a[...] = a[..., self.inv]
            self.perm = np.arange(self.N, dtype=np.int64)
            self.inv = self.perm.copy()
            self.identity = True

    def snapshot(self) -> LearningState:
        """What the state would be if the run ended now (replica order), leaving the run
        as it is."""
        st = self.learn.renormalised_copy()
        if self.identity:
            return st
        return LearningState(**{k: a[..., self.inv] for k, a in st.arrays().items()})

    def beliefs(self) -> np.ndarray:
        """[N] every replica's believed state, in replica order."""
        b = self.st.belief
        return b if self.identity else b[self.inv]

    def columns(self, values: np.ndarray) -> np.ndarray:
        """[N] values in replica order (an environment's), in the engine's column order."""
        return values if self.identity else values[self.perm]

    def _replica_arrays(self) -> list[np.ndarray]:
        """Every array whose last axis is the replicas' columns: the learning state's, the
        learning's caches and flags, the listeners'."""
        out = list(self.st.arrays().values()) + self.learn.replica_arrays()
        for x in _listeners(self.learn.listener):
            out += x.replica_arrays()  # type: ignore[attr-defined]
        return out

    def _regroup(self, b: np.ndarray) -> list[tuple[int, int, int]]:
        """Move the columns of replicas whose believed state changed so that each state's
        replicas are contiguous, in state order; (state, start, stop) of each group.
        Only misplaced columns move: a column of state s's range holding a replica of
        another state takes a replica of state s from outside that range."""
        S = self.lay.n_states
        counts = np.bincount(b, minlength=S)
        off = np.concatenate(([0], np.cumsum(counts)))
        seg = np.repeat(np.arange(S, dtype=np.int64), counts)
        mis = np.flatnonzero(b != seg)
        if mis.size:
            dst = mis[np.argsort(seg[mis], kind="stable")]   # by the range they are in
            src = mis[np.argsort(b[mis], kind="stable")]     # by the state they believe
            for a in self._replica_arrays():
                a[..., dst] = a[..., src]
            self.perm[dst] = self.perm[src]
            self.inv[self.perm[dst]] = dst
            self.identity = False
        return [(s, int(off[s]), int(off[s + 1])) for s in range(S) if counts[s]]

    # -- one episode --------------------------------------------------------------

    def episode(self, t: int) -> list[int]:
        """Run episode t for every replica; the believed states that learned."""
        self.t = t
        st = self.st
        reported = self.env.observe()
        if not self.simulated:
            reported = self._check_observed(reported)
        reported = self.columns(np.asarray(reported))
        np.copyto(st.belief, reported, where=reported >= 0)
        b = st.belief
        s0 = int(b[0])
        groups = [(s0, 0, self.N)] if (b == s0).all() else self._regroup(b)
        episodes = []
        for s, start, stop in groups:
            g = Group(s, start, stop, self.N, self.perm[start:stop])
            ep = Episode(g)
            if self.dep is not None:
                ep.status = self.dep.fresh(g.n)
                ep.status_ok = self.dep.fresh(g.n)
            if self.measure is not None:
                ep.true = self._true_states(g.gid)
                ep.run_R, ep.run_C = np.ones(g.n), np.zeros(g.n)
                ep.run_any = np.zeros(g.n, dtype=bool)
            self._derive_and_apply(ep)
            self.learn.episode(ep)
            episodes.append(ep)
        touched = [ep.s for ep in episodes]
        self.last = episodes
        for s in touched:
            self.since[s] += 1
            if self.since[s] >= RENORMALISE_EVERY:
                self.since[s] = 0
                self.learn.renormalise(s)
        return touched

    def _derive_and_apply(self, ep: Episode) -> None:
        if self.stack is not None:
            self.stack.run(ep)
            return
        tab, rng = self.tab, self.rng
        g = ep.group
        n = g.n
        self._traced_now = self._traced(g)
        if self.cond is not None:
            ep.node = np.full(n, self.cond.start[self.c], dtype=np.int64)
            ep.clean = np.ones(n, dtype=bool)
        if not self.sampling:
            ep.sample = self._sample(ep)
        sim_rng = self.sim.rng if self.sim is not None else None
        act = np.arange(n, dtype=np.int64)       # positions (in the group) of active replicas
        x = np.full(n, self.start, dtype=np.int64)
        same = True                              # every active replica at x[0]
        alive = np.ones(n, dtype=bool) if self.abort else None
        steps = 0
        while act.size:
            if steps >= self.limit:
                self._limit_error(int(g.gid[act[0]]))
            self._step_index = steps
            steps += 1
            m = act.size
            if same and m == n:
                plan = tab.plan(x[:1], True)
                Dl = rng.random((plan.n_learn, m)) if plan.n_learn and self.sampling else None
                Ds = (sim_rng.random((plan.n_sim, m))
                      if sim_rng is not None and plan.n_sim else None)
                nxt = self._dense_step(ep, int(x[0]), plan.choose, Dl, Ds, plan.lrow,
                                       plan.srow, alive)
            else:
                nxt = self._gathered_step(ep, act, x, alive)
            keep = nxt >= 0
            if keep.all():
                x = nxt
            else:
                act, x = act[keep], nxt[keep]
            same = bool(x.size) and bool((x == x[0]).all())
        ep.steps = steps
        self._count(ep)

    def _sample(self, ep: Episode) -> Sample:
        """A sampling scheme's sample for the group's episode; with top-two sampling, where
        a uniform is at least `leader`, that of the first of up to `challenges` new samples
        whose best task differs from the first sample's (each drawn for the replicas still
        looking)."""
        lay, tab, st, g, rng, cond = self.lay, self.tab, self.st, ep.group, self.rng, self.cond
        A = lay.n_actions
        R, W = g.block(st.R, 0, A), g.block(st.W_R, 0, A)
        Rc = Wc = None
        if cond is not None:
            assert st.R_ctx is not None and st.W_ctx is not None
            Rc, Wc = g.block(st.R_ctx, 0, cond.half), g.block(st.W_ctx, 0, cond.half)
        scheme, by_task, est = self.learn.scheme, self.learn.by_task, self.learn.estimator

        explore = self.opt.explore
        uses = g.block(st.uses, 0, lay.n_productions).copy() if explore else None
        execs = g.block(st.executions, 0, A).copy() if explore else None

        def make(cols: np.ndarray | slice, node: np.ndarray | None,
                 theta: np.ndarray | None = None, theta_c: np.ndarray | None = None) -> Sample:
            return Sample(lay, tab, self.c, R[:, cols], W[:, cols], rng, scheme, by_task, cond,
                          est, node, None if Rc is None else Rc[:, cols],
                          None if Wc is None else Wc[:, cols], theta, theta_c, explore,
                          None if uses is None else uses[:, cols],
                          None if execs is None else execs[:, cols])

        first = make(slice(None), ep.node)
        if not scheme.challenges:
            return first
        todo = np.flatnonzero(rng.random(g.n) >= self.opt.leader)
        if not todo.size:
            return first
        theta = first.theta.copy()
        theta_c = None if first.theta_c is None else first.theta_c.copy()
        lead = first.plan(self.limit)
        for _ in range(self.opt.challenges):
            other = make(todo, None)
            differs = other.plan(self.limit) != lead[todo]
            won = todo[differs]
            theta[:, won] = other.theta[:, differs]
            if theta_c is not None:
                assert other.theta_c is not None
                theta_c[:, won] = other.theta_c[:, differs]
            todo = todo[~differs]
            if not todo.size:
                break
        return make(slice(None), ep.node, theta, theta_c)

    # -- a step where the whole group is at one nonterminal: whole rows ---------------

    def _dense_step(self, ep: Episode, x: int, choose: bool, Dl: np.ndarray | None,
                    Ds: np.ndarray | None, lrow: np.ndarray, srow: np.ndarray,
                    alive: np.ndarray | None) -> np.ndarray:
        """Every replica of the group at nonterminal x; the next nonterminal of each."""
        tab, st, g, lay = self.tab, self.st, ep.group, self.lay
        n, i0, K = g.n, int(tab.first_prod[x]), int(tab.n_alt[x])
        if choose:
            if ep.sample is not None:
                k = ep.sample.production(x, np.arange(n))
            else:
                assert Dl is not None
                k = _pick_rows(Dl[0], [g.get(st.p, i0 + j) for j in range(K - 1)])
            row = ep.rows_x.get(x)
            if row is None:
                ep.rows_x[x] = np.ones(n)
            else:
                row += 1.0
        else:
            k = np.zeros(n, dtype=np.int64)
        chosen = [k == kk for kk in range(K)] if K > 1 else [None]
        if self.log or ep.sample is not None:
            everyone = np.arange(n)
            if self.log:
                ep.steps_log.append((everyone, i0 + k))
            if ep.sample is not None:
                ep.sample.advance(i0 + k, everyone)
        nodes = None
        if self.cond is not None:
            assert ep.node is not None
            nodes = ep.node.copy()
            ep.nodes_log.append(nodes)
        for kk in range(K):
            i = i0 + kk
            m = chosen[kk]
            uses = g.get(st.uses, i)
            uses += 1 if m is None else m
            for pos, gg in self._traced_now:
                if m is None or m[gg]:
                    self.trace[pos].derivation.append(i)
                    self.trace[pos].task.extend(lay.production_terminals[i])
        for kk in range(K):
            i = i0 + kk
            for j in range(int(tab.n_terms[i])):
                m = chosen[kk]
                if alive is not None:
                    if ep.run_R is not None:
                        dead = ~alive if m is None else m & ~alive
                        if dead.any():
                            self._measure_expected(ep, int(tab.terms[i, j]),
                                                   np.flatnonzero(dead))
                    m = alive.copy() if m is None else m & alive
                self._dense_execute(ep, int(tab.terms[i, j]), m,
                                    None if lrow[kk, j] < 0 or Dl is None else Dl[lrow[kk, j]],
                                    None if Ds is None else Ds[srow[kk, j]], alive,
                                    None if nodes is None else
                                    self.cond.site[nodes, kk, j])  # type: ignore[union-attr]
        if nodes is not None:
            ep.node = self.cond.next_node[nodes, k]  # type: ignore[union-attr]
            if ep.sample is not None:
                ep.sample.node = ep.node
        nx = tab.next[i0:i0 + K]
        return np.full(n, nx[0], dtype=np.int64) if (nx == nx[0]).all() else nx[k]

    def _dense_execute(self, ep: Episode, e: int, m: np.ndarray | None, u: np.ndarray | None,
                       u_out: np.ndarray | None, alive: np.ndarray | None,
                       sites: np.ndarray | None = None) -> None:
        """Primitive e executed by the replicas m of the group (None: all of them); with
        conditioned estimates, `sites` holds each replica's site of the execution."""
        tab, st, g = self.tab, self.st, ep.group
        a0, K = int(tab.first_act[e]), int(tab.n_act[e])
        if K > 1 and ep.sample is not None and sites is not None:
            c = ep.sample.action_at(sites, e, np.arange(g.n))
        elif K > 1 and ep.sample is not None:
            c = ep.sample.action(e, slice(None))
        elif K > 1:
            assert u is not None
            c = _pick_rows(u, [g.get(st.q, a0 + j) for j in range(K - 1)])
        else:
            c = None
        if u_out is not None and ep.status is not None:
            assert self.dep is not None
            a_all = np.full(g.n, a0, dtype=np.int64) if c is None else a0 + c
            o = u_out < self.dep.reliability(a_all, self._true_states(g.gid), ep.status)
        elif u_out is not None:
            shared = self.sim.shared_state  # type: ignore[union-attr]
            if shared is not None:
                rel = self._rel[shared, a0:a0 + K]
                r_true = rel[0] if c is None else rel.take(c)
            else:
                true = self.sim.true_state[g.gid]  # type: ignore[union-attr]
                r_true = self._rel.take(true * self.lay.n_actions + (a0 if c is None else a0 + c))
            o = u_out < r_true
        else:
            chosen = np.full(g.n, a0, dtype=np.int64) if c is None else a0 + c
            rows = np.arange(g.n) if m is None else np.flatnonzero(m)
            o = np.zeros(g.n, dtype=bool)
            if rows.size:
                o[rows] = self._ask(chosen[rows], g.gid[rows])
        if m is not None:
            o &= m
        if ep.status is not None:
            assert self.dep is not None
            run = np.arange(g.n) if m is None else np.flatnonzero(m)
            self.dep.record(ep.status, np.full(run.size, e), o[run], run)
        if self.log or self.detect:
            pos = np.arange(g.n) if m is None else np.flatnonzero(m)
            a_pos = np.full(pos.size, a0, dtype=np.int64) if c is None else a0 + c[pos]
            if self.log:
                ep.exec_log.append((self._step_index, pos, np.full(pos.size, e), a_pos, o[pos]))
            if self.detect:
                self._detect(ep, a_pos, pos, o[pos], None if sites is None else sites[pos])
            if sites is not None:
                self._learn_contexts(ep, pos, a_pos, sites[pos], o[pos])
        if ep.run_R is not None:
            pos = np.arange(g.n) if m is None else np.flatnonzero(m)
            self._measure_run(ep, pos, (a0 if c is None else a0 + c[pos]) +
                              np.zeros(pos.size, dtype=np.int64))
        if K == 1:
            self._apply_rows(g, a0, m, o)
        else:
            assert c is not None
            count = g.n if m is None else int(np.count_nonzero(m))
            if 40 * count < 11 * K * g.n:        # few executions: update them only
                pp = np.flatnonzero(m) if m is not None else None
                cc = c if pp is None else c[pp]
                op = o if pp is None else o[pp]
                flat = (g.s * self.lay.n_actions + a0 + cc) * self.N + \
                    (g.rid if pp is None else g.rid[pp])
                self._apply(flat, op)
                ep.executed.append(flat)
                ep.succeeded.append(flat[op])
            else:
                w = c[None, :] == np.arange(K)[:, None]    # [K, n] one-hot of the choice
                if m is not None:
                    w &= m
                self._apply_block(g, a0, w, o)
        row = ep.rows_e.get(e)
        add = np.ones(g.n) if m is None else m.astype(np.float64)
        if row is None:
            ep.rows_e[e] = add
        else:
            row += add
        if alive is not None and m is not None:
            alive &= o | ~m
        for pos, gg in self._traced_now:
            if m is None or m[gg]:
                self.trace[pos].executions.append((a0 + (0 if c is None else int(c[gg])),
                                                   bool(o[gg])))

    # -- a step where replicas are at different nonterminals: gathered pairs ----------

    def _choose(self, ep: Episode, act: np.ndarray, x: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
        """The production (id, and index in its subset) each replica at positions act uses
        for its nonterminal x: by the sample, or one uniform per replica from the learners'
        stream when some has several; its uses counted and logged."""
        lay, tab, st, rng = self.lay, self.tab, self.st, self.rng
        g = ep.group
        s, N = g.s, self.N
        P = lay.n_productions
        m = act.size
        r = g.rid[act]
        n_alt = tab.n_alt[x]
        k = np.zeros(m, dtype=np.int64)
        several = n_alt > 1
        if several.any() and ep.sample is not None:
            for xx in np.unique(x[several]).tolist():
                sel = np.flatnonzero(x == xx)
                k[sel] = ep.sample.production(xx, act[sel])
        elif several.any():
            u = rng.random(m)
            for c, sel in by_value(n_alt):
                if c < 2:
                    continue
                if sel is None:
                    k = _pick(st.p, (s * P + tab.first_prod[x]) * N + r, u, c, N)
                else:
                    k[sel] = _pick(st.p, (s * P + tab.first_prod[x[sel]]) * N + r[sel], u[sel],
                                   c, N)
        if several.any():
            cs = slice(None) if several.all() else np.flatnonzero(several)
            ep.use_r.append(r[cs])
            ep.use_x.append(x[cs])
        i = tab.first_prod[x] + k
        ep.used.append((s * P + i) * N + r)
        if self.log:
            ep.steps_log.append((act, i))
        if ep.sample is not None:
            ep.sample.advance(i, act)
        return i, k

    def _gathered_step(self, ep: Episode, act: np.ndarray, x: np.ndarray,
                       alive: np.ndarray | None) -> np.ndarray:
        """The active replicas (positions `act` in the group) at nonterminals x; their next
        nonterminals. Draws, from the learners' stream, one uniform per active replica for
        the choice (when some has several productions), then, at each position, one per
        replica that executes there for the action (when some primitive there has several);
        from the simulator's stream, one per replica that executes at each position."""
        lay, tab = self.lay, self.tab
        g = ep.group
        m = act.size
        r = g.rid[act]                           # columns (for the arrays)
        rg = g.gid[act]                          # replicas (for the environment)
        i, k = self._choose(ep, act, x)
        nodes = None
        if self.cond is not None:
            assert ep.node is not None
            nodes = ep.node[act]
            ep.nodes_log.append(nodes)
        for pos, gg in self._traced_now:
            if (hit := np.searchsorted(act, gg)) < m and act[hit] == gg:
                ip = int(i[hit])
                self.trace[pos].derivation.append(ip)
                self.trace[pos].task.extend(lay.production_terminals[ip])
        nt = tab.n_terms[i]
        for j in range(int(nt.max(initial=0))):
            if alive is None and nt.min() > j:
                pp = None
                rp, rpg, e = r, rg, tab.terms[i, j]
            else:
                part = nt > j
                if alive is not None:
                    part &= alive[act]
                pp = np.flatnonzero(part)
                if pp.size == 0:
                    continue
                rp, rpg, e = r[pp], rg[pp], tab.terms[i[pp], j]
            ap = act if pp is None else act[pp]
            sites = None
            if nodes is not None:
                assert self.cond is not None
                sites = (self.cond.site[nodes, k, j] if pp is None
                         else self.cond.site[nodes[pp], k[pp], j])
            dead_pos = dead_e = None
            if ep.run_R is not None and alive is not None:
                dead = np.flatnonzero((nt > j) & ~alive[act])
                dead_pos, dead_e = act[dead], tab.terms[i[dead], j]
            self._execute(ep, ap, rp, rpg, e, self._step_index, alive, dead_pos, dead_e,
                          sites)
        if nodes is not None:
            assert self.cond is not None and ep.node is not None
            ep.node[act] = self.cond.next_node[nodes, k]
        return tab.next[i]

    def _execute(self, ep: Episode, ap: np.ndarray, rp: np.ndarray, rpg: np.ndarray,
                 e: np.ndarray, step: int | np.ndarray, alive: np.ndarray | None,
                 dead_pos: np.ndarray | None = None, dead_e: np.ndarray | None = None,
                 sites: np.ndarray | None = None) -> None:
        """One execution slot of gathered replicas: the replicas at positions ap of the
        group (columns rp, global ids rpg) execute primitives e, of the production used at
        derivation step `step` (an int, or one per replica). Draws, from the learners'
        stream, one uniform per replica for the action (when some primitive has several),
        from the simulator's one per replica for the outcome; step a, the logs, the change
        detector, abort. `dead_pos`, `dead_e`: replicas whose task was aborted before their
        primitive `dead_e` of this slot (their expected true values are measured). `sites`:
        with conditioned estimates, the context site of each execution."""
        tab, st, rng = self.tab, self.st, self.rng
        s, N, A = ep.s, self.N, self.lay.n_actions
        shared = self.sim.shared_state if self.sim is not None else None
        a = tab.first_act[e]
        na = tab.n_act[e]
        if na.max() > 1 and ep.sample is not None and sites is not None:
            a = a + ep.sample.action_at(sites, e, ap)
        elif na.max() > 1 and ep.sample is not None:
            a = a + ep.sample.action(e, ap)
        elif na.max() > 1:
            u = rng.random(rp.size)
            a = a.copy()
            for K, sel in by_value(na):
                if K < 2:
                    continue
                if sel is None:
                    a += _pick(st.q, (s * A + a) * N + rp, u, K, N)
                else:
                    a[sel] += _pick(st.q, (s * A + a[sel]) * N + rp[sel], u[sel], K, N)
        if self.sim is not None:
            u = self.sim.rng.random(rp.size)
            if ep.status is not None:
                assert self.dep is not None
                o = u < self.dep.reliability(a, self._true_states(rpg), ep.status, ap)
                self.dep.record(ep.status, e, o, ap)
            elif shared is not None:
                o = u < self._rel[shared].take(a)
            else:
                o = u < self._rel.take(self.sim.true_state[rpg] * A + a)
        else:
            o = self._ask(a, rpg)
        if ep.run_R is not None:
            self._measure_run(ep, ap, a)
            if dead_pos is not None and dead_e is not None and dead_pos.size:
                for ee in np.unique(dead_e).tolist():
                    self._measure_expected(ep, int(ee), dead_pos[dead_e == ee])
        if self.log or self.detect:
            if self.log:
                ep.exec_log.append((step, ap, e, a, o))
            if self.detect:
                self._detect(ep, a, ap, o, sites)
            if sites is not None:
                self._learn_contexts(ep, ap, a, sites, o)
        flat = (s * A + a) * N + rp
        self._apply(flat, o)
        ep.executed.append(flat)
        ep.succeeded.append(flat[o])
        ep.ex_r.append(rp)
        ep.ex_e.append(e)
        if alive is not None:
            alive[ap[~o]] = False
        for pos, gg in self._traced_now:
            if (hit := np.searchsorted(ap, gg)) < ap.size and ap[hit] == gg:
                self.trace[pos].executions.append((int(a[hit]), bool(o[hit])))

    def _learn_contexts(self, ep: Episode, pos: np.ndarray, a: np.ndarray, sites: np.ndarray,
                        o: np.ndarray) -> None:
        """Step a in the contexts of executions (the replicas at positions pos ran actions a
        at those sites, with outcomes o); an execution is clean when every action before it
        in the episode succeeded."""
        assert self.cond is not None and ep.clean is not None
        ep.sites_log.append(sites)              # beside exec_log's entry
        if pos.size == 0:
            return
        self.cond.learn(ep.s, ep.rid[pos], a, sites, o, ep.clean[pos])
        ep.clean[pos] &= o

    def _count(self, ep: Episode) -> None:
        """The counters of the gathered steps' uses, executions and successes."""
        st = self.st
        for arr, flats in ((st.uses, ep.used), (st.executions, ep.executed),
                           (st.successes, ep.succeeded)):
            if flats:
                np.add.at(arr.reshape(-1), np.concatenate(flats), 1)

    def _detect(self, ep: Episode, a: np.ndarray, pos: np.ndarray, o: np.ndarray,
                sites: np.ndarray | None = None) -> None:
        """Feed the outcomes (or their prediction errors, before anything learns from them)
        to the change detectors of (action, replica); `sites`: their sites, with
        conditioned estimates."""
        if pos.size == 0:
            return
        det = self.st.detector
        assert det is not None
        r = ep.rid[pos]
        watched: np.ndarray = o
        if self.errors:
            if self.cond is None or sites is None:
                watched = o - self.st.R[ep.s, a, r]
                if self.scaled:
                    watched = scale(watched, self.st.W_R[ep.s, a, r])
            else:
                assert ep.clean is not None
                slots = self.cond.slots(sites, a, ep.clean[pos])
                watched = o - self.cond.reliability(ep.s, slots, r)
                if self.scaled:
                    watched = scale(watched, self.cond.weight(ep.s, slots, r))
        stats = det[:, ep.s, a, r]
        fired = self.detector.update(stats, watched)
        det[:, ep.s, a, r] = stats
        if fired.any():
            ep.fired.append((a[fired], pos[fired]))

    def _true_states(self, replicas: np.ndarray) -> np.ndarray:
        """The true states of these replicas (global ids)."""
        env = self.env
        shared = getattr(env, "shared_state", None)
        if shared is not None:
            return np.full(replicas.size, shared, dtype=np.int64)
        return np.asarray(env.true_state, dtype=np.int64)[replicas]  # type: ignore[attr-defined]

    def _measure_run(self, ep: Episode, pos: np.ndarray, a: np.ndarray) -> None:
        """Actions a run by the replicas at positions pos: their true R and cost."""
        assert self.measure is not None and ep.run_R is not None and ep.run_C is not None
        if pos.size == 0:
            return
        assert ep.true is not None
        if ep.status_ok is not None:
            assert self.dep is not None
            true = ep.true[pos]
            ep.run_R[pos] *= self.dep.reliability(a, true, ep.status_ok, pos)
            self.dep.record(ep.status_ok, self.tab.act_prim[a], np.ones(pos.size, bool), pos)
        else:
            at: np.ndarray | slice = slice(None) if pos.size == ep.true.size else pos
            ep.run_R[at] *= self.measure.reshape(-1)[ep.true[at] * self.lay.n_actions + a]
            pos = at  # type: ignore[assignment]
        ep.run_C[pos] += self.tab.cost[a]
        ep.run_any[pos] = True  # type: ignore[index]

    def _measure_expected(self, ep: Episode, e: int, pos: np.ndarray) -> None:
        """Primitive e not run (the task was aborted) by the replicas at pos: the true R and
        cost its actions would have had on average, under the replicas' q."""
        assert self.measure is not None and ep.run_R is not None and ep.run_C is not None
        a0, K = int(self.tab.first_act[e]), int(self.tab.n_act[e])
        assert ep.true is not None
        true = ep.true[pos]
        q = self.st.q[ep.s, a0:a0 + K][:, ep.rid[pos]]
        if ep.status_ok is not None:
            assert self.dep is not None
            rel = np.stack([self.dep.reliability(np.full(pos.size, a0 + k), true, ep.status_ok,
                                                 pos) for k in range(K)])
            self.dep.record(ep.status_ok, np.full(pos.size, e), np.ones(pos.size, bool), pos)
        else:
            rel = self.measure[true][:, a0:a0 + K].T
        ep.run_R[pos] *= (q * rel).sum(axis=0)
        ep.run_C[pos] += (q * self.tab.cost[a0:a0 + K, None]).sum(axis=0)
        ep.run_any[pos] = True  # type: ignore[index]

    def run_costs(self) -> np.ndarray | None:
        """[N] the true J of what every replica ran in the last episode (when measuring), in
        the engine's column order."""
        if self.measure is None:
            return None
        out = np.empty(self.N)
        null = (1.0 - self.lay.null_reliability) + self.lay.rho * self.lay.null_cost
        for ep in self.last:
            assert ep.run_R is not None and ep.run_C is not None and ep.run_any is not None
            J = (1.0 - ep.run_R) + self.lay.rho * ep.run_C
            J[~ep.run_any] = null
            out[ep.rid] = J
        return out

    def _apply(self, flat: np.ndarray, o: np.ndarray) -> None:
        """Step a for executions at flat indices of R (action and replica) with outcomes o
        (the counters are added after the derivation)."""
        st = self.st
        W_R, R = st.W_R.reshape(-1), st.R.reshape(-1)
        w = W_R[flat]
        if self.opt.f_R != 1.0:
            w *= self.opt.f_R
        w += 1.0
        W_R[flat] = w
        rv = R[flat]
        rv += (o - rv) / w
        R[flat] = rv

    def _apply_rows(self, g: Group, a: int, w: np.ndarray | None, o: np.ndarray) -> None:
        """Step a on whole rows for action a, executed where w (None: by every replica)."""
        st, f_R = self.st, self.opt.f_R
        R, W = g.get(st.R, a), g.get(st.W_R, a)
        ex, ok = g.get(st.executions, a), g.get(st.successes, a)
        if w is None:
            if f_R != 1.0:
                W *= f_R
            W += 1.0
            d = o - R
            d /= W
            R += d
            ex += 1
            ok += o
        else:
            wf = w.astype(np.float64)
            if f_R == 1.0:
                W += wf
            else:
                W *= _factor(f_R, wf)
                W += wf
            d = wf * R
            np.subtract(o & w, d, out=d)        # w*(o - R): exact, w is 0 or 1
            d /= np.maximum(W, 1.0)             # rows not executed may have W = 0
            R += d
            ex += w
            ok += o & w

    def _apply_block(self, g: Group, a0: int, w: np.ndarray, o: np.ndarray) -> None:
        """Step a on the rows a0.. of K actions of a primitive, executed where w ([K, n])."""
        st, f_R = self.st, self.opt.f_R
        K = w.shape[0]
        R, W = g.block(st.R, a0, K), g.block(st.W_R, a0, K)
        ex, ok = g.block(st.executions, a0, K), g.block(st.successes, a0, K)
        wf = w.astype(np.float64)
        if f_R == 1.0:
            W += wf
        else:
            W *= _factor(f_R, wf)
            W += wf
        ow = w & o
        d = wf * R
        np.subtract(ow, d, out=d)               # w*(o - R): exact, w is 0 or 1
        d /= np.maximum(W, 1.0)                 # rows not executed may have W = 0
        R += d
        ex += w
        ok += ow

    def _traced(self, g: Group) -> list[tuple[int, int]]:
        """(global id, position in the group) of the traced replicas in this group, by
        position."""
        out = [(r, j - g.start) for r in self.trace if g.start <= (j := int(self.inv[r])) < g.stop]
        return sorted(out, key=lambda rj: rj[1])

    def _limit_error(self, replica: int, s: int | None = None, column: int | None = None
                     ) -> None:
        """DerivationLimitError for a replica (global id); for a context-free command, with
        where the probabilities learned by that replica (column) in state s took it."""
        note = cycle_note(self.opt, self.lay, self.c) or ""
        if not note and s is not None and column is not None and \
                self.lay.command_context_free[self.c]:
            note = limit_note(self.lay, self.c, s, self.st.p[s, :, column])
        raise DerivationLimitError(
            f"command {self.lay.commands[self.c]}: in episode {self.t}, replica {replica}'s "
            f"derivation used more than {self.limit} productions (max_derivation); the run "
            f"stops and nothing is learned from that episode{note}")

    def _ask(self, actions: np.ndarray, replicas: np.ndarray) -> np.ndarray:
        """Outcomes from the environment for these replicas' chosen actions."""
        got = self.env.execute(actions, replicas)
        out = np.asarray(got)
        if out.shape != actions.shape or out.dtype != np.bool_:
            prims = sorted({self.lay.primitives[e] for e in self.tab.act_prim[actions].tolist()})
            what = f"primitive{'s' if len(prims) > 1 else ''} {', '.join(prims)}"
            raise BackendError(
                f"{type(self.env).__name__}.execute: in episode {self.t}, asked for "
                f"{actions.size} executions of {what}, it returned {_shape(got)}; expected a "
                f"bool array of shape ({actions.size},)")
        return out.copy()

    def _check_observed(self, reported: object) -> np.ndarray:
        """A batch environment's reported states, checked: [N] ints in -1..S-1."""
        n, S = self.N, self.lay.n_states
        arr = np.asarray(reported)
        if arr.shape != (n,) or not np.issubdtype(arr.dtype, np.integer):
            raise BackendError(f"{type(self.env).__name__}.observe: in episode {self.t} it "
                               f"returned {_shape(reported)}; expected an integer array of "
                               f"shape ({n},) (a state index per replica, -1 for none)")
        if n and (arr.min() < -1 or arr.max() >= S):
            bad = int(arr[(arr < -1) | (arr >= S)][0])
            raise BackendError(f"{type(self.env).__name__}.observe: in episode {self.t} it "
                               f"reported state {bad}; the machine has states 0..{S - 1} "
                               f"(-1: none reported)")
        return arr.astype(np.int64, copy=False)


def _factor(f: float, w: np.ndarray) -> np.ndarray:
    """f where w is 1, 1 where w is 0, exactly."""
    if (f - 1.0) + 1.0 == f:     # always so for f >= 0.5 (Sterbenz)
        return (f - 1.0) * w + 1.0
    return w * f + (1.0 - w)


def listener_nbytes(listeners: list[object]) -> int:
    """Bytes of the arrays the listeners (recorder, metrics) keep, their sums' included."""
    total = 0
    for x in listeners:
        total += sum(a.nbytes for a in vars(x).values() if isinstance(a, np.ndarray))
        for sums in vars(x).values():
            if hasattr(sums, "hi"):
                total += sum(a.nbytes for a in vars(sums).values() if isinstance(a, np.ndarray))
    return total


def _listeners(listener: object) -> list[object]:
    if listener is None:
        return []
    inner = getattr(listener, "all", None)
    return list(inner) if inner is not None else [listener]


def _pick(prob: np.ndarray, base: np.ndarray, u: np.ndarray, K: int, N: int) -> np.ndarray:
    """`_pick_rows` for gathered groups: row k of each group at flat index `base + k*N`."""
    flat = prob.reshape(-1)
    if K == 2:
        return _pick_rows(u, [flat[base]])
    return _pick_block(u, flat[base + (np.arange(K - 1) * N)[:, None]])


def _pick_block(u: np.ndarray, block: np.ndarray) -> np.ndarray:
    """`_pick_rows` on a [K-1, m] block (row by row: numpy's cumsum along the first axis
    gives the same sums, much more slowly)."""
    return _pick_rows(u, list(block))


def _pick_rows(u: np.ndarray, rows: list[np.ndarray]) -> np.ndarray:
    """Index of the choice among len(rows) + 1 options whose probabilities are `rows` (the
    last one's omitted): the first k with u < p_0 + ... + p_k, the last taking the rest."""
    cum = rows[0]
    k = (u >= cum).astype(np.int64)
    for row in rows[1:]:
        cum = cum + row
        k += u >= cum
    return k


def _shape(x: object) -> str:
    """What a batch environment returned, for messages."""
    if isinstance(x, np.ndarray):
        return f"an array of shape {x.shape} and dtype {x.dtype}"
    return f"a {type(x).__name__}"
