"""The compiled engine's updates of one group (an automaton): every scheme, as the reference.

A group is `v[i0 : i0 + K]` of a float64 scratch array (a primitive task's
action probabilities, or a conflicting subset's production probabilities),
indexed by action or production id. Each function is one update of the
reference learner (`hlsa.learning.schemes`), operation for operation, ending
with its renormalisation: the sum added in order, then each value divided by
it. They take arrays and numbers only and call nothing, so that they compile
inline where the kernel uses them.

Scheme codes (`SCHEME_CODES`): 0 paper, 1 pursuit, 2 lri, 3 thompson and top-two (which
learns as Thompson does; the kernel draws its challengers).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["SCHEME_CODES", "estimator_update", "lri_update", "renormalise", "tie"]

#: The kernel's code of each scheme it runs.
SCHEME_CODES = {"paper": 0, "pursuit": 1, "lri": 2, "thompson": 3, "top-two": 3}
PAPER, PURSUIT, LRI, THOMPSON = 0, 1, 2, 3


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def renormalise(v: np.ndarray, i0: int, K: int) -> None:
    """Divide the group by its sum (added in order)."""
    total = v[i0]
    for k in range(i0 + 1, i0 + K):
        total += v[k]
    for k in range(i0, i0 + K):
        v[k] = v[k] / total


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def tie(J: np.ndarray, K: int, lam: np.ndarray, l0: int) -> None:
    """One-hot of the argmin of J[:K] into lam[l0 : l0 + K]; exact ties share equally."""
    low = J[0]
    for k in range(1, K):
        if J[k] < low:
            low = J[k]
    hits = 0
    for k in range(K):
        if J[k] == low:
            hits += 1
    share = 1.0 if hits == 1 else 1.0 / hits
    for k in range(K):
        lam[l0 + k] = share if J[k] == low else 0.0


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def estimator_update(scheme: int, v: np.ndarray, i0: int, K: int, lam: np.ndarray, w: float,
                     step: float, resolution: int) -> None:
    """One update of an estimator scheme towards lam[i0 : i0 + K] (w: the group's weight
    after `W <- f*W + 1`), then renormalise: paper `p + (lambda - p)/W`, pursuit
    `p + a*(lambda - p)` or discretised, thompson `p + 1*(lambda - p)`."""
    if scheme == PAPER:
        for k in range(i0, i0 + K):
            x = v[k]
            v[k] = x + (lam[k] - x) / w
    elif scheme == PURSUIT and resolution == 0:
        for k in range(i0, i0 + K):
            x = v[k]
            v[k] = x + step * (lam[k] - x)
    elif scheme == PURSUIT:
        delta = 1.0 / (K * resolution)
        freed = 0.0
        for k in range(i0, i0 + K):
            if lam[k] == 0.0:
                cut = delta if delta < v[k] else v[k]
                v[k] = v[k] - cut
                freed += cut
        for k in range(i0, i0 + K):
            if lam[k] > 0.0:
                v[k] = v[k] + freed * lam[k]
    else:                                       # thompson: a pursuit step of 1
        for k in range(i0, i0 + K):
            x = v[k]
            v[k] = x + 1.0 * (lam[k] - x)
    renormalise(v, i0, K)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def lri_update(v: np.ndarray, i0: int, K: int, chosen: int, beta: float, step: float) -> None:
    """Linear reward-inaction after choosing row i0 + chosen with reward beta (nothing,
    not even the renormalisation, when beta <= 0)."""
    if beta <= 0.0:
        return
    g = step * beta
    for k in range(K):
        x = v[i0 + k]
        if k == chosen:
            v[i0 + k] = x + g * (1.0 - x)
        else:
            v[i0 + k] = x - g * x
    renormalise(v, i0, K)
