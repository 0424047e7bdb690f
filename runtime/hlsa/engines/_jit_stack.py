"""The compiled engine's stack for a context-free command: leftmost derivation, as the reference.

A replica's stack lives in per-chunk scratch: its symbols (s >= 0 a primitive
task, s < 0 the nonterminal ~s, as `Layout.production_symbols`) and, beside
each, the position in the derivation of the production that pushed it. The
kernel (`_jit.run_replicas`) pops the top: a primitive task is executed then
and there, a nonterminal gets a production, whose symbols are pushed last
first (`StackTables.pushed`), so that the first is on top. The task is the
yield of the derivation, in the reference's order (`hlsa.model.derivation.Stack`).

An execution is logged with the position of the production it belongs to:
`apart` gathers each production's own terminals wherever they lie in the task
(its outcomes, its cost added in execution order, how many ran), and
`realized` gives the realised J a reward scheme learns from, as
`Episode._realized_apart` does. The stack holds at most `1 + cap * L` symbols
for derivations of `cap` productions of at most `L` symbols each.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["apart", "begin", "expand", "pop", "realized"]


@njit(cache=True, nogil=True, inline="always")
def begin(stack: np.ndarray, owner: np.ndarray, x: int) -> int:
    """A stack holding nonterminal x alone (pushed by no production); its height."""
    stack[0] = ~x
    owner[0] = -1
    return 1


@njit(cache=True, nogil=True, inline="always")
def pop(stack: np.ndarray, owner: np.ndarray, top: int) -> tuple[int, int, int]:
    """The symbol on top, the derivation position that pushed it, and the new height."""
    top -= 1
    return stack[top], owner[top], top


@njit(cache=True, nogil=True, inline="always")
def expand(stack: np.ndarray, owner: np.ndarray, top: int, pushed: np.ndarray,
           n_syms: np.ndarray, i: int, k: int) -> int:
    """Push production i's symbols (the k-th production of the derivation); the new
    height."""
    for j in range(n_syms[i]):
        stack[top + j] = pushed[i, j]
        owner[top + j] = k
    return top + n_syms[i]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def apart(nd: int, nx: int, x_k: np.ndarray, x_o: np.ndarray, x_a: np.ndarray,
          cost: np.ndarray, ok: np.ndarray, C: np.ndarray, ran: np.ndarray) -> None:
    """For each of the nd productions: whether all its executed terminals succeeded, their
    cost (from 0, in execution order) and how many of them were executed."""
    for k in range(nd):
        ok[k] = True
        C[k] = 0.0
        ran[k] = 0
    for j in range(nx):
        k = x_k[j]
        ok[k] = ok[k] and x_o[j]
        C[k] += cost[x_a[j]]
        ran[k] += 1


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def realized(k: int, L: int, ok: np.ndarray, C: np.ndarray, ran: np.ndarray, rho: float,
             null_J: float) -> tuple[float, bool]:
    """The realised J of the k-th production (L own terminals) from `apart`: 1 if one
    failed, plus rho times their cost; null for none; invalid when some were not
    executed."""
    if L == 0:
        return null_J, True
    if ran[k] < L:
        return 0.0, False
    return (1.0 - (1.0 if ok[k] else 0.0)) + rho * C[k], True
