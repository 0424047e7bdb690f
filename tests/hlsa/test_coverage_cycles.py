"""Which commands a derivation can go round (`hlsa.learning.coverage.cycle`)."""

from __future__ import annotations

import hlsa
import pytest
from hlsa import Options
from hlsa.learning.coverage import cycle, cycle_note

from .conftest import SPECS


@pytest.mark.parametrize("spec, command, back_to", [
    ("grab_strut", "grab_strut", None),
    ("inspection_retry", "inspect", "Judge"),
    ("inspection_retry", "recalibrate", None),
    ("cabinet", "fetch_tool", "Inside"),
    ("strut_rack", "grab_strut", "W"),
    ("subassembly", "assemble", "Part"),
])
def test_the_specs_cycles(spec: str, command: str, back_to: str | None) -> None:
    import grammarc

    lay = hlsa.Layout.of(grammarc.compile_file(SPECS / f"{spec}.hgd"))
    c = lay.command_index(command)
    x = cycle(lay, c)
    assert (None if x is None else lay.nonterminals[x]) == back_to
    note = cycle_note(Options(scheme="thompson"), lay, c)
    assert (note is None) == (back_to is None)
    # a scheme that samples p, or Thompson valuing whole tasks, cannot go round for ever
    assert cycle_note(Options(), lay, c) is None
    assert cycle_note(Options(scheme="thompson", valuation="task"), lay, c) is None


def test_a_cycle_below_a_shared_nonterminal() -> None:
    """Mutual recursion through the second symbol of a production, below a nonterminal
    the walk has already finished with."""
    import grammarc

    text = """machine mutual
primitive e1 { action a1 cost 0.1 }
primitive e2 { action a2 cost 0.1 }
primitive e3 { action a3 cost 0.1 }
command go context_free {
  S -> D T [0.5] | D [0.5]
  D -> e1
  T -> e2 U [0.5] | e3 [0.5]
  U -> D T
}
"""
    lay = hlsa.Layout.of(grammarc.compile_text(text, "mutual.hgd"))
    assert lay.nonterminals[cycle(lay, 0)] == "T"
