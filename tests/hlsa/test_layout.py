"""Layout: flat, contiguous numbering of a machine."""

from __future__ import annotations

import numpy as np
import pytest
from hlsa import Layout, OptionsError

from .conftest import act, machine, prod


def test_paper_layout(paper) -> None:
    lay = Layout.of(paper)
    assert lay.actions == ("a11", "a12", "a21", "a22", "a23", "a24", "a31", "a32", "a41", "a51")
    assert lay.primitives == ("e1", "e2", "e3", "e4", "e5")
    assert lay.primitive_actions[1] == range(2, 6)
    assert lay.action_primitive.tolist() == [0, 0, 1, 1, 1, 1, 2, 2, 3, 4]
    assert lay.cost.tolist() == [0.55, 0.44, 0.18, 0.14, 0.16, 0.22, 0.35, 0.35, 0.0, 0.3]
    assert lay.prior.shape == (2, 10) and (lay.prior == 0.5).all()
    assert lay.q0[0, 2:6].tolist() == [0.25] * 4
    assert lay.nonterminals == ("S", "A", "B")
    assert lay.production_text == ("S -> e3 A", "S -> A", "A -> e4 e1 B", "B -> e2", "B -> e5")
    assert lay.production_terminals == ((2,), (), (3, 0), (1,), (4,))
    assert lay.production_next.tolist() == [1, 1, 2, -1, -1]
    assert lay.conflicting.tolist() == [True, False, True]
    assert lay.multi_action.tolist() == [True, True, True, False, False]
    assert lay.learning_nonterminals(0) == (0, 2)
    assert lay.learning_primitives(0) == (0, 1, 2)
    assert lay.command_productions(0) == range(0, 5)
    assert not lay.cost.flags.writeable


def test_several_commands_are_numbered_flat() -> None:
    m = machine({"e1": [act("a1", 0.1)], "e2": [act("a2", 0.1), act("a3", 0.2)]},
                {"go": {"S": [prod("e1", "S"), prod("e2")]},
                 "back": {"S": [prod("e2", "T")], "T": [prod("e1"), prod()]}})
    lay = Layout.of(m)
    assert lay.nonterminals == ("S", "S", "T")
    assert lay.command_start == (0, 1)
    assert lay.command_nonterminals == (range(0, 1), range(1, 3))
    assert lay.production_text == ("S -> e1 S", "S -> e2", "S -> e2 T", "T -> e1", "T -> ε")
    assert lay.production_next.tolist() == [0, -1, 2, -1, -1]
    assert lay.command_productions(1) == range(2, 5)
    assert lay.reachable(1) == (1, 2)
    assert lay.used_primitives(0) == (0, 1)
    assert lay.command_index("back") == 1
    with pytest.raises(OptionsError, match=r"has no command 'fly' .it has: go, back"):
        lay.command_index("fly")
    with pytest.raises(OptionsError, match="has no state 'dark'"):
        lay.state_index("dark")


def test_only_machines_are_laid_out(paper) -> None:
    lay = Layout.of(paper)
    assert Layout.of(lay) is lay
    with pytest.raises(OptionsError, match=r"expected an hlsa.Machine .* not dict"):
        Layout.of({"name": "x"})  # type: ignore[arg-type]


def test_unreachable_nonterminals_do_not_learn() -> None:
    m = machine({"e1": [act("a1", 0.1)]},
                {"go": {"S": [prod("e1")], "U": [prod("e1"), prod("e1", "U")]}})
    lay = Layout.of(m)
    assert lay.reachable(0) == (0,)
    assert lay.learning_nonterminals(0) == ()
    assert np.array_equal(lay.conflicting, [False, True])
