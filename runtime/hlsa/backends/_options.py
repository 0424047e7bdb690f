"""Reading backend options that arrive as strings (`--backend-arg key=value`) or Python values.

Every reader names the backend and the option in its error, so that a bad
command line says which `--backend-arg` to fix.
"""

from __future__ import annotations

import importlib
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import BackendError

__all__ = ["as_bool", "as_float", "as_int", "as_json", "as_str", "is_attr_spec", "load_attr",
           "resolve_object"]

_ATTR = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")


def _bad(backend: str, key: str, value: Any, want: str) -> BackendError:
    return BackendError(f"{backend} backend: option {key}={value!r} is not {want}")


def as_str(backend: str, key: str, value: Any) -> str:
    """A non-empty string."""
    if isinstance(value, Path):
        value = str(value)
    if not isinstance(value, str) or not value:
        raise _bad(backend, key, value, "a non-empty string")
    return value


def as_float(backend: str, key: str, value: Any, *, positive: bool = False) -> float:
    """A finite number (a string is parsed); with `positive`, above 0."""
    if isinstance(value, bool):
        raise _bad(backend, key, value, "a number")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise _bad(backend, key, value, "a number") from None
    if not math.isfinite(x) or (positive and x <= 0.0):
        raise _bad(backend, key, value, "a positive number" if positive else "a finite number")
    return x


def as_int(backend: str, key: str, value: Any, *, minimum: int | None = None) -> int:
    """A whole number (a string is parsed), at least `minimum` when given."""
    given = value
    if isinstance(value, bool):
        raise _bad(backend, key, given, "a whole number")
    if isinstance(value, str):
        try:
            value = int(value.strip())
        except ValueError:
            raise _bad(backend, key, given, "a whole number") from None
    if isinstance(value, np.integer):
        value = int(value)
    if not isinstance(value, int):
        raise _bad(backend, key, given, "a whole number")
    if minimum is not None and value < minimum:
        raise _bad(backend, key, given, f"a whole number of at least {minimum}")
    return value


_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}


def as_bool(backend: str, key: str, value: Any) -> bool:
    """A boolean, or one of the strings true/false, yes/no, on/off, 1/0."""
    if isinstance(value, bool):
        return value
    if isinstance(value, str):
        low = value.strip().lower()
        if low in _TRUE:
            return True
        if low in _FALSE:
            return False
    raise _bad(backend, key, value, "true or false")


def as_json(backend: str, key: str, value: Any) -> Any:
    """A Python value as it is; a string parsed as JSON, or read from a `.json` file."""
    if not isinstance(value, str | Path):
        return value
    text = str(value)
    if text.endswith(".json") and not text.lstrip().startswith(("{", "[")):
        try:
            text = Path(text).read_text(encoding="utf-8")
        except OSError as exc:
            raise BackendError(f"{backend} backend: option {key}: cannot read {value}: "
                               f"{exc.strerror}") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise BackendError(f"{backend} backend: option {key}: not valid JSON ({exc.msg} at "
                           f"character {exc.pos})") from None


def load_attr(backend: str, key: str, spec: str) -> Any:
    """The object named `package.module:attr` (attr may be dotted)."""
    module, sep, attr = spec.partition(":")
    if not sep or not module or not _ATTR.match(attr):
        raise BackendError(f"{backend} backend: option {key}={spec!r} must name an object as "
                           f"package.module:attribute")
    try:
        obj: Any = importlib.import_module(module)
    except ImportError as exc:
        raise BackendError(f"{backend} backend: option {key}: cannot import module "
                           f"{module!r}: {exc}") from None
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise BackendError(f"{backend} backend: option {key}: module {module!r} has no "
                               f"{attr!r}") from None
    return obj


def resolve_object(backend: str, key: str, value: Any) -> Any:
    """`value` itself, or the object a `module:attr` string names."""
    if isinstance(value, str):
        return load_attr(backend, key, value)
    return value


def is_attr_spec(text: str) -> bool:
    """True when `text` looks like `package.module:attr` (not, say, a Gymnasium env id)."""
    module, sep, attr = text.partition(":")
    return bool(sep and module and _ATTR.match(attr))
