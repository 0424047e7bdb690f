"""The arms of a flat bandit: enumeration, the cap, infinite languages, truth and optimum."""

from __future__ import annotations

import itertools

import hlsa
import numpy as np
import pytest
from hlsa import Arms, Layout, OptionsError
from hlsa.learning.valuation import enumerate_tasks
from hlsa.simulation.generate_language import chain_language

from ..conftest import SPECS, act, machine, prod


def test_the_paper_cell_has_30_arms_one_per_task_and_action_choice(paper: hlsa.Machine
                                                                   ) -> None:
    arms = Arms.of(paper)
    lay = Layout.of(paper)
    expected = set()
    for task, _ in enumerate_tasks(lay, 0, 10):
        for acts in itertools.product(*(lay.primitive_actions[e] for e in task)):
            expected.add(acts)
    got = {tuple(arms.actions[k, :arms.length[k]].tolist()) for k in range(len(arms))}
    assert got == expected and len(arms) == 30 == Arms.count(paper)
    assert len(set(arms.tasks)) == 4
    k = arms.index(["a31", "a41", "a12", "a23"])
    assert arms.name(k) == "e3:a31 e4:a41 e1:a12 e2:a23"
    assert arms.derivations[k] == (0, 2, 3)
    assert arms.rho_cost[k] == pytest.approx(0.35 + 0.0 + 0.44 + 0.16)


def test_true_J_and_the_optimal_arms_agree_with_the_ground_truth(paper: hlsa.Machine,
                                                                 lights_off: hlsa.Scenario
                                                                 ) -> None:
    arms = Arms.of(paper)
    lay = Layout.of(paper)
    truth = hlsa.GroundTruth.compute(lay, lights_off.reliability)
    J = arms.true_J(lights_off.reliability)
    opt = arms.optimal(truth)
    for s in range(lay.n_states):
        task, _, J_star = truth.optimum(s, "task")
        assert J[s].min() == pytest.approx(J_star, abs=1e-12)
        assert [arms.name(k) for k in np.flatnonzero(opt[1, s])] == \
            [arms.name(int(J[s].argmin()))]
        assert arms.tasks[int(J[s].argmin())] == task
    # lights on: the per-production optimum refines the pose, the whole-task one does not
    on = lay.state_index("lights_on")
    assert [arms.name(k) for k in np.flatnonzero(opt[0, on])] == ["e3:a31 e4:a41 e1:a12 e2:a23"]
    assert [arms.name(k) for k in np.flatnonzero(opt[1, on])] == ["e4:a41 e1:a12 e2:a23"]
    k = arms.index(["a31", "a41", "a12", "a23"])
    r = lights_off.reliability[on]
    ids = [lay.actions.index(a) for a in ("a31", "a41", "a12", "a23")]
    assert J[on, k] == pytest.approx(1 - np.prod(r[ids]) + 0.95)


def test_too_many_arms_is_an_error_naming_the_count(paper: hlsa.Machine) -> None:
    with pytest.raises(OptionsError, match=r"has 30 arms .* over the cap of 29"):
        Arms.of(paper, cap=29)
    assert len(Arms.of(paper, cap=30)) == 30
    for bad in (0, -1, 2.5, True):
        with pytest.raises(OptionsError, match="cap must be"):
            Arms.of(paper, cap=bad)  # type: ignore[arg-type]


def test_an_infinite_language_is_refused_with_its_cycle() -> None:
    m = machine({"e1": [act("a1", 0.1)], "e2": [act("a2", 0.1)]},
                {"go": {"S": [prod("e1", "A"), prod("e2")], "A": [prod("e2", "S"),
                                                                   prod("e1")]}})
    with pytest.raises(OptionsError, match=r"infinitely many tasks \(the cycle S -> A -> S\)"):
        Arms.of(m)
    with pytest.raises(OptionsError, match="infinitely many"):
        Arms.count(m)


def test_a_task_derived_twice_is_one_arm_and_the_empty_task_has_a_known_value() -> None:
    m = machine({"e1": [act("a1", 0.1), act("a2", 0.2)], "e2": [act("a3", 0.3)]},
                {"go": {"S": [prod("e1", "A"), prod("e1", "B"), prod("C")],
                        "A": [prod("e2")], "B": [prod("e2")], "C": [prod()]}},
                null_reliability=0.4, null_cost=0.05, rho=2.0)
    assert Arms.count(m) == 5                 # two derivations of e1 e2, two actions each, eps
    arms = Arms.of(m)
    assert [arms.name(k) for k in range(len(arms))] == ["e1:a1 e2:a3", "e1:a2 e2:a3", "eps"]
    assert arms.learnable.tolist() == [True, True, False]
    assert np.isnan(arms.fixed[:2]).all() and arms.fixed[2] == 0.4
    assert arms.rho_cost.tolist() == pytest.approx([0.8, 1.0, 0.1])
    J = arms.true_J(np.array([[0.5, 1.0, 0.9]]))
    assert J[0].tolist() == pytest.approx([1 - 0.45 + 0.8, 1 - 0.9 + 1.0, 1 - 0.4 + 0.1])


def test_bad_commands_are_errors(paper: hlsa.Machine) -> None:
    with pytest.raises(OptionsError, match="no command 'nope'"):
        Arms.of(paper, "nope")
    with pytest.raises(OptionsError, match="no command number 3"):
        Arms.of(paper, 3)
    with pytest.raises(OptionsError, match="unknown action"):
        Arms.of(paper).index(["a99"])
    with pytest.raises(OptionsError, match="no arm runs a11"):
        Arms.of(paper).index(["a11"])


def test_the_large_generated_language() -> None:
    m, sc = chain_language()                      # the benchmark's large machine
    lay = Layout.of(m)
    assert len(lay.used_primitives(0)) == 30
    arms = Arms.of(m)
    assert len(set(arms.tasks)) == 5 ** 6 >= 10_000
    assert len(arms) == Arms.count(m) == 5 ** 6 * 36 // 25   # two 2-action good alternatives
    J = np.sort(arms.true_J(sc.reliability)[0])
    assert J[1] - J[0] > 0.05                     # a clear optimum
    truth = hlsa.GroundTruth.compute(lay, sc.reliability)
    assert truth.optimum(0, "task")[2] == pytest.approx(J[0], abs=1e-12)
    assert truth.optimum(0, "task")[0] == truth.optimum(0, "production")[0]


def test_the_generated_switch_changes_the_optimum_by_both_criteria() -> None:
    m, sc = chain_language(layers=3, pool=4, multi=1, actions=3, switch_at=40, episodes=80,
                           seed=3)
    lay = Layout.of(m)
    truth = hlsa.GroundTruth.compute(lay, sc.reliability)
    for crit in ("production", "task"):
        assert truth.optimum(0, crit)[0] != truth.optimum(1, crit)[0]
    assert [(s.at, s.to, s.observed) for s in sc.switches] == [(40, "after", False)]
    with pytest.raises(OptionsError, match=r"drop=0\.0 does not change"):
        chain_language(layers=3, pool=4, switch_at=40, episodes=80, drop=0.0)
    with pytest.raises(OptionsError, match="switch_at must be"):
        chain_language(layers=2, pool=2, switch_at=80, episodes=80)
    with pytest.raises(OptionsError, match="pool must be"):
        chain_language(pool=1)



def test_with_dependent_outcomes_an_arm_succeeds_with_the_rules_that_hold(
        paper: hlsa.Machine) -> None:
    from hlsa.simulation.dependence import Dependence

    sc = hlsa.Scenario.load(SPECS / "grab_strut_refined_pose.toml", paper)
    dep = Dependence(sc)
    arms = Arms.of(paper)
    J = arms.true_J(sc.reliability, dep)[0]
    refined = arms.index(["a31", "a41", "a12", "a23"])
    rough = arms.index(["a41", "a12", "a23"])
    assert J[refined] == pytest.approx(1 - 0.82 * 0.99 * 0.95 * 0.99 + 0.95)   # grasp: 0.99
    assert J[rough] == pytest.approx(1 - 0.99 * 0.95 * 0.35 + 0.60)            # grasp: 0.35
    assert arms.true_J(sc.reliability)[0, refined] == pytest.approx(
        1 - 0.82 * 0.99 * 0.95 * 0.35 + 0.95)                                   # rules ignored
    truth = hlsa.GroundTruth.compute(Layout.of(paper), sc.reliability, 0, dep)
    assert J.min() == pytest.approx(truth.optimum(0, "task")[2], abs=1e-12)
    opt = arms.optimal(truth)
    assert np.flatnonzero(opt[1, 0]).tolist() == [refined]
    assert np.flatnonzero(opt[0, 0]).tolist() == [rough]      # S -> A by its own terminals
