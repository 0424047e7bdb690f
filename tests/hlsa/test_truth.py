"""Ground truth: optimal actions, productions and tasks per state."""

from __future__ import annotations

import numpy as np
from hlsa import GroundTruth, Layout

from .conftest import act, machine, prod


def test_the_paper_scenarios_tell_the_paper_story(paper, lights_on) -> None:
    lay = Layout.of(paper)
    t = GroundTruth.compute(lay, lights_on.reliability)
    on, off = lay.state_index("lights_on"), lay.state_index("lights_off")
    assert t.to_dict()["lights_on"] == {
        "productions": {"S": "S -> e3 A", "B": "B -> e2"},
        "actions": {"e1": "a12", "e2": "a23", "e3": "a31", "e4": "a41", "e5": "a51"}}
    assert t.to_dict()["lights_off"]["productions"] == {"S": "S -> A", "B": "B -> e2"}
    # J(S -> e3 A) = 1 - R_e3 + 0.35 against J(S -> A) = 1 - 0.5 + 0
    assert t.production_cost[on, 0] < 0.5 < t.production_cost[off, 0]
    assert t.production_cost[on, 1] == 0.5
    assert t.optimal_task_names(on) == ("e3", "e4", "e1", "e2")
    assert t.optimal_task_names(off) == ("e4", "e1", "e2")


def test_by_hand() -> None:
    m = machine({"e1": [act("a1", 0.2), act("a2", 0.1)], "e2": [act("a3", 0.3)]},
                {"go": {"S": [prod("e1", "e1", "A"), prod("e2")], "A": [prod("e2"), prod()]}},
                null_reliability=0.25, null_cost=0.125)
    lay = Layout.of(m)
    r = np.array([[0.9, 0.7, 0.6]])
    t = GroundTruth.compute(lay, r)
    # J(a1) = 0.1 + 0.2 = 0.3 < J(a2) = 0.3 + 0.1 = 0.4 (up to rounding)
    assert t.optimal_actions[0] == {0: (0,), 1: (2,)}
    # S -> e1 e1 A: R = 0.81, C = 0.4: J = 0.59; S -> e2: J = 0.4 + 0.3 = 0.7
    assert np.allclose(t.production_cost[0], [0.59, 0.7, 0.7, 0.875])
    assert t.optimal_productions[0] == {0: (0,), 1: (2,)}
    assert t.optimal_task_names(0) == ("e1", "e1", "e2")
    assert abs(t.optimal_task_cost(0) - (1 - 0.9 * 0.9 * 0.6 + 0.7)) < 1e-12


def test_ties_are_kept() -> None:
    m = machine({"e1": [act("a1", 0.25), act("a2", 0.25)]},
                {"go": {"S": [prod("e1"), prod("e1", "e1")]}})
    t = GroundTruth.compute(Layout.of(m), np.array([[1.0, 1.0]]))
    assert t.optimal_actions[0] == {0: (0, 1)}
    assert t.optimal_productions[0] == {0: (0,)}
