"""Learning options: how estimates propagate, what a failure does, forgetting.

Options are frozen and validated on construction; `to_dict`/`from_dict`
round-trip them through plain JSON data, so a run (or a learning database)
can record exactly which variant of the semantics produced its numbers.

>>> o = Options(f_R=0.95, f_q=0.95)
>>> Options.from_dict(o.to_dict()) == o
True
>>> Options(propagation="best")
Traceback (most recent call last):
hlsa.errors.OptionsError: propagation must be 'expected' or 'greedy', not 'best'
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from dataclasses import dataclass
from typing import Any, Literal

from ..errors import OptionsError

__all__ = ["Options"]

Propagation = Literal["expected", "greedy"]
OnFailure = Literal["continue", "abort"]

_CHOICES: dict[str, tuple[str, ...]] = {
    "propagation": ("expected", "greedy"),
    "on_failure": ("continue", "abort"),
}
_FORGETTING = ("f_R", "f_q", "f_p")


@dataclass(frozen=True)
class Options:
    """How one learner (or every replica of a run) learns.

    - `propagation`: how a primitive task's R and C come from its actions:
      `expected` (q-weighted means, the default) or `greedy` (those of the
      action of least J; exact ties share equally).
    - `on_failure`: `continue` (default) applies the rest of the task after a
      failed action; `abort` stops the task there.
    - `f_R`, `f_q`, `f_p`: forgetting factors in (0, 1] of the reliability
      estimates, the bottom-stage and the top-stage probabilities (1: none).
    - `max_derivation`: most productions a task derivation may use.
    """

    propagation: Propagation = "expected"
    on_failure: OnFailure = "continue"
    f_R: float = 1.0
    f_q: float = 1.0
    f_p: float = 1.0
    max_derivation: int = 10000

    def __post_init__(self) -> None:
        for key, allowed in _CHOICES.items():
            value = getattr(self, key)
            if not isinstance(value, str) or value not in allowed:
                raise OptionsError(f"{key} must be {' or '.join(map(repr, allowed))}, "
                                   f"not {_short(value)}")
        for key in _FORGETTING:
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise OptionsError(f"forgetting factor {key} must be a number in (0, 1], "
                                   f"not {_short(value)}")
            try:  # a huge integer read back from a database does not convert to a float
                finite = math.isfinite(value)
            except OverflowError:
                finite = False
            if not (finite and 0.0 < value <= 1.0):
                raise OptionsError(f"forgetting factor {key} must lie in (0, 1], not "
                                   f"{_short(value)}")
            object.__setattr__(self, key, float(value))
        md = self.max_derivation
        if isinstance(md, bool) or not isinstance(md, int) or md < 1:
            raise OptionsError(f"max_derivation must be a positive whole number of productions, "
                               f"not {_short(md)}")

    def replace(self, **changes: Any) -> Options:
        """A copy with some options changed (validated like the original)."""
        _check_keys(changes)
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready data, every option spelt out."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Any) -> Options:
        """Options from `to_dict` data; missing keys take their defaults."""
        if not isinstance(data, dict):
            raise OptionsError(f"options must be a mapping, not {type(data).__name__}")
        _check_keys(data)
        return cls(**data)


def _short(value: Any) -> str:
    """A value for a message, however long it is."""
    if isinstance(value, int) and value.bit_length() >= 256:
        return f"an integer of {value.bit_length():,} bits"
    try:
        text = repr(value)
    except RecursionError:  # deeply nested data from a damaged record
        text = f"a deeply nested {type(value).__name__}"
    return text if len(text) <= 60 else text[:57] + "..."


def _check_keys(data: dict[str, Any]) -> None:
    known = [f.name for f in dataclasses.fields(Options)]
    for key in data:
        if key not in known:
            folded = [k for k in known if k.lower() == str(key).lower()]
            close = folded or difflib.get_close_matches(str(key), known, n=1)
            hint = f" (did you mean {close[0]}?)" if close else f" (known: {', '.join(known)})"
            raise OptionsError(f"unknown option {_short(key)}{hint}")
