"""The gymnasium backend against a real Gymnasium environment class and a built-in one."""

from __future__ import annotations

import json
import sys
import types
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import hlsa
import numpy as np
import pytest
from hlsa import BackendError
from hlsa.backends import check_environment, create

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402
from hlsa.backends.gym import GymnasiumEnvironment, first_seed  # noqa: E402
from hlsa.backends.gym_example import StrutCellEnv  # noqa: E402

MAPPING = ",".join(f"{a}:{i}" for a, i in StrutCellEnv.action_mapping().items())
ENV = "hlsa.backends.gym_example:StrutCellEnv"


class Spy(gymnasium.Wrapper):  # type: ignore[misc]
    """Records the seeds of reset and can change what step returns."""

    def __init__(self, env: Any, step: Any = None, reset: Any = None) -> None:
        super().__init__(env)
        self.seeds: list[int | None] = []
        self._step, self._reset = step, reset
        self.closed = 0

    def reset(self, *, seed: int | None = None, options: Any = None) -> Any:
        self.seeds.append(seed)
        out = self.env.reset(seed=seed, options=options)
        return self._reset(out) if self._reset else out

    def step(self, action: Any) -> Any:
        out = self.env.step(action)
        return self._step(out) if self._step else out

    def close(self) -> None:
        self.closed += 1
        super().close()


def _make(paper: hlsa.Machine, env: Any = None, **options: Any) -> GymnasiumEnvironment:
    opts = {"env": StrutCellEnv() if env is None else env,
            "actions": StrutCellEnv.action_mapping(), **options}
    made = create("gymnasium", paper, opts)
    assert isinstance(made, GymnasiumEnvironment)
    return made


def test_the_example_environment_passes_gymnasiums_checker() -> None:
    check_env(StrutCellEnv(), skip_render_check=True)
    check_env(StrutCellEnv(lights_off_at=0, max_steps=3), skip_render_check=True)


def test_an_episode_is_one_reset_then_one_step_per_execute(paper) -> None:
    spy = Spy(StrutCellEnv(lights_off_at=2))
    env = _make(paper, spy, state_key="state", seed=9)
    seen = []
    for i in range(3):
        env.set_episode(i)
        seen.append(env.observe())
        for p, a in (("e3", "a31"), ("e4", "a41"), ("e1", "a12"), ("e2", "a23")):
            assert type(env.execute(p, a)) is bool
        env.end_episode(False)
    assert seen == ["lights_on", "lights_on", "lights_off"]
    assert spy.seeds == [9, None, None]       # seeded once, then unseeded resets
    env.close()
    env.close()
    assert spy.closed == 1


def test_the_same_seed_gives_the_same_outcomes(paper) -> None:
    def run(seed: int) -> list[bool]:
        env = _make(paper, seed=seed)
        out = []
        for _ in range(10):
            env.observe()
            out += [env.execute("e3", "a32"), env.execute("e5", "a51")]
        env.close()
        return out

    assert run(1) == run(1)
    assert run(1) != run(2)


def test_a_resumed_run_is_seeded_from_its_first_episode(paper) -> None:
    spy = Spy(StrutCellEnv())
    env = _make(paper, spy, seed=4)
    env.set_episode(120)
    env.observe()
    assert spy.seeds == [first_seed(4, 120)] and first_seed(4, 120) != 4
    assert first_seed(4, 0) == 4


def test_the_gymnasium_backend_conforms(paper) -> None:
    check_environment(_make(paper, state_key="state"), paper)
    check_environment(create("gymnasium", paper, {"env": ENV, "actions": MAPPING,
                                                  "env_kwargs": '{"max_steps": 3}'}), paper)


def test_cli_style_options(paper, tmp_path: Path) -> None:
    env = create("gymnasium", paper, {"env": ENV, "actions": MAPPING, "state_key": "state",
                                      "seed": "3", "env_kwargs": '{"lights_off_at": 0}'})
    assert env.observe() == "lights_off"
    path = tmp_path / "actions.json"
    path.write_text(json.dumps(StrutCellEnv.action_mapping()), encoding="utf-8")
    env = create("gymnasium", paper, {"env": ENV, "actions": str(path)})
    assert env.observe() is None             # no state_key, no state_fn: nothing reported
    env = create("gymnasium", paper, {"env": ENV,
                                      "actions": json.dumps(StrutCellEnv.action_mapping())})
    assert isinstance(env.execute("e3", "a31") if env.observe() is None else None, bool)


@pytest.fixture
def helpers() -> Iterator[types.ModuleType]:
    mod = types.ModuleType("gym_helpers_mod")
    mod.lights = lambda obs: int(obs)  # type: ignore[attr-defined]
    mod.name = lambda obs: "lights_off" if int(obs) else "lights_on"  # type: ignore[attr-defined]
    mod.bad = lambda obs: 7  # type: ignore[attr-defined]
    sys.modules["gym_helpers_mod"] = mod
    yield mod
    del sys.modules["gym_helpers_mod"]


def test_state_from_a_function_of_the_observation(paper, helpers: types.ModuleType) -> None:
    for fn in ("gym_helpers_mod:lights", "gym_helpers_mod:name", helpers.name):
        env = _make(paper, StrutCellEnv(lights_off_at=1), state_fn=fn)
        assert [env.observe(), env.observe()] == ["lights_on", "lights_off"]
    env = _make(paper, state_fn="gym_helpers_mod:bad")
    with pytest.raises(BackendError, match=r"episode 0: reset\(seed=0\): state_fn returned: "
                                           r"state index 7 is out of range"):
        env.observe()


def test_state_from_info(paper) -> None:
    def with_state(value: Any) -> Any:
        return lambda out: (out[0], {**out[1], "where": value})

    for value, want in ((1, "lights_off"), (np.int64(0), "lights_on"), ("lights_off",
                                                                        "lights_off"),
                        (None, None)):
        env = _make(paper, Spy(StrutCellEnv(), reset=with_state(value)), state_key="where")
        assert env.observe() == want
    env = _make(paper, Spy(StrutCellEnv(), reset=with_state("dusk")), state_key="where")
    with pytest.raises(BackendError, match=r"info\['where'\]: 'dusk' is not a state"):
        env.observe()
    env = _make(paper, state_key="absent")
    assert env.observe() is None              # a key the env does not give: no report


def test_success_from_info_values(paper) -> None:
    for value, want in ((True, True), (np.float32(1.0), True), (0, False), (np.bool_(False),
                                                                           False)):
        def step(out: Any, v: Any = value) -> Any:
            return (*out[:4], {**out[4], "is_success": v})

        env = _make(paper, Spy(StrutCellEnv(), step=step))
        env.observe()
        assert env.execute("e3", "a31") is want
    for value in (0.5, "yes", None):
        def step(out: Any, v: Any = value) -> Any:
            return (*out[:4], {**out[4], "is_success": v})

        env = _make(paper, Spy(StrutCellEnv(), step=step))
        env.observe()
        with pytest.raises(BackendError, match=r"episode 0, step 0 \(e3/a31\): step\(6\): "
                                               r"info\['is_success'\] is .* not a bool"):
            env.execute("e3", "a31")


def test_success_from_the_reward(paper) -> None:
    def step(out: Any) -> Any:
        return (out[0], 0.25, *out[2:4], {})

    env = _make(paper, Spy(StrutCellEnv(), step=step), success="reward", threshold="0.2")
    env.observe()
    assert env.execute("e3", "a31") is True
    env = _make(paper, Spy(StrutCellEnv(), step=step), success="reward", threshold=0.3)
    env.observe()
    assert env.execute("e3", "a31") is False
    env = _make(paper, Spy(StrutCellEnv(), step=step))
    env.observe()
    with pytest.raises(BackendError, match=r"info has no 'is_success' \(keys: none\); report "
                                           r"success there or use success=reward"):
        env.execute("e3", "a31")


def test_when_the_gymnasium_episode_ends_early(paper) -> None:
    """max_steps=2 truncates after two steps: the rest fails, continues, or is an error."""
    task = [("e3", "a31"), ("e4", "a41"), ("e1", "a11"), ("e1", "a12")]
    sure = {a: 1.0 for a in StrutCellEnv.ACTIONS}
    spy = Spy(StrutCellEnv(max_steps=2, reliability=sure))
    env = _make(paper, spy)
    env.observe()
    assert [env.execute(*s) for s in task] == [True, True, False, False]
    assert len(spy.seeds) == 1
    spy = Spy(StrutCellEnv(max_steps=2, reliability=sure))
    env = _make(paper, spy, on_done="reset")
    env.observe()
    assert [env.execute(*s) for s in task] == [True, True, True, True]
    assert spy.seeds == [0, None]            # a new, unseeded episode went on with the task
    env = _make(paper, StrutCellEnv(max_steps=2, reliability=sure), on_done="error")
    env.observe()
    env.execute(*task[0])
    env.execute(*task[1])
    with pytest.raises(BackendError, match=r"episode 0, step 2 \(e1/a11\): the Gymnasium "
                                           r"episode ended .* \(on_done=error\)"):
        env.execute(*task[2])
    env.reconnect()                          # a retry starts over with a reset
    env.observe()
    assert env.execute(*task[0]) is True


def test_a_built_in_gymnasium_environment(paper) -> None:
    """FrozenLake (deterministic): four moves; success is reaching the goal (reward 1)."""
    moves = {"left": 0, "down": 1, "right": 2, "up": 3}
    m = hlsa.Machine.model_validate({
        "name": "lake", "states": ["s"],
        "primitives": [{"name": "step", "actions": [
            {"name": k, "cost": 0.1, "prior": [0.5], "confidence": [0.0],
             "probability": [0.25]} for k in moves]}],
        "commands": [{"name": "go", "start": "S", "nonterminals": [
            {"name": "S", "productions": [{"terminals": ["step"] * 6,
                                           "probability": [1.0]}]}]}]})
    env = create("gymnasium", m, {"env": "FrozenLake-v1", "actions": "left:0,down:1,right:2,up:3",
                                  "env_kwargs": '{"is_slippery": false}', "success": "reward",
                                  "threshold": "1"})
    assert "FrozenLake-v1" in env.label  # type: ignore[attr-defined]
    env.observe()
    path = ["right", "right", "down", "down", "down", "right"]   # the 4x4 map's safe path
    assert [env.execute("step", a) for a in path] == [False] * 5 + [True]
    env.observe()
    # down, then right into the hole at (1, 1): terminated; the rest fails without a step
    assert [env.execute("step", a) for a in ("down", "right", "right", "down")] == [False] * 4
    env.close()
    check_environment(create("gymnasium", m, {"env": "FrozenLake-v1", "actions": moves,
                                              "success": "reward", "threshold": 1}), m)


@pytest.mark.parametrize(("options", "message"), [
    ({"actions": "a11:0"}, r"no discrete action for a12, a21, .*a51 \(every action"),
    ({"actions": MAPPING + ",a99:3"}, r"'a99' is not an action of machine grab_strut_cell"),
    ({"actions": MAPPING.replace("a51:9", "a51:10")}, r"a51: 10 is outside the action space "
                                                      r"Discrete\(10\)"),
    ({"actions": MAPPING.replace("a51:9", "a51:x")}, "a51: 'x' is not a whole number"),
    ({"actions": "a11"}, "'a11' is not ACTION:INDEX"),
    ({"actions": "[1, 2]"}, r"must map each action .* not \[1, 2\] \(list\)"),
    ({"env": "Pendulum-v1"}, r"the action space is Box\(.*\), not Discrete"),
    ({"env": "NoSuchEnv-v0"}, r"gymnasium.make\('NoSuchEnv-v0'\) failed"),
    ({"env": "gym_nothing_mod:Env"}, "cannot import module 'gym_nothing_mod'"),
    ({"env": 42}, r"42 \(int\) is not a Gymnasium environment"),
    ({"success": "maybe"}, "success='maybe' must be one of info, reward"),
    ({"success": "reward"}, "success=reward needs threshold=NUMBER"),
    ({"threshold": "1"}, "threshold goes with success=reward"),
    ({"on_done": "retry"}, "on_done='retry' must be one of fail, reset, error"),
    ({"state_key": "s", "state_fn": print}, "give state_key or state_fn, not both"),
    ({"env_kwargs": "[1]"}, "env_kwargs must be a JSON object"),
    ({"env_kwargs": "{bad"}, "env_kwargs: not valid JSON"),
    ({"env": StrutCellEnv(), "env_kwargs": {"max_steps": 2}}, "env_kwargs go with an env id"),
    ({"seed": "-1"}, "seed='-1' is not a whole number of at least 0"),
])
def test_bad_options(paper, options: dict[str, Any], message: str) -> None:
    opts = {"env": ENV, "actions": MAPPING, **options}
    with pytest.raises(BackendError, match=message):
        create("gymnasium", paper, opts)


def test_misbehaving_environments(paper) -> None:
    env = _make(paper, Spy(StrutCellEnv(), step=lambda out: out[:4]))
    with pytest.raises(BackendError, match=r"execute\('e3', 'a31'\) before observe"):
        env.execute("e3", "a31")
    env.observe()
    with pytest.raises(BackendError, match=r"step\(6\) returned 4 values, not \(observation, "
                                           r"reward, terminated, truncated, info\) .*old Gym"):
        env.execute("e3", "a31")

    def boom(out: Any) -> Any:
        raise RuntimeError("motor fault")

    env = _make(paper, Spy(StrutCellEnv(), step=boom))
    env.set_episode(2)
    env.observe()
    with pytest.raises(BackendError, match=r"episode 2, step 0 \(e3/a31\): step\(6\) raised "
                                           r"RuntimeError: motor fault"):
        env.execute("e3", "a31")
    env = _make(paper, Spy(StrutCellEnv(), reset=lambda out: out[0]))
    with pytest.raises(BackendError, match=r"reset\(seed=0\) returned .* not \(observation, "
                                           r"info\)"):
        env.observe()
    env.close()
    with pytest.raises(BackendError, match=r"observe\(\) after close"):
        env.observe()


def test_learning_against_the_example_environment(paper) -> None:
    """The lights go off at episode 60 and the cell says so: each state learns its optimum."""
    env = _make(paper, StrutCellEnv(lights_off_at=60), state_key="state", seed=2)
    learner = hlsa.Learner(paper, seed=2)
    for i in range(160):
        env.set_episode(i)
        learner.run_episode(env.execute, env.observe())
    assert learner.episodes == 160
    on, off = (learner.production_probabilities(s)["S"] for s in ("lights_on", "lights_off"))
    assert int(learner.state.episodes[0, 0]) == 60
    assert off["S -> A"] > 0.9                # stereo vision in the dark: skip it
    assert on["S -> e3 A"] > 0.5
