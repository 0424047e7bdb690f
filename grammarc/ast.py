"""The syntax tree of an `.hgd` file: what was written, each node with its span.

Nothing here is checked yet: names are unresolved, numbers are exact but may be
out of range, declarations may repeat. grammarc.resolve turns it into the IR.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction

from .source import Span


class _Node:
    """Every node records where it was written: character offsets `start`/`end`."""

    __slots__ = ()
    start: int
    end: int

    @property
    def span(self) -> Span:
        """The node's extent in the source text."""
        return Span(self.start, self.end)

__all__ = [
    "ActionDecl",
    "Alternative",
    "CommandDecl",
    "HgdFile",
    "Item",
    "MachineDecl",
    "Name",
    "Number",
    "PrimitiveDecl",
    "Production",
    "Setting",
    "SettingsDecl",
    "StartDecl",
    "StatesDecl",
    "String",
    "Value",
    "Values",
]


@dataclass(slots=True)
class Name(_Node):
    """An identifier as written."""

    text: str
    start: int
    end: int


@dataclass(slots=True)
class Number(_Node):
    """A numeric literal, read as an exact rational (`1/3`, `0.1`, `1e-3`)."""

    text: str
    value: Fraction
    start: int
    end: int


@dataclass(slots=True)
class String(_Node):
    """A double-quoted string, escapes resolved."""

    value: str
    start: int
    end: int


@dataclass(slots=True)
class Values(_Node):
    """A bracketed value: `[p]` for every state, or one per state `[s1=p1, s2=p2]`."""

    single: Number | None
    per_state: list[tuple[Name, Number]]
    start: int
    end: int


#: What a prior may be written as: a bare number or a bracketed value.
Value = Number | Values


@dataclass(slots=True)
class Setting(_Node):
    """`key = value` inside `settings { ... }`."""

    key: Name
    value: Number | Name | String | Values
    start: int
    end: int


@dataclass(slots=True)
class MachineDecl(_Node):
    """`machine NAME`."""

    name: Name
    start: int
    end: int


@dataclass(slots=True)
class SettingsDecl(_Node):
    """`settings { ... }`."""

    settings: list[Setting]
    start: int
    end: int


@dataclass(slots=True)
class StatesDecl(_Node):
    """`states s1, s2, ...`: the first state is the initial one."""

    names: list[Name]
    start: int
    end: int


@dataclass(slots=True)
class ActionDecl(_Node):
    """`action NAME cost C [prior P] [confidence N] [PROB]`."""

    name: Name
    cost: Number
    start: int
    end: int
    prior: Value | None = None
    confidence: Number | None = None
    probability: Values | None = None
    #: Attributes given more than once: (attribute, span of the repetition).
    repeated: list[tuple[str, Span]] = field(default_factory=list)


@dataclass(slots=True)
class PrimitiveDecl(_Node):
    """`primitive NAME "description" { action ... }`."""

    name: Name
    description: String | None
    actions: list[ActionDecl]
    start: int
    end: int


@dataclass(slots=True)
class Alternative(_Node):
    """One alternative of a production: symbols (ε omitted) and an optional probability."""

    symbols: list[Name]
    probability: Values | None
    start: int
    end: int


@dataclass(slots=True)
class Production(_Node):
    """`PREMISE -> alt | alt ...` (one line of a subset)."""

    premise: Name
    alternatives: list[Alternative]
    start: int
    end: int


@dataclass(slots=True)
class StartDecl(_Node):
    """`start NAME` inside a command."""

    name: Name
    start: int
    end: int


@dataclass(slots=True)
class CommandDecl(_Node):
    """`command NAME "description" { start ...; productions }`."""

    name: Name
    description: String | None
    starts: list[StartDecl]
    productions: list[Production]
    start: int
    end: int


Item = MachineDecl | SettingsDecl | StatesDecl | PrimitiveDecl | CommandDecl


@dataclass(slots=True)
class HgdFile:
    """A whole file: its items in the order written."""

    items: list[Item]
