"""Per-episode trajectories whose cost follows the work: sums kept up to date by deltas.

The trajectories are means and spreads over all replicas of every recorded
row (p of the command's conflicting productions, J of its productions with
terminals, q of every multi-action primitive's actions), per state and
episode. Instead of summing every row over every replica after every
episode, the recorder keeps, per state and row, the sum and the sum of
squares over replicas, and adds what changed: the engine tells it each value
of p and q it moved and each primitive estimate that changed (the J of the
productions holding that primitive are then recomputed for those replicas
only). The sums are compensated (a second float carries the rounding), so
they stay the sums of the current values to within a few ulps however long
the run.
"""

from __future__ import annotations

import numpy as np

from ..learning.state import LearningState
from ..model.layout import Layout
from ..results.run_result import Trajectories
from ._group import Group
from ._learn import Kind, Learning
from ._tables import ragged

__all__ = ["Recorder"]


class _Sums:
    """Compensated sums and sums of squares over replicas, per state and column."""

    def __init__(self, values: np.ndarray) -> None:
        # values: [S, cols, N]
        self.hi = values.sum(axis=-1)
        self.sq = np.einsum("sij,sij->si", values, values)
        self.lo = np.zeros_like(self.hi)
        self.sq_lo = np.zeros_like(self.sq)
        self.d = np.zeros_like(self.hi)
        self.d2 = np.zeros_like(self.sq)

    def add(self, s: int, col: np.ndarray, old: np.ndarray, new: np.ndarray) -> None:
        n = self.hi.shape[1]
        d = new - old
        self.d[s] += np.bincount(col, weights=d, minlength=n)
        self.d2[s] += np.bincount(col, weights=d * (new + old), minlength=n)

    def add_row(self, s: int, col: int, old: np.ndarray, new: np.ndarray) -> None:
        d = new - old
        self.d[s, col] += float(d.sum())
        self.d2[s, col] += float(np.dot(d, new + old))     # new^2 - old^2

    def set_block(self, s: int, cols: np.ndarray, values: np.ndarray) -> None:
        """Columns whose values over every replica are `values` ([k, N]) now."""
        self.hi[s, cols] = values.sum(axis=1)
        self.sq[s, cols] = np.einsum("ij,ij->i", values, values)
        self.lo[s, cols] = self.sq_lo[s, cols] = 0.0
        self.d[s, cols] = self.d2[s, cols] = 0.0

    def set_row(self, s: int, col: int, values: np.ndarray) -> None:
        self.hi[s, col] = values.sum()
        self.sq[s, col] = np.dot(values, values)
        self.lo[s, col] = self.sq_lo[s, col] = 0.0
        self.d[s, col] = self.d2[s, col] = 0.0

    def add_block(self, s: int, cols: np.ndarray, old: np.ndarray, new: np.ndarray) -> None:
        d = new - old
        self.d[s, cols] += d.sum(axis=1)
        self.d2[s, cols] += np.einsum("ij,ij->i", d, new + old)

    def settle(self, s: int) -> None:
        if not (self.d[s].any() or self.d2[s].any()):
            return
        for hi, lo, d in ((self.hi, self.lo, self.d), (self.sq, self.sq_lo, self.d2)):
            t = hi[s] + d[s]
            bp = t - hi[s]
            lo[s] += (hi[s] - (t - bp)) + (d[s] - bp)
            hi[s] = t
            d[s] = 0.0

    def mean_std(self, s: int, n: int) -> tuple[np.ndarray, np.ndarray]:
        mean = (self.hi[s] + self.lo[s]) / n
        var = (self.sq[s] + self.sq_lo[s]) / n - mean * mean
        return mean, np.sqrt(np.maximum(var, 0.0))


class Recorder:
    """Listens to the engine's learning and writes one row of trajectories per episode."""

    def __init__(self, lay: Layout, command: int, st: LearningState, traj: Trajectories,
                 learning: Learning) -> None:
        self.lay, self.st, self.traj, self.learning = lay, st, traj, learning
        self.do_p, self.do_q, self.do_J = (traj.p_mean is not None, traj.q_mean is not None,
                                           traj.J_mean is not None)
        self.N = st.n_replicas
        prods = lay.command_productions(command)
        self.P0 = prods.start
        self.p_rows = np.array([i for i in prods
                                if len(lay.nonterminal_productions[lay.production_nonterminal[i]])
                                > 1], dtype=np.int64)
        self.J_rows = np.array([i for i in prods if lay.production_terminals[i]],
                               dtype=np.int64)
        self.q_rows = np.array([a for e in range(lay.n_primitives)
                                if len(lay.primitive_actions[e]) > 1
                                for a in lay.primitive_actions[e]], dtype=np.int64)
        P, A = lay.n_productions, lay.n_actions
        # column of every production / action in the sums (-1: not recorded)
        self.p_col = np.full(P, -1, dtype=np.int64)
        self.p_col[self.p_rows] = np.arange(self.p_rows.size)
        self.J_col = np.full(P, -1, dtype=np.int64)
        self.J_col[self.J_rows] = np.arange(self.J_rows.size)
        self.q_col = np.full(A, -1, dtype=np.int64)
        self.q_col[self.q_rows] = np.arange(self.q_rows.size)
        # productions (with terminals, of the command) holding each primitive
        holders: list[set[int]] = [set() for _ in range(lay.n_primitives)]
        for i in self.J_rows.tolist():
            for e in lay.production_terminals[i]:
                holders[e].add(i)
        self.hold_start = np.cumsum([0] + [len(h) for h in holders])[:-1]
        self.hold_count = np.array([len(h) for h in holders], dtype=np.int64)
        self.hold = np.array([i for h in holders for i in sorted(h)], dtype=np.int64)
        S, N = lay.n_states, self.N
        if not self.do_J:
            self.J_rows = np.zeros(0, dtype=np.int64)
        self.J = np.zeros((S, self.J_rows.size, N))
        everyone = np.arange(N, dtype=np.int64)
        for s in range(S):
            for c, i in enumerate(self.J_rows.tolist()):
                self.J[s, c] = learning.production_costs(s, np.full(N, i), everyone)
        self.Jflat = self.J.reshape(-1)
        self.p_sums = _Sums(st.p[:, self.p_rows if self.do_p else [], :])
        self.J_sums = _Sums(self.J)
        self.q_sums = _Sums(st.q[:, self.q_rows if self.do_q else [], :])
        self.seen_J = np.zeros(max(1, self.J_rows.size) * N, dtype=np.int64)
        #: states whose sums changed since the last row was written
        self.dirty: set[int] = set(range(S))
        if self.do_p:
            traj.p_mean[...] = lay.p0[None, :, prods.start:prods.stop]
        if self.do_q:
            traj.q_mean[...] = lay.q0[None]
        if self.do_J:
            traj.J_mean[...] = learning.null_J

    # -- the engine's learning, as it happens ---------------------------------------

    def changed_rows(self, g: Group, kind: Kind, start: int, old: np.ndarray | None,
                     new: np.ndarray) -> None:
        if not (self.do_p if kind == "p" else self.do_q):
            return
        self.dirty.add(g.s)
        cols = (self.p_col if kind == "p" else self.q_col)[start:start + new.shape[0]]
        sums = self.p_sums if kind == "p" else self.q_sums
        keep = None if (cols >= 0).all() else np.flatnonzero(cols >= 0)
        if keep is not None:
            cols, new = cols[keep], new[keep]
            old = None if old is None else old[keep]
        if old is None:
            sums.set_block(g.s, cols, new)
        else:
            sums.add_block(g.s, cols, old, new)

    def changed_pairs(self, s: int, kind: Kind, rows: np.ndarray, r: np.ndarray,
                      old: np.ndarray, new: np.ndarray) -> None:
        if not (self.do_p if kind == "p" else self.do_q):
            return
        self.dirty.add(s)
        col = (self.p_col if kind == "p" else self.q_col)[rows].ravel()
        old, new = old.ravel(), new.ravel()
        keep = col >= 0
        if not keep.all():
            col, old, new = col[keep], old[keep], new[keep]
        (self.p_sums if kind == "p" else self.q_sums).add(s, col, old, new)

    def changed_estimates(self, s: int, e: np.ndarray, r: np.ndarray | None,
                          g: Group | None) -> None:
        if not self.do_J:
            return
        self.dirty.add(s)
        if g is not None:
            prods = sorted({int(i) for ee in e.tolist()
                            for i in self.hold[self.hold_start[ee]:
                                               self.hold_start[ee] + self.hold_count[ee]]})
            for i in prods:
                c = int(self.J_col[i])
                new = self.learning.production_cost_row(g, i)
                if g.full:
                    self.J[s, c] = new
                    self.J_sums.set_row(s, c, new)
                else:
                    old = g.copy(self.J, c)
                    self.J[s, c, g.rid] = new
                    self.J_sums.add_row(s, c, old, new)
            return
        assert r is not None
        items, owner = ragged(self.hold_start[e], self.hold_count[e])
        if items.size == 0:
            return
        i = self.hold[items]
        rr = r[owner]
        col = self.J_col[i]
        keys = col * self.N + rr
        pos = np.arange(keys.size, dtype=np.int64)
        self.seen_J[keys] = pos
        first = self.seen_J[keys] == pos
        if not first.all():
            i, rr, col, keys = i[first], rr[first], col[first], keys[first]
        new = self.learning.production_costs(s, i, rr)
        flat = s * self.J_rows.size * self.N + keys
        old = self.Jflat[flat]
        self.Jflat[flat] = new
        self.J_sums.add(s, col, old, new)

    # -- one row per episode -----------------------------------------------------------

    def record(self, t: int, touched: list[int], env: object) -> None:
        traj, lay, N, P0 = self.traj, self.lay, self.N, self.P0
        for s in range(lay.n_states):
            kinds = [(self.do_p, traj.p_mean, traj.p_std, self.p_sums, self.p_rows - P0),
                     (self.do_J, traj.J_mean, traj.J_std, self.J_sums, self.J_rows - P0),
                     (self.do_q, traj.q_mean, traj.q_std, self.q_sums, self.q_rows)]
            for on, mean, std, sums, cols in kinds:
                if not on or not cols.size:
                    continue
                if t > 0 and s not in self.dirty:
                    mean[t, s], std[t, s] = mean[t - 1, s], std[t - 1, s]
                    continue
                sums.settle(s)
                mean[t, s, cols], std[t, s, cols] = sums.mean_std(s, N)
        self.dirty = set()
        belief, S = self.st.belief, lay.n_states
        if len(touched) == 1:
            traj.believed[t, touched[0]] = 1.0
        else:
            traj.believed[t] = np.bincount(belief, minlength=S) / N
        shared_true = getattr(env, "shared_state", None)
        true = getattr(env, "true_state", None)
        if shared_true is not None:
            traj.true[t, shared_true] = 1.0
        elif true is not None:
            traj.true[t] = np.bincount(np.asarray(true), minlength=S) / N
        else:
            traj.true[t] = np.nan   # the environment does not tell its true states
