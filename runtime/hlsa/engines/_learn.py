"""Learning after an episode, on what the episode touched only.

Steps b and c of the semantics for a group of replicas (one believed state):
every multi-action primitive a replica executed k times moves its q towards
the one-hot of the least-J action in closed form (k updates sharing one
lambda: with M = W*q, `M <- f*M + lambda`, `W <- f*W + 1`, k times), and every
conflicting nonterminal it used k times moves its p the same way towards the
least-J production. A primitive (or nonterminal) that many replicas of the
group touched is learned on whole rows (a replica that did not touch it gets
a step of exactly 0, so its values do not change); one that few touched is
learned on the gathered (replica, primitive) pairs. Both give the same
numbers bit for bit. The primitive estimates (R and C of every primitive
task, per state and replica) are kept in a cache, updated where they change,
so valuing a production costs a gather per terminal.

Each closed-form update moves a group's sum away from 1 by a few ulps, so
the groups updated since the last time are divided by their sums every 64
episodes in a state and at the end of a run (`renormalise`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal, Protocol

import numpy as np

from ..learning.options import Options
from ..learning.schemes import SCHEMES, EstimatorScheme, RewardScheme, reward_bounds
from ..learning.state import LearningState
from ..learning.valuations import VALUATIONS
from ..model.layout import Layout
from ._group import Group
from ._hulls import GroupHulls
from ._tables import Tables
from ._tree_hulls import GroupStack, GroupTreeHulls

if TYPE_CHECKING:
    from ._episode import Episode

__all__ = ["Learning", "Listener", "Listeners", "tie_block"]

Kind = Literal["p", "q"]


class Listener(Protocol):
    """What a statistics recorder hears about, as it happens."""

    def changed_rows(self, g: Group, kind: Kind, start: int, old: np.ndarray | None,
                     new: np.ndarray) -> None:
        """Rows start.. (production or action ids) of p or q changed for the whole group:
        `new` ([K, n]) holds their values now; `old` what they were, or None when the group
        is every replica (then `new` is all there is to know)."""

    def changed_pairs(self, s: int, kind: Kind, rows: np.ndarray, r: np.ndarray,
                      old: np.ndarray, new: np.ndarray) -> None:
        """p or q of row `rows[..., j]` and replica `r[j]` went from `old[..., j]` to
        `new[..., j]` (rows, old and new of shape [m] or [K, m])."""

    def changed_estimates(self, s: int, e: np.ndarray, r: np.ndarray | None,
                          g: Group | None) -> None:
        """The cached R and C of primitives e changed: for replicas r (pairs), or for the
        whole group g (then e lists primitives and r is None)."""

    def replica_arrays(self) -> list[np.ndarray]:
        """The listener's arrays whose last axis is the replicas' columns (the engine moves
        their columns with the replicas')."""


class Listeners:
    """Several listeners heard as one."""

    def __init__(self, *listeners: Listener) -> None:
        self.all = [x for x in listeners if x is not None]

    def changed_rows(self, g: Group, kind: Kind, start: int, old: np.ndarray | None,
                     new: np.ndarray) -> None:
        for x in self.all:
            x.changed_rows(g, kind, start, old, new)

    def changed_pairs(self, s: int, kind: Kind, rows: np.ndarray, r: np.ndarray,
                      old: np.ndarray, new: np.ndarray) -> None:
        for x in self.all:
            x.changed_pairs(s, kind, rows, r, old, new)

    def changed_estimates(self, s: int, e: np.ndarray, r: np.ndarray | None,
                          g: Group | None) -> None:
        for x in self.all:
            x.changed_estimates(s, e, r, g)


def tie_block(J: np.ndarray) -> np.ndarray:
    """`tie` on a [K, n] block of costs: one-hot of the argmin of each column, ties sharing."""
    if J.shape[0] == 2:
        lam = np.empty_like(J)
        both = np.less(J[0], J[1]).view(np.uint8) + np.less_equal(J[0], J[1]).view(np.uint8)
        np.multiply(both, 0.5, out=lam[0])      # 1 where the first is less, 0.5 on a tie
        np.subtract(1.0, lam[0], out=lam[1])
        return lam
    flags = J.min(axis=0) == J
    return flags * (1.0 / flags.sum(axis=0))


def by_value(v: np.ndarray) -> list[tuple[int, np.ndarray | None]]:
    """The distinct values of a small-integer array with where each occurs (None: all)."""
    lo, hi = int(v.min()), int(v.max())
    if lo == hi:
        return [(lo, None)]
    counts = np.bincount(v - lo)
    return [(lo + int(c), np.flatnonzero(v == lo + c)) for c in np.flatnonzero(counts)]


class _Pairs:
    """Distinct (id, replica) pairs of a list of them, with how often each occurs.

    Cost follows the number of pairs: a stamp array marks one position per distinct
    key; when the pairs are many compared with the table, one counting pass over it is
    cheaper and gives them in order.
    """

    def __init__(self, n_ids: int, N: int) -> None:
        self.N = N
        self.size = n_ids * N
        self.count = np.zeros(self.size, dtype=np.int64)
        self.stamp = np.zeros(self.size, dtype=np.int64)

    def __call__(self, ids: np.ndarray, reps: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        keys = ids * self.N + reps
        if keys.size == 0:
            return keys, keys, keys
        if 4 * keys.size >= self.size:
            counts = np.bincount(keys, minlength=self.size)
            uniq = np.flatnonzero(counts)
            k = counts[uniq]
        else:
            np.add.at(self.count, keys, 1)
            pos = np.arange(keys.size, dtype=np.int64)
            self.stamp[keys] = pos                 # some position of each key wins
            uniq = keys[self.stamp[keys] == pos]
            k = self.count[uniq]
            self.count[uniq] = 0
        idv, rv = np.divmod(uniq, self.N)
        return idv, rv, k


class Learning:
    """Steps b and c for the engine, the estimate cache and renormalisation."""

    #: learn on whole rows when at least this fraction of the group touched the row
    DENSE = 1 / 3

    def __init__(self, lay: Layout, opt: Options, st: LearningState, tab: Tables,
                 listener: Listener | None = None, command: int = 0) -> None:
        self.lay, self.opt, self.st, self.tab = lay, opt, st, tab
        self.command = command
        #: the scheme and the valuation the options name
        self.scheme = SCHEMES.of(opt)
        self.by_task = VALUATIONS.of(opt).whole_task
        #: a context-free command (derived with a stack: valued by `_tree_hulls`)
        self.context_free = lay.command_context_free[command]
        #: per primitive, the largest rho*C of its actions (a reward scheme's action rewards)
        self.top_cost = np.array([max(lay.rho * lay.cost_list[a] for a in r)
                                  for r in lay.primitive_actions])
        bounds = reward_bounds(lay, command, self.by_task)
        self.bounds = np.ones(lay.n_nonterminals)
        for x, b in bounds.items():
            self.bounds[x] = b
        #: per primitive, the conflicting nonterminals valuing it (for restarts)
        self.valuing = [[x for x in lay.learning_nonterminals(command)
                         if any(e in lay.production_terminals[i]
                                for i in lay.nonterminal_productions[x])]
                        for e in range(lay.n_primitives)]
        self.listener = listener
        self.N = N = st.n_replicas
        S, E, X = lay.n_states, lay.n_primitives, lay.n_nonterminals
        self.S, self.E, self.A, self.P, self.X = S, E, lay.n_actions, lay.n_productions, X
        self.rho = lay.rho
        self.null_J = (1.0 - lay.null_reliability) + lay.rho * lay.null_cost
        self.greedy = opt.propagation == "greedy"
        for k in ("R", "W_R", "q", "W_q", "p", "W_p", "executions", "successes", "uses",
                  "episodes", "belief"):
            a = getattr(st, k)
            if not a.flags.c_contiguous:
                setattr(st, k, np.ascontiguousarray(a))
        self.pairs_e = _Pairs(E, N)
        self.pairs_x = _Pairs(X, N)
        #: groups updated since their last renormalisation, per state
        self.pending_q = np.zeros((S, E, N), dtype=bool)
        self.pending_p = np.zeros((S, X, N), dtype=bool)
        self._pow_q = np.ones(1)
        self._pow_p = np.ones(1)
        # the estimate cache, [S, E + 1, N]: row E of every state is a sentinel (R 1, C 0)
        # that padded positions of productions point to
        self.E1 = E + 1
        self.R3 = np.empty((S, E + 1, N))
        self.C3 = np.empty((S, E + 1, N))
        self.R3[:, E], self.C3[:, E] = 1.0, 0.0
        self.Rest, self.Cest = self.R3.reshape(-1), self.C3.reshape(-1)
        for s in range(S):
            g = Group(s, 0, N, N)
            for e in range(E):
                self._estimate_row(g, e)

    def replica_arrays(self) -> list[np.ndarray]:
        """The caches and flags whose last axis is the replicas' columns (the counting
        scratch arrays are all zero between uses)."""
        return [self.R3, self.C3, self.pending_q, self.pending_p]

    def working_nbytes(self) -> int:
        """Bytes of the arrays kept beside the learning state."""
        arrays = [self.pending_q, self.pending_p, self.pairs_e.count, self.pairs_e.stamp,
                  self.pairs_x.count, self.pairs_x.stamp, self.R3, self.C3, self._pow_q,
                  self._pow_p, self.bounds, self.top_cost]
        return sum(a.nbytes for a in arrays)

    # -- estimates --------------------------------------------------------------------

    def _estimate_row(self, g: Group, e: int) -> None:
        """R and C of primitive e for the whole group, into the cache."""
        st, tab = self.st, self.tab
        a0, K = int(tab.first_act[e]), int(tab.n_act[e])
        if K == 1:
            Re = g.copy(st.R, a0)
            Ce = np.full(g.n, tab.cost[a0])
        else:
            R = g.block(st.R, a0, K)
            cost = tab.cost[a0:a0 + K, None]
            w = tie_block((1.0 - R) + self.rho * cost) if self.greedy else g.block(st.q, a0, K)
            Re = (w * R).sum(axis=0)            # over K rows: in order, as the learner adds
            Ce = (w * cost).sum(axis=0)
        self.R3[g.s, e, g.sl] = Re
        self.C3[g.s, e, g.sl] = Ce

    def _estimate_pairs(self, s: int, e: np.ndarray, r: np.ndarray) -> None:
        """R and C of primitive e[j] for replica r[j], into the cache."""
        tab, N, A = self.tab, self.N, self.A
        Rf, qf = self.st.R.reshape(-1), self.st.q.reshape(-1)
        a0 = tab.first_act[e]
        Re = Rf[(s * A + a0) * N + r]           # fresh copies (fancy indexing)
        Ce = tab.cost[a0]
        for K, sel in by_value(tab.n_act[e]):
            if K < 2:
                continue
            rows = (a0 if sel is None else a0[sel]) + np.arange(K)[:, None]    # [K, m]
            flat = (s * A + rows) * N + (r if sel is None else r[sel])
            R = Rf[flat]
            cost = tab.cost[rows]
            w = tie_block((1.0 - R) + self.rho * cost) if self.greedy else qf[flat]
            Rs, Cs = (w * R).sum(axis=0), (w * cost).sum(axis=0)
            if sel is None:
                Re, Ce = Rs, Cs
            else:
                Re[sel], Ce[sel] = Rs, Cs
        flat = (s * self.E1 + e) * N + r
        self.Rest[flat] = Re
        self.Cest[flat] = Ce

    def production_costs(self, s: int, i: np.ndarray, r: np.ndarray) -> np.ndarray:
        """J of productions i (any shape) for replicas r (broadcast against i) in state s,
        each valued by its own terminals."""
        tab, N = self.tab, self.N
        nt = tab.n_terms[i]
        L = int(nt.max(initial=0))
        if L == 0:
            return np.full(np.broadcast(i, r).shape, self.null_J)
        base = s * self.E1 * N + r
        terms = tab.terms_e[i]                  # [..., L]
        flat = terms[..., 0] * N + base
        R = self.Rest[flat]
        C = self.Cest[flat]
        for j in range(1, L):
            flat = terms[..., j] * N + base
            R *= self.Rest[flat]
            C += self.Cest[flat]
        J = (1.0 - R) + self.rho * C
        if (nt == 0).any():
            J[np.broadcast_to(nt == 0, J.shape)] = self.null_J
        return J

    def production_cost_row(self, g: Group, i: int) -> np.ndarray:
        """J of production i for the whole group, valued by its own terminals."""
        terms = self.lay.production_terminals[i]
        if not terms:
            return np.full(g.n, self.null_J)
        R = g.get(self.R3, terms[0])
        C = g.get(self.C3, terms[0])
        for e in terms[1:]:
            R = R * g.get(self.R3, e)
            C = C + g.get(self.C3, e)
        return (1.0 - R) + self.rho * C

    # -- one episode ----------------------------------------------------------------

    def episode(self, ep: Episode) -> None:
        """Steps b and c for one group's episode (step a happened during it), then the
        restarts the change detector asked for."""
        g = ep.group
        closed_b = not self.scheme.sequential
        closed_c = closed_b and not self.by_task
        if not closed_b:
            self._sequential_b(ep)
        rows_e, (e, r, k) = self._rows(g, ep.rows_e, ep.ex_e, ep.ex_r, self.pairs_e, self.E)
        # b in closed form, and the estimates of everything executed (R changed; q too)
        for e_row, k_row in rows_e.items():
            self._learn_q_row(g, e_row, k_row, learn=closed_b)
        if e.size:
            self._learn_q_pairs(g.s, e, r, k, learn=closed_b)
        if self.listener is not None:
            if rows_e:
                self.listener.changed_estimates(g.s, np.array(list(rows_e)), None, g)
            if e.size:
                self.listener.changed_estimates(g.s, e, r, None)
        # c
        if closed_c:
            rows_x, (x, r, k) = self._rows(g, ep.rows_x, ep.use_x, ep.use_r, self.pairs_x,
                                           self.X)
            for x_row, k_row in rows_x.items():
                self._learn_p_row(g, x_row, k_row)
            if x.size:
                self._learn_p_pairs(g.s, x, r, k)
        else:
            self._sequential_c(ep)
        self.st.episodes[g.s, g.sl] += 1
        for a, pos in ep.fired:
            self._restart(g, a, pos)

    # -- schemes that learn execution by execution, use by use -------------------------

    def _sequential_b(self, ep: Episode) -> None:
        """Step b of a reward scheme: every execution of a multi-action primitive, in order."""
        tab, N, A, opt = self.tab, self.N, self.A, self.opt
        scheme = self.scheme
        assert isinstance(scheme, RewardScheme)
        s = ep.s
        qf, Wf = self.st.q.reshape(-1), self.st.W_q.reshape(-1)
        for _k, pos, e, a, o in ep.exec_log:
            several = tab.n_act[e] > 1
            if not several.any():
                continue
            if not several.all():
                pos, e, a, o = pos[several], e[several], a[several], o[several]
            r = ep.rid[pos]
            wflat = (s * self.E + e) * N + r
            Wf[wflat] = opt.f_q * Wf[wflat] + 1.0
            for K, sel in by_value(tab.n_act[e]):
                es, rs, as_, os_ = (e, r, a, o) if sel is None else (e[sel], r[sel], a[sel],
                                                                     o[sel])
                rows = tab.first_act[es] + np.arange(K)[:, None]
                flat = (s * A + rows) * N + rs
                old = qf[flat]
                onehot = (rows == as_).astype(np.float64)
                top = self.top_cost[es]
                beta = (os_ - self.rho * tab.cost[as_] + top) / (1.0 + top)
                new = scheme.move(old, onehot, beta)
                qf[flat] = new
                if self.listener is not None:
                    self.listener.changed_pairs(s, "q", rows, rs, old, new)
            self.pending_q.reshape(-1)[wflat] = True

    def _sequential_c(self, ep: Episode) -> None:
        """Step c use by use, in derivation order: a reward scheme, and any scheme valuing
        whole tasks (a use's lambda then depends on the prefix before it)."""
        tab, N, P, opt, lay = self.tab, self.N, self.P, self.opt, self.lay
        g, s = ep.group, ep.s
        n = g.n
        pf, Wf = self.st.p.reshape(-1), self.st.W_p.reshape(-1)
        by_task, scheme = self.by_task, self.scheme
        hulls = None
        walk = None                              # a context-free derivation, replayed
        if by_task and isinstance(scheme, EstimatorScheme):
            R = g.block(self.R3, 0, self.E1)
            C = g.block(self.C3, 0, self.E1)
            if self.context_free:
                walk = GroupStack(GroupTreeHulls(lay, tab, self.command, R, C),
                                  lay.command_start[self.command])
            else:
                hulls = GroupHulls(lay, tab, self.command, R, C)
        R_pre, C_pre = np.ones(n), np.zeros(n)
        empty = np.ones(n, dtype=bool)
        realized = self._realized(ep) if isinstance(scheme, RewardScheme) else None
        for k, (pos, i) in enumerate(ep.steps_log):
            if walk is not None:
                walk.next(pos)
            x = tab.prod_nt[i]
            conf = tab.n_alt[x] > 1
            if conf.any():
                cp = pos[conf] if not conf.all() else pos
                ci, cx = (i[conf], x[conf]) if not conf.all() else (i, x)
                r = g.rid[cp]
                wflat = (s * self.X + cx) * N + r
                for K, sel in by_value(tab.n_alt[cx]):
                    ps_, is_, xs, rs = (cp, ci, cx, r) if sel is None else (cp[sel], ci[sel],
                                                                            cx[sel], r[sel])
                    rows = tab.first_prod[xs] + np.arange(K)[:, None]
                    flat = (s * P + rows) * N + rs
                    old = pf[flat]
                    onehot = (rows == is_).astype(np.float64)
                    if isinstance(scheme, EstimatorScheme):
                        if hulls is not None:
                            J = np.empty(rows.shape)
                            for xx in np.unique(xs).tolist():
                                m = np.flatnonzero(xs == xx)
                                J[:, m] = hulls.alternatives(xx, ps_[m], R_pre[ps_[m]],
                                                             C_pre[ps_[m]], empty[ps_[m]])
                        elif walk is not None:
                            J = np.empty(rows.shape)
                            for xx in np.unique(xs).tolist():
                                m = np.flatnonzero(xs == xx)
                                J[:, m] = walk.alternatives(xx, ps_[m])
                        else:
                            J = self.production_costs(s, rows, rs)
                        wsel = (s * self.X + xs) * N + rs
                        w = Wf[wsel]
                        new = self._move(old, tie_block(J), w, np.ones(rs.size), opt.f_p, "p")
                        Wf[wsel] = w                 # the move counted the use
                    else:
                        assert realized is not None
                        Jr, ok = realized(k, ps_, is_)
                        beta = np.where(ok, np.maximum(0.0, 1.0 - Jr / self.bounds[xs]), 0.0)
                        new = scheme.move(old, onehot, beta)
                    pf[flat] = new
                    if self.listener is not None:
                        self.listener.changed_pairs(s, "p", rows, rs, old, new)
                if scheme.sequential:          # an estimator scheme's move counted the use
                    Wf[wflat] = opt.f_p * Wf[wflat] + 1.0
                self.pending_p.reshape(-1)[wflat] = True
            if walk is not None:
                walk.expand(pos, i)
            elif by_task and not self.context_free:   # extend the prefixes by the productions
                for j in range(tab.max_terms):
                    e = tab.terms[i, j]
                    has = e >= 0
                    if not has.any():
                        break
                    pp = pos[has]
                    flat = (s * self.E1 + e[has]) * N + g.rid[pp]
                    R_pre[pp] *= self.Rest[flat]
                    C_pre[pp] += self.Cest[flat]
                    empty[pp] = False

    def _realized(self, ep: Episode):
        """For a reward scheme: the realized J of a use's production (by its own terminals:
        None where some were not executed) or of the whole task, as a function of (step, pos,
        i)."""
        tab, lay = self.tab, self.lay
        steps, n = len(ep.steps_log), ep.group.n
        ok = np.ones((steps, n), dtype=bool)
        cost = np.zeros((steps, n))
        count = np.zeros((steps, n), dtype=np.int64)
        for k, pos, _e, a, o in ep.exec_log:
            ok[k, pos] &= o
            cost[k, pos] += tab.cost[a]
            count[k, pos] += 1
        null = self.null_J
        if self.by_task:
            terms = np.zeros(n, dtype=bool)
            for pos, i in ep.steps_log:
                terms[pos] |= tab.n_terms[i] > 0
            whole = (1.0 - ok.all(axis=0)) + lay.rho * cost.sum(axis=0)
            whole[~terms] = null

            def task(k: int, pos: np.ndarray, i: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
                return whole[pos], np.ones(pos.size, dtype=bool)
            return task

        def own(k: int, pos: np.ndarray, i: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            nt = tab.n_terms[i]
            J = (1.0 - ok[k, pos]) + lay.rho * cost[k, pos]
            J[nt == 0] = null
            return J, count[k, pos] == nt
        return own

    def _restart(self, g: Group, a: np.ndarray, pos: np.ndarray) -> None:
        """The change detector fired for actions a of the replicas at pos: restart their
        estimates, their primitives' q and the subsets valuing those primitives."""
        lay, tab, st, N = self.lay, self.tab, self.st, self.N
        s, r = g.s, g.rid[pos]
        st.R[s, a, r] = lay.prior[s, a]
        st.W_R[s, a, r] = lay.confidence[s, a]
        e = tab.act_prim[a]
        for K, sel in by_value(tab.n_act[e]):
            es, rs = (e, r) if sel is None else (e[sel], r[sel])
            rows = tab.first_act[es] + np.arange(K)[:, None]
            flat = (s * self.A + rows) * N + rs
            old = st.q.reshape(-1)[flat]
            new = lay.q0[s][rows]
            st.q.reshape(-1)[flat] = new
            st.W_q[s, es, rs] = 1.0
            if self.listener is not None and K > 1:
                self.listener.changed_pairs(s, "q", rows, rs, old, new)
        self._estimate_pairs(s, e, r)
        if self.listener is not None:
            self.listener.changed_estimates(s, e, r, None)
        for ee in np.unique(e).tolist():
            rs = r[e == ee]
            for x in self.valuing[ee]:
                i0, K = int(tab.first_prod[x]), int(tab.n_alt[x])
                rows = np.broadcast_to(np.arange(i0, i0 + K)[:, None], (K, rs.size))
                flat = (s * self.P + rows) * N + rs
                old = st.p.reshape(-1)[flat]
                new = lay.p0[s][rows]
                st.p.reshape(-1)[flat] = new
                st.W_p[s, x, rs] = 1.0
                if self.listener is not None:
                    self.listener.changed_pairs(s, "p", rows, rs, old, new)

    def _rows(self, g: Group, rows: dict[int, np.ndarray], ids: list[np.ndarray],
              reps: list[np.ndarray], pairs: _Pairs, n_ids: int
              ) -> tuple[dict[int, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """What to learn on rows (id -> count per replica of the group) and as pairs
        (ids, replicas, counts): counts of gathered steps join the rows of dense steps,
        and an id that many replicas touched becomes a row."""
        if not ids:
            z = np.zeros(0, dtype=np.int64)
            return rows, (z, z, z)
        idv, rv, k = pairs(np.concatenate(ids), np.concatenate(reps))
        if idv.size == 0:
            return rows, (idv, rv, k)
        per = np.bincount(idv, minlength=n_ids)
        dense = per * 1.0 >= self.DENSE * g.n
        for x in rows:
            dense[x] = True
        to_rows = dense[idv]
        if not to_rows.any():
            return rows, (idv, rv, k)
        rows = dict(rows)
        sel = np.flatnonzero(to_rows)
        ids_d = np.flatnonzero(dense)
        slot = np.zeros(n_ids, dtype=np.int64)
        slot[ids_d] = np.arange(ids_d.size)
        added = np.bincount(slot[idv[sel]] * g.n + g.positions(rv[sel]), weights=k[sel],
                            minlength=ids_d.size * g.n).reshape(ids_d.size, g.n)
        for j, x in enumerate(ids_d.tolist()):
            row = rows.get(x)
            rows[x] = added[j] if row is None else row + added[j]
        keep = np.flatnonzero(~to_rows)
        return rows, (idv[keep], rv[keep], k[keep])

    def _power(self, f: float, k: np.ndarray, which: Kind) -> np.ndarray:
        """f**k: for q a running product of f (as k updates make it), for p numpy's power."""
        table = self._pow_q if which == "q" else self._pow_p
        top = int(k.max(initial=0))
        if top >= table.size:
            size = max(top + 1, 2 * table.size, 16)
            if which == "q":
                table = np.empty(size)
                table[0] = 1.0
                table[1] = f
                for j in range(2, size):
                    table[j] = table[j - 1] * f
                self._pow_q = table
            else:
                table = np.power(f, np.arange(size, dtype=np.float64))
                self._pow_p = table
        return table[k]

    def _step(self, w: np.ndarray, k: np.ndarray, f: float, which: Kind) -> np.ndarray:
        """Apply k updates `W <- f*W + 1` to w (in place); the step G/W_k of
        `p += (lam - p) * step` (exactly 0 where k is 0)."""
        kf = k if k.dtype == np.float64 else k.astype(np.float64)
        if f == 1.0:
            w += kf
            return kf / w
        fk = self._power(f, k.astype(np.int64), which)
        G = (1.0 - fk) / (1.0 - f)
        w *= fk
        w += G
        return G / w

    def _move(self, old: np.ndarray, lam: np.ndarray, w: np.ndarray, k: np.ndarray, f: float,
              kind: Kind, out: np.ndarray | None = None) -> np.ndarray:
        """k updates of groups ([K, m], old) towards one lambda by the (estimator) scheme,
        in closed form, into `out` if given; w, their weights, counts them
        (`W <- f*W + 1`)."""
        step = self._step(w, k, f, kind)
        scheme = self.scheme
        assert isinstance(scheme, EstimatorScheme)
        return scheme.move(old, lam, step, k, out)

    def _learn_q_row(self, g: Group, e: int, k: np.ndarray, learn: bool = True) -> None:
        """Step b for primitive e on whole rows (unless `learn` is False: the scheme learned
        it execution by execution), and its estimate."""
        st, tab = self.st, self.tab
        a0, K = int(tab.first_act[e]), int(tab.n_act[e])
        R = g.block(st.R, a0, K)
        if K == 1:
            Re, Ce = R[0].copy(), np.full(g.n, tab.cost[a0])
        else:
            cost = tab.cost[a0:a0 + K, None]
            lam = tie_block((1.0 - R) + self.rho * cost)
            if learn:
                q = self._learn_block(g, st.W_q, e, st.q, a0, lam, k, self.opt.f_q, "q")
                self._mark(self.pending_q, g, e, k)
            else:
                q = g.block(st.q, a0, K)
            w = lam if self.greedy else q      # greedy: the lambda is the tie of J
            Re = (w * R).sum(axis=0)            # over K rows: in order, as the learner adds
            Ce = (w * cost).sum(axis=0)
        self.R3[g.s, e, g.sl] = Re
        self.C3[g.s, e, g.sl] = Ce

    def _learn_p_row(self, g: Group, x: int, k: np.ndarray) -> None:
        tab = self.tab
        i0, K = int(tab.first_prod[x]), int(tab.n_alt[x])
        J = np.empty((K, g.n))
        for j in range(K):
            J[j] = self.production_cost_row(g, i0 + j)
        self._learn_block(g, self.st.W_p, x, self.st.p, i0, tie_block(J), k, self.opt.f_p, "p")
        self._mark(self.pending_p, g, x, k)

    def _learn_block(self, g: Group, W: np.ndarray, row: int, prob: np.ndarray, start: int,
                     lam: np.ndarray, k: np.ndarray, f: float, kind: Kind) -> np.ndarray:
        """k closed-form updates of one group of probabilities, for the whole group; the
        new values ([K, n])."""
        w = g.get(W, row)                       # views: the weights count in place
        block = g.block(prob, start, lam.shape[0])
        # a listener learns what changed: the whole rows, or the group's old and new values
        old = None if self.listener is None or g.full else block.copy()
        new = self._move(block, lam, w, k, f, kind, out=block)     # in place (a view)
        if self.listener is not None:
            self.listener.changed_rows(g, kind, start, old, new)
        return new

    @staticmethod
    def _mark(pending: np.ndarray, g: Group, row: int, k: np.ndarray) -> None:
        pending[g.s, row, g.sl] |= k > 0

    def _learn_q_pairs(self, s: int, e: np.ndarray, r: np.ndarray, k: np.ndarray,
                       learn: bool = True) -> None:
        """Step b for the pairs (primitive e[j], replica r[j]) (unless `learn` is False), and
        their estimates."""
        tab, N, A = self.tab, self.N, self.A
        Rf, qf, Wf = self.st.R.reshape(-1), self.st.q.reshape(-1), self.st.W_q.reshape(-1)
        a0 = tab.first_act[e]
        Re = Rf[(s * A + a0) * N + r]           # single actions: R itself (a fresh copy)
        Ce = tab.cost[a0]
        several = tab.n_act[e] > 1
        for K, sel in by_value(tab.n_act[e]):
            if K < 2:
                continue
            es, rs, ks = (e, r, k) if sel is None else (e[sel], r[sel], k[sel])
            rows = tab.first_act[es] + np.arange(K)[:, None]          # [K, m] action ids
            flat = (s * A + rows) * N + rs
            R = Rf[flat]
            cost = tab.cost[rows]
            lam = tie_block((1.0 - R) + self.rho * cost)
            q = self._learn_pairs(Wf, (s * self.E + es) * N + rs, qf, flat, lam, ks,
                                  self.opt.f_q, s, "q", rows, rs) if learn else qf[flat]
            w = lam if self.greedy else q
            Rs, Cs = (w * R).sum(axis=0), (w * cost).sum(axis=0)
            if sel is None:
                Re, Ce = Rs, Cs
            else:
                Re[sel], Ce[sel] = Rs, Cs
        if several.any() and learn:
            self.pending_q.reshape(-1)[((s * self.E + e) * N + r)[several]] = True
        flat = (s * self.E1 + e) * N + r
        self.Rest[flat] = Re
        self.Cest[flat] = Ce

    def _learn_p_pairs(self, s: int, x: np.ndarray, r: np.ndarray, k: np.ndarray) -> None:
        """Step c for the pairs (nonterminal x[j], replica r[j])."""
        tab, N, P = self.tab, self.N, self.P
        pf, Wf = self.st.p.reshape(-1), self.st.W_p.reshape(-1)
        for K, sel in by_value(tab.n_alt[x]):
            xs, rs, ks = (x, r, k) if sel is None else (x[sel], r[sel], k[sel])
            rows = tab.first_prod[xs] + np.arange(K)[:, None]         # [K, m] production ids
            J = self.production_costs(s, rows, rs)
            self._learn_pairs(Wf, (s * self.X + xs) * N + rs, pf, (s * P + rows) * N + rs,
                              tie_block(J), ks, self.opt.f_p, s, "p", rows, rs)
        self.pending_p.reshape(-1)[(s * self.X + x) * N + r] = True

    def _learn_pairs(self, Wf: np.ndarray, wflat: np.ndarray, prob: np.ndarray,
                     flat: np.ndarray, lam: np.ndarray, k: np.ndarray, f: float, s: int,
                     kind: Kind, rows: np.ndarray, r: np.ndarray) -> np.ndarray:
        """k closed-form updates of the gathered groups `flat` ([K, m] flat indices); the
        new values."""
        w = Wf[wflat]
        old = prob[flat]
        new = self._move(old, lam, w, k, f, kind)
        Wf[wflat] = w
        prob[flat] = new
        if self.listener is not None:
            self.listener.changed_pairs(s, kind, rows, r, old, new)
        return new

    # -- renormalisation -----------------------------------------------------------

    def renormalise(self, s: int) -> None:
        """Divide every group of q and p of state s updated since the last time by its sum."""
        tab, N = self.tab, self.N
        keys = np.flatnonzero(self.pending_q[s].reshape(-1))
        if keys.size:
            self.pending_q[s] = False
            e, r = keys // N, keys % N
            self._divide(self.st.q.reshape(-1), s * self.A, tab.first_act[e], r,
                         tab.n_act[e], s, "q")
            if not self.greedy:
                self._estimate_pairs(s, e, r)
                if self.listener is not None:
                    self.listener.changed_estimates(s, e, r, None)
        keys = np.flatnonzero(self.pending_p[s].reshape(-1))
        if keys.size:
            self.pending_p[s] = False
            x, r = keys // N, keys % N
            self._divide(self.st.p.reshape(-1), s * self.P, tab.first_prod[x], r,
                         tab.n_alt[x], s, "p")

    def renormalised_copy(self) -> LearningState:
        """A copy of the learning state with every pending group divided by its sum (what
        the state would be if the run ended now), leaving the run as it is."""
        tab, N = self.tab, self.N
        st = self.st.copy()
        for s in range(self.S):
            keys = np.flatnonzero(self.pending_q[s].reshape(-1))
            if keys.size:
                e, r = np.divmod(keys, N)
                self._divide(st.q.reshape(-1), s * self.A, tab.first_act[e], r, tab.n_act[e],
                             s, "q", listen=False)
            keys = np.flatnonzero(self.pending_p[s].reshape(-1))
            if keys.size:
                x, r = np.divmod(keys, N)
                self._divide(st.p.reshape(-1), s * self.P, tab.first_prod[x], r,
                             tab.n_alt[x], s, "p", listen=False)
        return st

    def _divide(self, prob: np.ndarray, offset: int, row0: np.ndarray, r: np.ndarray,
                size: np.ndarray, s: int, kind: Kind, listen: bool = True) -> None:
        N = self.N
        for K, sel in by_value(size):
            if K < 2:
                continue
            rr = r if sel is None else r[sel]
            rows = (row0 if sel is None else row0[sel]) + np.arange(K)[:, None]   # [K, m]
            flat = (offset + rows) * N + rr
            old = prob[flat]
            new = old / old.sum(axis=0)         # the sum in order, as the learner adds
            prob[flat] = new
            if listen and self.listener is not None:
                self.listener.changed_pairs(s, kind, rows, rr, old, new)
