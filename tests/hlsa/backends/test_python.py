"""The python backend: objects, classes, factories, callables; every answer checked."""

from __future__ import annotations

import sys
import types
from collections.abc import Iterator
from typing import Any

import hlsa
import numpy as np
import pytest
from hlsa import BackendError
from hlsa.backends import check_environment, create, hook
from hlsa.backends.python import PythonEnvironment


class Robot:
    """A well-behaved robot: seeded, with every hook."""

    def __init__(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)
        self.calls: list[tuple[Any, ...]] = []
        self.closed = 0

    def observe(self) -> str:
        self.calls.append(("observe",))
        return "lights_on"

    def execute(self, primitive: str, action: str) -> bool:
        self.calls.append(("execute", primitive, action))
        return self.rng.random() < 0.8      # a numpy bool

    def close(self) -> None:
        self.closed += 1

    def set_episode(self, index: int) -> None:
        self.calls.append(("set_episode", index))

    def end_episode(self, aborted: bool) -> None:
        self.calls.append(("end_episode", aborted))

    def reconnect(self) -> None:
        self.calls.append(("reconnect",))

    def snapshot(self) -> dict[str, Any]:
        return {"rng": self.rng.bit_generator.state}

    def restore(self, data: dict[str, Any]) -> None:
        self.rng.bit_generator.state = data["rng"]


@pytest.fixture
def module() -> Iterator[types.ModuleType]:
    """A module `fake_robot_mod` on sys.modules, for `module:attr` options."""
    mod = types.ModuleType("fake_robot_mod")
    mod.Robot = Robot  # type: ignore[attr-defined]
    mod.robot = Robot(1)  # type: ignore[attr-defined]
    mod.make_robot = lambda: Robot(2)  # type: ignore[attr-defined]
    mod.execute = lambda primitive, action: action == "a31"  # type: ignore[attr-defined]
    mod.observe = lambda: "lights_off"  # type: ignore[attr-defined]
    mod.nothing = lambda: 42  # type: ignore[attr-defined]
    sys.modules["fake_robot_mod"] = mod
    yield mod
    del sys.modules["fake_robot_mod"]


def test_an_object_with_every_hook(paper) -> None:
    robot = Robot()
    env = create("python", paper, {"object": robot})
    assert isinstance(env, PythonEnvironment)
    env.set_episode(4)
    assert env.observe() == "lights_on"
    ok = env.execute("e3", "a31")
    assert type(ok) is bool                  # numpy bool made a Python bool
    env.end_episode(False)
    env.reconnect()
    assert robot.calls == [("set_episode", 4), ("observe",), ("execute", "e3", "a31"),
                           ("end_episode", False), ("reconnect",)]
    snap = hook(env, "snapshot")()
    first = [env.execute("e3", "a31") for _ in range(20)]
    hook(env, "restore")(snap)
    assert [env.execute("e3", "a31") for _ in range(20)] == first
    env.close()
    env.close()
    assert robot.closed == 1


def test_the_object_backend_conforms(paper) -> None:
    check_environment(create("python", paper, {"object": Robot()}), paper)
    check_environment(create("python", paper, {"execute": lambda p, a: True}), paper)


def test_hooks_exist_only_when_the_object_has_them(paper) -> None:
    class Bare:
        def execute(self, primitive: str, action: str) -> bool:
            return True

    env = create("python", paper, {"object": Bare()})
    assert hook(env, "snapshot") is None and hook(env, "restore") is None
    assert env.observe() is None           # no observe: no state reported
    env.set_episode(0)
    env.end_episode(True)
    env.reconnect()
    env.close()                            # no close: nothing to do


def test_module_attr_specs(paper, module: types.ModuleType) -> None:
    for spec in ("fake_robot_mod:Robot", "fake_robot_mod:robot", "fake_robot_mod:make_robot"):
        env = create("python", paper, {"object": spec})
        assert env.observe() == "lights_on"
        assert isinstance(env.execute("e1", "a11"), bool)
        assert spec in str(env.label)  # type: ignore[attr-defined]
        env.close()
    assert module.robot.closed == 1
    env = create("python", paper, {"execute": "fake_robot_mod:execute",
                                   "observe": "fake_robot_mod:observe"})
    assert env.observe() == "lights_off"
    assert env.execute("e3", "a31") is True and env.execute("e3", "a32") is False


@pytest.mark.parametrize(("options", "message"), [
    ({"object": "fake_robot_mod:Nobody"}, "module 'fake_robot_mod' has no 'Nobody'"),
    ({"object": "no_such_module_xyz:Robot"}, "cannot import module 'no_such_module_xyz'"),
    ({"object": "fake_robot_mod"}, "must name an object as package.module:attribute"),
    ({"object": "fake_robot_mod:nothing"}, r"'<lambda>'\(\) made 42 \(int\), which has no "
                                           r"execute"),
    ({"object": 42}, r"42 \(int\) has no execute"),
    ({}, "give either object=... .* or execute=..."),
    ({"object": Robot(), "execute": print}, "give either object"),
    ({"object": Robot(), "observe": print}, "observe=... goes with execute"),
    ({"execute": 3}, r"execute must be callable, not 3 \(int\)"),
    ({"execute": print, "observe": 3}, "observe must be callable"),
    ({"objet": "x"}, "has no option 'objet'; did you mean 'object'"),
])
def test_bad_options(paper, module: types.ModuleType, options: dict[str, Any],
                     message: str) -> None:
    with pytest.raises(BackendError, match=message):
        create("python", paper, options)


@pytest.mark.parametrize(("value", "shown"), [
    (1, r"1 \(int\)"), (0, r"0 \(int\)"), (1.0, r"1.0 \(float\)"), (None, r"None \(NoneType\)"),
    ("yes", r"'yes' \(str\)"), (np.array([True]), r"array\(\[ True\]\) \(numpy.ndarray\)"),
])
def test_execute_must_return_a_bool(paper, value: Any, shown: str) -> None:
    env = create("python", paper, {"execute": lambda p, a: value})
    env.set_episode(3)
    env.observe()
    with pytest.raises(BackendError, match=rf"python backend: episode 3, step 0 \(e3/a31\): "
                                           rf"execute\('e3', 'a31'\) returned {shown}, not True "
                                           rf"or False"):
        env.execute("e3", "a31")


def test_numpy_bools_are_accepted(paper) -> None:
    env = create("python", paper, {"execute": lambda p, a: np.bool_(a == "a31")})
    env.observe()
    assert env.execute("e3", "a31") is True and env.execute("e3", "a32") is False


def test_observe_must_return_a_state_or_none(paper) -> None:
    env = create("python", paper, {"execute": lambda p, a: True, "observe": lambda: "lights_of"})
    with pytest.raises(BackendError, match=r"episode 0: observe\(\) returned: 'lights_of' is not "
                                           r"a state of machine grab_strut_cell .*did you mean "
                                           r"'lights_off'\?"):
        env.observe()
    env = create("python", paper, {"execute": lambda p, a: True, "observe": lambda: 1})
    with pytest.raises(BackendError, match="1 is not a state"):
        env.observe()


def test_exceptions_of_user_code_name_the_call(paper) -> None:
    def execute(primitive: str, action: str) -> bool:
        if action == "a41":
            raise RuntimeError("joint 3 over temperature")
        return True

    env = create("python", paper, {"execute": execute})
    env.observe()
    env.execute("e3", "a31")
    with pytest.raises(BackendError, match=r"episode 0, step 1 \(e4/a41\): execute\('e4', "
                                           r"'a41'\) raised RuntimeError: joint 3 over "
                                           r"temperature") as info:
        env.execute("e4", "a41")
    assert isinstance(info.value.__cause__, RuntimeError)

    def observe() -> str:
        raise OSError("camera unplugged")

    env = create("python", paper, {"execute": execute, "observe": observe})
    with pytest.raises(BackendError, match=r"observe\(\) raised OSError: camera unplugged"):
        env.observe()


def test_wrong_steps_and_closed_environments(paper) -> None:
    env = create("python", paper, {"execute": lambda p, a: True})
    env.observe()
    with pytest.raises(BackendError, match="machine grab_strut_cell has no action 'a33' "
                                           r"\(did you mean a3.\?\)"):
        env.execute("e3", "a33")
    with pytest.raises(BackendError, match="action a11 translates primitive task e1, not 'e3'"):
        env.execute("e3", "a11")
    env.close()
    with pytest.raises(BackendError, match=r"execute\(\) after close"):
        env.execute("e3", "a31")


def test_learning_through_the_python_backend(paper) -> None:
    """A learner against a python backend learns from its answers (lights on)."""
    rel = {"a11": 0.99, "a12": 0.95, "a21": 0.90, "a22": 0.80, "a23": 0.95, "a24": 0.85,
           "a31": 0.97, "a32": 0.90, "a41": 0.99, "a51": 0.75}
    rng = np.random.default_rng(5)
    env = create("python", paper, {"execute": lambda p, a: bool(rng.random() < rel[a]),
                                   "observe": lambda: "lights_on"})
    learner = hlsa.Learner(paper, seed=5)
    for _ in range(300):
        learner.run_episode(env.execute, env.observe())
    assert abs(learner.reliabilities("lights_on")["a41"] - 0.99) < 0.03  # run every episode
    assert learner.production_probabilities("lights_on")["B"]["B -> e2"] > 0.8
