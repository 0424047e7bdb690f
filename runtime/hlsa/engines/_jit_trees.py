"""Whole-task valuation of a context-free command in the compiled engine: the trees' hulls.

The reference's `hlsa.learning.tree_hulls`, for one replica, in per-chunk
scratch. A nonterminal's hull (`hR[x, :hN[x]]`, `hC`; `empty[x]` when it can
derive the empty task) is the hull of its productions' symbol strings,
component by component (`tree_build`); a string's hull is combined from the
right (`_combine`: products of the two hulls' points when neither can be
empty, else the other's points). Beside the kernel's stack (`_jit_stack`),
every entry holds the hull of its symbol and everything below it
(`eR[j, :eN[j]]`, `eC`, `eE[j]`), as `TreeStack` does: `tree_fold` computes
the entries a production pushes, `tree_alternatives` values each production
of a nonterminal by the best whole task through it (the prefix, a task of the
production's symbols, a task of the rest of the stack). A hull is the
candidates sorted by cost (then greater reliability), their Pareto front and
the upper concave chain, with the reference's tests: the values only depend
on the candidates' (R, C), which the reference and this module compute with
the same operations in the same order. A hull with more points than the
scratch holds says so (False): the caller grows it and runs the replica again.

Arguments come in tuples: `syms` (`StackTables.n_syms`, `pushed`), `nt` (the
nonterminals' hulls hR, hC, hN and `empty`), `tr` (the entries' hulls eR, eC,
eN, eE, and the candidate scratch cR, cC, gR, gC).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._jit_hulls import chain, store

__all__ = ["tree_alternatives", "tree_build", "tree_enter", "tree_fold"]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _first(s: int, a: int, vR: np.ndarray, vC: np.ndarray, hR: np.ndarray, hC: np.ndarray
           ) -> tuple[float, float]:
    """Point a of symbol s's hull (a primitive's one point, or a nonterminal's)."""
    if s >= 0:
        return vR[s], vC[s]
    return hR[~s, a], hC[~s, a]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _combine(s: int, below: int, out: int, vR: np.ndarray, vC: np.ndarray, nt: tuple,
             tr: tuple) -> bool:
    """Entry out: the hull of symbol s followed by entry below (-1: the empty string)."""
    hR, hC, hN, empty = nt
    eR, eC, eN, eE, cR, cC, _gR, _gC = tr
    H = eR.shape[1]
    fn = 1 if s >= 0 else hN[~s]
    f_empty = False if s >= 0 else empty[~s]
    t_empty = True if below < 0 else eE[below]
    tn = 0 if below < 0 else eN[below]
    if below < 0 or (not f_empty and t_empty):          # the first's points
        for a in range(fn):
            eR[out, a], eC[out, a] = _first(s, a, vR, vC, hR, hC)
        eN[out] = fn
        eE[out] = f_empty and t_empty
        return True
    if f_empty and not t_empty:                          # the rest's points
        for b in range(tn):
            eR[out, b], eC[out, b] = eR[below, b], eC[below, b]
        eN[out] = tn
        eE[out] = False
        return True
    m = 0
    if not f_empty:                                      # neither can be empty: products
        for a in range(fn):
            fR, fC = _first(s, a, vR, vC, hR, hC)
            for b in range(tn):
                cR[m], cC[m] = fR * eR[below, b], fC + eC[below, b]
                m += 1
    else:                                                # both can: either's points
        for a in range(fn):
            cR[m], cC[m] = _first(s, a, vR, vC, hR, hC)
            m += 1
        for b in range(tn):
            cR[m], cC[m] = eR[below, b], eC[below, b]
            m += 1
    top = chain(cR, cC, m)
    if top > H:
        return False
    for h in range(top):
        eR[out, h], eC[out, h] = cR[m + h], cC[m + h]
    eN[out] = top
    eE[out] = f_empty
    return True


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def tree_fold(i: int, top: int, vR: np.ndarray, vC: np.ndarray, syms: tuple, nt: tuple,
              tr: tuple) -> bool:
    """Entries top .. top + n - 1: the hulls of production i's symbols as the stack pushes
    them (the last first), each followed by everything below (entry top - 1)."""
    n_syms, pushed = syms
    for t in range(n_syms[i]):
        if not _combine(pushed[i, t], top + t - 1, top + t, vR, vC, nt, tr):
            return False
    return True


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def tree_enter(x: int, nt: tuple, tr: tuple) -> None:
    """Entry 0: the hull of nonterminal x alone (a stack holding the start symbol)."""
    hR, hC, hN, empty = nt
    eR, eC, eN, eE = tr[0], tr[1], tr[2], tr[3]
    for h in range(hN[x]):
        eR[0, h], eC[0, h] = hR[x, h], hC[x, h]
    eN[0] = hN[x]
    eE[0] = empty[x]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _value(slot: int, R_pre: float, C_pre: float, empty_prefix: bool, tr: tuple, rho: float,
           null_J: float) -> float:
    """The least whole-task J of the prefix followed by a task of entry slot (-1: nothing
    more)."""
    eR, eC, eN, eE = tr[0], tr[1], tr[2], tr[3]
    best = np.inf
    if slot < 0 or eE[slot]:
        best = null_J if empty_prefix else (1.0 - R_pre) + rho * C_pre
    if slot >= 0:
        for h in range(eN[slot]):
            J = (1.0 - R_pre * eR[slot, h]) + rho * (C_pre + eC[slot, h])
            if best > J:
                best = J
    return best


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def tree_alternatives(x: int, top: int, R_pre: float, C_pre: float, empty_prefix: bool,
                      vR: np.ndarray, vC: np.ndarray, first_prod: np.ndarray,
                      n_alt: np.ndarray, syms: tuple, nt: tuple, tr: tuple, rho: float,
                      null_J: float, out: np.ndarray) -> bool:
    """out[k]: J of production k of x (just popped: the rest is entry top - 1) valued by the
    best whole task through it; inf for one that leads to no task (`TreeStack`)."""
    n_syms = syms[0]
    i0 = first_prod[x]
    for k in range(n_alt[x]):
        i = i0 + k
        if not tree_fold(i, top, vR, vC, syms, nt, tr):
            return False
        out[k] = _value(top + n_syms[i] - 1, R_pre, C_pre, empty_prefix, tr, rho, null_J)
    return True


@njit(cache=True, nogil=True, error_model="numpy")
def tree_build(vR: np.ndarray, vC: np.ndarray, order: tuple, syms: tuple, nt: tuple,
               tr: tuple, first_prod: np.ndarray, n_alt: np.ndarray) -> bool:
    """The hull of every reachable nonterminal for primitive values vR, vC, component by
    component (those a component leads to first, a cyclic one until nothing changes);
    entries from 0 serve as scratch. False when a hull needs more points."""
    seq, comp_start, comp_len, cyclic = order
    n_syms = syms[0]
    hR, hC, hN, _empty = nt
    eR, eC, eN = tr[0], tr[1], tr[2]
    gR, gC = tr[6], tr[7]
    H = hR.shape[1]
    for c in range(comp_start.size):
        c0, cn = comp_start[c], comp_len[c]
        for k in range(c0, c0 + cn):
            hN[seq[k]] = 0
        passes = cn + 2 if cyclic[c] else 1
        for _ in range(passes):
            changed = False
            for k in range(c0, c0 + cn):
                x = seq[k]
                m = 0
                for i in range(first_prod[x], first_prod[x] + n_alt[x]):
                    n = n_syms[i]
                    if n == 0:
                        continue
                    if not tree_fold(i, 0, vR, vC, syms, nt, tr):
                        return False
                    for h in range(eN[n - 1]):
                        gR[m], gC[m] = eR[n - 1, h], eC[n - 1, h]
                        m += 1
                top = chain(gR, gC, m)
                if top > H:
                    return False
                changed = store(x, gR, gC, m, top, hR, hC, hN, cyclic[c]) or changed
            if not changed:
                break
    return True
