"""Small helpers on blocks of values over replicas, shared by the engine's modules.

`tie_block` is the lambda of a block of costs (one-hot of each column's
least, exact ties sharing), `by_value` groups positions by a small integer
(the arity of a subset, the number of actions of a primitive).

>>> import numpy as np
>>> tie_block(np.array([[0.3, 0.5], [0.3, 0.4]])).tolist()
[[0.5, 0.0], [0.5, 1.0]]
>>> [(v, None if w is None else w.tolist()) for v, w in by_value(np.array([2, 3, 2]))]
[(2, [0, 2]), (3, [1])]
"""

from __future__ import annotations

import numpy as np

__all__ = ["by_value", "tie_block"]


def tie_block(J: np.ndarray) -> np.ndarray:
    """`tie` on a [K, n] block of costs: one-hot of the argmin of each column, ties sharing."""
    if J.shape[0] == 2:
        lam = np.empty_like(J)
        both = np.less(J[0], J[1]).view(np.uint8) + np.less_equal(J[0], J[1]).view(np.uint8)
        np.multiply(both, 0.5, out=lam[0])      # 1 where the first is less, 0.5 on a tie
        np.subtract(1.0, lam[0], out=lam[1])
        return lam
    flags = J.min(axis=0) == J
    return flags * (1.0 / flags.sum(axis=0))


def by_value(v: np.ndarray) -> list[tuple[int, np.ndarray | None]]:
    """The distinct values of a small-integer array with where each occurs (None: all)."""
    lo, hi = int(v.min()), int(v.max())
    if lo == hi:
        return [(lo, None)]
    counts = np.bincount(v - lo)
    return [(lo + int(c), np.flatnonzero(v == lo + c)) for c in np.flatnonzero(counts)]
