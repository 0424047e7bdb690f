"""Estimates of J = 1 - R + rho*C for actions, primitive tasks and productions.

Written once for both engines. Every function reads one believed state's
slice of the learning arrays: `R_s` and `q_s` indexed by action, whose items
are either arrays over replicas (the vectorised engine passes `[A, n]`
arrays) or Python floats (the ask/tell learner passes lists). The arithmetic
is the same IEEE double arithmetic in the same order either way, so both
engines compute bit-identical estimates from identical learning states.

>>> import numpy as np
>>> tie_lambda([np.array([0.3, 0.5]), np.array([0.3, 0.4]), np.array([0.9, 0.4])])
[array([0.5, 0. ]), array([0.5, 0.5]), array([0. , 0.5])]
>>> tie_lambda([0.3, 0.3, 0.9])
[0.5, 0.5, 0.0]
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any, TypeVar

import numpy as np

from ..model.layout import Layout
from .options import Propagation

__all__ = [
    "action_cost",
    "primitive_estimate",
    "production_cost",
    "string_cost",
    "string_estimate",
    "tie_lambda",
]

#: A value per replica: an array over replicas, or a float for a single learner.
V = TypeVar("V", np.ndarray, float)
#: One state's slice, indexed by action: `[A, n]` array or a list of floats.
Slice = Any
Cache = dict[int, tuple[Any, Any]]


def _const(like: Any, value: float) -> Any:
    return np.full(like.shape, value) if isinstance(like, np.ndarray) else value


def action_cost(layout: Layout, R_s: Slice, a: int) -> Any:
    """`J[s,a] = 1 - R[s,a] + rho*C[a]`."""
    return (1.0 - R_s[a]) + layout.rho * layout.cost_list[a]


def tie_lambda(costs: Sequence[V]) -> list[V]:
    """One-hot of the argmin over `costs` (one value per choice); exact ties share equally."""
    if not isinstance(costs[0], np.ndarray):
        low = min(costs)
        hits = [c == low for c in costs]
        n_hits = sum(hits)
        if n_hits == 1:
            return [1.0 if h else 0.0 for h in hits]  # type: ignore[misc]
        share = 1.0 / n_hits
        return [share if h else 0.0 for h in hits]  # type: ignore[misc]
    if len(costs) == 2:
        a, b = costs
        # 2 where a < b, 1 on a tie, 0 where a > b (uint8 views of bools: cheap)
        first = (np.less(a, b).view(np.uint8) + np.less_equal(a, b).view(np.uint8)) * 0.5
        return [first, 1.0 - first]  # type: ignore[list-item]
    low = np.minimum(costs[0], costs[1])
    for c in costs[2:]:
        np.minimum(low, c, out=low)
    flags = [np.equal(c, low) for c in costs]
    count = flags[0].view(np.uint8) + flags[1].view(np.uint8)
    for h in flags[2:]:
        count += h.view(np.uint8)
    lam = [h.astype(np.float64) for h in flags]
    if count.size and count.max() > 1:   # some exact ties: they share
        share = 1.0 / count
        for x in lam:
            x *= share
    return lam  # type: ignore[return-value]


def primitive_estimate(layout: Layout, R_s: Slice, q_s: Slice, e: int,
                       propagation: Propagation) -> tuple[Any, Any]:
    """R and C of primitive task `e`: q-weighted (`expected`) or of its least-J action(s)
    (`greedy`, exact ties sharing equally)."""
    acts = layout.primitive_actions[e]
    a0 = acts.start
    if len(acts) == 1:
        R = R_s[a0]
        return (R.copy() if isinstance(R, np.ndarray) else R), _const(R, layout.cost_list[a0])
    weights = (tie_lambda([action_cost(layout, R_s, a) for a in acts])
               if propagation == "greedy" else [q_s[a] for a in acts])
    R = weights[0] * R_s[a0]
    C = weights[0] * layout.cost_list[a0]
    for w, a in zip(weights[1:], acts[1:], strict=True):
        R = R + w * R_s[a]
        C = C + w * layout.cost_list[a]
    return R, C


def string_estimate(layout: Layout, R_s: Slice, q_s: Slice, terminals: Iterable[int],
                    propagation: Propagation, cache: Cache | None = None) -> tuple[Any, Any]:
    """R (product) and C (sum) of a string of primitive tasks (one occurring twice counts
    twice); the null string gets the machine's `null_reliability` and `null_cost`.

    Results may share memory with `cache`: read them, do not modify them in place.
    """
    R: Any = None
    C: Any = None
    for e in terminals:
        if cache is not None and e in cache:
            Re, Ce = cache[e]
        else:
            Re, Ce = primitive_estimate(layout, R_s, q_s, e, propagation)
            if cache is not None:
                cache[e] = (Re, Ce)
        R = Re if R is None else R * Re
        C = Ce if C is None else C + Ce
    if R is None:
        like = R_s[0]
        return _const(like, layout.null_reliability), _const(like, layout.null_cost)
    return R, C


def string_cost(layout: Layout, R_s: Slice, q_s: Slice, terminals: Sequence[int],
                propagation: Propagation, cache: Cache | None = None) -> Any:
    """J = 1 - R + rho*C of a string of primitive tasks (a production's or a whole task)."""
    if not terminals:
        return _const(R_s[0], (1.0 - layout.null_reliability) + layout.rho * layout.null_cost)
    R, C = string_estimate(layout, R_s, q_s, terminals, propagation, cache)
    return (1.0 - R) + layout.rho * C


def production_cost(layout: Layout, R_s: Slice, q_s: Slice, production: int,
                    propagation: Propagation, cache: Cache | None = None) -> Any:
    """J of a production, valued by its own terminals only."""
    return string_cost(layout, R_s, q_s, layout.production_terminals[production],
                       propagation, cache)
