"""The vectorised episode kernel behind `simulate` (see vectorized.py for the why).

One `Engine` runs one episode for every replica: derive each replica's task
production by production (sampling conflicting productions from p),
execute each primitive task at each position (sampling actions from q,
drawing outcomes from the simulator's true reliabilities), updating R and
its weight in execution order, then learn q (step b) and p (step c) in
closed form. Every operation is a dense ufunc over a group of replicas;
Python loops run over positions, productions and actions only.

Against the built-in `BatchSimulator` the engine draws outcomes itself from
the true reliabilities (no action ids needed); against any other
`BatchEnvironment` it asks the environment, position by position, with the
flat action id chosen by every replica that executes there.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..backends.base import BatchEnvironment
from ..errors import BackendError, DerivationLimitError
from ..learning.estimates import Cache, action_cost, production_cost, tie_lambda
from ..learning.options import Options
from ..learning.state import LearningState
from ..model.layout import Layout
from ..simulation.simulator import BatchSimulator

__all__ = ["Engine", "TraceRow"]

Mask = np.ndarray | None  # bool over the group's replicas; None: all of them
_COUNTERS = ("executions", "successes", "uses")
_PENDING = ("pending_q", "pending_p")
#: Renormalise a state's distributions after this many episodes in it: each closed-form
#: update adds at most a few ulps to |sum - 1|, so the sums stay within 1e-13 of 1.
RENORMALISE_EVERY = 64


@dataclass
class TraceRow:
    """What one traced replica did in one episode (flat ids)."""

    task: list[int] = field(default_factory=list)
    derivation: list[int] = field(default_factory=list)
    executions: list[tuple[int, bool]] = field(default_factory=list)


class _Group:
    """One believed state's slice of the arrays, for all replicas (views) or some (copies)."""

    def __init__(self, eng: Engine, s: int, idx: np.ndarray | None) -> None:
        self.s, self.idx = s, idx
        st = eng.st
        self.arrays = {k: getattr(st, k)[s] for k in ("R", "W_R", "q", "W_q", "p", "W_p")}
        self.arrays.update({k: eng.counts[k][s] for k in (*_COUNTERS, *_PENDING)})
        if idx is not None:
            self.arrays = {k: a[:, idx] for k, a in self.arrays.items()}
        a = self.arrays
        self.R, self.W_R, self.q, self.W_q = a["R"], a["W_R"], a["q"], a["W_q"]
        self.p, self.W_p = a["p"], a["W_p"]
        self.ex, self.ok, self.uses = a["executions"], a["successes"], a["uses"]
        self.pending_q, self.pending_p = a["pending_q"], a["pending_p"]
        self.n = self.R.shape[1]
        # true success probabilities: one float per action, or [A, n] rows; None: the
        # environment answers each execution itself
        self.r: list[float] | np.ndarray | None = None
        sim = eng.sim
        if sim is None:
            return
        shared = sim.shared_state
        if shared is not None:
            self.r = sim.scenario.reliability[shared].tolist()
        else:
            true = sim.true_state if idx is None else sim.true_state[idx]
            self.r = sim.scenario.reliability[true].T.copy()

    def scatter(self, eng: Engine) -> None:
        if self.idx is None:
            return
        st = eng.st
        for k, a in self.arrays.items():
            target = eng.counts[k] if k in eng.counts else getattr(st, k)
            target[self.s][:, self.idx] = a


class Engine:
    """Runs episodes for all replicas of a `LearningState` against a batch environment."""

    def __init__(self, lay: Layout, command: int, opt: Options, st: LearningState,
                 rng: np.random.Generator, env: BatchSimulator | BatchEnvironment) -> None:
        self.lay, self.c, self.opt, self.st, self.rng, self.env = lay, command, opt, st, rng, env
        #: the built-in simulator, whose true reliabilities the engine draws outcomes from
        self.sim = env if isinstance(env, BatchSimulator) else None
        self.simulated = self.sim is not None
        self._outcome_rng = rng if self.sim is None else self.sim.rng
        self.abort = opt.on_failure == "abort"
        self.limit = opt.max_derivation
        self.trace: dict[int, TraceRow] = {}
        self.t = 0
        # counters as float64 while running (exact below 2**53; dense float ufuncs are fast)
        self.counts = {k: getattr(st, k).astype(np.float64) for k in _COUNTERS}
        # closed-form updates applied since the last renormalisation, per group and replica
        self.counts["pending_q"] = np.zeros(st.W_q.shape)
        self.counts["pending_p"] = np.zeros(st.W_p.shape)
        self.since = [0] * lay.n_states    # episodes in each state since its renormalisation
        self.prods = [[(i, lay.production_terminals[i], int(lay.production_next[i]))
                       for i in lay.nonterminal_productions[x]]
                      for x in range(lay.n_nonterminals)]
        self.common_next = [nx[0] if len(set(nx)) == 1 else None
                            for nx in ([n for _, _, n in ps] for ps in self.prods)]
        # per (state, action): is W_R >= 1 for every replica? (then it stays so: W <- f*W + 1)
        self.safe = [[False] * lay.n_actions for _ in range(lay.n_states)]
        #: After an episode in which every replica believed one state: the primitive
        #: estimates and the J of the conflicting productions used, after learning.
        self.last_cache: Cache | None = None
        self.last_costs: dict[int, np.ndarray] = {}

    def finish(self) -> None:
        """Renormalise what is pending; write the counters back into the state (as int64)."""
        for s in range(self.lay.n_states):
            self._renormalise(s)
        for k in _COUNTERS:
            getattr(self.st, k)[...] = self.counts[k].astype(np.int64)

    def _renormalise(self, s: int) -> None:
        """Divide every group of q and p updated since the last time by its sum."""
        lay, st = self.lay, self.st
        self.since[s] = 0
        for prob, pend, groups in ((st.q[s], self.counts["pending_q"][s], lay.primitive_actions),
                                   (st.p[s], self.counts["pending_p"][s],
                                    lay.nonterminal_productions)):
            for row, rows in enumerate(groups):
                if len(rows) > 1 and pend[row].any():
                    _renormalise(prob, rows, pend[row])
                    pend[row] = 0.0

    # -- one episode --------------------------------------------------------------

    def episode(self, t: int) -> list[int]:
        """Run episode t for every replica; the believed states that learned."""
        self.t = t
        st = self.st
        reported = self.env.observe()
        if not self.simulated:
            reported = self._check_observed(reported)
        np.copyto(st.belief, reported, where=reported >= 0)
        b = st.belief
        s0 = int(b[0])
        if (b == s0).all():
            self._run(_Group(self, s0, None))
            touched = [s0]
        else:
            self.last_cache, self.last_costs = None, {}
            touched = []
            for s in range(self.lay.n_states):
                idx = np.flatnonzero(b == s)
                if idx.size:
                    g = _Group(self, s, idx)
                    self._run(g)
                    g.scatter(self)
                    touched.append(s)
        for s in touched:
            self.since[s] += 1
            if self.since[s] >= RENORMALISE_EVERY:
                self._renormalise(s)
        return touched

    def _run(self, g: _Group) -> None:
        lay, rng = self.lay, self.rng
        n = g.n
        self.g = g
        self.alive = np.ones(n, dtype=bool) if self.abort else None
        self.k_q: dict[int, np.ndarray] = {}      # executions per multi-action primitive
        self.fk: dict[int, np.ndarray] = {}       # f_q ** executions, when f_q < 1
        self.cum: dict[int, list[np.ndarray]] = {}
        safe = self.safe[g.s]
        for a in range(lay.n_actions):
            if not safe[a]:
                safe[a] = bool(self.st.W_R[g.s, a].min() >= 1.0)
        self.local = self._local_trace(g.idx)
        k_p: dict[int, np.ndarray] = {}           # uses per conflicting nonterminal
        at = lay.command_start[self.c]            # every replica is at `at` (-1: all done)
        cur: np.ndarray | None = None            # or: each replica's nonterminal (-1: done)
        present: list[int] = []                   # then: the nonterminals some replica is at
        steps = 0
        while True:
            if cur is None:
                if at < 0:
                    break
                groups: list[tuple[int, Mask]] = [(at, None)]
            else:
                groups = [(x, cur == x) for x in present]
                if not groups:
                    break
            if steps >= self.limit:
                self._limit_error(g, cur)
            steps += 1
            moves: list[tuple[int, Mask]] = []
            for x, mx in groups:
                prods = self.prods[x]
                if len(prods) == 1:
                    chosen: list[tuple[tuple[int, tuple[int, ...], int], Mask]] = [
                        (prods[0], mx)]
                else:
                    chosen = self._choose(g.p, prods, rng.random(n), mx)
                    if x in k_p:
                        k_p[x] += 1.0 if mx is None else mx
                    else:
                        k_p[x] = np.ones(n) if mx is None else mx.astype(np.float64)
                for (i, terms, nxt), m in chosen:
                    g.uses[i] += 1.0 if m is None else m
                    if self.local:
                        self._trace_production(i, terms, m)
                    for e in terms:
                        self._execute(e, m)
                    moves.append((nxt, m))
            if cur is None and self.common_next[groups[0][0]] is not None:
                at = self.common_next[groups[0][0]]
                continue
            if cur is None:
                cur = np.full(n, at, dtype=np.int64)
            for nxt, m in moves:
                np.copyto(cur, nxt, where=m if m is not None else True)
            c0 = int(cur[0])
            if (cur == c0).all():
                cur, at = None, c0
            else:
                present = sorted({nxt for nxt, m in moves
                                  if nxt >= 0 and (m is None or bool(m.any()))})
        self._learn(g, k_p)

    @staticmethod
    def _choose(p: np.ndarray, prods: list, u: np.ndarray, mx: Mask) -> list:
        """Sample one production per replica: the k-th where u < p_0 + ... + p_k first holds."""
        chosen = []
        cum = None
        below = None
        last = len(prods) - 1
        for k, prod in enumerate(prods):
            if k < last:
                cum = p[prod[0]] if cum is None else cum + p[prod[0]]
                g = u < cum
                m = g if below is None else g & ~below
                below = g
            else:
                m = ~below
            if mx is not None:
                m = m & mx
            chosen.append((prod, m))
        return chosen

    def _limit_error(self, g: _Group, cur: np.ndarray | None) -> None:
        j = 0 if cur is None else int(np.flatnonzero(cur >= 0)[0])
        r = j if g.idx is None else int(g.idx[j])
        raise DerivationLimitError(
            f"command {self.lay.commands[self.c]}: in episode {self.t}, replica {r}'s "
            f"derivation used more than {self.limit} productions (max_derivation); the run "
            f"stops and nothing is learned from that episode")

    # -- one primitive task at one position ----------------------------------------

    def _execute(self, e: int, m: Mask) -> None:
        g, opt = self.g, self.opt
        n = g.n
        if self.alive is not None:
            m = self.alive.copy() if m is None else m & self.alive
        mf = None if m is None else m.astype(np.float64)
        acts = self.lay.primitive_actions[e]
        K = len(acts)
        r = g.r
        picks: list[tuple[int, np.ndarray | None]]
        below: list[np.ndarray] | None = None
        if K == 1:
            picks = [(acts.start, mf)]
            if r is not None:
                rc = r[acts.start]
        else:
            below = self._below(e, self.rng.random(n))   # K-1 floats: 1 where choice <= k
            chosen = [below[0]]                          # 1 where action k is chosen
            chosen += [below[k] - below[k - 1] for k in range(1, K - 1)]
            chosen.append(1.0 - below[-1])
            if r is not None:
                rc = chosen[0] * r[acts.start]           # exact: one term is nonzero
                for w, a in zip(chosen[1:], acts[1:], strict=True):
                    rc += w * r[a]
            picks = [(a, w if mf is None else w * mf) for a, w in zip(acts, chosen, strict=True)]
        o = self._ask(acts, below, m) if r is None else self._outcome_rng.random(n) < rc
        if m is not None:
            o &= m
        of = o.astype(np.float64)
        fR = opt.f_R
        safe = self.safe[g.s]
        for a, w in picks:
            R, W = g.R[a], g.W_R[a]
            if w is None:                       # every replica executes a
                if fR != 1.0:
                    W *= fR
                W += 1.0
                d = of - R
                d /= W
                R += d
                g.ex[a] += 1.0
                g.ok[a] += of
                continue
            if fR == 1.0:
                W += w
            else:
                W *= _factor(fR, w)
                W += w
            ow = w * of
            g.ok[a] += ow
            g.ex[a] += w
            d = w * R
            np.subtract(ow, d, out=d)           # w*(o - R): exact, w is 0 or 1
            d /= W if safe[a] else np.maximum(W, 1.0)   # unpicked rows may still have W = 0
            R += d
        if K > 1:
            k = self.k_q.get(e)
            if k is None:
                self.k_q[e] = np.ones(n) if mf is None else mf
            else:
                k += 1.0 if mf is None else mf
            if opt.f_q != 1.0:
                step = np.full(n, opt.f_q) if mf is None else _factor(opt.f_q, mf)
                fk = self.fk.get(e)
                if fk is None:
                    self.fk[e] = step
                else:
                    fk *= step
        if self.alive is not None and m is not None:
            self.alive &= o | ~m
        if self.local:
            self._trace_execution(acts, picks, m, o)

    def _ask(self, acts: range, below: list[np.ndarray] | None, m: Mask) -> np.ndarray:
        """Outcomes from the environment for the replicas of the group that execute (m)."""
        g = self.g
        if below is None:
            ids = np.full(g.n, acts.start, dtype=np.int64)
        else:   # the chosen action is the last one less one per k with choice <= k
            ids = (acts.stop - 1) - np.add.reduce(below).astype(np.int64)
        rows = None if m is None else np.flatnonzero(m)
        if rows is not None:
            ids = ids[rows]
            if ids.size == 0:
                return np.zeros(g.n, dtype=bool)
        replicas = rows if g.idx is None else (g.idx if rows is None else g.idx[rows])
        got = self.env.execute(ids, replicas)
        out = np.asarray(got)
        if out.shape != ids.shape or out.dtype != np.bool_:
            prim = self.lay.primitives[int(self.lay.action_primitive[acts.start])]
            raise BackendError(
                f"{type(self.env).__name__}.execute: in episode {self.t}, asked for {ids.size} "
                f"executions of primitive {prim}, it returned {_shape(got)}; expected a bool "
                f"array of shape ({ids.size},)")
        if rows is None:
            return out.copy()
        o = np.zeros(g.n, dtype=bool)
        o[rows] = out
        return o

    def _check_observed(self, reported: object) -> np.ndarray:
        """A batch environment's reported states, checked: [N] ints in -1..S-1."""
        n, S = self.st.belief.shape[0], self.lay.n_states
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

    def _below(self, e: int, u: np.ndarray) -> list[np.ndarray]:
        """[u < q_0 + ... + q_k as float for k < K-1] (cumulative sums cached per episode)."""
        cum = self.cum.get(e)
        if cum is None:
            q = self.g.q
            acts = self.lay.primitive_actions[e]
            cum = [q[acts.start]]
            for a in acts[1:-1]:
                cum.append(cum[-1] + q[a])
            self.cum[e] = cum
        return [(u < c).astype(np.float64) for c in cum]

    # -- learning after the task ---------------------------------------------------

    def _learn(self, g: _Group, k_p: dict[int, np.ndarray]) -> None:
        lay, opt = self.lay, self.opt
        # b. q of every multi-action primitive executed: lambda from argmin J after a
        for e, k in self.k_q.items():
            acts = lay.primitive_actions[e]
            lam = tie_lambda([action_cost(lay, g.R, a) for a in acts])
            step = _closed_form(g.W_q, e, k, opt.f_q, self.fk.get(e))
            _nikolic_fu(g.q, acts, lam, step)
            g.pending_q[e] += k
        # c. p of every conflicting nonterminal used: lambda from argmin J after a and b
        cache: Cache = {}
        costs: dict[int, np.ndarray] = {}
        for x, k in k_p.items():
            prods = lay.nonterminal_productions[x]
            for i in prods:
                costs[i] = production_cost(lay, g.R, g.q, i, opt.propagation, cache)
            lam = tie_lambda([costs[i] for i in prods])
            fk = None if opt.f_p == 1.0 else np.power(opt.f_p, k)
            step = _closed_form(g.W_p, x, k, opt.f_p, fk)
            _nikolic_fu(g.p, prods, lam, step)
            g.pending_p[x] += k
        self.last_cache, self.last_costs = (cache, costs) if g.idx is None else (None, {})
        self.st.episodes[g.s, g.idx if g.idx is not None else slice(None)] += 1

    # -- tracing -----------------------------------------------------------------

    def _local_trace(self, idx: np.ndarray | None) -> list[tuple[int, int]]:
        if not self.trace:
            return []
        if idx is None:
            return [(r, r) for r in self.trace]
        out = []
        for r in self.trace:
            j = int(np.searchsorted(idx, r))
            if j < idx.size and idx[j] == r:
                out.append((r, j))
        return out

    def _trace_production(self, i: int, terms: tuple[int, ...], m: Mask) -> None:
        for r, j in self.local:
            if m is None or m[j]:
                self.trace[r].derivation.append(i)
                self.trace[r].task.extend(terms)

    def _trace_execution(self, acts: range, picks: list, m: Mask, o: np.ndarray) -> None:
        for r, j in self.local:
            if m is None or m[j]:
                a = next(a for a, w in picks if w is None or w[j] == 1.0)
                self.trace[r].executions.append((a, bool(o[j])))


def _shape(x: object) -> str:
    """What a batch environment returned, for messages."""
    if isinstance(x, np.ndarray):
        return f"an array of shape {x.shape} and dtype {x.dtype}"
    return f"a {type(x).__name__}"


def _factor(f: float, w: np.ndarray) -> np.ndarray:
    """f where w is 1, 1 where w is 0, exactly."""
    if (f - 1.0) + 1.0 == f:     # always so for f >= 0.5 (Sterbenz)
        return (f - 1.0) * w + 1.0
    return w * f + (1.0 - w)


def _closed_form(W: np.ndarray, row: int, k: np.ndarray, f: float,
                 fk: np.ndarray | None) -> np.ndarray:
    """Apply k updates `W <- f*W + 1` to W[row]; return the step G/W_k of `p += (lam-p)*step`.

    With M = W*p, k updates give M_k = f^k M + lam*G and W_k = f^k W + G where
    G = 1 + f + ... + f^(k-1); hence p_k = p + (lam - p) * G / W_k. Where k = 0
    the step is exactly 0, so p stays exactly as it was.
    """
    if f == 1.0:
        W[row] += k
        return k / W[row]
    assert fk is not None
    G = (1.0 - fk) / (1.0 - f)
    W[row] *= fk
    W[row] += G
    return G / W[row]


def _nikolic_fu(prob: np.ndarray, rows: range, lam: list[np.ndarray], step: np.ndarray) -> None:
    """`p += (lam - p) * step` over a group (step 0: p stays exactly as it was)."""
    for lk, r in zip(lam, rows, strict=True):
        d = lk - prob[r]
        d *= step
        prob[r] += d


def _renormalise(prob: np.ndarray, rows: range, pending: np.ndarray) -> None:
    """Divide a group by its sum where `pending` > 0 (elsewhere by exactly 1)."""
    total = prob[rows.start] + prob[rows.start + 1]
    for r in rows[2:]:
        total += prob[r]
    total -= 1.0                       # exact (Sterbenz): the sum is within ulps of 1
    total *= np.minimum(pending, 1.0)  # 0 where nothing was updated
    total += 1.0
    for r in rows:
        prob[r] /= total
