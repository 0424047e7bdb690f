"""Finding a backend by name, lazily: the built-in table, then entry points, then `module:attr`.

A backend is a factory `make(machine, **options) -> Environment`, where the
options are the `--backend-arg key=value` strings of the command line (or
keyword arguments from Python). Nothing is imported until a backend is asked
for, so an unused optional backend (Gymnasium) costs nothing and needs nothing.

Third-party packages add backends under the entry-point group `hlsa.backends`:

    [project.entry-points."hlsa.backends"]
    my_robot = "my_package.env:make"
"""

from __future__ import annotations

import difflib
import importlib
import inspect
from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any

from ..errors import BackendError
from ..model.machine import Machine
from .base import Environment

__all__ = ["BUILTIN", "ENTRY_POINT_GROUP", "available", "create", "find"]

ENTRY_POINT_GROUP = "hlsa.backends"
#: Built-in backends: name -> "module:factory" (imported only when used).
BUILTIN: dict[str, str] = {
    "simulator": "hlsa.backends.simulator:make",
    "python": "hlsa.backends.python:make",
    "gymnasium": "hlsa.backends.gym:make",
    "process": "hlsa.backends.process:make_process",
    "tcp": "hlsa.backends.process:make_tcp",
    "cell": "hlsa.cell.backend:make",
}

Factory = Callable[..., Environment]


def available() -> list[str]:
    """Names of the built-in backends and of those installed under the entry-point group."""
    names = set(BUILTIN)
    names.update(ep.name for ep in entry_points(group=ENTRY_POINT_GROUP))
    return sorted(names)


def find(name: str) -> Factory:
    """The factory of backend `name` (built-in, entry point, or `module:attr`)."""
    target = BUILTIN.get(name)
    if target is None:
        for ep in entry_points(group=ENTRY_POINT_GROUP):
            if ep.name == name:
                try:
                    return ep.load()  # type: ignore[no-any-return]
                except Exception as exc:
                    raise BackendError(f"backend {name!r} (entry point {ep.value}) cannot be "
                                       f"loaded: {type(exc).__name__}: {exc}") from None
        if ":" not in name:
            near = difflib.get_close_matches(name, available(), n=1)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            raise BackendError(f"unknown backend {name!r}{hint} (backends: "
                               f"{', '.join(available())}, or module:attr)")
        target = name
    module, _, attr = target.partition(":")
    try:
        mod = importlib.import_module(module)
    except ImportError as exc:
        if module.startswith("hlsa.backends.gym"):
            raise BackendError("the gymnasium backend needs Gymnasium: "
                               "pip install 'grammarc[gym]'") from None
        raise BackendError(f"backend {name!r}: cannot import module {module!r}: {exc}") from None
    obj: Any = mod
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise BackendError(f"backend {name!r}: module {module!r} has no {attr!r}") from None
    if not callable(obj):
        raise BackendError(f"backend {name!r}: {target} is not callable (a backend is a "
                           "factory make(machine, **options) -> environment)")
    return obj  # type: ignore[no-any-return]


def create(name: str, machine: Machine, options: dict[str, Any] | None = None) -> Environment:
    """Make the environment of backend `name` for `machine` with the given options.

    Options the factory does not take are refused before it is called, with
    the options it does take and the nearest one.
    """
    factory = find(name)
    opts = dict(options or {})
    _check_options(name, factory, opts)
    env = factory(machine, **opts)
    missing = [m for m in ("observe", "execute", "close") if not callable(getattr(env, m, None))]
    if missing:
        raise BackendError(f"backend {name!r} made a {type(env).__name__}, which lacks "
                           f"{', '.join(missing)} (see hlsa.backends.Environment)")
    return env


def _check_options(name: str, factory: Factory, options: dict[str, Any]) -> None:
    """Refuse option names the factory's signature does not accept (when it can be read)."""
    try:
        sig = inspect.signature(factory)
    except (TypeError, ValueError):
        return
    params = list(sig.parameters.values())
    if any(p.kind is p.VAR_KEYWORD for p in params):
        return
    known = [p.name for p in params[1:] if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
    for key in options:
        if key not in known:
            near = difflib.get_close_matches(key, known, n=1)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            raise BackendError(f"backend {name!r} has no option {key!r}{hint} (its options: "
                               f"{', '.join(known) or 'none'})")
    required = [p.name for p in params[1:] if p.default is p.empty
                and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and p.name not in options]
    if required:
        raise BackendError(f"backend {name!r} needs the option{'s' if len(required) > 1 else ''} "
                           f"{', '.join(required)} (--backend-arg {required[0]}=...)")
