"""How a machine's names meet the cell's: its actions to the cell's algorithms, and the
cell's two states to the machine's.

By default a machine's action names are the cell's (`a11` ... `a51`, the
paper's) and so are its states (`lights_on`, `lights_off`). A machine of your
own names its actions and states as it likes and maps them with the options
`algorithms` (`my_move:a11,my_grasp:a23,...`) and `states`
(`lights_on:bright,lights_off:dark`). Every action of the machine must map to
an algorithm of the cell, and all actions of one primitive task to algorithms
of one of the cell's primitive tasks.

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> Binding.of(Machine.model_validate(EXAMPLE))  # doctest: +ELLIPSIS
Traceback (most recent call last):
ValueError: machine tiny: action a1 is not an algorithm of the cell (a11, ..., a51); map it ...
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..model.machine import Machine
from .cell import ACTIONS, PRIMITIVE, STATES

__all__ = ["Binding", "parse_mapping"]


def parse_mapping(value: Any, what: str) -> dict[str, str]:
    """A mapping given as a dict, or as text `key:value,key:value`."""
    if value is None:
        return {}
    if isinstance(value, dict):
        if not all(isinstance(k, str) and isinstance(v, str) for k, v in value.items()):
            raise ValueError(f"{what} must map names to names, not {value!r}")
        return dict(value)
    if not isinstance(value, str):
        raise ValueError(f"{what} must be a dict or text key:value,..., not {value!r}")
    out: dict[str, str] = {}
    for item in filter(None, (p.strip() for p in value.split(","))):
        key, sep, val = item.partition(":")
        if not sep or not key.strip() or not val.strip():
            raise ValueError(f"{what}: {item!r} is not key:value")
        if key.strip() in out:
            raise ValueError(f"{what}: {key.strip()!r} is given twice")
        out[key.strip()] = val.strip()
    return out


@dataclass(frozen=True)
class Binding:
    """A machine's actions as the cell's algorithms, the cell's states as the machine's."""

    machine: str
    algorithm: dict[str, str]      # machine action -> cell algorithm
    state: dict[str, str]          # cell state -> machine state

    @classmethod
    def of(cls, machine: Machine, algorithms: Any = None, states: Any = None) -> Binding:
        """The binding for `machine`; ValueError says what does not fit."""
        amap = parse_mapping(algorithms, "algorithms")
        smap = parse_mapping(states, "states")
        names = {a.name for p in machine.primitives for a in p.actions}
        for key in amap:
            if key not in names:
                raise ValueError(f"algorithms: machine {machine.name} has no action {key!r}")
        algorithm: dict[str, str] = {}
        kinds: dict[str, tuple[str, str]] = {}
        for p in machine.primitives:
            for a in p.actions:
                alg = amap.get(a.name, a.name)
                if alg not in PRIMITIVE:
                    hint = (f"; map it with the option algorithms={a.name}:a11,..."
                            if a.name not in amap else "")
                    raise ValueError(f"machine {machine.name}: action {a.name} is not an "
                                     f"algorithm of the cell ({', '.join(ACTIONS)}){hint}")
                kind = PRIMITIVE[alg]
                seen = kinds.setdefault(p.name, (kind, a.name))
                if seen[0] != kind:
                    raise ValueError(f"machine {machine.name}: primitive task {p.name} mixes "
                                     f"{seen[1]} (the cell's {seen[0]}) and {a.name} (the "
                                     f"cell's {kind}): one primitive task is one of the cell's")
                algorithm[a.name] = alg
        for key in smap:
            if key not in STATES:
                raise ValueError(f"states: the cell's states are {', '.join(STATES)}, not "
                                 f"{key!r}")
        state = {s: smap.get(s, s) for s in STATES}
        missing = [v for v in state.values() if v not in machine.states]
        if missing:
            raise ValueError(f"machine {machine.name} has no state {missing[0]!r} (its states: "
                             f"{', '.join(machine.states)}); the cell reports "
                             f"{' and '.join(STATES)}: map them with the option "
                             f"states=lights_on:NAME,lights_off:NAME")
        return cls(machine.name, algorithm, state)
