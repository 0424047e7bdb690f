"""'Did you mean ...?' suggestions for misspelt names."""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = ["did_you_mean", "nearest"]


def nearest(name: str, candidates: Iterable[str]) -> str | None:
    """The candidate closest to `name`, if one is close enough to be a likely typo.

    >>> nearest("grsp", ["e1", "e5", "grasp"])
    'grasp'
    >>> nearest("rhoo", ["rho", "null_cost"])
    'rho'
    >>> nearest("zzz", ["rho"]) is None
    True
    """
    pool = sorted(set(candidates))
    if not pool:
        return None
    lowered = {c.lower(): c for c in pool}
    if name.lower() in lowered and lowered[name.lower()] != name:
        return lowered[name.lower()]
    cutoff = 0.5 if len(name) <= 3 else 0.6
    found = difflib.get_close_matches(name, pool, n=1, cutoff=cutoff)
    return found[0] if found else None


def did_you_mean(name: str, candidates: Iterable[str], otherwise: str | None) -> str | None:
    """A hint `did you mean `x`?`, or `otherwise` when nothing is close."""
    best = nearest(name, candidates)
    return f"did you mean `{best}`?" if best is not None else otherwise
