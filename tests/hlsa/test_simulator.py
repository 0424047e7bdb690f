"""The built-in simulator: state dynamics, reports, outcomes, for one or a batch."""

from __future__ import annotations

import numpy as np
import pytest
from hlsa import BatchSimulator, Environment, OptionsError, Simulator

from .conftest import act, machine, prod, scenario


@pytest.fixture(scope="module")
def m():
    return machine({"e1": [act("a1", 0.1), act("a2", 0.1)]}, {"go": {"S": [prod("e1")]}},
                   states=("on", "off", "dim"))


def test_switches_and_what_is_reported(m) -> None:
    sc = scenario(m, {"a1": {"on": 1.0, "off": 0.0, "dim": 0.5}, "a2": 1.0}, episodes=6,
                  extra='initial_state = "off"\nswitches = [ {at = 2, to = "on"}, '
                        '{at = 4, to = "dim", observed = false} ]')
    env = Simulator(sc, seed=0)
    assert isinstance(env, Environment) and env.episode == -1
    seen = []
    for _ in range(6):
        seen.append((env.observe(), env.true_state, env.execute("e1", "a1")))
    assert seen == [("off", "off", False), (None, "off", False), ("on", "on", True),
                    (None, "on", True), (None, "dim", seen[4][2]), (None, "dim", seen[5][2])]
    env.close()


def test_unobserved_switch_at_zero_hides_the_initial_state(m) -> None:
    sc = scenario(m, {"a1": 1.0, "a2": 1.0}, episodes=2,
                  extra='switches = [ {at = 0, to = "dim", observed = false} ]')
    env = Simulator(sc)
    assert env.observe() is None and env.true_state == "dim"


def test_execute_checks_names(m) -> None:
    env = Simulator(scenario(m, {"a1": 1.0, "a2": 1.0}))
    with pytest.raises(OptionsError, match="call observe"):
        env.execute("e1", "a1")
    env.observe()
    with pytest.raises(OptionsError, match="no action 'a9'"):
        env.execute("e1", "a9")
    with pytest.raises(OptionsError, match="action a1 translates primitive task e1, not e2"):
        env.execute("e2", "a1")


def test_outcomes_follow_the_true_reliability(m) -> None:
    env = Simulator(scenario(m, {"a1": 0.3, "a2": 1.0}), seed=1)
    env.observe()
    wins = sum(env.execute("e1", "a1") for _ in range(20000))
    assert abs(wins / 20000 - 0.3) < 0.015


def test_batch_markov_transitions(m) -> None:
    sc = scenario(m, {"a1": {"on": 1.0, "off": 0.0, "dim": 0.0}, "a2": 1.0}, episodes=50,
                  extra="[transitions]\nobserved = true\non = { off = 0.2 }\n"
                        "off = { on = 0.5, dim = 0.1 }\n")
    env = BatchSimulator(sc, replicas=20000, seed=3)
    first = env.observe()
    assert (first == 0).all() and env.shared_state == 0
    prev = env.true_state.copy()
    rep = env.observe()
    moved = env.true_state != prev
    assert abs(moved.mean() - 0.2) < 0.015
    assert (rep[moved] == env.true_state[moved]).all() and (rep[~moved] == -1).all()
    assert env.shared_state is None
    for _ in range(40):
        env.observe()
    # after 41 transitions the states are distributed as e_on T^41
    expected = np.linalg.matrix_power(sc.transitions, 41)[0]
    observed = np.bincount(env.true_state, minlength=3) / 20000
    assert np.abs(observed - expected).max() < 0.015
    out = env.execute(np.zeros(20000, dtype=np.int64))
    assert (out == (env.true_state == 0)).all()


def test_batch_execute_with_subsets_and_idle_replicas(m) -> None:
    sc = scenario(m, {"a1": {"on": 1.0, "off": 0.0, "dim": 0.0}, "a2": 0.0})
    env = BatchSimulator(sc, replicas=4, seed=0)
    env.observe()
    out = env.execute(np.array([0, 1, -1, 0]))
    assert out.tolist() == [True, False, False, True]
    assert env.execute(np.array([0, 0]), replicas=np.array([1, 3])).tolist() == [True, True]
    with pytest.raises(OptionsError):
        BatchSimulator(sc, replicas=0)
