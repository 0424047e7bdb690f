"""Learned probabilities for a picture: from a learning database or a run's JSON report.

A learning database (`grammarc run --db`) holds a learner's state: its
production and action probabilities and reliability estimates, per state.
A run report (`grammarc run --format json`) holds their means over replicas
for the conflicting subsets and the actions of the primitives the command
uses; the productions of a nonterminal with one production have probability 1.
Both must belong to the machine being drawn (same states, nonterminals and
productions, and actions), or LearnedError says why not.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .diagram import Values, initial_values
from .errors import GrammarcError

if TYPE_CHECKING:
    from hlsa import Layout

__all__ = ["LearnedError", "values_from_run", "values_from_store"]


class LearnedError(GrammarcError):
    """Learned values that cannot be had, or do not fit the machine."""


def values_from_store(path: str | Path, lay: Layout, command: int,
                      state: int) -> tuple[Values, str]:
    """The learner's values in a state, and the command the database learned."""
    from hlsa import StoreError
    from hlsa.durable.store import Store

    try:
        with Store.read(path) as store:
            info, learned, episodes = store.info, store.state(), store.episodes
    except StoreError as exc:
        raise LearnedError(str(exc)) from None
    if info.machine.sha256() != lay.machine.sha256():
        raise LearnedError(f"{path} learned another machine ({info.machine.name}) than the one "
                           f"drawn ({lay.machine.name}): give the machine the run was started "
                           "with")
    s = state
    origin = (f"learned in {episodes:,} episodes "
              f"({int(learned.episodes[s, 0]):,} in this state), {Path(path).name}")
    vals = Values(lay.states[s], tuple(float(v) for v in learned.p[s, :, 0]),
                  tuple(float(v) for v in learned.q[s, :, 0]),
                  tuple(float(v) for v in learned.R[s, :, 0]), origin)
    return vals, info.command


def values_from_run(path: str | Path, lay: Layout, command: str | None,
                    state: int) -> tuple[Values, str]:
    """The mean values over the run's replicas in a state, and the run's command."""
    p = Path(path)
    try:
        data = json.loads(p.read_bytes())
    except OSError as exc:
        raise LearnedError(f"cannot read {path}: {exc.strerror}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise LearnedError(f"{path} is not a run report (JSON): {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("final"), dict) or not isinstance(
            data.get("command"), str):
        raise LearnedError(f"{path} is not a run report: no `command` and `final` "
                           "(write one with `grammarc run ... --format json`)")
    run_command = data["command"]
    if command is not None and command != run_command:
        raise LearnedError(f"{path} learned command {run_command}, not {command}")
    try:
        c = lay.command_index(run_command)
    except Exception:
        raise LearnedError(f"{path} learned command {run_command}, which machine "
                           f"{lay.machine.name} does not have") from None
    name = lay.states[state]
    final = data["final"]
    if set(final) != set(lay.states):
        raise LearnedError(f"{path} has the states {', '.join(final)}, the machine "
                           f"{', '.join(lay.states)}")
    here = final[name]
    base = initial_values(lay, state)
    prod = list(base.production)  # subsets the report leaves out keep their initial values
    action = list(base.action)
    reliability = list(base.reliability)
    by_text: dict[tuple[str, str], list[int]] = {}
    for x in lay.command_nonterminals[c]:
        for i in lay.nonterminal_productions[x]:
            by_text.setdefault((lay.nonterminals[x], lay.production_text[i]), []).append(i)
    for x_name, subset in _table(here, "productions", path).items():
        for text, v in _table({"_": subset}, "_", path).items():
            ids = by_text.get((x_name, text))
            if not ids:
                raise LearnedError(f"{path}: the production `{text}` is not in command "
                                   f"{run_command} of machine {lay.machine.name}")
            for i in ids:
                prod[i] = _unit(v, path) / len(ids)
    for acts in _table(here, "actions", path).values():
        for a_name, v in _table({"_": acts}, "_", path).items():
            action[_action(lay, a_name, path)] = _unit(v, path)
    for a_name, v in _table(here, "reliability", path).items():
        reliability[_action(lay, a_name, path)] = _unit(v, path)
    episodes, replicas = data.get("episodes"), data.get("replicas")
    origin = "learned"
    if isinstance(episodes, int) and isinstance(replicas, int):
        origin += (f" in {episodes:,} episodes, mean of {replicas:,} replicas" if replicas > 1
                   else f" in {episodes:,} episodes")
    origin += f", {p.name}"
    return Values(name, tuple(prod), tuple(action), tuple(reliability), origin), run_command


def _table(data: Any, key: str, path: str | Path) -> dict[str, Any]:
    value = data.get(key, {}) if isinstance(data, dict) else None
    if not isinstance(value, dict):
        raise LearnedError(f"{path} is not a run report: `{key}` is not an object")
    return value


def _unit(v: Any, path: str | Path) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not 0 <= v <= 1 or not (
            math.isfinite(v)):  # in [0, 1] first: an integer beyond any float is not
        shown = repr(v) if len(repr(v)) <= 40 else repr(v)[:37] + "..."
        raise LearnedError(f"{path}: {shown} is not a probability")
    return float(v)


def _action(lay: Layout, name: str, path: str | Path) -> int:
    try:
        return lay.actions.index(name)
    except ValueError:
        raise LearnedError(f"{path}: action {name} is not in machine {lay.machine.name}") from None
