"""The `python` backend: any Python object, or a pair of callables, as the environment.

The object needs `execute(primitive, action) -> bool`; `observe() -> str | None`
and `close()` are optional (default: None, nothing to do), and so are the
hooks `set_episode`, `end_episode`, `snapshot`/`restore` and `reconnect`,
which are passed on when the object has them. Every answer is checked:

- `execute` must return a bool (`True`/`False`, or a numpy bool such as
  `rng.random() < p`); anything else, 0 and 1 included, is a BackendError:
  a number may as well be a reward or a count, so the backend does not guess;
- `observe` must return None or the name of one of the machine's states;
- an exception raised by the user's code becomes a BackendError naming the
  call, the episode and the step (the original is its `__cause__`).

From the command line: `--backend-arg object=package.module:attr` (a class
or a factory, called with no arguments, or an instance), or
`--backend-arg execute=package.module:func [--backend-arg observe=package.module:func]`.

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> env = make(Machine.model_validate(EXAMPLE), execute=lambda p, a: a != "a2")
>>> env.observe(), env.execute("e2", "a3"), env.execute("e2", "a2")
(None, True, False)
>>> env.execute("e2", 1)
Traceback (most recent call last):
hlsa.errors.BackendError: python backend: execute('e2', 1): machine tiny has no action 1
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..errors import BackendError
from ..model.machine import Machine
from ._common import EpisodeCounter, MachineNames, describe, success_value
from ._options import resolve_object

__all__ = ["PythonEnvironment", "make"]

#: Hooks passed on to the wrapped object only when it has them.
_PASSED_ON = ("snapshot", "restore")


class PythonEnvironment:
    """An `Environment` around user callables, checking every call and every answer."""

    def __init__(self, machine: Machine, execute: Callable[[str, str], Any],
                 observe: Callable[[], Any] | None = None, close: Callable[[], Any] | None = None,
                 target: Any = None, label: str = "python backend") -> None:
        if not callable(execute):
            raise BackendError(f"{label}: execute must be callable, not {describe(execute)}")
        if observe is not None and not callable(observe):
            raise BackendError(f"{label}: observe must be callable, not {describe(observe)}")
        self.names = MachineNames(machine)
        self.label = label
        self.target = target
        self._execute = execute
        self._observe = observe
        self._close = close
        self._count = EpisodeCounter()
        self._closed = False

    def __getattr__(self, name: str) -> Any:
        # snapshot/restore exist exactly when the wrapped object has them
        if name in _PASSED_ON and self.__dict__.get("target") is not None:
            fn = getattr(self.target, name, None)
            if callable(fn):
                return self._guard(name, fn)
        raise AttributeError(f"{type(self).__name__} has no attribute {name!r}")

    def _guard(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def call(*args: Any) -> Any:
            try:
                return fn(*args)
            except BackendError:
                raise
            except Exception as exc:
                raise BackendError(f"{self.label}: {self._count.where()}: {name}() raised "
                                   f"{type(exc).__name__}: {exc}") from exc
        call.__name__ = name
        return call

    def _hook(self, name: str, *args: Any) -> None:
        fn = getattr(self.target, name, None) if self.target is not None else None
        if callable(fn):
            self._guard(name, fn)(*args)

    def _check_open(self, what: str) -> None:
        if self._closed:
            raise BackendError(f"{self.label}: {what} after close()")

    # -- the contract ---------------------------------------------------------

    def set_episode(self, index: int) -> None:
        """Remember the index of the next episode (for messages) and pass it on."""
        self._count.set(index)
        self._hook("set_episode", index)

    def observe(self) -> str | None:
        """The state the user's `observe` reports (None without one)."""
        self._check_open("observe()")
        self._count.start()
        if self._observe is None:
            return None
        where = f"{self.label}: {self._count.where()}: observe()"
        try:
            value = self._observe()
        except BackendError:
            raise
        except Exception as exc:
            raise BackendError(f"{where} raised {type(exc).__name__}: {exc}") from exc
        return self.names.state(value, f"{where} returned")

    def execute(self, primitive: str, action: str) -> bool:
        """The user's `execute`, with its answer checked to be a bool."""
        self._check_open("execute()")
        self.names.check_step(self.label, primitive, action)
        where = f"{self.label}: {self._count.where(primitive, action)}: " \
                f"execute({primitive!r}, {action!r})"
        try:
            value = self._execute(primitive, action)
        except BackendError:
            raise
        except Exception as exc:
            raise BackendError(f"{where} raised {type(exc).__name__}: {exc}") from exc
        ok = success_value(value)
        if ok is None:
            raise BackendError(f"{where} returned {describe(value)}, not True or False "
                               f"(return a bool: e.g. bool(x) or x >= threshold)")
        self._count.step += 1
        return ok

    def end_episode(self, aborted: bool) -> None:
        """Pass the end of the episode on."""
        self._hook("end_episode", aborted)

    def reconnect(self) -> None:
        """Pass a retry on (`reconnect()` of the object, if it has one)."""
        self._check_open("reconnect()")
        self._hook("reconnect")

    def close(self) -> None:
        """Close the user's object once (later calls do nothing)."""
        if self._closed:
            return
        self._closed = True
        if self._close is not None:
            try:
                self._close()
            except Exception as exc:
                raise BackendError(f"{self.label}: close() raised {type(exc).__name__}: "
                                   f"{exc}") from exc


def make(machine: Machine, object: Any = None, execute: Any = None,
         observe: Any = None) -> PythonEnvironment:
    """Wrap `object` (an instance, a class or a factory, or `module:attr`), or callables."""
    if (object is None) == (execute is None):
        raise BackendError("python backend: give either object=... (an object with execute, "
                           "or a class or factory making one) or execute=... [observe=...]")
    if object is not None:
        if observe is not None:
            raise BackendError("python backend: observe=... goes with execute=..., not with "
                               "object=... (give the object an observe method)")
        label = f"python backend ({object})" if isinstance(object, str) \
            else "python backend"
        target = _instance(resolve_object("python", "object", object), label)
        fn_observe = getattr(target, "observe", None)
        fn_close = getattr(target, "close", None)
        return PythonEnvironment(machine, target.execute,
                                 fn_observe if callable(fn_observe) else None,
                                 fn_close if callable(fn_close) else None,
                                 target=target, label=label)
    fn_execute = resolve_object("python", "execute", execute)
    fn_observe = None if observe is None else resolve_object("python", "observe", observe)
    return PythonEnvironment(machine, fn_execute, fn_observe)


def _instance(obj: Any, label: str) -> Any:
    """An instance with `execute`: obj itself, or what calling the class or factory gives."""
    if not isinstance(obj, type) and callable(getattr(obj, "execute", None)):
        return obj
    if callable(obj):
        try:
            made = obj()
        except Exception as exc:
            raise BackendError(f"{label}: calling {getattr(obj, '__name__', obj)!r}() to make "
                               f"the environment raised {type(exc).__name__}: {exc}") from exc
        if callable(getattr(made, "execute", None)):
            return made
        raise BackendError(f"{label}: {getattr(obj, '__name__', obj)!r}() made "
                           f"{describe(made)}, which has no execute(primitive, action) method")
    raise BackendError(f"{label}: {describe(obj)} has no execute(primitive, action) method "
                       f"and is not a class or factory")
