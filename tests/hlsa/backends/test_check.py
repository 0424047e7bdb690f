"""The conformance checker passes sound environments and catches every kind of breach."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hlsa import BackendError
from hlsa.backends import ConformanceError, check_environment


class Good:
    """A minimal environment that keeps the contract, with snapshot/restore."""

    def __init__(self) -> None:
        self.rng = np.random.default_rng(0)
        self.actions: dict[str, str] | None = None
        self.closed = False

    def observe(self) -> str | None:
        return "lights_on"

    def execute(self, primitive: str, action: str) -> bool:
        if self.actions is None:
            self.actions = {"a11": "e1", "a12": "e1", "a21": "e2", "a22": "e2", "a23": "e2",
                            "a24": "e2", "a31": "e3", "a32": "e3", "a41": "e4", "a51": "e5"}
        if self.actions.get(action) != primitive:
            raise ValueError(f"no {primitive}/{action}")
        return bool(self.rng.random() < 0.7)

    def close(self) -> None:
        self.closed = True

    def snapshot(self) -> Any:
        return self.rng.bit_generator.state

    def restore(self, data: Any) -> None:
        self.rng.bit_generator.state = data


def _problems(env: Any, paper: Any) -> list[str]:
    return check_environment(env, paper, episodes=3, strict=False)


def test_a_good_environment_passes_and_is_closed(paper) -> None:
    env = Good()
    assert check_environment(env, paper) == []
    assert env.closed


def _broken(**overrides: Any) -> Good:
    env = Good()
    for name, fn in overrides.items():
        setattr(env, name, fn)
    return env


@pytest.mark.parametrize(("overrides", "expected"), [
    ({"observe": lambda: "dark"}, "observe() in episode 0 returned 'dark' (str), not None or a "
                                  "state of machine grab_strut_cell"),
    ({"observe": lambda: 0}, "observe() in episode 0 returned 0 (int)"),
    ({"execute": lambda p, a: np.True_}, "in episode 0 returned np.True_ (numpy.bool), not a "
                                         "bool (the first such answer)"),
    ({"execute": lambda p, a: 1}, "returned 1 (int), not a bool"),
    ({"execute": lambda p, a: True}, "execute('e5', 'no_such_action') returned True (bool): "
                                     "an unknown action must raise"),
    ({"execute": lambda p, a: a != "no_such_action" or 1 / 0},
     "execute('e5', 'a11') returned True (bool): a11 translates e1, not e5, so it must raise"),
    ({"snapshot": lambda: object()}, "snapshot() returned <object object"),
    ({"restore": lambda data: None}, "after restore(snapshot()) the environment did not repeat"),
    ({"restore": None}, "the environment has snapshot() but no restore(): give both or neither"),
    ({"set_episode": lambda i: i}, "set_episode(0) returned 0 (int); hooks return None"),
    ({"end_episode": lambda aborted: 1 / 0}, "end_episode(False) in episode 0 raised "
                                             "ZeroDivisionError"),
    ({"reconnect": lambda: 1 / 0}, "reconnect() in episode 5 raised ZeroDivisionError"),
    ({"observe": lambda: 1 / 0}, "observe() in episode 0 raised ZeroDivisionError: division by "
                                 "zero"),
])
def test_each_breach_is_caught(paper, overrides: dict[str, Any], expected: str) -> None:
    problems = _problems(_broken(**overrides), paper)
    assert any(expected in p for p in problems), problems


def test_close_must_be_idempotent(paper) -> None:
    env = Good()

    def close() -> None:
        if env.closed:
            raise RuntimeError("already closed")
        env.closed = True

    env.close = close  # type: ignore[method-assign]
    assert _problems(env, paper) == ["close() raised RuntimeError the second time: already "
                                     "closed (close must be idempotent)"]


def test_missing_methods_and_strict_mode(paper) -> None:
    class Nothing:
        pass

    assert _problems(Nothing(), paper) == ["Nothing lacks observe, execute, close (see "
                                           "hlsa.backends.Environment)"]
    with pytest.raises(ConformanceError) as info:
        check_environment(_broken(observe=lambda: "dark", execute=lambda p, a: 1), paper)
    err = info.value
    assert isinstance(err, BackendError)
    assert len(err.problems) >= 3
    assert str(err).startswith("the environment does not conform to "
                               "hlsa.backends.Environment:\n  - observe()")
    with pytest.raises(BackendError, match="episodes must be a positive whole number"):
        check_environment(Good(), paper, episodes=0)


def test_every_action_is_executed_with_its_primitive(paper) -> None:
    seen: set[tuple[str, str]] = set()
    env = Good()
    inner = env.execute

    def execute(primitive: str, action: str) -> bool:
        seen.add((primitive, action))
        return inner(primitive, action)

    env.execute = execute  # type: ignore[method-assign]
    check_environment(env, paper, episodes=1)
    every = {(p.name, a.name) for p in paper.primitives for a in p.actions}
    assert every <= seen
