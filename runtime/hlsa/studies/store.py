"""A study's results database: one SQLite row per finished point, written as it finishes.

The file (WAL journal, `synchronous=FULL`) holds what the study is (its
definition and identity, in `meta`) and a row per point: done (its metric
values) or failed (its error), each written in one transaction, so that a
study killed at any moment keeps every point finished before, and a rerun
computes only the others (and the failed ones again). A database of another
study (another machine, scenario, grid, seeds, metrics, ...) is refused and
left as it is; so is a file that is not a study database. One study at a
time: it holds an exclusive lock on the side file `FILE.lock` while open.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._version import __version__
from ..errors import StudyError, StudyRefusedError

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


class _Lock:
    """An exclusive advisory lock on `FILE.lock`, dropped by the OS if the process dies."""

    def __init__(self, db: Path) -> None:
        path = db.with_name(db.name + ".lock")
        try:
            self.fd: int | None = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise StudyError(f"{db}: cannot create the lock file {path.name}: "
                             f"{exc.strerror}") from None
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
        os.ftruncate(self.fd, 0)
        os.write(self.fd, str(os.getpid()).encode("ascii"))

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


@contextmanager
def _sqlite(path: Path) -> Iterator[None]:
    try:
        yield
    except sqlite3.DatabaseError as exc:
        raise StudyRefusedError(f"{path} is not a study database (or it is damaged): "
                                f"{exc}") from None


class StudyStore:
    """An open study database (make one with `StudyStore.open`; close it after)."""

    def __init__(self, conn: sqlite3.Connection, path: Path, lock: _Lock) -> None:
        self._conn, self.path, self._lock = conn, path, lock

    @classmethod
    def open(cls, path: str | Path, identity: dict[str, Any],
             definition: dict[str, Any]) -> StudyStore:
        """Open or create the database of the study with this identity; StudyRefusedError
        (the file unchanged) if it holds another study or is not a study database."""
        p = Path(path)
        if p.is_dir():
            raise StudyError(f"{p} is a directory, not a study database")
        if not p.parent.exists():
            raise StudyError(f"cannot create {p}: folder {p.parent} does not exist")
        lock = _Lock(p)
        conn = None
        try:
            with _sqlite(p):
                conn = sqlite3.connect(str(p), timeout=10.0, isolation_level=None)
                tables = {r[0] for r in conn.execute(
                    "SELECT name FROM sqlite_master WHERE type = 'table'")}
                if tables:
                    _refuse_other(p, conn, tables, identity)
                mode = conn.execute("PRAGMA journal_mode=WAL").fetchone()[0]
                if str(mode).lower() != "wal":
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
            return cls(conn, p, lock)
        except BaseException:
            if conn is not None:
                if conn.in_transaction:
                    conn.execute("ROLLBACK")
                conn.close()
            lock.release()
            raise

    def close(self) -> None:
        try:
            self._conn.close()
        finally:
            self._lock.release()

    def __enter__(self) -> StudyStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def records(self) -> list[PointRecord]:
        """Every finished point (done or failed), in point order."""
        with _sqlite(self.path):
            rows = self._conn.execute(
                "SELECT key, idx, config, scenario, seed, status, result, error, attempts, "
                "tasks, seconds FROM points ORDER BY idx").fetchall()
        return [PointRecord(k, int(i), c, int(sc), int(sd), st,
                            None if res is None else json.loads(res), err, int(a), int(t),
                            float(s))
                for k, i, c, sc, sd, st, res, err, a, t, s in rows]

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


def _refuse_other(p: Path, conn: sqlite3.Connection, tables: set[str],
                  identity: dict[str, Any]) -> None:
    if not {"meta", "points"} <= tables:
        raise StudyRefusedError(f"{p} is not a study database (it has tables "
                                f"{', '.join(sorted(tables))}); it was not changed")
    meta = dict(conn.execute("SELECT key, value FROM meta").fetchall())
    if meta.get("format") != FORMAT:
        raise StudyRefusedError(f"{p} is not a study database; it was not changed")
    if meta.get("version") != str(VERSION):
        raise StudyRefusedError(f"{p} is a study database of version {meta.get('version')}, "
                                f"which this runtime (version {VERSION}) does not read")
    stored = json.loads(meta.get("identity", "{}"))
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


def _short(value: Any, limit: int = 160) -> str:
    text = json.dumps(value, ensure_ascii=False)
    return text if len(text) <= limit else text[:limit - 3] + "..."
