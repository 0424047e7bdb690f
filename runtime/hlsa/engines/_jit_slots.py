"""The slots of one replica's block in the compiled engine, and the values read from them.

The engine keeps each replica's numbers of each believed state in one block
(`_state_blocks`), read through four views of one buffer (float64, float32,
int64, int32: two of them empty, `cp` says which precision is used): `ld` and
`st` read and write a float slot, `ild` and `iadd` an integer one (`iadd`
refuses to overflow a compact counter). `estimate` values a primitive task
from its actions' estimates (q-weighted, or greedy), `block_estimate` from
the block itself, and `sample` draws Thompson's sample of a primitive's
actions. The kernel (`_jit`) and the conditioned estimates' helpers
(`_jit_contexts`) share them; they compile inline where they are used.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._jit_rng import beta

__all__ = ["I32", "block_estimate", "estimate", "iadd", "ild", "ld", "sample", "st"]

#: the largest number a compact (int32) counter holds
I32 = 2147483647


@njit(cache=True, nogil=True, inline="always")
def ld(f8: np.ndarray, f4: np.ndarray, cp: bool, i: int) -> float:
    if cp:
        return np.float64(f4[i])
    return f8[i]


@njit(cache=True, nogil=True, inline="always")
def st(f8: np.ndarray, f4: np.ndarray, cp: bool, i: int, v: float) -> None:
    if cp:
        f4[i] = v
    else:
        f8[i] = v


@njit(cache=True, nogil=True, inline="always")
def ild(i8: np.ndarray, i4: np.ndarray, cp: bool, i: int) -> int:
    if cp:
        return np.int64(i4[i])
    return i8[i]


@njit(cache=True, nogil=True, inline="always")
def iadd(i8: np.ndarray, i4: np.ndarray, cp: bool, i: int, d: int) -> bool:
    """Add d to an integer slot; False (nothing written) when a compact one would overflow."""
    if cp:
        v = np.int64(i4[i]) + d
        if v > I32:
            return False
        i4[i] = v
    else:
        i8[i] += d
    return True


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def estimate(R: np.ndarray, q: np.ndarray, base: int, Rs: np.ndarray, qs: np.ndarray, e: int,
             first_act: np.ndarray, n_act: np.ndarray, cost: np.ndarray, rho: float,
             greedy: bool) -> tuple[float, float]:
    """R and C of primitive e from R[base + Rs[a]], q[base + qs[a]] (q-weighted, or of its
    least-J actions when greedy, exact ties sharing), added in the reference's order."""
    a0, K = first_act[e], n_act[e]
    if K == 1:
        return R[base + Rs[a0]], cost[a0]
    if not greedy:
        Re = q[base + qs[a0]] * R[base + Rs[a0]]
        Ce = q[base + qs[a0]] * cost[a0]
        for a in range(a0 + 1, a0 + K):
            Re = Re + q[base + qs[a]] * R[base + Rs[a]]
            Ce = Ce + q[base + qs[a]] * cost[a]
        return Re, Ce
    low = (1.0 - R[base + Rs[a0]]) + rho * cost[a0]
    for a in range(a0 + 1, a0 + K):
        Ja = (1.0 - R[base + Rs[a]]) + rho * cost[a]
        if Ja < low:
            low = Ja
    hits = 0
    for a in range(a0, a0 + K):
        if (1.0 - R[base + Rs[a]]) + rho * cost[a] == low:
            hits += 1
    share = 1.0 if hits == 1 else 1.0 / hits
    w = share if (1.0 - R[base + Rs[a0]]) + rho * cost[a0] == low else 0.0
    Re = w * R[base + Rs[a0]]
    Ce = w * cost[a0]
    for a in range(a0 + 1, a0 + K):
        w = share if (1.0 - R[base + Rs[a]]) + rho * cost[a] == low else 0.0
        Re = Re + w * R[base + Rs[a]]
        Ce = Ce + w * cost[a]
    return Re, Ce


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def block_estimate(f8: np.ndarray, f4: np.ndarray, cp: bool, blk: int, e: int,
                   sR: np.ndarray, sq: np.ndarray, first_act: np.ndarray, n_act: np.ndarray,
                   cost: np.ndarray, rho: float, greedy: bool, tmpR: np.ndarray,
                   tmpq: np.ndarray, ident: np.ndarray) -> tuple[float, float]:
    """R and C of primitive e from the block (its values read into tmpR, tmpq first)."""
    a0, K = first_act[e], n_act[e]
    for a in range(a0, a0 + K):
        tmpR[a] = ld(f8, f4, cp, blk + sR[a])
        tmpq[a] = ld(f8, f4, cp, blk + sq[a])
    return estimate(tmpR, tmpq, 0, ident, ident, e, first_act, n_act, cost, rho, greedy)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def sample(z: np.uint64, g: np.uint64, e: int, tag: int, st_t: np.ndarray, theta: np.ndarray,
           tbest: np.ndarray, tR: np.ndarray, tC: np.ndarray, f8: np.ndarray, f4: np.ndarray,
           cp: bool, blk: int, sR: np.ndarray, sW: np.ndarray, first_act: np.ndarray,
           n_act: np.ndarray, cost: np.ndarray, rho: float) -> np.uint64:
    """Thompson's sample of primitive e's actions in this episode (once): theta from
    Beta(1 + R*W, 1 + (1 - R)*W) of each action; its action of least sampled J (the first
    on a tie), whose theta and cost are e's values under the sample."""
    if st_t[e] == tag:
        return z
    st_t[e] = tag
    a0, K = first_act[e], n_act[e]
    best = a0
    low = 0.0
    for a in range(a0, a0 + K):
        R = ld(f8, f4, cp, blk + sR[a])
        W = ld(f8, f4, cp, blk + sW[a])
        z, t = beta(z, g, 1.0 + R * W, 1.0 + (1.0 - R) * W)
        theta[a] = t
        Ja = (1.0 - t) + rho * cost[a]
        if a == a0 or Ja < low:
            best, low = a, Ja
    tbest[e] = best
    tR[e], tC[e] = theta[best], cost[best]
    return z
