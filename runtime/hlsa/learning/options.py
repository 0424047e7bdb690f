"""Learning options: the scheme, how productions are valued, propagation, forgetting.

Options are frozen and validated on construction; `to_dict`/`from_dict`
round-trip them through plain JSON data, so a run (or a learning database)
can record exactly which variant of the semantics produced its numbers. The
defaults are the paper's scheme, exactly.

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

__all__ = ["SCHEMES", "Options"]

Propagation = Literal["expected", "greedy"]
OnFailure = Literal["continue", "abort"]
Valuation = Literal["production", "task"]
Scheme = Literal["paper", "lri", "pursuit", "thompson"]
Detect = Literal["none", "page-hinkley"]

#: The learning schemes (`Options.scheme`), the paper's first.
SCHEMES: tuple[str, ...] = ("paper", "lri", "pursuit", "thompson")
_CHOICES: dict[str, tuple[str, ...]] = {
    "scheme": SCHEMES,
    "valuation": ("production", "task"),
    "propagation": ("expected", "greedy"),
    "on_failure": ("continue", "abort"),
    "detect": ("none", "page-hinkley"),
}
_FORGETTING = ("f_R", "f_q", "f_p")


@dataclass(frozen=True)
class Options:
    """How one learner (or every replica of a run) learns.

    - `scheme`: how the automata move their probabilities: `paper` (the default:
      Nikolic & Fu's running mean towards the choice of least estimated J),
      `lri` (linear reward-inaction, step `step`, rewarded by the outcomes),
      `pursuit` (towards the choice of least estimated J by a constant step
      `step`, or, with `resolution` N > 0, by steps of 1/(K*N)), `thompson`
      (choices by J sampled from Beta posteriors of the reliabilities; p and q
      then say which choice the current estimates favour). See docs/runtime.md.
    - `valuation`: `production` (the paper's: a production by its own
      terminals) or `task` (by the best whole task it leads to).
    - `propagation`: how a primitive task's R and C come from its actions:
      `expected` (q-weighted means, the default) or `greedy` (those of the
      action of least J; exact ties share equally).
    - `on_failure`: `continue` (default) applies the rest of the task after a
      failed action; `abort` stops the task there.
    - `f_R`, `f_q`, `f_p`: forgetting factors in (0, 1] of the reliability
      estimates (every scheme), the bottom-stage and the top-stage running
      means of the paper scheme (1: none).
    - `step`: in (0, 1], the step of `lri` and `pursuit`.
    - `resolution`: a whole number >= 0, `pursuit`'s discretisation (0: continuous).
    - `detect`: `none` or `page-hinkley`: a change detector on every action's
      outcomes that, when it fires, restarts the statistics of that action and
      the automata that value it; `ph_delta` (>= 0) is the change it tolerates,
      `ph_threshold` (> 0) how much evidence makes it fire.
    - `max_derivation`: most productions a task derivation may use.
    """

    scheme: Scheme = "paper"
    valuation: Valuation = "production"
    propagation: Propagation = "expected"
    on_failure: OnFailure = "continue"
    f_R: float = 1.0
    f_q: float = 1.0
    f_p: float = 1.0
    step: float = 0.1
    resolution: int = 0
    detect: Detect = "none"
    ph_delta: float = 0.1
    ph_threshold: float = 8.0
    max_derivation: int = 10000

    def __post_init__(self) -> None:
        for key, allowed in _CHOICES.items():
            value = getattr(self, key)
            if not isinstance(value, str) or value not in allowed:
                close = difflib.get_close_matches(str(value), allowed, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close and key == "scheme" else ""
                raise OptionsError(f"{key} must be {' or '.join(map(repr, allowed))}, "
                                   f"not {_short(value)}{hint}")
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
        self._number("step", lambda v: 0.0 < v <= 1.0, "in (0, 1]")
        self._number("ph_delta", lambda v: v >= 0.0, ">= 0")
        self._number("ph_threshold", lambda v: v > 0.0, "> 0")
        res = self.resolution
        if isinstance(res, bool) or not isinstance(res, int) or res < 0:
            raise OptionsError(f"resolution must be a whole number >= 0 (0: continuous "
                               f"pursuit), not {_short(res)}")
        md = self.max_derivation
        if isinstance(md, bool) or not isinstance(md, int) or md < 1:
            raise OptionsError(f"max_derivation must be a positive whole number of productions, "
                               f"not {_short(md)}")

    def _number(self, key: str, ok: Any, what: str) -> None:
        value = getattr(self, key)
        try:  # a huge integer read back from a database does not convert to a float
            usable = not isinstance(value, bool) and isinstance(value, int | float) \
                and math.isfinite(value) and ok(value)
        except OverflowError:
            usable = False
        if not usable:
            raise OptionsError(f"{key} must be a number {what}, not {_short(value)}")
        object.__setattr__(self, key, float(value))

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
