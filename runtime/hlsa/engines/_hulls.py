"""Whole-task valuation for many replicas at once: the hulls of `hlsa.learning.valuation`,
vectorised over the replicas of a group.

Every replica has its own estimates, hence its own hull (the (R, C) of the
continuations that are best for some prefix) below every nonterminal. The
hulls are kept as padded arrays `[points, replicas]` per nonterminal and
computed by the same dynamic programme, in the same floating-point order and
with the same tests, as the reference learner's (`Hulls`), so that both
engines value productions identically.
"""

from __future__ import annotations

import numpy as np

from ..learning.valuation import Hulls
from ..model.graph import components as _components
from ..model.layout import Layout
from ._tables import Tables

__all__ = ["GroupHulls", "HullOrder", "chain"]


class GroupHulls:
    """The hull of every reachable nonterminal of a command, for the replicas of a group whose
    primitive values are `R[e, j]`, `C[e, j]` ([E + 1, n], row E a sentinel of R 1, C 0)."""

    def __init__(self, lay: Layout, tab: Tables, command: int, R: np.ndarray,
                 C: np.ndarray) -> None:
        self.lay, self.tab, self.R, self.C = lay, tab, R, C
        self.n = R.shape[1]
        self.rho = lay.rho
        self.null = (1.0 - lay.null_reliability) + lay.rho * lay.null_cost
        order = tab.hull_orders.get(command)
        if order is None:
            order = tab.hull_orders[command] = HullOrder(lay, command)
        assert isinstance(order, HullOrder)
        self.empty = order.empty
        n = self.n
        self.hR: dict[int, np.ndarray] = {}
        self.hC: dict[int, np.ndarray] = {}
        self.size: dict[int, np.ndarray] = {}
        for comp, cyclic in order.components:
            for x in comp:
                self.hR[x], self.hC[x] = np.zeros((0, n)), np.zeros((0, n))
                self.size[x] = np.zeros(n, dtype=np.int64)
            for _ in range(len(comp) + 2 if cyclic else 1):
                changed = False
                for x in comp:
                    hR, hC, size = self._hull(x)
                    if cyclic and (size.shape != self.size[x].shape
                                   or hR.shape != self.hR[x].shape
                                   or not (np.array_equal(size, self.size[x])
                                           and np.array_equal(hR, self.hR[x])
                                           and np.array_equal(hC, self.hC[x]))):
                        changed = True
                    self.hR[x], self.hC[x], self.size[x] = hR, hC, size
                if not changed:
                    break

    def _own(self, i: int, pos: np.ndarray | slice) -> tuple[np.ndarray, np.ndarray]:
        """R (product in order) and C (sum) of production i's own terminals."""
        terms = self.lay.production_terminals[i]
        n = self.n if isinstance(pos, slice) else pos.size
        Rb, Cb = np.ones(n), np.zeros(n)
        for e in terms:
            Rb = Rb * self.R[e, pos]
            Cb = Cb + self.C[e, pos]
        return Rb, Cb

    def _hull(self, x: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        lay, n = self.lay, self.n
        Rs, Cs, Vs = [], [], []
        for i in lay.nonterminal_productions[x]:
            terms = lay.production_terminals[i]
            Rb, Cb = self._own(i, slice(None))
            nxt = int(lay.production_next[i])
            if nxt < 0:
                if terms:
                    Rs.append(Rb[None])
                    Cs.append(Cb[None])
                    Vs.append(np.ones((1, n), dtype=bool))
                continue
            H = self.hR[nxt].shape[0]
            if H:
                Rs.append(Rb[None] * self.hR[nxt])
                Cs.append(Cb[None] + self.hC[nxt])
                Vs.append(np.arange(H)[:, None] < self.size[nxt][None])
            if terms and nxt in self.empty:
                Rs.append(Rb[None])
                Cs.append(Cb[None])
                Vs.append(np.ones((1, n), dtype=bool))
        if not Rs:
            return np.zeros((0, n)), np.zeros((0, n)), np.zeros(n, dtype=np.int64)
        return chain(np.concatenate(Rs), np.concatenate(Cs), np.concatenate(Vs))

    def alternatives(self, x: int, pos: np.ndarray, R_pre: np.ndarray, C_pre: np.ndarray,
                     empty: np.ndarray) -> np.ndarray:
        """[K, m] J of each production of x valued by the best whole task through it, for the
        replicas at positions pos after their prefix (as `Hulls.alternatives`)."""
        lay, rho = self.lay, self.rho
        prods = lay.nonterminal_productions[x]
        out = np.full((len(prods), pos.size), np.inf)
        for k, i in enumerate(prods):
            terms = lay.production_terminals[i]
            Rb, Cb = self._own(i, pos)
            sigma, c0 = R_pre * Rb, C_pre + Cb
            nxt = int(lay.production_next[i])
            best = out[k]
            if nxt < 0 or nxt in self.empty:
                best[...] = (1.0 - sigma) + rho * c0
                if not terms:
                    best[empty] = self.null
            if nxt >= 0:
                hR, hC, size = self.hR[nxt][:, pos], self.hC[nxt][:, pos], self.size[nxt][pos]
                for h in range(hR.shape[0]):
                    J = (1.0 - sigma * hR[h]) + rho * (c0 + hC[h])
                    better = (h < size) & (best > J)
                    best[better] = J[better]
        return out


class HullOrder:
    """How a command's hulls are computed: its reachable nonterminals as strongly connected
    components, those they lead to first, each marked cyclic (iterated to a fixed point)
    or not (one pass suffices); and the shortest empty derivation of each nonterminal."""

    def __init__(self, lay: Layout, command: int) -> None:
        self.empty = Hulls(lay, command, {e: (1.0, 0.0) for e in range(lay.n_primitives)}).empty
        nts = lay.reachable(command)
        succ = {x: sorted({int(lay.production_next[i]) for i in lay.nonterminal_productions[x]
                           if lay.production_next[i] >= 0}) for x in nts}
        self.components: list[tuple[list[int], bool]] = [
            (comp, len(comp) > 1 or comp[0] in succ[comp[0]]) for comp in _components(succ)]


def chain(R: np.ndarray, C: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The hull of the candidate points (R, C) valid where V ([M, n] each) of every column:
    its points by C ([H, n] R and C, H the largest hull) and their number per column. The
    same points, tests and order as `hlsa.learning.valuation`'s hull."""
    n = R.shape[1]
    R = np.where(V, R, -np.inf)
    C = np.where(V, C, np.inf)
    order = np.lexsort((-R, C), axis=0)             # by C, then by greater R
    R = np.take_along_axis(R, order, 0)
    C = np.take_along_axis(C, order, 0)
    V = np.take_along_axis(V, order, 0)
    before = np.maximum.accumulate(R, axis=0)       # Pareto: more cost, more reliability
    prev = np.full_like(R, -np.inf)
    prev[1:] = before[:-1]
    keep = V & (prev < R)
    M = R.shape[0]
    SR, SC = np.zeros((M, n)), np.zeros((M, n))
    top = np.zeros(n, dtype=np.int64)
    # the chain's last two points per column (a below b), kept beside SR/SC so that a
    # test gathers nothing; undefined where the chain is shorter (masked by top)
    aR, aC, bR, bC = (np.zeros(n) for _ in range(4))
    for j in range(M):                              # the upper concave chain over C
        k = keep[j]
        if not k.any():
            continue
        pR, pC = R[j], C[j]
        while True:
            ok = k & (top >= 2)
            if not ok.any():
                break
            with np.errstate(invalid="ignore"):    # columns without a point: masked
                pop = ok & ((bR - aR) * (pC - aC) <= (pR - aR) * (bC - aC))
            w = np.flatnonzero(pop)
            if not w.size:
                break
            top[w] -= 1                             # b goes: a becomes the last point
            bR[w], bC[w] = aR[w], aC[w]
            below = np.maximum(top[w] - 2, 0)
            aR[w], aC[w] = SR[below, w], SC[below, w]
        w = np.flatnonzero(k)
        SR[top[w], w] = pR[w]
        SC[top[w], w] = pC[w]
        aR[w], aC[w] = bR[w], bC[w]
        bR[w], bC[w] = pR[w], pC[w]
        top[w] += 1
    H = int(top.max(initial=0))
    return SR[:H].copy(), SC[:H].copy(), top
