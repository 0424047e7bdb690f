"""States that behave alike: per-state passes run once per class of states, not per state.

Two states are alike for a pass when every value the pass reads is the same in
both. A value written once applies to every state (`Same`), so only values
written per state (`[s1=..., s2=...]`, as long as the states) split states
apart: finding the classes costs time in what is written, and a machine with
thousands of states and values written once is analysed once, not once per
state.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

from ..ir import Same

__all__ = ["state_classes"]


def state_classes(n: int, vectors: Iterable[Sequence[Any]]) -> list[list[int]]:
    """The classes of `range(n)` (in order of their first state) within which every vector
    has one value; vectors that are `Same` are skipped.

    >>> state_classes(4, [Same(1, 4), (1, 2, 1, 2), (0, 0, 0, 5)])
    [[0, 2], [1], [3]]
    """
    label = [0] * n
    for vec in vectors:
        if isinstance(vec, Same):
            continue
        ids: dict[tuple[int, Any], int] = {}
        label = [ids.setdefault((label[s], vec[s]), len(ids)) for s in range(n)]
    classes: dict[int, list[int]] = {}
    for s, c in enumerate(label):
        classes.setdefault(c, []).append(s)
    return list(classes.values())
