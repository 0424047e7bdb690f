"""A study's results database: one SQLite row per finished point, written as it finishes.

The file (WAL journal, `synchronous=FULL`) holds what the study is (its
definition and identity, in `meta`) and a row per point: done (its metric
values) or failed (its error), each written in one transaction, so that a
study killed at any moment keeps every point finished before, and a rerun
computes only the others (and the failed ones again). A database of another
study (another machine, scenario, grid, seeds, metrics, ...) is refused and
left as it is; so is a file that is not a study database. One study at a
time: it holds an exclusive lock on the side file `FILE.lock` while open
(a refused file gets none left beside it).

The file is read as untrusted data (a disk can truncate it, a bit can flip,
someone can edit it): every cell of `meta` and `points` is checked (its
SQLite type, UTF-8, JSON, the structure and finite values of a point's
result, every metric there, the point among the study's), SQLite checks the
pages, and anything wrong raises `StudyDamagedError` naming the table, the
row and the column; `open` checks it all before it writes anything.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import re
import sqlite3
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._sqlite import problem_of
from .._version import __version__
from ..errors import StudyDamagedError, StudyError, StudyRefusedError, short

if TYPE_CHECKING:
    from .metrics import Metric
    from .points import Point

__all__ = ["FORMAT", "VERSION", "PointRecord", "StudyStore"]

FORMAT = "hlsa-study-db"
VERSION = 1
#: `PRAGMA application_id` of a study database ("HLSS").
APPLICATION_ID = 0x484C5353

_SCHEMA = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE points (
    key TEXT PRIMARY KEY,
    idx INTEGER NOT NULL,
    config TEXT NOT NULL,
    scenario INTEGER NOT NULL,
    seed INTEGER NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('done', 'failed')),
    result TEXT,
    error TEXT,
    attempts INTEGER NOT NULL,
    tasks INTEGER NOT NULL,
    seconds REAL NOT NULL,
    finished TEXT NOT NULL
);
"""


@dataclass(frozen=True)
class PointRecord:
    """A finished point: its metric values (done) or its error (failed)."""

    key: str
    index: int
    config: str
    scenario: int
    seed: int
    status: str
    values: dict[str, dict[str, Any]] | None
    error: str | None
    attempts: int
    tasks: int
    #: Compute time of its tasks, summed (seconds).
    seconds: float

    @property
    def done(self) -> bool:
        return self.status == "done"


def dumps(data: Any) -> str:
    """Canonical compact JSON (no NaN)."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=False,
                      allow_nan=False)


def now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds").replace("+00:00", "Z")


def _names(path: Path, fd: int) -> bool:
    """Whether `path` still names the open file `fd` (not removed or replaced since)."""
    try:
        a, b = os.stat(path), os.fstat(fd)
    except OSError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


class _Lock:
    """An exclusive advisory lock on `FILE.lock`, dropped by the OS if the process dies."""

    def __init__(self, db: Path) -> None:
        self.path = path = db.with_name(db.name + ".lock")
        for _ in range(100):  # a lock file removed while we locked it is not a lock: again
            #: Whether this lock made the lock file (so that a refused database leaves none).
            self.made = not path.exists()
            try:
                self.fd: int | None = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise StudyError(f"{db}: cannot create the lock file {path.name}: "
                                 f"{exc.strerror}") from None
            self._take(db)
            if _names(path, self.fd):
                break
            self.release()
        else:
            raise StudyError(f"{db}: its lock file {self.path.name} keeps being removed by "
                             f"another program")
        os.ftruncate(self.fd, 0)
        os.write(self.fd, str(os.getpid()).encode("ascii"))

    def _take(self, db: Path) -> None:
        assert self.fd is not None
        try:
            import fcntl

            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:  # pragma: no cover - Windows
            import msvcrt

            try:
                msvcrt.locking(self.fd, msvcrt.LK_NBLCK, 1)  # type: ignore[attr-defined]
            except OSError:
                self._busy(db)
        except OSError:
            self._busy(db)

    def _busy(self, db: Path) -> None:
        assert self.fd is not None
        os.lseek(self.fd, 0, os.SEEK_SET)
        text = os.read(self.fd, 32).decode("ascii", "replace").strip()
        os.close(self.fd)
        self.fd = None
        holder = f" (process {text})" if text.isdigit() else ""
        raise StudyError(f"{db} is in use by another study{holder}: wait for it to finish "
                         f"or stop it")

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None

    def discard(self) -> None:
        """Release, and remove the lock file if this lock made it."""
        if self.made and self.fd is not None:
            with suppress(OSError):
                self.path.unlink()
        self.release()


def _put_back(p: Path, was_empty: bool) -> None:
    """The database file as it was before `open` made it (none, or empty), without SQLite's
    side files."""
    with suppress(OSError):
        if was_empty:
            os.truncate(p, 0)
        else:
            p.unlink()
    for suffix in ("-wal", "-shm"):
        with suppress(OSError):
            p.with_name(p.name + suffix).unlink()


@contextmanager
def _sqlite(path: Path) -> Iterator[None]:
    """sqlite3 errors as StudyErrors that name the file: the file system's problems (busy,
    no access, disk full) as StudyError; a file that is not SQLite as StudyRefusedError;
    everything else SQLite says about the file (malformed, a table or column missing) as
    StudyDamagedError."""
    try:
        yield
    except UnicodeDecodeError:  # sqlite3 could not decode SQLite's message (damaged names)
        raise _damaged(path, "sqlite_master", None, None,
                       "SQLite's own record of the tables is damaged") from None
    except sqlite3.DatabaseError as exc:
        msg = str(exc)
        kind = problem_of(exc)
        if kind == "busy":
            raise StudyError(f"{path} is busy (another program holds it): {msg}") from None
        if kind == "file system":
            raise StudyError(f"{path}: cannot use the study database: {msg}") from None
        if kind == "not a database":
            raise StudyRefusedError(f"{path} is not a study database ({msg}); it was not "
                                    f"changed: use another database file") from None
        raise _damaged(path, None, None, None, f"SQLite says: {msg}") from None


class StudyStore:
    """An open study database (make one with `StudyStore.open`; close it after)."""

    def __init__(self, conn: sqlite3.Connection, path: Path, lock: _Lock,
                 made: bool = False, was_empty: bool = False) -> None:
        self._conn, self.path, self._lock = conn, path, lock
        #: Whether `open` made this database (from no file, or an empty one), and the
        #: points written since.
        self.made, self.was_empty, self.written = made, was_empty, 0

    @classmethod
    def open(cls, path: str | Path, identity: dict[str, Any], definition: dict[str, Any],
             *, points: Sequence[Point] | None = None,
             metrics: Sequence[Metric] | None = None) -> StudyStore:
        """Open or create the database of the study with this identity; StudyRefusedError
        if it holds another study or is not a study database, StudyDamagedError if it is
        damaged (checked with the study's `points` and `metrics` as `records` does, when
        given). A refused file is left unchanged, and no lock file or new file remains."""
        p = Path(path)
        if p.is_dir():
            raise StudyError(f"{p} is a directory, not a study database")
        if not p.parent.exists():
            raise StudyError(f"cannot create {p}: folder {p.parent} does not exist")
        lock = _Lock(p)
        existed = p.exists()
        if existed and p.with_name(p.name + "-wal").exists():
            try:  # a killed study's journal: judged read-only, so a refusal changes no byte
                _look(p, identity, points, metrics)
            except BaseException:
                lock.discard()
                raise
        was_empty = existed and p.stat().st_size == 0  # a new study, put back empty on failure
        conn = None
        try:
            with _sqlite(p):
                conn = sqlite3.connect(str(p), timeout=10.0, isolation_level=None)
                conn.text_factory = bytes  # text is decoded, and checked, here
                tables = {_str(r[0]) for r in conn.execute(
                    "SELECT CAST(name AS BLOB) FROM sqlite_master WHERE type = 'table'")}
                if tables:  # everything is read, and checked, before anything is written
                    _refuse_other(p, conn, tables, identity)
                    _read_records(conn, p, points, metrics)  # first: it says where
                    _check_sound(conn, p)
                mode = _str(conn.execute("PRAGMA journal_mode=WAL").fetchone()[0])
                if mode.lower() != "wal":
                    raise StudyError(f"{p}: SQLite cannot use its WAL journal here (journal "
                                     f"mode {mode}); use a local file system")
                conn.execute("PRAGMA synchronous=FULL")
                if not tables:
                    conn.execute("BEGIN IMMEDIATE")
                    for stmt in _SCHEMA.split(";"):
                        if stmt.strip():
                            conn.execute(stmt)
                    meta = {"format": FORMAT, "version": str(VERSION),
                            "identity": dumps(identity), "definition": dumps(definition),
                            "created": now(), "hlsa_version": __version__}
                    conn.executemany("INSERT INTO meta (key, value) VALUES (?, ?)",
                                     meta.items())
                    conn.execute(f"PRAGMA application_id = {APPLICATION_ID}")
                    conn.execute("COMMIT")
            return cls(conn, p, lock, made=not existed or was_empty, was_empty=was_empty)
        except BaseException:
            if conn is not None:
                if conn.in_transaction:
                    conn.execute("ROLLBACK")
                conn.close()
            if not existed or was_empty:  # the file this call made, and SQLite's side files
                _put_back(p, was_empty)
            lock.discard()
            raise

    def close(self) -> None:
        try:
            self._conn.close()
        finally:
            self._lock.release()

    def abandon(self) -> bool:
        """Close; if `open` made the file and no point was written, remove it with SQLite's
        side files (a study that failed before its first point leaves nothing). True if
        so."""
        empty = self.made and not self.written
        try:
            self._conn.close()
            if empty:
                _put_back(self.path, self.was_empty)
        finally:
            if empty:
                self._lock.discard()  # its lock file too, if this run made it
            else:
                self._lock.release()
        return empty

    def __enter__(self) -> StudyStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def records(self, points: Sequence[Point] | None = None,
                metrics: Sequence[Metric] | None = None) -> list[PointRecord]:
        """Every finished point (done or failed), in point order, each cell checked
        (StudyDamagedError); with the study's `points` and `metrics`, also that each row is
        one of its points and holds a value of each metric, and nothing else."""
        return _read_records(self._conn, self.path, points, metrics)

    def put(self, record: PointRecord) -> None:
        """Write a finished point (replacing an earlier failure of it), atomically."""
        with _sqlite(self.path):
            self._conn.execute(
                "INSERT OR REPLACE INTO points (key, idx, config, scenario, seed, status, "
                "result, error, attempts, tasks, seconds, finished) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (record.key, record.index, record.config, record.scenario, record.seed,
                 record.status, None if record.values is None else dumps(record.values),
                 record.error, record.attempts, record.tasks, record.seconds, now()))
        self.written += 1


def _look(p: Path, identity: dict[str, Any], points: Sequence[Point] | None,
          metrics: Sequence[Metric] | None) -> None:
    """The checks of `open` on a read-only connection (a read-write one would fold the
    journal of a killed study into the file when it closes, even to refuse it)."""
    with _sqlite(p):
        conn = sqlite3.connect(p.absolute().as_uri() + "?mode=ro", uri=True, timeout=10.0,
                               isolation_level=None)
        try:
            conn.text_factory = bytes
            tables = {_str(r[0]) for r in conn.execute(
                "SELECT CAST(name AS BLOB) FROM sqlite_master WHERE type = 'table'")}
            if tables:
                _refuse_other(p, conn, tables, identity)
                _read_records(conn, p, points, metrics)
                _check_sound(conn, p)
        finally:
            conn.close()


def _refuse_other(p: Path, conn: sqlite3.Connection, tables: set[str],
                  identity: dict[str, Any]) -> None:
    if not {"meta", "points"} <= tables:
        raise StudyRefusedError(f"{p} is not a study database (it has tables "
                                f"{', '.join(sorted(tables))}); it was not changed")
    if _format_of(conn) != FORMAT:  # another program's tables `meta` and `points`
        raise StudyRefusedError(f"{p} is not a study database (its table meta is not "
                                f"hlsa's); it was not changed")
    meta = _meta(p, conn)
    if meta.get("format") != FORMAT:
        raise StudyRefusedError(f"{p} is not a study database; it was not changed")
    stored = _meta_checked(p, meta)
    if stored == json.loads(dumps(identity)):
        return
    lines = []
    for key in sorted(set(stored) | set(identity)):
        a, b = stored.get(key), json.loads(dumps(identity.get(key)))
        if a != b:
            lines.append(f"  {key}: the database has {_short(a)}, this study {_short(b)}")
    raise StudyRefusedError(f"{p} holds another study and was not changed:\n"
                            + "\n".join(lines)
                            + "\nto continue that study, give the same study; to start a new "
                              "one, use another database file")


# -- reading untrusted rows -----------------------------------------------------------------

_ADVICE = "it was not changed; restore it from a copy, or start a new results file"
#: The columns of `points` a record is read from, in `PointRecord`'s order.
_COLUMNS = ("key", "idx", "config", "scenario", "seed", "status", "result", "error",
            "attempts", "tasks", "seconds")
#: Rounding a mean or spread of fractions may take past [0, 1] (and 1/2).
_SLACK = 1e-9
#: The largest integer a float holds (approximately): beyond it arithmetic overflows.
_LARGEST = int(sys.float_info.max)


class _Bad(Exception):
    """A problem with one cell (or row), before the table and row are known."""

    def __init__(self, column: str | None, problem: str) -> None:
        super().__init__(problem)
        self.column, self.problem = column, problem


def _damaged(path: Path, table: str | None, row: str | None, column: str | None,
             problem: str, advice: str = _ADVICE) -> StudyDamagedError:
    """`FILE is damaged: table T, row R, column C: problem; what to do`."""
    where = ", ".join(x for x in (table and f"table {table}", row and f"row {row}",
                                  column and f"column {column}") if x)
    return StudyDamagedError(f"{path} is damaged: {where + ': ' if where else ''}{problem}; "
                             f"{advice}", table=table, row=row, column=column,
                             problem=problem)


def _row_damaged(path: Path, row: Sequence[Any], bad: _Bad) -> StudyDamagedError:
    """The damage of one `points` row, named by its key when that is readable."""
    rowid, key, key_kind = row[0], row[1], row[2]
    name = f"rowid={rowid}"
    if _str(key_kind) == "text" and isinstance(key, bytes) and re.fullmatch(rb"[0-9a-f]{24}",
                                                                          key):
        name = f"key={key.decode('ascii')}"
    advice = (f"it was not changed; delete that row to compute the point again (DELETE FROM "
              f"points WHERE rowid = {rowid}), restore the file from a copy, or start a new "
              f"results file")
    return _damaged(path, "points", name, bad.column, bad.problem, advice)


def _check_sound(conn: sqlite3.Connection, path: Path) -> None:
    """StudyDamagedError unless SQLite's own check of the file passes (pages no query reads,
    such as an index's, included)."""
    with _sqlite(path):
        report = [_str(r[0]) for r in conn.execute("PRAGMA quick_check(3)").fetchall()]
    if report != ["ok"]:
        raise _damaged(path, None, None, None, "SQLite's check of the file: "
                       + "; ".join(report))


def _read_records(conn: sqlite3.Connection, path: Path, points: Sequence[Point] | None,
                  metrics: Sequence[Metric] | None) -> list[PointRecord]:
    """Every row of `points`, checked (see `StudyStore.records`)."""
    by_key = None if points is None else {pt.key: pt for pt in points}
    with _sqlite(path):
        rows = conn.execute("SELECT rowid, " + ", ".join(f"{c}, typeof({c})" for c in _COLUMNS)
                            + " FROM points ORDER BY idx, rowid").fetchall()
    out: list[PointRecord] = []
    seen: set[str] = set()
    for row in rows:
        try:
            rec = _record(row[1:], by_key, metrics)
            if rec.key in seen:
                raise _Bad("key", "a second row of the same point")
        except _Bad as bad:
            raise _row_damaged(path, row, bad) from None
        seen.add(rec.key)
        out.append(rec)
    return out


def _format_of(conn: sqlite3.Connection) -> str | None:
    """The `format` row of table meta as text, or None where there is no such row."""
    try:
        row = conn.execute("SELECT value FROM meta WHERE key = 'format'").fetchone()
    except sqlite3.OperationalError:  # a table meta of other columns
        return None
    if row is None or not isinstance(row[0], bytes):
        return None
    try:
        return row[0].decode("utf-8")
    except UnicodeDecodeError:
        return None


def _meta(path: Path, conn: sqlite3.Connection) -> dict[str, str]:
    """Every `meta` row as text, each key once."""
    with _sqlite(path):
        rows = conn.execute("SELECT rowid, key, typeof(key), value, typeof(value) FROM meta "
                            "ORDER BY rowid").fetchall()
    out: dict[str, str] = {}
    for rowid, key, key_kind, value, value_kind in rows:
        try:
            name = _text(key, key_kind, "key")
        except _Bad as bad:
            raise _damaged(path, "meta", f"rowid={rowid}", bad.column, bad.problem) from None
        if name in out:
            raise _damaged(path, "meta", repr(name), "key", "a second row of the same key")
        try:
            out[name] = _text(value, value_kind, "value")
        except _Bad as bad:
            raise _damaged(path, "meta", repr(name), bad.column, bad.problem) from None
    return out


def _meta_checked(path: Path, meta: dict[str, str]) -> dict[str, Any]:
    """The identity a study database's `meta` holds, every row it must have checked."""
    for key in ("version", "identity", "definition", "created", "hlsa_version"):
        if key not in meta:
            raise _damaged(path, "meta", None, None, f"no row {key!r}")
    version = meta["version"]
    if not version.isdigit():
        raise _damaged(path, "meta", "'version'", "value",
                       f"{_describe(version)} is not a version number")
    if version != str(VERSION):
        raise StudyRefusedError(f"{path} is a study database of version {version}, which "
                                f"this runtime (version {VERSION}) does not read")
    data = {}
    for key in ("identity", "definition"):
        try:
            data[key] = _json_text(meta[key], "value")
        except _Bad as bad:
            raise _damaged(path, "meta", repr(key), bad.column, bad.problem) from None
        if not isinstance(data[key], dict):
            raise _damaged(path, "meta", repr(key), "value",
                           f"{_describe(data[key])} is not a JSON object")
    return data["identity"]


def _record(cells: Sequence[Any], by_key: dict[str, Point] | None,
            metrics: Sequence[Metric] | None) -> PointRecord:
    """One `points` row (each cell followed by its `typeof`) as a checked record."""
    cell = dict(zip(_COLUMNS, zip(cells[0::2], cells[1::2], strict=True), strict=True))

    def get(column: str) -> tuple[Any, str]:
        value, kind = cell[column]
        return value, _str(kind)

    key = _text(*get("key"), "key")
    index = _integer(*get("idx"), "idx", 0)
    config = _text(*get("config"), "config")
    scenario = _integer(*get("scenario"), "scenario", 0)
    seed = _integer(*get("seed"), "seed", 0)
    point = None
    if by_key is not None:
        point = by_key.get(key)
        if point is None:
            raise _Bad("key", f"{_describe(key)} is not a point of this study")
        for column, got, want in (("idx", index, point.index), ("config", config, point.config),
                                  ("scenario", scenario, point.scenario),
                                  ("seed", seed, point.seed)):
            if got != want:
                raise _Bad(column, f"{_describe(got)} is not that point's ({_describe(want)})")
    elif not isinstance(_json_text(config, "config"), dict):
        raise _Bad("config", f"{_describe(config)} is not a configuration (a JSON object)")
    status = _text(*get("status"), "status")
    if status not in ("done", "failed"):
        raise _Bad("status", f"{_describe(status)} is neither 'done' nor 'failed'")
    result, result_kind = get("result")
    error, error_kind = get("error")
    values: dict[str, dict[str, Any]] | None = None
    message: str | None = None
    if status == "done":
        if error_kind != "null":
            raise _Bad("error", "a done point has no error (it holds one)")
        values = _values(_json_text(_text(result, result_kind, "result"), "result"),
                         metrics, point.episodes if point is not None else None)
    else:
        if result_kind != "null":
            raise _Bad("result", "a failed point has no result (it holds one)")
        message = _text(error, error_kind, "error")
    attempts = _integer(*get("attempts"), "attempts", 1)
    tasks = _integer(*get("tasks"), "tasks", 1)
    seconds = _real(*get("seconds"), "seconds")
    return PointRecord(key, index, config, scenario, seed, status, values, message, attempts,
                       tasks, seconds)


def _values(data: Any, metrics: Sequence[Metric] | None,
            episodes: int | None) -> dict[str, dict[str, Any]]:
    """A done point's result: per metric column its value and spread, checked."""
    if not isinstance(data, dict):
        raise _Bad("result", f"{_describe(data)} is not a JSON object of metric values")
    wanted = None if metrics is None else {m.column: m for m in metrics}
    if wanted is not None:
        for column in wanted:
            if column not in data:
                raise _Bad("result", f"no value of metric {column!r}")
    for column, entry in data.items():
        m = None if wanted is None else wanted.get(column)
        if wanted is not None and m is None:
            raise _Bad("result", f"{_describe(column)} is not a metric of this study")
        where = f"{column}: "
        if not isinstance(entry, dict) or set(entry) != {"value", "sd"}:
            raise _Bad("result", f"{where}{_describe(entry)} is not "
                                 f'{{"value": ..., "sd": ...}}')
        value, sd = entry["value"], entry["sd"]
        if value is not None:
            _finite(value, f"{where}the value")
        if sd is not None:
            _finite(sd, f"{where}the spread")
            if value is None:
                raise _Bad("result", f"{where}a spread ({short(sd)}) without a value")
            if sd < 0:
                raise _Bad("result", f"{where}the spread {short(sd)} is negative")
        if m is None:
            continue
        if m.curve:
            if value is not None and (type(value) is not int or value < 0
                                      or (episodes is not None and value > episodes)):
                raise _Bad("result", f"{where}{short(value)} is not an episode of the run (0 to "
                                     f"{episodes if episodes is not None else 'its last'})")
            if sd is not None:
                raise _Bad("result", f"{where}a spread ({short(sd)}) where there is none")
        elif m.fraction:
            if value is not None and not -_SLACK <= value <= 1 + _SLACK:
                raise _Bad("result", f"{where}the value {short(value)} is not in [0, 1]")
            if sd is not None and sd > 0.5 + _SLACK:
                raise _Bad("result", f"{where}the spread {short(sd)} is above 1/2 (a spread of "
                                     f"values in [0, 1])")
    return data


def _finite(x: Any, what: str) -> None:
    """A JSON number that is a finite float (an integer too large for one is not)."""
    if type(x) not in (int, float):
        raise _Bad("result", f"{what} {_describe(x)} is not a number")
    if type(x) is int and abs(x) > _LARGEST:
        raise _Bad("result", f"{what} {short(x)} is too large a number")
    if not math.isfinite(x):
        raise _Bad("result", f"{what} {x!r} is not a finite number")


# -- cells ----------------------------------------------------------------------------------

def _text(value: Any, kind: Any, column: str) -> str:
    kind = _str(kind)
    if kind != "text" or not isinstance(value, bytes):
        raise _Bad(column, f"holds {_kind(kind)}, not text")
    try:
        return value.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _Bad(column, f"text that is not UTF-8 (byte 0x{value[exc.start]:02x} at byte "
                           f"{exc.start})") from None


def _json_text(text: str, column: str) -> Any:
    try:
        return json.loads(text)
    except RecursionError:
        raise _Bad(column, "JSON nested too deeply") from None
    except json.JSONDecodeError as exc:
        raise _Bad(column, f"not JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})") \
            from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        raise _Bad(column, f"JSON that cannot be read ({str(exc)[:80]})") from None


def _integer(value: Any, kind: Any, column: str, minimum: int) -> int:
    kind = _str(kind)
    if kind != "integer" or type(value) is not int:
        raise _Bad(column, f"holds {_kind(kind)}, not a whole number")
    if value < minimum:
        raise _Bad(column, f"{value} is below {minimum}")
    return value


def _real(value: Any, kind: Any, column: str) -> float:
    kind = _str(kind)
    if kind not in ("real", "integer") or type(value) not in (int, float):
        raise _Bad(column, f"holds {_kind(kind)}, not a number")
    x = float(value)
    if not math.isfinite(x) or x < 0:
        raise _Bad(column, f"{x!r} is not a finite number of seconds")
    return x


def _str(x: Any) -> str:
    """Text SQLite returned (bytes, with text_factory = bytes) as str."""
    return x.decode("utf-8", "replace") if isinstance(x, bytes) else str(x)


def _kind(kind: str) -> str:
    return {"null": "NULL", "integer": "an integer", "real": "a real number", "text": "text",
            "blob": "a blob"}.get(kind, kind)


def _describe(x: Any) -> str:
    text = json.dumps(x, ensure_ascii=True, default=str) if not isinstance(x, str) else repr(x)
    return text if len(text) <= 60 else text[:57] + "..."


def _short(value: Any, limit: int = 160) -> str:
    text = json.dumps(value, ensure_ascii=False)
    return text if len(text) <= limit else text[:limit - 3] + "..."
