"""What one field of `Options` is: its default, its check, its help and its flag, in one place.

A `Param` describes one option field. `Options` takes its fields, defaults
and checks from these; `grammarc run` its flags, help and defaults; a study
its keys (the flags' spellings that set several fields, `forgetting`). The
learning schemes, the valuations and the change detectors declare their own
parameters in their modules the same way.

>>> step = Number("step", 0.1, "the step", low=0.0, high=1.0, low_open=True)
>>> step.check(1), step.range()
(1.0, 'in (0, 1]')
>>> step.check(0)
Traceback (most recent call last):
hlsa.errors.OptionsError: step must be a number in (0, 1], not 0
>>> step.parse("x")
Traceback (most recent call last):
ValueError: not a number: 'x'
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from ..errors import OptionsError

__all__ = ["Choice", "Number", "Param", "Whole", "short"]


def short(value: Any) -> str:
    """A value for a message, however long it is."""
    if isinstance(value, int) and value.bit_length() >= 256:
        return f"an integer of {value.bit_length():,} bits"
    try:
        text = repr(value)
    except RecursionError:  # deeply nested data from a damaged record
        text = f"a deeply nested {type(value).__name__}"
    return text if len(text) <= 60 else text[:57] + "..."


@dataclass(frozen=True)
class Param:
    """One option field: its name, default and meaning, and how the command line sets it."""

    name: str
    default: Any
    #: what it is, for `grammarc run --help` and the docs (the default is added there)
    help: str
    #: the flag of `grammarc run` (without the dashes; default: the name, `_` as `-`);
    #: fields that share a flag are set together by it (`--forgetting`: f_R and f_q), and
    #: the help of the first of them is the flag's
    flag: str = ""
    metavar: str | None = None
    #: how messages name it (default: its name)
    label: str = ""
    #: the flag's help when it is not the field's (a flag that sets several fields)
    flag_help: str = ""
    #: set on a field added after studies were first stored: its default is how the runtime
    #: behaved before the field existed, so a study's identity leaves that default out and a
    #: study database of an earlier version is still the same study
    added: bool = False

    def __post_init__(self) -> None:
        if not self.flag:
            object.__setattr__(self, "flag", self.name.replace("_", "-"))
        if not self.label:
            object.__setattr__(self, "label", self.name)

    @property
    def annotation(self) -> Any:
        """The field's type annotation."""
        return type(self.default)

    def check(self, value: Any) -> Any:
        """The value as the field keeps it; OptionsError saying why it is not valid."""
        return value

    def parse(self, text: str) -> Any:
        """A value from command-line text (ValueError when it is not of the field's kind;
        `check` judges the value)."""
        return text

    def show(self, value: Any) -> str:
        """The value in a report line."""
        return f"{value:g}" if isinstance(value, float) else str(value)


@dataclass(frozen=True)
class Choice(Param):
    """A name among a few: a tuple of them, or a registry (`hlsa.learning.registry`: its
    names are read when a value is checked, so that what is registered later is
    accepted)."""

    among: tuple[str, ...] | Mapping[str, Any] = ()
    #: suggest the nearest name in the message ("did you mean ...")
    suggest: bool = False

    def choices(self) -> tuple[str, ...]:
        """The names it accepts, in order."""
        return tuple(self.among)

    def described(self) -> list[tuple[str, str]]:
        """(name, one line of help) of each choice (empty help for a plain tuple's)."""
        if isinstance(self.among, Mapping):
            return [(n, getattr(m, "help", "")) for n, m in self.among.items()]
        return [(n, "") for n in self.among]

    @property
    def annotation(self) -> Any:
        return Literal[self.choices()]  # type: ignore[valid-type]

    def check(self, value: Any) -> Any:
        allowed = self.choices()
        if not isinstance(value, str) or value not in allowed:
            close = difflib.get_close_matches(str(value), allowed, n=1) if self.suggest else []
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise OptionsError(f"{self.label} must be {' or '.join(map(repr, allowed))}, "
                               f"not {short(value)}{hint}")
        return value


@dataclass(frozen=True)
class Number(Param):
    """A finite number in a range (kept as a float)."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    #: how a message says a number out of range is wrong: "must <verb> <range>"
    verb: str = "be a number"

    @property
    def annotation(self) -> Any:
        return float

    def range(self) -> str:
        """The range in words: 'in (0, 1]', '>= 0', '> 0'."""
        lo, hi = self.low, self.high
        if lo is not None and hi is not None:
            return (f"in {'(' if self.low_open else '['}{lo:g}, {hi:g}"
                    f"{')' if self.high_open else ']'}")
        if lo is not None:
            return f"{'>' if self.low_open else '>='} {lo:g}"
        if hi is not None:
            return f"{'<' if self.high_open else '<='} {hi:g}"
        return "(finite)"

    def within(self, value: float) -> bool:
        lo, hi = self.low, self.high
        if lo is not None and (value <= lo if self.low_open else value < lo):
            return False
        return not (hi is not None and (value >= hi if self.high_open else value > hi))

    def check(self, value: Any) -> Any:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise OptionsError(f"{self.label} must be a number {self.range()}, "
                               f"not {short(value)}")
        try:  # a huge integer read back from a database does not convert to a float
            usable = math.isfinite(value) and self.within(value)
        except OverflowError:
            usable = False
        if not usable:
            raise OptionsError(f"{self.label} must {self.verb} {self.range()}, "
                               f"not {short(value)}")
        return float(value)

    def parse(self, text: str) -> Any:
        try:
            return float(text)
        except ValueError:
            raise ValueError(f"not a number: {text!r}") from None


@dataclass(frozen=True)
class Whole(Param):
    """A whole number of at least `minimum`; `what` says what it is in messages."""

    minimum: int = 0
    what: str = ""

    @property
    def annotation(self) -> Any:
        return int

    def check(self, value: Any) -> Any:
        if isinstance(value, bool) or not isinstance(value, int) or value < self.minimum:
            what = self.what or f"a whole number >= {self.minimum}"
            raise OptionsError(f"{self.label} must be {what}, not {short(value)}")
        return value

    def parse(self, text: str) -> Any:
        try:
            return int(text)
        except ValueError:
            raise ValueError(f"not a whole number: {text!r}") from None
