"""Whole-task valuation in the compiled engine: one replica's hulls, as the reference.

For per-primitive values (R_e, C_e) the hull of a nonterminal X is the upper-left
convex hull of the (R, C) of the tasks X derives (`hlsa.learning.valuation`).
`build` computes the hulls of a command's reachable nonterminals by the numpy
engine's dynamic programme (`_hulls.GroupHulls`): strongly connected components
in order, each after those it leads to, a cyclic one iterated until nothing
changes; candidates sorted by cost (then greater reliability), the Pareto front
kept, then the upper concave chain, with the reference's arithmetic and tests.
`alternatives` values the productions of X after a prefix as
`Hulls.alternatives` does. The hulls live in per-chunk scratch, `[X, cap]`
points per nonterminal: `build` says when a hull needs more room.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["alternatives", "build", "chain", "front", "store", "upper"]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _own(i: int, n_terms: np.ndarray, terms: np.ndarray, vR: np.ndarray, vC: np.ndarray
         ) -> tuple[float, float]:
    """R (product in order, from 1) and C (sum, from 0) of production i's own terminals.
    Every row of `terms` is read to its end: its padding (-1) reads the values' last
    entry, one past the primitives, which holds R 1 and C 0 (the engine's scratch), so
    the same bits come out without a loop whose length the processor cannot predict."""
    Rb, Cb = 1.0, 0.0
    for j in range(terms.shape[1]):
        e = terms[i, j]
        Rb = Rb * vR[e]
        Cb = Cb + vC[e]
    return Rb, Cb


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def chain(cR: np.ndarray, cC: np.ndarray, m: int) -> int:
    """The hull of candidates cR[:m], cC[:m] (`front`, then `upper`), written at cR[m:],
    cC[m:]: its size."""
    return upper(cR, cC, front(cR, cC, m), cR, cC, m)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def front(cR: np.ndarray, cC: np.ndarray, m: int) -> int:
    """The Pareto front of candidates cR[:m], cC[:m] at cR[:k], cC[:k]: its size k. They
    are sorted in place by cost, then by greater reliability (an insertion sort, stable,
    of a few points), then more cost must buy more reliability (a select and an add per
    point rather than a branch the processor cannot predict)."""
    for j in range(1, m):
        tR, tC = cR[j], cC[j]
        q = j - 1
        while q >= 0 and (cC[q] > tC or (cC[q] == tC and cR[q] < tR)):
            cR[q + 1], cC[q + 1] = cR[q], cC[q]
            q -= 1
        cR[q + 1], cC[q + 1] = tR, tC
    k = 0                         # the Pareto front, compacted in place (no branch per point)
    best = -np.inf
    for j in range(m):
        pR, pC = cR[j], cC[j]
        keep = best < pR
        best = pR if keep else best
        cR[k], cC[k] = pR, pC
        k += 1 if keep else 0
    return k


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def upper(cR: np.ndarray, cC: np.ndarray, k: int, oR: np.ndarray, oC: np.ndarray, o: int
          ) -> int:
    """The upper concave chain over C of a Pareto front cR[:k], cC[:k], with the
    reference's tests, written at oR[o:], oC[o:] (room for k points): its size."""
    top = 0
    for j in range(k):
        pR, pC = cR[j], cC[j]
        while top >= 2:
            aR, aC = oR[o + top - 2], oC[o + top - 2]
            bR, bC = oR[o + top - 1], oC[o + top - 1]
            if (bR - aR) * (pC - aC) <= (pR - aR) * (bC - aC):
                top -= 1
            else:
                break
        oR[o + top], oC[o + top] = pR, pC
        top += 1
    return top


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def store(x: int, cR: np.ndarray, cC: np.ndarray, at: int, top: int, hR: np.ndarray,
          hC: np.ndarray, hN: np.ndarray, compare: bool) -> bool:
    """Nonterminal x's hull is the top points of cR, cC from `at` now; `compare`: whether
    it differs from the hull it had (what the fixed point of a cyclic component goes on
    until none does; False without comparing otherwise)."""
    differs = False
    if compare:
        differs = top != hN[x]
        if not differs:
            for h in range(top):
                if hR[x, h] != cR[at + h] or hC[x, h] != cC[at + h]:
                    differs = True
                    break
    for h in range(top):
        hR[x, h], hC[x, h] = cR[at + h], cC[at + h]
    hN[x] = top
    return differs


@njit(cache=True, nogil=True, error_model="numpy")
def build(vR: np.ndarray, vC: np.ndarray, grammar: tuple, order: tuple, hR: np.ndarray,
          hC: np.ndarray, hN: np.ndarray, cR: np.ndarray, cC: np.ndarray) -> bool:
    """The hulls of every reachable nonterminal for primitive values vR, vC (one entry
    more than the primitives: R 1, C 0, what `_own` reads for a production's padding) into
    hR[x, :hN[x]], hC[x, :hN[x]]; False when one has more points than hR has columns (the
    caller grows the scratch and runs the replica again). cR, cC: candidate scratch of at
    least 2 * (most alternatives) * (columns + 1) entries."""
    n_terms, terms, nxt, first_prod, n_alt = grammar
    seq, comp_start, comp_len, comp_cyclic, empty = order
    cap = hR.shape[1]
    for c in range(comp_start.size):
        c0, cn = comp_start[c], comp_len[c]
        for k in range(c0, c0 + cn):
            hN[seq[k]] = 0
        passes = cn + 2 if comp_cyclic[c] else 1
        for _ in range(passes):
            changed = False
            for k in range(c0, c0 + cn):
                x = seq[k]
                # the candidates: each production's terminals followed by a point of the
                # hull below it (or by an empty continuation)
                m = 0
                for i in range(first_prod[x], first_prod[x] + n_alt[x]):
                    Rb, Cb = _own(i, n_terms, terms, vR, vC)
                    y = nxt[i]
                    if y < 0:
                        if n_terms[i] > 0:
                            cR[m], cC[m] = Rb, Cb
                            m += 1
                        continue
                    for h in range(hN[y]):
                        cR[m], cC[m] = Rb * hR[y, h], Cb + hC[y, h]
                        m += 1
                    if n_terms[i] > 0 and empty[y]:
                        cR[m], cC[m] = Rb, Cb
                        m += 1
                k = front(cR, cC, m)
                if k <= cap and not comp_cyclic[c]:    # straight into x's hull
                    hN[x] = upper(cR, cC, k, hR[x], hC[x], 0)
                    continue
                top = upper(cR, cC, k, cR, cC, m)
                if top > cap:
                    return False
                changed = store(x, cR, cC, m, top, hR, hC, hN, comp_cyclic[c]) or changed
            if not changed:
                break
    return True


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def alternatives(x: int, R_pre: float, C_pre: float, empty_prefix: bool, vR: np.ndarray,
                 vC: np.ndarray, grammar: tuple, empty: np.ndarray, hR: np.ndarray,
                 hC: np.ndarray, hN: np.ndarray, rho: float, null_J: float, out: np.ndarray
                 ) -> None:
    """out[k]: J of production k of x valued by the best whole task through it after a
    prefix of reliability R_pre and cost C_pre (`empty_prefix`: no primitive yet); inf for
    a production that leads to no task."""
    n_terms, terms, nxt, first_prod, n_alt = grammar
    i0 = first_prod[x]
    for k in range(n_alt[x]):
        i = i0 + k
        Rb, Cb = _own(i, n_terms, terms, vR, vC)
        sigma, c0 = R_pre * Rb, C_pre + Cb
        y = nxt[i]
        best = np.inf
        if y < 0 or empty[y]:
            best = null_J if (empty_prefix and n_terms[i] == 0) else (1.0 - sigma) + rho * c0
        if y >= 0:
            for h in range(hN[y]):
                J = (1.0 - sigma * hR[y, h]) + rho * (c0 + hC[y, h])
                if best > J:
                    best = J
        out[k] = best
