"""'Did you mean ...?' suggestions for misspelt names, at a bounded cost per distinct name.

A `Names` pool answers `nearest` once per distinct name (memoised). A small
pool is compared whole with difflib; a large one first narrows the candidates
through an index of single-character deletions (which holds every name within
one edit, a transposition included, and many within two), at most
`_BUCKET` names per key, so one lookup costs time in the length of the name,
not in the size of the pool: checking stays linear in the input however many
unknown names it has.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = ["Names", "did_you_mean", "nearest"]

#: Pools up to this size are compared whole with difflib.
_SMALL = 200
#: Names kept per deletion key of a large pool.
_BUCKET = 16
#: Longest name looked up by deletions (longer ones are cut: they are rare and costly).
_LONGEST = 64


class Names:
    """A pool of known names to suggest from.

    >>> pool = Names(["e1", "e5", "grasp"])
    >>> pool.nearest("grsp"), pool.nearest("zzz"), pool.nearest("GRASP")
    ('grasp', None, 'grasp')
    >>> big = Names([f"N{i}" for i in range(5000)] + ["approach"])
    >>> big.nearest("aproach"), big.nearest("N4999x")
    ('approach', 'N4999')
    """

    __slots__ = ("_folded", "_index", "_memo", "pool")

    def __init__(self, candidates: Iterable[str]) -> None:
        self.pool = sorted(set(candidates))
        self._folded: dict[str, str] = {}
        for c in self.pool:
            self._folded.setdefault(c.lower(), c)
        self._memo: dict[str, str | None] = {}
        self._index: dict[str, list[str]] | None = None

    def nearest(self, name: str) -> str | None:
        """The known name closest to `name`, if one is close enough to be a likely typo."""
        if name in self._memo:
            return self._memo[name]
        found = self._nearest(name)
        self._memo[name] = found
        return found

    def did_you_mean(self, name: str, otherwise: str | None) -> str | None:
        """A hint `did you mean `x`?`, or `otherwise` when nothing is close."""
        best = self.nearest(name)
        return f"did you mean `{best}`?" if best is not None else otherwise

    def _nearest(self, name: str) -> str | None:
        if not self.pool:
            return None
        folded = self._folded.get(name.lower())
        if folded is not None and folded != name:
            return folded
        pool = self.pool if len(self.pool) <= _SMALL else self._close(name)
        cutoff = 0.5 if len(name) <= 3 else 0.6
        n = len(name)  # difflib's ratio is at most 2 min(n, m) / (n + m): others cannot pass
        pool = [c for c in pool if 2 * min(n, len(c)) >= cutoff * (n + len(c))]
        if not pool:  # (and difflib is not handed a name of megabytes to index)
            return None
        found = difflib.get_close_matches(name, pool, n=1, cutoff=cutoff)
        return found[0] if found else None

    def _close(self, name: str) -> list[str]:
        """Candidates of a large pool that share a deletion key with `name`."""
        index = self._index
        if index is None:
            index = self._index = {}
            for c in self.pool:
                for key in _deletions(c):
                    bucket = index.setdefault(key, [])
                    if len(bucket) < _BUCKET:
                        bucket.append(c)
        out: dict[str, None] = {}
        for key in _deletions(name):
            for c in index.get(key, ()):
                out[c] = None
        return sorted(out)


def _deletions(name: str) -> set[str]:
    """The name and every string one character shorter."""
    word = name[:_LONGEST]
    return {word, *(word[:i] + word[i + 1:] for i in range(len(word)))}


def nearest(name: str, candidates: Iterable[str]) -> str | None:
    """The candidate closest to `name`, if one is close enough to be a likely typo.

    For many lookups in one pool, make a `Names` once.

    >>> nearest("grsp", ["e1", "e5", "grasp"])
    'grasp'
    >>> nearest("rhoo", ["rho", "null_cost"])
    'rho'
    >>> nearest("zzz", ["rho"]) is None
    True
    """
    return Names(candidates).nearest(name)


def did_you_mean(name: str, candidates: Iterable[str], otherwise: str | None) -> str | None:
    """A hint `did you mean `x`?`, or `otherwise` when nothing is close."""
    return Names(candidates).did_you_mean(name, otherwise)
