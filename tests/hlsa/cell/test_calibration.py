"""Calibration: intervals, dependence found where it is and nowhere else, the scenario."""

from __future__ import annotations

from pathlib import Path

import hlsa
import numpy as np
import pytest
from hlsa.cell.calibration import calibrate, wilson

SPECS = Path(__file__).resolve().parents[3] / "specs"


def _near(rate: object, p: float) -> bool:
    """Within 4 standard errors (ten such checks in a test: a miss is not chance)."""
    n = rate.trials  # type: ignore[attr-defined]
    return abs(rate.value - p) <= 4 * max(np.sqrt(p * (1 - p) / n), 1 / n)  # type: ignore[attr-defined]


def test_wilson_intervals() -> None:
    assert [round(x, 4) for x in wilson(9, 10)] == [0.5958, 0.9821]
    assert wilson(0, 20)[0] == 0.0 and wilson(20, 20)[1] == 1.0
    lo, hi = wilson(500, 1000)
    assert lo == pytest.approx(0.4691, abs=1e-4) and hi == pytest.approx(0.5309, abs=1e-4)


@pytest.fixture(scope="module")
def refined(paper: hlsa.Machine) -> tuple[hlsa.Scenario, object]:
    sc = hlsa.Scenario.load(SPECS / "grab_strut_refined_pose.toml", paper)
    return sc, calibrate(paper, hlsa.Simulator(sc, seed=2), trials=150)


def test_calibrating_the_simulator_recovers_its_rule(paper: hlsa.Machine, refined) -> None:
    sc, cal = refined
    lay = hlsa.Layout.of(paper)
    e3 = lay.primitives.index("e3")
    grasps = {"a21", "a22", "a23", "a24", "a51"}
    assert {lay.actions[a] for a, e in cal.dependence.items() if e == e3} == grasps
    assert set(cal.dependence) == {lay.actions.index(a) for a in grasps}
    rule = sc.rules[0]
    for a in grasps:
        i = lay.actions.index(a)
        assert _near(cal.rate("lights_on", a, "e3", "success"),
                     rule.reliability[0, rule.actions.index(i)]), a
        assert _near(cal.base_rate(0, i), sc.reliability[0, i]), a
    back = cal.scenario(episodes=300, fill="lights_on")
    assert len(back.rules) == 2 and {OUT for OUT in (r.outcome for r in back.rules)} == {1, 2}
    assert np.abs(back.reliability - sc.reliability).max() < 0.12
    assert "# Not measured: lights_off; given the values of lights_on." in \
        cal.scenario_text(fill="lights_on")


def test_the_measured_optimum_is_the_scenarios(paper: hlsa.Machine, refined) -> None:
    sc, cal = refined
    truth = hlsa.GroundTruth.compute(hlsa.Layout.of(paper), sc.reliability, 0,
                                     hlsa.simulation.dependence.Dependence(sc))
    best = truth.task_optimum[0]
    lay = hlsa.Layout.of(paper)
    names = " ".join(f"{lay.primitives[lay.action_primitive[a]]}:{lay.actions[a]}"
                     for a in (acts[0] for acts in best.actions))
    assert cal.optimum("lights_on").name == names
    assert cal.model_optimum("lights_on") == names
    J = [r.J for r in cal.task_rates("lights_on")]
    assert sorted(J) == J


def test_a_state_never_visited_cannot_make_a_scenario(paper: hlsa.Machine) -> None:
    sc = hlsa.Scenario.load(SPECS / "grab_strut_lights_on.toml", paper)
    cal = calibrate(paper, hlsa.Simulator(sc, seed=0), trials=5)
    assert cal.measured.tolist() == [True, False]
    with pytest.raises(hlsa.OptionsError, match="no episode was in state lights_off"):
        cal.scenario_text()
    assert "state lights_off: not measured" in cal.format()


def test_independent_outcomes_get_no_rule(paper: hlsa.Machine) -> None:
    sc = hlsa.Scenario.load(SPECS / "grab_strut_lights_off.toml", paper)
    import dataclasses

    from hlsa.simulation.scenario import Switch

    both = dataclasses.replace(sc, switches=(Switch(1, "lights_off", True),
                                             Switch(3000, "lights_on", True)))
    cal = calibrate(paper, hlsa.Simulator(both, seed=4), trials=60)
    assert cal.measured.all()
    assert cal.dependence == {}
    text = cal.scenario_text(episodes=400)
    assert "[[when]]" not in text
    back = hlsa.Scenario.parse(text, paper)
    assert np.abs(back.reliability - sc.reliability).max() < 0.15


def test_a_calibration_reads_back_from_its_json(paper: hlsa.Machine, refined) -> None:
    import json

    from hlsa.cell.calibration import Calibration

    _, cal = refined
    back = Calibration.from_dict(json.loads(json.dumps(cal.to_dict())), paper)
    assert back.scenario_text(fill="lights_on") == cal.scenario_text(fill="lights_on")
    assert back.dependence == cal.dependence
    assert Calibration.from_dict(cal.to_dict(), paper, alpha=1e-300).dependence == {}
