"""The moves between a learning state's arrays and the compiled engine's blocks, compiled.

A state keeps one array per kind of number, `[S, rows, N]` (replica last); the
blocks are `[N, S, slots]`. Moving one kind's rows into its slots is a
transpose with a scatter: numpy's fancy assignment does it element by element
through the strides, which made the start and the end of a run on a large
machine cost several times what these loops do. They take eight replicas at a
time, so that the rows are read and written in whole cache lines.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["gather", "scatter"]

_TILE = 8


@njit(cache=True, nogil=True)
def scatter(blocks: np.ndarray, rows: np.ndarray, at: np.ndarray) -> None:
    """blocks[n, s, at[k]] = rows[s, k, n] for every replica n, state s and row k."""
    N, S, K = blocks.shape[0], rows.shape[0], rows.shape[1]
    for n0 in range(0, N, _TILE):
        n1 = min(n0 + _TILE, N)
        for s in range(S):
            for k in range(K):
                c = at[k]
                for n in range(n0, n1):
                    blocks[n, s, c] = rows[s, k, n]


@njit(cache=True, nogil=True)
def gather(rows: np.ndarray, blocks: np.ndarray, at: np.ndarray) -> None:
    """rows[s, k, n] = blocks[n, s, at[k]] for every replica n, state s and row k."""
    N, S, K = blocks.shape[0], rows.shape[0], rows.shape[1]
    for n0 in range(0, N, _TILE):
        n1 = min(n0 + _TILE, N)
        for s in range(S):
            for k in range(K):
                c = at[k]
                for n in range(n0, n1):
                    rows[s, k, n] = blocks[n, s, c]
