"""The cell as a Gymnasium environment: Gymnasium's checker, `make`, the gymnasium backend."""

from __future__ import annotations

import hlsa
import numpy as np
import pytest

pytest.importorskip("mujoco")
gymnasium = pytest.importorskip("gymnasium")


def test_gymnasiums_checker_passes() -> None:
    from gymnasium.utils.env_checker import check_env
    from hlsa.cell.gym_env import StrutCellPhysicsEnv

    check_env(StrutCellPhysicsEnv(), skip_render_check=True)


def test_make_by_module_and_id_and_the_return_is_one_minus_J() -> None:
    env = gymnasium.make("hlsa.cell.gym_env:hlsa/StrutCell-v0", max_steps=6)
    from hlsa.cell.gym_env import StrutCellPhysicsEnv

    idx = StrutCellPhysicsEnv.action_mapping()
    obs, info = env.reset(seed=4)
    assert obs.dtype == np.float32 and info["state"] == "lights_on"
    total, done, steps = 0.0, False, []
    for a in ("a31", "a41", "a11", "a22"):
        obs, reward, done, truncated, info = env.step(idx[a])
        total += reward
        steps.append(info["is_success"])
    assert done and not truncated
    cost = 0.35 + 0.0 + 0.55 + 0.14                   # Table 1: the time over 10 s
    assert total == pytest.approx((1.0 if all(steps) else 0.0) - cost)
    env.close()


def test_the_gymnasium_backend_drives_it(paper: hlsa.Machine) -> None:
    from hlsa.backends import check_environment, create
    from hlsa.cell.gym_env import StrutCellPhysicsEnv

    env = create("gymnasium", paper, {"env": StrutCellPhysicsEnv(),
                                      "actions": StrutCellPhysicsEnv.action_mapping(),
                                      "state_key": "state", "on_done": "reset"})
    check_environment(env, paper, episodes=1)
