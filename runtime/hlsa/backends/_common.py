"""What every built-in backend checks the same way: names of the machine, steps, messages."""

from __future__ import annotations

import difflib
from typing import Any

import numpy as np

from ..errors import BackendError
from ..model.machine import Machine

__all__ = ["EpisodeCounter", "MachineNames", "describe", "success_value"]


class MachineNames:
    """The states, primitives and actions of a machine, for validating calls and replies."""

    def __init__(self, machine: Machine) -> None:
        self.machine = machine.name
        self.states: tuple[str, ...] = tuple(machine.states)
        self.primitives: dict[str, tuple[str, ...]] = {
            p.name: tuple(a.name for a in p.actions) for p in machine.primitives}
        self.action_primitive = {a: p for p, acts in self.primitives.items() for a in acts}

    def check_step(self, who: str, primitive: Any, action: Any) -> None:
        """BackendError unless `action` is an action of the machine that translates `primitive`."""
        prim = self.action_primitive.get(action) if isinstance(action, str) else None
        if prim is None:
            near = difflib.get_close_matches(action, list(self.action_primitive), n=1) \
                if isinstance(action, str) else []
            hint = f" (did you mean {near[0]}?)" if near else ""
            raise BackendError(f"{who}: execute({primitive!r}, {action!r}): machine "
                               f"{self.machine} has no action {action!r}{hint}")
        if prim != primitive:
            raise BackendError(f"{who}: execute({primitive!r}, {action!r}): action {action} "
                               f"translates primitive task {prim}, not {primitive!r}")

    def state(self, value: Any, where: str) -> str | None:
        """A reported state: None, or the name of one of the machine's states."""
        if value is None:
            return None
        if isinstance(value, str) and value in self.states:
            return str(value)
        near = difflib.get_close_matches(str(value), self.states, n=1) \
            if isinstance(value, str) else []
        hint = f"; did you mean {near[0]!r}?" if near else ""
        raise BackendError(f"{where}: {value!r} is not a state of machine {self.machine} "
                           f"(states: {', '.join(self.states)}, or None){hint}")

    def state_from_index_or_name(self, value: Any, where: str) -> str | None:
        """A state given as a name or as an index into the machine's states (or None)."""
        if isinstance(value, np.ndarray) and value.shape == ():
            value = value.item()
        if isinstance(value, np.integer | int) and not isinstance(value, bool | np.bool_):
            i = int(value)
            if 0 <= i < len(self.states):
                return self.states[i]
            raise BackendError(f"{where}: state index {i} is out of range (machine "
                               f"{self.machine} has {len(self.states)} states: "
                               f"{', '.join(self.states)})")
        if isinstance(value, np.str_):
            value = str(value)
        return self.state(value, where)


class EpisodeCounter:
    """The episode and step a backend is at, for messages (from `set_episode` or counted)."""

    def __init__(self) -> None:
        self.episode = -1
        self.step = 0
        self._given: int | None = None

    def set(self, index: int) -> None:
        """The index the runtime announced for the next episode."""
        if isinstance(index, bool) or not isinstance(index, int | np.integer) or index < 0:
            raise BackendError(f"set_episode({index!r}): the episode index must be a "
                               f"non-negative whole number")
        self._given = int(index)

    def start(self) -> int:
        """A new episode starts (at `observe`): its index."""
        self.episode = self._given if self._given is not None else self.episode + 1
        self._given = None
        self.step = 0
        return self.episode

    def where(self, primitive: str | None = None, action: str | None = None) -> str:
        """`episode 12, step 3 (e3/a31)`, or `episode 12` between steps."""
        text = f"episode {max(self.episode, 0)}"
        if primitive is not None:
            text += f", step {self.step} ({primitive}/{action})"
        return text


def describe(value: Any) -> str:
    """A value with its type, for messages: `1 (int)`."""
    text = repr(value)
    if len(text) > 80:
        text = text[:77] + "..."
    t = type(value)
    name = t.__name__ if t.__module__ == "builtins" else f"{t.__module__}.{t.__qualname__}"
    return f"{text} ({name})"


def success_value(value: Any) -> bool | None:
    """`value` as a success when it is a bool (Python or numpy), else None."""
    if isinstance(value, bool | np.bool_):
        return bool(value)
    return None
