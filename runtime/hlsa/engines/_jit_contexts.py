"""Conditioned estimates in the compiled engine: one replica's context slots, as the reference.

With `Options(estimates="context")` an action's reliability is estimated per
context of its execution (`hlsa.learning.contexts`): the site where the
derivation ran it, and whether every action before it in the episode
succeeded. The kernel follows the derivation through the command's context
graph (a node per derivation state: `next_node`, `site`), learns each
execution's slot in step a (`learn`), and values actions, primitive tasks and
productions where they run by the conditioned estimates, `(Wc*Rc + k*R) /
(Wc + k)` (`combine`), with the reference's operations, so that a replica's
trace replayed through `Learner` gives the same bits.

A replica's slots of its believed state lie together in an array of their
own (float64 whatever the precision, as `LearningState.R_ctx`): `[N, S, 2M]`
flat, the M running means, then their M weights. An episode reads a slot
into per-chunk scratch the first time it needs it (`get`, stamped with the
episode's tag), learns there, and writes back the slots step a changed
(`put`) with the rest of the state: until then nothing has changed, so a
replica whose scratch is too small can run again.

The context graph's nodes and productions also make a grammar of their own
(a node per nonterminal, sites for terminals), which the whole-task hulls of
`_jit_hulls` build and read unchanged.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["combine", "get", "put", "restart", "view"]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def combine(R: float, Rc: float, Wc: float, k: float) -> float:
    """The conditioned estimate of an action of estimate R in a context of running mean Rc
    and weight Wc, shrunk by k pseudo-observations (`ContextEstimates.combine`)."""
    return (Wc * Rc + k * R) / (Wc + k)


@njit(cache=True, nogil=True, inline="always")
def get(m: int, tag: int, stamp: np.ndarray, Rv: np.ndarray, Wv: np.ndarray,
        state: np.ndarray, base: int, M: int) -> tuple[float, float]:
    """Slot m's running mean and weight, read into the scratch at its first use this
    episode (the replica's slots start at `base` of the state)."""
    if stamp[m] != tag:
        stamp[m] = tag
        Rv[m] = state[base + m]
        Wv[m] = state[base + M + m]
    return Rv[m], Wv[m]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def learn(m: int, o: float, f_R: float, Rv: np.ndarray, Wv: np.ndarray) -> None:
    """Step a in slot m (read into the scratch): `W <- f_R*W + 1`, `Rc += (o - Rc)/W`."""
    W = f_R * Wv[m] + 1.0
    Wv[m] = W
    Rv[m] += (o - Rv[m]) / W


@njit(cache=True, nogil=True, inline="always")
def put(m: int, tag: int, stamp: np.ndarray, Rv: np.ndarray, Wv: np.ndarray,
        state: np.ndarray, base: int, M: int) -> None:
    """Write slot m back to the state (once: its stamp then says so)."""
    if stamp[m] == tag:
        stamp[m] = -tag
        state[base + m] = Rv[m]
        state[base + M + m] = Wv[m]


@njit(cache=True, nogil=True, inline="always")
def restart(a: int, slot_start: np.ndarray, slot_count: np.ndarray, slots: np.ndarray,
            state: np.ndarray, base: int, M: int) -> None:
    """Every context of action a back to no data (the change detector fired for a)."""
    for h in range(slot_start[a], slot_start[a] + slot_count[a]):
        m = slots[h]
        state[base + m] = 0.0
        state[base + M + m] = 0.0


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def view(l0: int, a0: int, K: int, R: np.ndarray, k: float, tag: int, stamp: np.ndarray,
         Rv: np.ndarray, Wv: np.ndarray, state: np.ndarray, base: int, M: int,
         out: np.ndarray) -> None:
    """out[a0 + j] for j < K: the conditioned estimates of actions a0 + j at a site whose
    clean slots start at l0, from their own estimates R[a0 + j] (`_Conditioned.view`)."""
    for j in range(K):
        Rc, Wc = get(l0 + j, tag, stamp, Rv, Wv, state, base, M)
        out[a0 + j] = combine(R[a0 + j], Rc, Wc, k)
