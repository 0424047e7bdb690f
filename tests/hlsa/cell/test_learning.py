"""A short learning run on the cell: deterministic, and it learns what the physics says."""

from __future__ import annotations

import hlsa
import numpy as np
import pytest
from hlsa.backends import create

pytest.importorskip("mujoco")


def _learn(machine: hlsa.Machine, seed: int) -> hlsa.Learner:
    learner = hlsa.Learner(machine, options=hlsa.Options(scheme="thompson"), seed=seed)
    env = create("cell", machine, {"seed": str(seed)})
    hlsa.run_session(learner, env, 20)
    env.close()
    return learner


def test_learning_on_the_cell_is_deterministic_and_follows_the_physics(
        paper: hlsa.Machine) -> None:
    a, b = _learn(paper, 4), _learn(paper, 4)
    assert a.reliabilities("lights_on") == b.reliabilities("lights_on")
    assert a.production_probabilities("lights_on") == b.production_probabilities("lights_on")
    R = a.reliabilities("lights_on")
    # the computed-torque move meets its tolerance, the fast PD one often does not; with the
    # lights on, planning always works and stereo almost always locates the strut
    assert R["a11"] > R["a12"]
    assert R["a41"] == 1.0
    assert R["a31"] > 0.8
    # nothing was learned in the other state: the lights stayed on
    assert a.reliabilities("lights_off") == hlsa.Learner(paper).reliabilities("lights_off")


def test_simulate_runs_replicas_against_a_batch_of_cells(paper: hlsa.Machine) -> None:
    from hlsa.cell.batch import simulate_cell

    run = simulate_cell(paper, episodes=6, replicas=3, jobs=1, seed=1,
                        options=hlsa.Options(scheme="thompson", valuation="task"),
                        snapshots=[6])
    assert run.replicas == 3 and run.episodes == 6 and run.at_optimum is None
    assert np.array_equal(run.final_true, [0, 0, 0])
    again = simulate_cell(paper, episodes=6, replicas=3, jobs=1, seed=1,
                          options=hlsa.Options(scheme="thompson", valuation="task"))
    assert np.array_equal(run.state.R, again.state.R)
