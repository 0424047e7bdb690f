"""Grids, unions of grids and random samples of a study's configurations."""

from __future__ import annotations

import hlsa
import pytest
from hlsa import Layout, StudyError
from hlsa.studies.space import Range, Space, parse_axis


@pytest.fixture(scope="module")
def lay(paper: hlsa.Machine) -> Layout:
    return Layout.of(paper)


def test_a_grid_is_every_combination_last_key_fastest(lay: Layout) -> None:
    space = Space.build([[("f_R", ["0.9", "1"]), ("confidence", [0, 10]),
                          ("propagation", "greedy")]], lay)
    assert [tuple(c.values()) for c in space.configurations()] == [
        (0.9, 0.0, "greedy"), (0.9, 10.0, "greedy"), (1.0, 0.0, "greedy"),
        (1.0, 10.0, "greedy")]


def test_a_union_of_grids_keeps_each_configuration_once(lay: Layout) -> None:
    space = Space.build([[("f_p", [0.9, 1.0])], [("f_p", [1.0, 0.8])],
                         [("prior.e3.lights_on", [0.6])]], lay)
    assert space.configurations() == [{"f_p": 0.9}, {"f_p": 1.0}, {"f_p": 0.8},
                                      {"prior.e3.lights_on": 0.6}]
    assert list(space.keys) == ["f_p", "prior.e3.lights_on"]
    assert Space.build([], lay).configurations() == [{}]


def test_samples_are_drawn_from_the_keys_with_their_seed(lay: Layout) -> None:
    def draw(seed: int) -> list[dict[str, object]]:
        return Space.build([[("f_R", Range(0.5, 1.0)), ("confidence", Range(1, 100, log=True)),
                             ("max_derivation", Range(10, 20)),
                             ("propagation", ["expected", "greedy"])]], lay,
                           samples=40, sample_seed=seed).configurations()

    a, b = draw(3), draw(3)
    assert a == b and a != draw(4)
    assert len(a) == 40
    assert all(0.5 <= c["f_R"] <= 1.0 for c in a)
    assert all(1.0 <= c["confidence"] <= 100.0 for c in a)
    assert all(isinstance(c["max_derivation"], int) and 10 <= c["max_derivation"] <= 20
               for c in a)
    assert {c["propagation"] for c in a} == {"expected", "greedy"}
    logs = sorted(c["confidence"] for c in a)
    assert logs[len(logs) // 2] < 30   # log-uniform: the median is near 10, not 50


def test_command_line_axes() -> None:
    assert parse_axis("f_R=0.9, 0.95,1") == ("f_R", ["0.9", "0.95", "1"])
    assert parse_axis("confidence=1..100:log") == ("confidence", Range(1.0, 100.0, True))
    for bad, msg in (("f_R", "expected KEY=V1,V2"), ("f_R=0.9,,1", "none empty"),
                     ("f_R=1..x", "not a range of numbers"), ("f_R=1..2:exp", "not a range")):
        with pytest.raises(StudyError, match=msg):
            parse_axis(bad)


def test_bad_spaces_say_what_is_wrong(lay: Layout) -> None:
    cases = [
        ([[("f_R", Range(0.5, 1.0))]], None, "a range is sampled: give --samples"),
        ([[("propagation", Range(0.5, 1.0))]], 3, "a range needs a numeric key"),
        ([[("f_R", Range(1.0, 0.5))]], 3, "the range is empty"),
        ([[("confidence", Range(0.0, 5.0, True))]], 3, "a log range needs LO above 0"),
        ([[("f_R", [0.9, "0.9"])]], None, "value '0.9' is given twice"),
        ([[("f_R", [0.9]), ("f-R", [1.0])]], None, "key f_R is given twice in one grid"),
        ([[("f_R", [0.9])], [("f_q", [0.9])]], 3, "not a union of grids"),
        ([[("f_R", [])]], None, "give a list of values"),
    ]
    for grids, samples, msg in cases:
        with pytest.raises(StudyError, match=msg):
            Space.build(grids, lay, samples=samples)


def test_precision_is_a_key_of_the_space(lay: Layout) -> None:
    """A study sweeps the learning state's precision like any option: each point's options
    (what the results database records) say which; a bad value is refused."""
    from hlsa.studies.keys import apply

    space = Space.build([[("precision", ["full", "compact"])]], lay)
    configs = space.configurations()
    assert configs == [{"precision": "full"}, {"precision": "compact"}]
    assert [apply(c, space.keys).options.precision for c in configs] == ["full", "compact"]
    with pytest.raises(StudyError, match="precision"):
        apply({"precision": "half"}, space.keys)
