"""'Did you mean' suggestions: the same as difflib's, at a cost bounded by the names."""

from __future__ import annotations

import difflib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from grammarc import suggest
from grammarc.suggest import Names

names = st.text(alphabet="abcdeE_1", min_size=1, max_size=12)


@settings(max_examples=300, deadline=None)
@given(st.lists(names, min_size=1, max_size=30), names)
def test_the_same_suggestion_as_difflib_over_the_whole_pool(pool: list[str], name: str) -> None:
    """The length bound drops only candidates difflib could not choose."""
    cutoff = 0.5 if len(name) <= 3 else 0.6
    folded = {c.lower(): c for c in sorted(set(pool), reverse=True)}
    expected = folded.get(name.lower()) if folded.get(name.lower()) not in (None, name) else None
    if expected is None:
        found = difflib.get_close_matches(name, sorted(set(pool)), n=1, cutoff=cutoff)
        expected = found[0] if found else None
    assert Names(pool).nearest(name) == expected


def test_a_name_of_megabytes_is_not_handed_to_difflib(monkeypatch: pytest.MonkeyPatch) -> None:
    """No known name is close to a name of a million characters: difflib (which indexes
    every character of it) is not even asked."""
    def refuse(*args: object, **kwargs: object) -> list[str]:
        raise AssertionError("difflib was asked")

    monkeypatch.setattr(suggest.difflib, "get_close_matches", refuse)
    assert Names(["e1", "grasp", "approach"]).nearest("e1" * 500_000) is None
