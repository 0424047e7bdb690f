"""The rows of a learning database, read as untrusted data.

A learning database is a user's file like any other: it may be truncated, hit
by a bit flip, or edited by hand. Every cell is read through a check of its
SQLite type, its encoding and its value, and anything wrong raises
`StoreDamagedError` naming the table, the row and the column. Nothing is
allocated from a size a cell claims, and JSON that nests too deeply or holds
an integer too long to read is reported like any other damage. The
connection must return text as bytes (`text_factory = bytes`), so that text
that is not UTF-8 is found here rather than deep inside sqlite3.
"""

from __future__ import annotations

import json
import math
import sqlite3
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import MachineError, OptionsError, StoreDamagedError, short
from ..learning.options import Options
from ..model.layout import Layout
from ..model.machine import Machine

__all__ = [
    "Bad",
    "LogEntry",
    "Snapshot",
    "StoreInfo",
    "damaged",
    "episode_rows",
    "meta_values",
    "place",
    "run_rows",
    "snapshot_row",
    "store_info",
    "table_names",
]

_ADVICE = "it was not changed; restore it from a copy, or use another database file"


class Bad(Exception):
    """A problem with one cell (or row), before the table and row are known."""

    def __init__(self, column: str | None, problem: str) -> None:
        super().__init__(problem)
        self.column, self.problem = column, problem


def damaged(path: Path, table: str | None, row: str | None, column: str | None,
            problem: str, advice: str = _ADVICE) -> StoreDamagedError:
    """`FILE is damaged: table T, row R, column C: problem; advice`."""
    where = ", ".join(x for x in (table and f"table {table}", row and f"row {row}",
                                  column and f"column {column}") if x)
    return StoreDamagedError(f"{path} is damaged: {where + ': ' if where else ''}{problem}; "
                             f"{advice}", table=table, row=row, column=column,
                             problem=problem)


def place(exc: StoreDamagedError) -> str:
    """`table T, row R, column C: problem` (for lists of problems)."""
    where = ", ".join(x for x in (exc.table and f"table {exc.table}",
                                  exc.row and f"row {exc.row}",
                                  exc.column and f"column {exc.column}") if x)
    return f"{where}: {exc.problem}" if where else exc.problem


# -- cells ----------------------------------------------------------------------------------

def _text(value: Any, kind: str, column: str) -> str:
    kind = _k(kind)
    if kind != "text" or not isinstance(value, bytes):
        raise Bad(column, f"holds {_kind(kind)}, not text")
    try:
        return value.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise Bad(column, f"text that is not UTF-8 (byte 0x{value[exc.start]:02x} at byte "
                          f"{exc.start})") from None


def _json(value: Any, kind: str, column: str) -> Any:
    text = _text(value, kind, column)
    try:
        return json.loads(text)
    except RecursionError:
        raise Bad(column, "JSON nested too deeply") from None
    except json.JSONDecodeError as exc:
        raise Bad(column, f"not JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})") \
            from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        raise Bad(column, f"JSON that cannot be read ({str(exc)[:80]})") from None


def _integer(value: Any, kind: str, column: str, minimum: int = 0) -> int:
    kind = _k(kind)
    if kind != "integer" or type(value) is not int:
        raise Bad(column, f"holds {_kind(kind)}, not a whole number")
    if value < minimum:
        raise Bad(column, f"{value} is below {minimum}")
    return value


def _real(value: Any, kind: str, column: str) -> float:
    kind = _k(kind)
    if kind not in ("real", "integer") or type(value) not in (int, float):
        raise Bad(column, f"holds {_kind(kind)}, not a number")
    try:
        x = float(value)
    except OverflowError:  # an integer beyond any float
        raise Bad(column, f"{short(value)} is not a finite number of seconds") from None
    if not math.isfinite(x) or x < 0:
        raise Bad(column, f"{x!r} is not a finite number of seconds")
    return x


def _blob(value: Any, kind: str, column: str) -> bytes:
    kind = _k(kind)
    if kind != "blob" or not isinstance(value, bytes):
        raise Bad(column, f"holds {_kind(kind)}, not bytes (a blob)")
    return value


def _k(kind: Any) -> str:
    """A `typeof()` result (bytes, with text_factory = bytes) as text."""
    return kind.decode("ascii", "replace") if isinstance(kind, bytes) else str(kind)


def _kind(kind: str) -> str:
    return {"null": "NULL", "integer": "an integer", "real": "a real number", "text": "text",
            "blob": "a blob"}.get(kind, kind)


def _describe(x: Any) -> str:
    text = json.dumps(x, ensure_ascii=True, default=str) if not isinstance(x, str) else repr(x)
    return text if len(text) <= 60 else text[:57] + "..."


# -- tables -------------------------------------------------------------------------------

def table_names(conn: sqlite3.Connection) -> set[str]:
    """The tables (a name that is not UTF-8 is shown with U+FFFD: it is nobody's table)."""
    rows = conn.execute("SELECT CAST(name AS BLOB) FROM sqlite_master "
                        "WHERE type = 'table'").fetchall()
    return {bytes(r[0] or b"").decode("utf-8", "replace") for r in rows}


def meta_values(conn: sqlite3.Connection, path: Path) -> dict[str, Any]:
    """Every `meta` row, its value read as JSON."""
    out: dict[str, Any] = {}
    for n, (key, kkind, value, vkind) in enumerate(conn.execute(
            "SELECT key, typeof(key), value, typeof(value) FROM meta ORDER BY rowid")):
        try:
            name = _text(key, kkind, "key")
        except Bad as bad:
            raise damaged(path, "meta", f"{n + 1}", bad.column, bad.problem) from None
        try:
            out[name] = _json(value, vkind, "value")
        except Bad as bad:
            raise damaged(path, "meta", f"{name!r}", bad.column, bad.problem) from None
    return out


@dataclass(frozen=True)
class StoreInfo:
    """What a learning database says about its run."""

    path: str
    version: int
    machine: Machine
    machine_sha256: str
    command: str
    options: Options
    seed: int
    backend: str
    backend_options: dict[str, Any]
    created: str
    hlsa_version: str


def store_info(path: Path, meta: dict[str, Any]) -> StoreInfo:
    """The run a database records, every meta value checked (StoreDamagedError)."""
    def bad(key: str, problem: str) -> StoreDamagedError:
        return damaged(path, "meta", repr(key), "value", problem)

    def get(key: str, kind: type | tuple[type, ...], what: str) -> Any:
        if key not in meta:
            raise damaged(path, "meta", None, None, f"no row {key!r}")
        value = meta[key]
        if not isinstance(value, kind) or isinstance(value, bool):
            raise bad(key, f"{_describe(value)} is not {what}")
        return value

    try:
        machine = Machine.from_data(get("machine", dict, "a machine (a JSON object)"),
                                    name="the machine")
    except MachineError as exc:
        raise bad("machine", str(exc)) from None
    except RecursionError:
        raise bad("machine", "nested too deeply") from None
    sha = get("machine_sha256", str, "a sha256 (text)")
    if sha != machine.sha256():
        raise bad("machine_sha256", f"{sha[:16]}... is not the sha256 of the stored machine "
                                    f"({machine.sha256()[:16]}...): one of them was changed")
    command = get("command", str, "a command name (text)")
    if command not in {c.name for c in machine.commands}:
        raise bad("command", f"the stored machine has no command {_describe(command)}")
    try:
        options = Options.from_dict(get("options", dict, "learning options (a JSON object)"))
    except OptionsError as exc:
        raise bad("options", str(exc)) from None
    seed = get("seed", int, "a seed (a whole number)")
    if seed < 0:
        raise bad("seed", f"{seed} is negative")
    backend_options = meta.get("backend_options") or {}
    if not isinstance(backend_options, dict):
        raise bad("backend_options", f"{_describe(backend_options)} is not a JSON object")
    for key in ("created", "hlsa_version"):
        if not isinstance(meta.get(key, ""), str):
            raise bad(key, f"{_describe(meta[key])} is not text")
    return StoreInfo(path=str(path), version=int(meta["version"]), machine=machine,
                     machine_sha256=sha, command=command, options=options, seed=seed,
                     backend=get("backend", str, "a backend name (text)"),
                     backend_options=backend_options, created=str(meta.get("created", "")),
                     hlsa_version=str(meta.get("hlsa_version", "")))


@dataclass(frozen=True)
class Snapshot:
    """The `snapshot` row: the learner after its last completed episode."""

    episodes: int
    state: bytes
    rng: Any
    environment: Any


def snapshot_row(conn: sqlite3.Connection, path: Path) -> Snapshot | None:
    """The one `snapshot` row, every cell checked (None when no episode was committed)."""
    rows = conn.execute("SELECT id, episodes, typeof(episodes), state, typeof(state), rng, "
                        "typeof(rng), environment, typeof(environment) FROM snapshot "
                        "LIMIT 2").fetchall()
    if not rows:
        return None
    if len(rows) > 1 or rows[0][0] != 1:
        raise damaged(path, "snapshot", None, None, "it must hold exactly one row, with id 1")
    _, ep, ep_kind, state, state_kind, rng, rng_kind, env, env_kind = rows[0]
    try:
        return Snapshot(episodes=_integer(ep, ep_kind, "episodes"),
                        state=_blob(state, state_kind, "state"),
                        rng=_json(rng, rng_kind, "rng"),
                        environment=None if _k(env_kind) == "null"
                        else _json(env, env_kind, "environment"))
    except Bad as bad:
        raise damaged(path, "snapshot", "1", bad.column, bad.problem) from None


@dataclass(frozen=True)
class LogEntry:
    """One completed episode as the log keeps it."""

    episode: int
    believed: str
    reported: str | None
    true_state: str | None
    task: tuple[str, ...]
    derivation: tuple[str, ...]
    actions: tuple[str, ...]
    outcomes: tuple[bool, ...]
    aborted: bool
    action_costs: dict[str, float]
    production_costs: dict[str, dict[str, float]]
    wall_time: float
    finished: str

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready data (what `grammarc log --format json` prints)."""
        return {"episode": self.episode, "believed": self.believed, "reported": self.reported,
                "true_state": self.true_state, "task": list(self.task),
                "derivation": list(self.derivation), "actions": list(self.actions),
                "outcomes": list(self.outcomes), "aborted": self.aborted,
                "action_costs": dict(self.action_costs),
                "production_costs": {k: dict(v) for k, v in self.production_costs.items()},
                "wall_time": self.wall_time, "finished": self.finished}


_LOG = ("idx", "believed", "reported", "true_state", "task", "derivation", "actions",
        "outcomes", "aborted", "action_costs", "production_costs", "wall_time", "finished")
#: Columns of the log, each with its SQLite type, for a checked read.
LOG_SELECT = ", ".join(f"{c}, typeof({c})" for c in _LOG)


def episode_rows(rows: Iterator[tuple[Any, ...]] | list[tuple[Any, ...]], path: Path,
                 layout: Layout) -> Iterator[LogEntry]:
    """Log entries of rows selected with LOG_SELECT, each checked against the machine."""
    states, actions = set(layout.states), set(layout.actions)
    primitives = set(layout.primitives)
    for row in rows:
        try:
            yield _entry(row, states, actions, primitives)
        except Bad as bad:
            idx = row[0] if type(row[0]) is int else "?"
            raise damaged(path, "episodes", f"idx={idx}", bad.column, bad.problem) from None


def _entry(row: tuple[Any, ...], states: set[str], actions: set[str],
           primitives: set[str]) -> LogEntry:
    cells = {c: (row[2 * i], row[2 * i + 1]) for i, c in enumerate(_LOG)}

    def state(column: str, optional: bool, known: set[str] | None) -> str | None:
        value, kind = cells[column]
        if optional and _k(kind) == "null":
            return None
        name = _text(value, kind, column)
        if known is not None and name not in known:
            raise Bad(column, f"{_describe(name)} is not a state of the machine")
        return name

    def names(column: str, known: set[str] | None) -> tuple[str, ...]:
        data = _json(*cells[column], column)
        if not isinstance(data, list) or not all(isinstance(x, str) for x in data):
            raise Bad(column, f"{_describe(data)} is not a list of names")
        if known is not None and not set(data) <= known:
            odd = next(x for x in data if x not in known)
            raise Bad(column, f"{_describe(odd)} is not one of the machine's")
        return tuple(data)

    def costs(column: str, nested: bool) -> dict[str, Any]:
        data = _json(*cells[column], column)
        groups = data.values() if nested and isinstance(data, dict) else [data]
        if not isinstance(data, dict) or not all(
                isinstance(g, dict) and all(isinstance(k, str) and _finite(v)
                                            for k, v in g.items()) for g in groups):
            raise Bad(column, f"{_describe(data)} is not "
                              + ("a JSON object of JSON objects of finite numbers" if nested
                                 else "a JSON object of finite numbers"))
        return data  # type: ignore[no-any-return]

    idx = _integer(*cells["idx"], "idx")
    acts = names("actions", actions)
    outcomes = _json(*cells["outcomes"], "outcomes")
    if not isinstance(outcomes, list) or not all(type(o) is bool for o in outcomes):
        raise Bad("outcomes", f"{_describe(outcomes)} is not a list of true and false")
    if len(outcomes) != len(acts):
        raise Bad("outcomes", f"{len(outcomes)} outcomes for {len(acts)} actions")
    aborted = _integer(*cells["aborted"], "aborted")
    if aborted > 1:
        raise Bad("aborted", f"{aborted} is neither 0 nor 1")
    believed = state("believed", False, states)
    assert believed is not None
    return LogEntry(idx, believed, state("reported", True, states),
                    state("true_state", True, None), names("task", primitives),
                    names("derivation", None), acts, tuple(outcomes), bool(aborted),
                    costs("action_costs", False), costs("production_costs", True),
                    _real(*cells["wall_time"], "wall_time"),
                    _text(*cells["finished"], "finished"))


def _finite(x: Any) -> bool:
    """A JSON number that is a finite float (an integer beyond any float is not)."""
    try:
        return type(x) in (int, float) and math.isfinite(x)
    except OverflowError:
        return False


def run_rows(conn: sqlite3.Connection, path: Path) -> list[dict[str, Any]]:
    """Every `runs` row, checked."""
    out = []
    for row in conn.execute("SELECT id, started, typeof(started), episodes_at_start, "
                            "typeof(episodes_at_start), backend_options, "
                            "typeof(backend_options), note, typeof(note) FROM runs ORDER BY id"):
        rid, started, sk, eps, ek, bopts, bk, note, nk = row
        try:
            options = _json(bopts, bk, "backend_options")
            if not isinstance(options, dict):
                raise Bad("backend_options", f"{_describe(options)} is not a JSON object")
            out.append({"started": _text(started, sk, "started"),
                        "episodes_at_start": _integer(eps, ek, "episodes_at_start"),
                        "backend_options": options, "note": _text(note, nk, "note")})
        except Bad as bad:
            raise damaged(path, "runs", f"id={rid}", bad.column, bad.problem) from None
    return out
