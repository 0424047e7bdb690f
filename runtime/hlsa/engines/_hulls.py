"""Whole-task valuation for many replicas at once: the hulls of `hlsa.learning.valuation`,
vectorised over the replicas of a group.

Every replica has its own estimates, hence its own hull (the (R, C) of the
continuations that are best for some prefix) below every node of the
derivation graph (the nonterminals; with conditioned estimates the context
graph of `hlsa.learning.contexts`). The hulls are kept as padded arrays
`[points, replicas]` per node and computed by the same dynamic programme, in
the same floating-point order and with the same tests, as the reference
learner's (`Hulls`), so that both engines value productions identically.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable

import numpy as np

from ..learning.contexts import Graph
from ..learning.valuation import Hulls
from ..model.graph import components as _components
from ..model.layout import Layout
from ._tables import Tables

__all__ = ["GroupHulls", "HullOrder", "chain", "order_arrays"]


class GroupHulls:
    """The hull of every node of a command's derivation graph, for the replicas of a group
    whose site values are `R[e, j]`, `C[e, j]` (a row per site, and a last row, a sentinel of
    R 1, C 0: per primitive in the plain graph, per site of a context graph)."""

    def __init__(self, lay: Layout, tab: Tables, command: int, R: np.ndarray,
                 C: np.ndarray, graph: Graph | None = None, key: Hashable = None) -> None:
        self.lay, self.tab, self.R, self.C = lay, tab, R, C
        self.n = R.shape[1]
        self.rho = lay.rho
        self.null = (1.0 - lay.null_reliability) + lay.rho * lay.null_cost
        key = command if key is None else key
        order = tab.hull_orders.get(key)
        if order is None:
            order = tab.hull_orders[key] = HullOrder(lay, command, graph)
        assert isinstance(order, HullOrder)
        self.graph = order.graph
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

    def _own(self, terms: tuple[int, ...], pos: np.ndarray | slice
             ) -> tuple[np.ndarray, np.ndarray]:
        """R (product in order) and C (sum) of a production's own terminals (their sites)."""
        n = self.n if isinstance(pos, slice) else pos.size
        Rb, Cb = np.ones(n), np.zeros(n)
        for e in terms:
            Rb = Rb * self.R[e, pos]
            Cb = Cb + self.C[e, pos]
        return Rb, Cb

    def _hull(self, x: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = self.n
        Rs, Cs, Vs = [], [], []
        for _i, terms, nxt in self.graph.productions(x):
            Rb, Cb = self._own(terms, slice(None))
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
        """[K, m] J of each production of node x (a nonterminal in the plain graph) valued by
        the best whole task through it, for the replicas at positions pos after their prefix
        (as `Hulls.alternatives`)."""
        rho = self.rho
        edges = self.graph.productions(x)
        out = np.full((len(edges), pos.size), np.inf)
        for k, (_i, terms, nxt) in enumerate(edges):
            Rb, Cb = self._own(terms, pos)
            sigma, c0 = R_pre * Rb, C_pre + Cb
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
    """How a command's hulls are computed: the nodes of its derivation graph as strongly
    connected components, those they lead to first, each marked cyclic (iterated to a
    fixed point) or not (one pass suffices); and the shortest empty derivation of each
    node."""

    def __init__(self, lay: Layout, command: int, graph: Graph | None = None) -> None:
        self.graph = graph = Graph.plain(lay, command) if graph is None else graph
        self.empty = Hulls(lay, command, _Ones(), graph).empty
        succ = {x: graph.successors(x) for x in graph.nodes}
        self.components: list[tuple[list[int], bool]] = [
            (comp, len(comp) > 1 or comp[0] in succ[comp[0]]) for comp in _components(succ)]


def order_arrays(components: list[tuple[list[int], bool]], empty: Iterable[int], n: int
                 ) -> tuple[np.ndarray, ...]:
    """An order's components as the compiled kernel reads them (`_jit_hulls.build`, and a
    context-free command's `_jit_trees`): their nodes one after the other, where each
    component starts, its size, whether it is cyclic; and, per node of n, whether it
    derives the empty task."""
    seq = np.array([x for comp, _ in components for x in comp], dtype=np.int64)
    size = np.array([len(comp) for comp, _ in components], dtype=np.int64)
    start = np.concatenate(([0], np.cumsum(size)[:-1])).astype(np.int64)
    cyclic = np.array([cyc for _, cyc in components], dtype=bool)
    derives = np.zeros(n, dtype=bool)
    derives[list(empty)] = True
    return seq, start, size, cyclic, derives


class _Ones(dict[int, tuple[float, float]]):
    """R 1 and C 0 for every site (for the empty derivations, which need no values)."""

    def __missing__(self, key: int) -> tuple[float, float]:
        return (1.0, 0.0)


def chain(R: np.ndarray, C: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The hull of the candidate points (R, C) valid where V ([M, n] each) of every column:
    its points by C ([H, n] R and C, H the largest hull) and their number per column. The
    same points, tests and order as `hlsa.learning.valuation`'s hull."""
    n = R.shape[1]
    if R.shape[0] == 1:                             # one candidate: the hull, where valid
        top = V[0].astype(np.int64)
        H = int(top.max(initial=0))
        return np.where(V, R, 0.0)[:H], np.where(V, C, 0.0)[:H], top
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
