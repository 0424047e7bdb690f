"""Learning options: the scheme, how productions are valued, propagation, forgetting, precision.

Options are frozen and validated on construction; `to_dict`/`from_dict`
round-trip them through plain JSON data, so a run (or a learning database)
can record exactly which variant of the semantics produced its numbers. The
defaults are the paper's scheme, exactly.

Every field is described once, by a `Param` in `FIELDS` (its default, its
check, its help and its flag on the command line): the fields of the
learning schemes, valuations, reliability estimators and change detectors
come from their own modules (`hlsa.learning.schemes`, `.valuations`,
`.estimators`, `.detectors`), whose registries also give the names the
`scheme`, `valuation`, `estimates` and `detect` fields accept.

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
from typing import Any, Literal

from ..errors import OptionsError
from .detectors import DETECTORS
from .estimators import ESTIMATORS
from .params import Choice, Number, Param, Whole, short
from .schemes import SCHEMES
from .valuations import VALUATIONS

__all__ = ["FAMILIES", "FIELDS", "SCHEMES", "Options", "param"]

Propagation = Literal["expected", "greedy"]
OnFailure = Literal["continue", "abort"]


#: The families of variants an option names: learning schemes, valuations, reliability
#: estimators, change detectors.
FAMILIES = (SCHEMES, VALUATIONS, ESTIMATORS, DETECTORS)


def _factor(name: str, help: str, flag: str, flag_help: str = "") -> Number:
    return Number(name, 1.0, help, flag=flag, metavar="F", label=f"forgetting factor {name}",
                  low=0.0, high=1.0, low_open=True, verb="lie", flag_help=flag_help)


#: Every field of `Options`, in order: what it is, its default, its check and its flag.
FIELDS: tuple[Param, ...] = (
    Choice("scheme", "paper", "how the automata learn", among=SCHEMES, suggest=True),
    Choice("valuation", "production", "how a production is valued",
           among=VALUATIONS),
    Choice("estimates", "action", "what an action's reliability estimate depends on: "
           "action (one per action, the paper's) or context (one per context of the "
           "episode, shrunk towards the action's)", among=ESTIMATORS, added=True),
    Choice("propagation", "expected", "how a primitive task's R and C come from its actions: "
           "expected (q-weighted means) or greedy (those of its action of least J)",
           among=("expected", "greedy")),
    Choice("on_failure", "continue", "after a failed action: apply the rest of the task "
           "(continue) or stop it (abort)", among=("continue", "abort")),
    _factor("f_R", "forgetting factor of the reliability estimates (every scheme); 1 = none",
            "forgetting", "forgetting factor of the bottom stage (reliabilities and action "
            "probabilities); 1 = none"),
    _factor("f_q", "forgetting factor of the paper scheme's running means of the action "
            "probabilities", "forgetting"),
    _factor("f_p", "forgetting factor of the paper scheme's running means of the production "
            "probabilities (the top stage)", "forgetting-top",
            "forgetting factor of the top stage (production probabilities)"),
    *SCHEMES.parameters(),
    Choice("detect", "none", "a change detector on every action's outcomes",
           among=DETECTORS),
    *DETECTORS.parameters(),
    *VALUATIONS.parameters(),
    *ESTIMATORS.parameters(),
    Whole("max_derivation", 10000, "most productions one task derivation may use",
          minimum=1, what="a positive whole number of productions", metavar="N"),
    Choice("precision", "full", "how the learning state is stored: full (float64 estimates, "
           "probabilities and weights, int64 counters) or compact (float32 and int32: half "
           "the memory; each episode computes in float64 and stores its results rounded to "
           "float32; runs on the compiled engine and the ask/tell learner)",
           among=("full", "compact"), added=True),
)
_BY_NAME = {p.name: p for p in FIELDS}
if len(_BY_NAME) != len(FIELDS):  # a variant's parameter named like another field
    _twice = sorted({p.name for p in FIELDS if sum(q.name == p.name for q in FIELDS) > 1})
    raise OptionsError(f"two option fields are called {', '.join(_twice)}")


class Options:
    """How one learner (or every replica of a run) learns; its fields (from `FIELDS`):"""

    def __post_init__(self) -> None:
        for p in FIELDS:
            object.__setattr__(self, p.name, p.check(getattr(self, p.name)))
        for family in FAMILIES:
            family[getattr(self, family.field)].check(self)  # type: ignore[arg-type]

    def replace(self, **changes: Any) -> Options:
        """A copy with some options changed (validated like the original)."""
        _check_keys(changes)
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready data, every option spelt out."""
        return dataclasses.asdict(self)  # type: ignore[call-overload]

    @classmethod
    def from_dict(cls, data: Any) -> Options:
        """Options from `to_dict` data; missing keys take their defaults."""
        if not isinstance(data, dict):
            raise OptionsError(f"options must be a mapping, not {type(data).__name__}")
        _check_keys(data)
        return cls(**data)


def _build(cls: type) -> type:
    """`cls` as a frozen dataclass with the fields of FIELDS (their metadata: the Param)."""
    cls.__annotations__ = {p.name: p.annotation for p in FIELDS}
    for p in FIELDS:
        setattr(cls, p.name, dataclasses.field(default=p.default, metadata={"param": p}))
    lines = [f"- `{p.name}` (default {p.default!r}): {p.help}" for p in FIELDS]
    cls.__doc__ = f"{cls.__doc__}\n\n" + "\n".join(lines) + "\n"
    return dataclasses.dataclass(frozen=True)(cls)


Options = _build(Options)  # type: ignore[misc]
for _family in FAMILIES:
    _family.fields = dict(_BY_NAME)


def param(name: str) -> Param:
    """The `Param` of the field `name` of `Options`."""
    return _BY_NAME[name]


def _check_keys(data: dict[str, Any]) -> None:
    known = [f.name for f in dataclasses.fields(Options)]  # type: ignore[arg-type]
    for key in data:
        if key not in known:
            folded = [k for k in known if k.lower() == str(key).lower()]
            close = folded or difflib.get_close_matches(str(key), known, n=1)
            hint = f" (did you mean {close[0]}?)" if close else f" (known: {', '.join(known)})"
            raise OptionsError(f"unknown option {short(key)}{hint}")
