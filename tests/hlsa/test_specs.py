"""The paper's scenario files: they load and reproduce the paper's story."""

from __future__ import annotations

from pathlib import Path

import pytest
from hlsa import Options, simulate

from .conftest import SPECS


def test_every_scenario_in_specs_loads(paper) -> None:
    import hlsa

    files = sorted(SPECS.glob("grab_strut*.toml"))
    assert len(files) >= 2
    for path in files:
        hlsa.Scenario.load(path, paper)


def test_lights_on_learns_to_refine_the_pose(paper, lights_on) -> None:
    assert lights_on.episodes == 150 and lights_on.switches == ()
    run = simulate(paper, lights_on, replicas=200, seed=0)
    final = run.final()["lights_on"]["productions"]
    assert final["S"]["S -> e3 A"] > 0.7 and final["B"]["B -> e2"] > 0.8
    assert run.optimal()["lights_on"]["productions"] == {"S": "S -> e3 A", "B": "B -> e2"}


def test_lights_off_unobserved_switch_turns_to_the_rough_pose(paper, lights_off) -> None:
    assert lights_off.episodes == 400
    assert [(s.at, s.to, s.observed) for s in lights_off.switches] == [
        (150, "lights_off", False)]
    run = simulate(paper, lights_off, replicas=200, seed=0, options=Options(f_R=0.95, f_q=0.95))
    traj = run.trajectories
    s_e3a, s_a = 0, 1
    # learned in the lights_on automata before and after the unacknowledged switch
    assert traj.p_mean[149, 0, s_e3a] > 0.7
    assert traj.J_mean[399, 0, s_e3a] > traj.J_mean[399, 0, s_a]      # S -> A now looks best
    assert traj.p_mean[399, 0, s_a] > 0.5                            # and is being learned
    assert run.optimal()["lights_off"]["productions"]["S"] == "S -> A"


def _spec_of(scenario: str) -> str:
    """The machine a scenario file is for: the longest spec stem its name starts with."""
    stems = sorted((p.stem for p in SPECS.glob("*.hgd")), key=len, reverse=True)
    return next(s for s in stems if scenario == s or scenario.startswith(s + "_"))


SCENARIOS = sorted(SPECS.glob("*.toml"))


def test_every_machine_but_the_papers_variant_has_a_scenario() -> None:
    assert {_spec_of(p.stem) for p in SCENARIOS} == {p.stem for p in SPECS.glob("*.hgd")} - {
        "grab_strut_accelerated"}


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_every_scenario_runs_with_its_machine(path: Path) -> None:
    import hlsa

    import grammarc

    m = grammarc.compile_file(SPECS / f"{_spec_of(path.stem)}.hgd")
    sc = hlsa.Scenario.load(path, m)
    run = simulate(m, sc, replicas=20, seed=1)
    assert run.episodes == sc.episodes
    at = run.at_optimum
    assert at is not None and all(0.0 <= v <= 1.0 for v in at.values())


def _spec(name: str, scenario: str):
    import hlsa

    import grammarc

    m = grammarc.compile_file(SPECS / f"{name}.hgd")
    return m, hlsa.Scenario.load(SPECS / f"{scenario}.toml", m)


def test_the_rack_turns_to_the_rough_pose_after_the_unobserved_switch() -> None:
    """The paper's third experiment on its context-free variant: the same story."""
    m, sc = _spec("strut_rack", "strut_rack_lights_off")
    run = simulate(m, sc, replicas=200, seed=0, options=Options(f_R=0.95, f_q=0.95))
    traj = run.trajectories
    texts = [run.layout.production_text[i] for i in run.productions]
    s_e3a, s_a = texts.index("S -> e3 A"), texts.index("S -> A")
    assert traj.p_mean[149, 0, s_e3a] > 0.7
    assert traj.J_mean[399, 0, s_e3a] > traj.J_mean[399, 0, s_a]
    assert traj.p_mean[399, 0, s_a] > 0.5
    assert run.optimal()["lights_off"]["productions"]["S"] == "S -> A"
    assert run.final()["lights_on"]["productions"]["W"]["W -> B"] > 0.95   # a short reach
    assert run.grammar("lights_on")["kind"] == "subcritical"


def test_tidy_learns_a_different_pick_in_each_state() -> None:
    m, sc = _spec("tidy", "tidy")
    run = simulate(m, sc, replicas=200, seed=0)
    final = run.final()
    assert final["clear"]["productions"]["Pick"]["Pick -> suction"] > 0.8
    assert final["cluttered"]["productions"]["Pick"]["Pick -> gripper"] > 0.8
    assert run.optimal()["clear"]["productions"]["Pick"] == "Pick -> suction"
    assert run.optimal()["cluttered"]["productions"]["Pick"] == "Pick -> gripper"
    assert run.at_optimum["clear"] > 0.8 and run.at_optimum["cluttered"] > 0.8
    assert run.most_probable_task("cluttered").task == ("look", "gripper", "done", "place")
