"""The conformance checker for backend authors, in the spirit of Gymnasium's `check_env`.

`check_environment(env, machine)` drives an environment the way the runtime
does and collects everything that breaks the contract of
`hlsa.backends.Environment` (see base.py), all at once:

- `observe()` returns None or the name of one of the machine's states;
- `execute(primitive, action)` returns a Python bool for every action of the
  machine with its primitive task (a numpy bool is not JSON and is refused
  here, although the learner would take it);
- `execute` refuses, by raising an exception, an action the machine does not
  have and an action given with another primitive task than its own;
- the optional hooks, when present, take what the runtime gives them:
  `set_episode(i)` before `observe`, `end_episode(aborted)` after the last
  execution, `snapshot()` returns JSON-able data and `restore(snapshot())`
  makes the environment repeat what it did after the snapshot, exactly;
  after `reconnect()` the environment works again;
- `close()` can be called twice.

It runs `episodes` episodes that each execute every action of the machine
once, in an order drawn from `seed`, then the hooks, the refusals and close.
By default it raises `ConformanceError` listing every problem; with
`strict=False` it returns the list (empty: the environment conforms).

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> from hlsa.backends.python import make
>>> m = Machine.model_validate(EXAMPLE)
>>> check_environment(make(m, execute=lambda p, a: True), m)
[]
>>> class Sloppy:
...     def observe(self): return "lights"
...     def execute(self, primitive, action): return 1
...     def close(self): pass
>>> for problem in check_environment(Sloppy(), m, episodes=1, strict=False):
...     print(problem)
observe() in episode 0 returned 'lights' (str), not None or a state of machine tiny (nominal)
execute('e2', 'a3') in episode 0 returned 1 (int), not a bool (the first such answer)
execute('e2', 'no_such_action') returned 1 (int): an unknown action must raise
execute('e2', 'a1') returned 1 (int): a1 translates e1, not e2, so it must raise
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import BackendError
from ..model.machine import Machine
from ._common import describe
from .base import hook

__all__ = ["ConformanceError", "check_environment"]

#: The action name the checker uses to see that unknown actions are refused.
UNKNOWN_ACTION = "no_such_action"


class ConformanceError(BackendError):
    """An environment that breaks the backend contract; `problems` lists every breach."""

    def __init__(self, problems: list[str]) -> None:
        self.problems = list(problems)
        super().__init__("the environment does not conform to hlsa.backends.Environment:\n"
                         + "\n".join(f"  - {p}" for p in self.problems))


class _Stop(Exception):
    """An environment so broken that checking on makes no sense."""


class _Checker:
    def __init__(self, env: Any, machine: Machine, seed: int) -> None:
        self.env = env
        self.machine = machine
        self.states = tuple(machine.states)
        self.steps = [(p.name, a.name) for p in machine.primitives for a in p.actions]
        self.rng = np.random.default_rng(seed)
        self.problems: list[str] = []
        self._seen: set[str] = set()
        self.episode = 0

    def problem(self, text: str, key: str | None = None) -> None:
        """Record a problem once (the same breach in a later episode is not repeated)."""
        key = re.sub(r" in episode \d+", "", text) if key is None else key
        if key not in self._seen:
            self._seen.add(key)
            self.problems.append(text)

    def call(self, name: str, fn: Callable[..., Any], *args: Any, fatal: bool = True) -> Any:
        """fn(*args); a raised exception is a problem (and ends the check when fatal)."""
        try:
            return fn(*args)
        except Exception as exc:
            self.problem(f"{name}({', '.join(map(repr, args))}) in episode {self.episode} "
                         f"raised {type(exc).__name__}: {exc}")
            if fatal:
                raise _Stop from None
            return None

    def observe(self) -> Any:
        fn = hook(self.env, "set_episode")
        if fn is not None:
            self.check_none("set_episode", self.call("set_episode", fn, self.episode),
                            (self.episode,))
        value = self.call("observe", self.env.observe)
        if value is not None and not (isinstance(value, str) and value in self.states):
            self.problem(f"observe() in episode {self.episode} returned {describe(value)}, "
                         f"not None or a state of machine {self.machine.name} "
                         f"({', '.join(self.states)})")
        return value

    def execute(self, primitive: str, action: str) -> Any:
        value = self.call("execute", self.env.execute, primitive, action)
        if type(value) is not bool:
            self.problem(f"execute({primitive!r}, {action!r}) in episode {self.episode} "
                         f"returned {describe(value)}, not a bool (the first such answer)",
                         key=f"execute returned {type(value)}")
        return value

    def end(self) -> None:
        fn = hook(self.env, "end_episode")
        if fn is not None:
            self.check_none("end_episode", self.call("end_episode", fn, False), (False,))
        self.episode += 1

    def check_none(self, name: str, value: Any, args: tuple[Any, ...]) -> None:
        if value is not None:
            self.problem(f"{name}({', '.join(map(repr, args))}) returned {describe(value)}; "
                         f"hooks return None")

    def one_episode(self, order: list[int]) -> list[Any]:
        seen = [self.observe()]
        for k in order:
            seen.append(self.execute(*self.steps[k]))
        self.end()
        return seen

    # -- the parts of the check -------------------------------------------------

    def episodes(self, n: int) -> None:
        for _ in range(n):
            self.one_episode(self.rng.permutation(len(self.steps)).tolist())

    def snapshot(self) -> None:
        snap_fn, restore_fn = hook(self.env, "snapshot"), hook(self.env, "restore")
        if snap_fn is None and restore_fn is None:
            return
        if snap_fn is None or restore_fn is None:
            have, lack = ("snapshot", "restore") if restore_fn is None else ("restore",
                                                                              "snapshot")
            self.problem(f"the environment has {have}() but no {lack}(): give both or neither")
            return
        snap = self.call("snapshot", snap_fn)
        try:
            json.dumps(snap)
        except (TypeError, ValueError) as exc:
            self.problem(f"snapshot() returned {describe(snap)}, which is not JSON-able: {exc}")
            return
        order = self.rng.permutation(len(self.steps)).tolist()
        start = self.episode
        first = [self.one_episode(order) for _ in range(2)]
        self.check_none("restore", self.call("restore", restore_fn, snap), ("<snapshot>",))
        self.episode = start
        again = [self.one_episode(order) for _ in range(2)]
        if again != first:
            self.problem(f"after restore(snapshot()) the environment did not repeat what it did "
                         f"after the snapshot (first {first}, then {again})")

    def reconnect(self) -> None:
        fn = hook(self.env, "reconnect")
        if fn is None:
            return
        self.check_none("reconnect", self.call("reconnect", fn), ())
        order = self.rng.permutation(len(self.steps)).tolist()
        self.one_episode(order)

    def refusals(self) -> None:
        prims = [p.name for p in self.machine.primitives]
        primitive = prims[-1]
        cases: list[tuple[str, str, str]] = [
            (primitive, UNKNOWN_ACTION, "an unknown action must raise")]
        if len(prims) > 1:
            first = self.machine.primitives[0]
            cases.append((primitive, first.actions[0].name,
                          f"{first.actions[0].name} translates {first.name}, not "
                          f"{primitive}, so it must raise"))
        self.observe()
        for prim, action, why in cases:
            try:
                value = self.env.execute(prim, action)
            except Exception:
                continue
            self.problem(f"execute({prim!r}, {action!r}) returned {describe(value)}: {why}")
        self.end()

    def close(self) -> None:
        for time in ("first", "second"):
            try:
                self.env.close()
            except Exception as exc:
                self.problem(f"close() raised {type(exc).__name__} the {time} time: {exc} "
                             f"(close must be idempotent)")


def check_environment(env: Any, machine: Machine, *, episodes: int = 10, seed: int = 0,
                      strict: bool = True) -> list[str]:
    """Drive `env` as the runtime does and list what breaks the contract; closes `env`.

    Raises `ConformanceError` with every problem when `strict` (the default),
    else returns them (an empty list: the environment conforms).
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise BackendError(f"check_environment: episodes must be a positive whole number, "
                           f"not {episodes!r}")
    checker = _Checker(env, machine, seed)
    missing = [m for m in ("observe", "execute", "close") if not callable(getattr(env, m, None))]
    if missing:
        checker.problem(f"{type(env).__name__} lacks {', '.join(missing)} "
                        f"(see hlsa.backends.Environment)")
    else:
        try:
            checker.episodes(episodes)
            checker.snapshot()
            checker.reconnect()
            checker.refusals()
        except _Stop:
            pass
        checker.close()
    if strict and checker.problems:
        raise ConformanceError(checker.problems)
    return checker.problems
