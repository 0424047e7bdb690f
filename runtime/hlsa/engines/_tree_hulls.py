"""Whole-task valuation of a context-free command for many replicas at once.

The hulls of `hlsa.learning.tree_hulls`, vectorised over the replicas of a
group: every hull is padded arrays `[points, columns]` of R and C with the
number of points and whether the empty task belongs, per column. A
string's hull is combined from its symbols' from the right, a nonterminal's
from its productions', component by component, with the same points, tests
and floating-point order as the reference learner (`TreeHulls`), so that
both engines value productions identically. `GroupStack` follows the
replicas' leftmost derivations with the hull of the rest of each stack at
every depth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..learning.tree_hulls import HullOrder
from ..model.layout import Layout
from ._hulls import chain
from ._tables import Tables

__all__ = ["GroupStack", "GroupTreeHulls", "Hulls"]


@dataclass
class Hulls:
    """One hull per column: points `R`, `C` ([H, m], by C), their number `size` ([m]) and
    whether the empty task belongs (`empty`, [m])."""

    R: np.ndarray
    C: np.ndarray
    size: np.ndarray
    empty: np.ndarray

    @classmethod
    def nothing(cls, m: int) -> Hulls:
        """The hull of the empty string: no point, the empty task."""
        return cls(np.zeros((0, m)), np.zeros((0, m)), np.zeros(m, dtype=np.int64),
                   np.ones(m, dtype=bool))

    def valid(self) -> np.ndarray:
        return np.arange(self.R.shape[0])[:, None] < self.size[None]


def combine(first: Hulls, then: Hulls) -> Hulls:
    """Column by column, the hull of the tasks of a string followed by another's."""
    m = first.size.size
    Ha, Hb = first.R.shape[0], then.R.shape[0]
    Va, Vb = first.valid(), then.valid()
    Rs = [(first.R[:, None] * then.R[None]).reshape(Ha * Hb, m)]
    Cs = [(first.C[:, None] + then.C[None]).reshape(Ha * Hb, m)]
    Vs = [(Va[:, None] & Vb[None]).reshape(Ha * Hb, m)]
    if then.empty.any():
        Rs.append(first.R)
        Cs.append(first.C)
        Vs.append(Va & then.empty[None])
    if first.empty.any():
        Rs.append(then.R)
        Cs.append(then.C)
        Vs.append(Vb & first.empty[None])
    R, C, size = chain(np.concatenate(Rs), np.concatenate(Cs), np.concatenate(Vs))
    return Hulls(R, C, size, first.empty & then.empty)


class GroupTreeHulls:
    """The hull of every reachable nonterminal of a context-free command, for the replicas of
    a group whose primitive values are `R[e, j]`, `C[e, j]` ([E + 1, n])."""

    def __init__(self, lay: Layout, tab: Tables, command: int, R: np.ndarray,
                 C: np.ndarray) -> None:
        self.lay, self.R, self.C = lay, R, C
        self.n = n = R.shape[1]
        self.rho = lay.rho
        self.null = (1.0 - lay.null_reliability) + lay.rho * lay.null_cost
        key = ("context-free", command)
        order = tab.hull_orders.get(key)  # type: ignore[call-overload]
        if order is None:
            order = tab.hull_orders[key] = HullOrder(lay, command)  # type: ignore[index]
        assert isinstance(order, HullOrder)
        self.hulls: dict[int, Hulls] = {}
        for comp, cyclic in order.components:
            for x in comp:
                self.hulls[x] = Hulls(np.zeros((0, n)), np.zeros((0, n)),
                                      np.zeros(n, dtype=np.int64), np.full(n, x in order.empty))
            for _ in range(len(comp) + 2 if cyclic else 1):
                changed = False
                for x in comp:
                    new = self._nonterminal(x, x in order.empty)
                    old = self.hulls[x]
                    if cyclic and not (np.array_equal(new.size, old.size)
                                       and new.R.shape == old.R.shape
                                       and np.array_equal(new.R, old.R)
                                       and np.array_equal(new.C, old.C)):
                        changed = True
                    self.hulls[x] = new
                if not changed:
                    break

    def symbol(self, s: int, pos: np.ndarray | slice) -> Hulls:
        """The hull of one symbol for the columns pos."""
        if s >= 0:
            R, C = self.R[s, pos][None], self.C[s, pos][None]
            m = R.shape[1]
            return Hulls(R, C, np.ones(m, dtype=np.int64), np.zeros(m, dtype=bool))
        h = self.hulls[~s]
        if isinstance(pos, slice):
            return h
        return Hulls(h.R[:, pos], h.C[:, pos], h.size[pos], h.empty[pos])

    def fold(self, production: int, pos: np.ndarray | slice, rest: Hulls) -> list[Hulls]:
        """`TreeHulls.fold` for the columns pos: the hull of every suffix of the production's
        symbols followed by `rest`, the longest first."""
        out: list[Hulls] = []
        h = rest
        for s in reversed(self.lay.production_symbols[production]):
            h = combine(self.symbol(s, pos), h)
            out.append(h)
        out.reverse()
        return out

    def _nonterminal(self, x: int, empty: bool) -> Hulls:
        n = self.n
        nothing = Hulls.nothing(n)
        Rs, Cs, Vs = [], [], []
        for i in self.lay.nonterminal_productions[x]:
            folds = self.fold(i, slice(None), nothing)
            if folds:
                h = folds[0]
                Rs.append(h.R)
                Cs.append(h.C)
                Vs.append(h.valid())
        if not Rs:
            R, C, size = np.zeros((0, n)), np.zeros((0, n)), np.zeros(n, dtype=np.int64)
        else:
            R, C, size = chain(np.concatenate(Rs), np.concatenate(Cs), np.concatenate(Vs))
        return Hulls(R, C, size, np.full(n, empty))

    def value(self, h: Hulls, R_pre: np.ndarray, C_pre: np.ndarray,
              empty_prefix: np.ndarray) -> np.ndarray:
        """`TreeHulls.value` per column."""
        rho = self.rho
        best = np.full(h.size.size, np.inf)
        some = h.empty
        best[some] = np.where(empty_prefix[some], self.null,
                              (1.0 - R_pre[some]) + rho * C_pre[some])
        for k in range(h.R.shape[0]):
            J = (1.0 - R_pre * h.R[k]) + rho * (C_pre + h.C[k])
            better = (k < h.size) & (best > J)
            best[better] = J[better]
        return best

    def alternatives(self, x: int, pos: np.ndarray, R_pre: np.ndarray, C_pre: np.ndarray,
                     empty_prefix: np.ndarray, rest: Hulls) -> np.ndarray:
        """[K, m] J of each production of x for the replicas at columns pos, after their
        prefixes, with `rest` the hulls of the rest of their stacks (`TreeHulls`)."""
        prods = self.lay.nonterminal_productions[x]
        out = np.empty((len(prods), pos.size))
        for k, i in enumerate(prods):
            folds = self.fold(i, pos, rest)
            out[k] = self.value(folds[0] if folds else rest, R_pre, C_pre, empty_prefix)
        return out


class GroupStack:
    """The leftmost derivations of a group's replicas followed with whole-task values (as
    `TreeStack`): each replica's prefix (R, C, empty) and, at every depth of its stack, the
    symbol and the hull of it and everything below it."""

    def __init__(self, hulls: GroupTreeHulls, start: int) -> None:
        self.h = hulls
        n = hulls.n
        self.sym = np.full((8, n), ~start, dtype=np.int64)
        self.hR = np.zeros((8, 1, n))
        self.hC = np.zeros((8, 1, n))
        self.hsize = np.zeros((8, n), dtype=np.int64)
        self.hempty = np.zeros((8, n), dtype=bool)
        self.top = np.ones(n, dtype=np.int64)
        self.R, self.C = np.ones(n), np.zeros(n)
        self.empty = np.ones(n, dtype=bool)

    def next(self, pos: np.ndarray) -> None:
        """For the replicas at pos: pop the primitive tasks on top into the prefix, then the
        nonterminal on top."""
        h = self.h
        while True:
            t = self.top[pos]
            has = t > 0
            cand = pos[has]
            sym = self.sym[t[has] - 1, cand]
            run = sym >= 0
            if not run.any():
                break
            p, e = cand[run], sym[run]
            self.R[p] *= h.R[e, p]
            self.C[p] += h.C[e, p]
            self.empty[p] = False
            self.top[p] -= 1
        self.top[pos] -= 1

    def rest(self, pos: np.ndarray) -> Hulls:
        """The hulls of what lies below the nonterminal just popped, for the replicas at pos."""
        t = self.top[pos]
        below = np.maximum(t - 1, 0)
        bottom = t == 0
        R = self.hR[below, :, pos].T
        C = self.hC[below, :, pos].T
        size = np.where(bottom, 0, self.hsize[below, pos])
        empty = np.where(bottom, True, self.hempty[below, pos])
        return Hulls(R, C, size, empty)

    def alternatives(self, x: int, pos: np.ndarray) -> np.ndarray:
        """[K, m] J of each production of x (just popped) for the replicas at pos."""
        return self.h.alternatives(x, pos, self.R[pos], self.C[pos], self.empty[pos],
                                   self.rest(pos))

    def expand(self, pos: np.ndarray, production: np.ndarray) -> None:
        """The replicas at pos rewrite the nonterminal just popped by their productions."""
        syms = self.h.lay.production_symbols
        for i in np.unique(production).tolist():
            p = pos[production == i]
            folds = self.h.fold(i, p, self.rest(p))
            k = len(folds)
            if not k:
                continue
            self._room(int(self.top[p].max()) + k, max(f.R.shape[0] for f in folds))
            for j in range(k):            # the last symbol deepest, the first on top
                f = folds[k - 1 - j]
                d = self.top[p] + j
                self.sym[d, p] = syms[i][k - 1 - j]
                H = f.R.shape[0]
                self.hR[d, :H, p] = f.R.T
                self.hC[d, :H, p] = f.C.T
                self.hsize[d, p] = f.size
                self.hempty[d, p] = f.empty
            self.top[p] += k

    def _room(self, depth: int, points: int) -> None:
        D, H, n = self.hR.shape
        if depth <= D and points <= H:
            return
        D2, H2 = max(D, depth if depth <= D else max(depth, 2 * D)), max(H, points)
        hR, hC = np.zeros((D2, H2, n)), np.zeros((D2, H2, n))
        hR[:D, :H], hC[:D, :H] = self.hR, self.hC
        self.hR, self.hC = hR, hC
        for name in ("sym", "hsize", "hempty"):
            old = getattr(self, name)
            new = np.zeros((D2, n), dtype=old.dtype)
            new[:D] = old
            setattr(self, name, new)
