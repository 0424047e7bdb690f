"""One believed state's replicas: a contiguous range of the engine's columns.

The arrays keep the replica axis last: `arr[s, g]` is row g of state s over
all replicas, contiguous. The engine keeps the replicas that believe the same
state next to each other (`_order`), so a group's row is always a view
`arr[s, g, start:stop]` that updates land in place, whether the group is
every replica or some of them (Markov changes of state). Only the rows the
episode touches are read, never the whole slice.

Column j of the engine's arrays is replica `gid[j - start]` of the run (its
global id: what environments, traces and results name); the order of the
columns is the engine's business and never shows outside it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Group"]


class Group:
    """The replicas in columns start..stop-1 (global ids `gid`) that believe state `s`."""

    def __init__(self, s: int, start: int, stop: int, n_total: int,
                 gid: np.ndarray | None = None) -> None:
        self.s = s
        self.start, self.stop = start, stop
        self.sl = slice(start, stop)
        #: the group's columns
        self.rid = np.arange(start, stop, dtype=np.int64)
        #: their global replica ids
        self.gid = self.rid if gid is None else gid
        self.n = stop - start
        self.full = self.n == n_total

    def get(self, arr: np.ndarray, g: int) -> np.ndarray:
        """Row g of state s for the group (a view of the state)."""
        return arr[self.s, g, self.sl]

    def copy(self, arr: np.ndarray, g: int) -> np.ndarray:
        """Row g of state s for the group, as a copy."""
        return arr[self.s, g, self.sl].copy()

    def block(self, arr: np.ndarray, start: int, K: int) -> np.ndarray:
        """Rows start..start+K-1 of state s for the group, [K, n] (a view)."""
        return arr[self.s, start:start + K, self.sl]

    def put_block(self, arr: np.ndarray, start: int, values: np.ndarray) -> None:
        """Write rows start.. (values of shape [K, n]; nothing to do for the view itself)."""
        rows = arr[self.s, start:start + values.shape[0], self.sl]
        if values is not rows:
            rows[...] = values

    def positions(self, columns: np.ndarray) -> np.ndarray:
        """Positions in the group of some of its columns."""
        return columns - self.start
