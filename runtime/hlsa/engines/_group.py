"""One believed state's replicas: rows of the learning arrays, as views or as gathered copies.

The arrays keep the replica axis last: `arr[s, g]` is row g of state s over
all replicas, contiguous. When a group is every replica (all believe the
same state), a row is that view and updates land in place; when it is some
replicas (Markov changes of state), a row is gathered for them and written
back after the update. Either way only the rows the episode touches are
read, never the whole slice.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Group"]


class Group:
    """The replicas `rid` (ascending global ids) that believe state `s` this episode."""

    def __init__(self, s: int, rid: np.ndarray, n_total: int) -> None:
        self.s = s
        self.rid = rid
        self.n = int(rid.size)
        self.full = self.n == n_total

    def get(self, arr: np.ndarray, g: int) -> np.ndarray:
        """Row g of state s for the group (a view of the state when the group is full)."""
        return arr[self.s, g] if self.full else arr[self.s, g, self.rid]

    def copy(self, arr: np.ndarray, g: int) -> np.ndarray:
        """Row g of state s for the group, as a copy."""
        return arr[self.s, g].copy() if self.full else arr[self.s, g, self.rid]

    def put(self, arr: np.ndarray, g: int, values: np.ndarray) -> None:
        """Write a row back (nothing to do for a view updated in place)."""
        if not self.full:
            arr[self.s, g, self.rid] = values

    def block(self, arr: np.ndarray, start: int, K: int) -> np.ndarray:
        """Rows start..start+K-1 of state s for the group, [K, n] (a view when full)."""
        rows = arr[self.s, start:start + K]
        return rows if self.full else rows[:, self.rid]

    def put_block(self, arr: np.ndarray, start: int, values: np.ndarray) -> None:
        """Write rows start.. back (values of shape [K, n])."""
        rows = arr[self.s, start:start + values.shape[0]]
        if self.full:
            if values is not rows:
                rows[...] = values
        else:
            rows[:, self.rid] = values

    def positions(self, replicas: np.ndarray) -> np.ndarray:
        """Positions in the group of some of its replicas (global ids)."""
        return replicas if self.full else np.searchsorted(self.rid, replicas)
