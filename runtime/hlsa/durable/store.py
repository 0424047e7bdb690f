"""Durable learning: a learner's state and its episode log in one SQLite database.

A learning database (the standard library's sqlite3, WAL journal,
`synchronous=FULL`) holds what a run is (the machine and its sha256, the
command, the options, the seed, the backend), a log row per completed
episode, and one snapshot of the learner after the last of them: its
learning state, its random generator's state and the environment's own
snapshot (when it has the `snapshot` hook). Each episode commits its log row
and the new snapshot in one transaction, so a run killed at any moment loses
at most the episode in flight, and reopening the database resumes exactly
where the last committed episode left off. A database of another run
(machine, command, options, seed or backend) is refused, never changed; so is
anything that is not a learning database. One run at a time: a run holds an
exclusive lock (on the side file `FILE.lock`) until it closes the store;
readers (`Store.read`, `grammarc log`, `grammarc export`) need no lock.

`Learner.save`/`Learner.load` (`hlsa.engines.saved`) keep one learner in a single
snapshot file instead, written atomically.

>>> import tempfile, pathlib
>>> from hlsa.model.machine import EXAMPLE, Machine
>>> m = Machine.model_validate(EXAMPLE)
>>> db = pathlib.Path(tempfile.mkdtemp()) / "learn.db"
>>> with Store.open(db, m, seed=1) as store:
...     learner = store.learner()
...     record = learner.run_episode(lambda e, a: a != "a3")
...     store.commit(learner, record)
>>> with Store.open(db, m, seed=1) as store:
...     store.episodes, store.learner().episodes
(1, 1)
>>> Store.open(db, m, seed=2)  # doctest: +ELLIPSIS
Traceback (most recent call last):
hlsa.errors.StoreRefusedError: ...learn.db belongs to another run and was not changed:
  seed: the database has 1, this run 2
to continue that run, give the same machine, command, options, seed and backend; ...
"""

from __future__ import annotations

import json
import os
import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

from .._sqlite import problem_of
from .._version import __version__
from ..engines.learner import EpisodeRecord, Learner
from ..engines.saved import differences, dumps, identity, now
from ..errors import HlsaError, OptionsError, StoreError, StoreRefusedError
from ..learning.options import Options
from ..learning.state import LearningState
from ..model.layout import Layout
from ..model.machine import Machine
from ..rng import generator_from_state, generator_state, seed_streams
from .rows import (
    LOG_SELECT,
    LogEntry,
    Snapshot,
    StoreInfo,
    damaged,
    episode_rows,
    meta_values,
    run_rows,
    snapshot_row,
    store_info,
    table_names,
)

__all__ = [
    "FORMAT",
    "VERSION",
    "LogEntry",
    "Store",
    "StoreInfo",
]

FORMAT = "hlsa-learning-db"
#: Version of the database layout this runtime writes and reads (it refuses newer ones).
VERSION = 1
#: `PRAGMA application_id` of a learning database ("HLSA").
APPLICATION_ID = 0x484C5341
_SQLITE_MAGIC = b"SQLite format 3\x00"

_SCHEMA = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE episodes (
    idx INTEGER PRIMARY KEY,
    believed TEXT NOT NULL,
    reported TEXT,
    true_state TEXT,
    task TEXT NOT NULL,
    derivation TEXT NOT NULL,
    actions TEXT NOT NULL,
    outcomes TEXT NOT NULL,
    aborted INTEGER NOT NULL,
    action_costs TEXT NOT NULL,
    production_costs TEXT NOT NULL,
    wall_time REAL NOT NULL,
    finished TEXT NOT NULL
);
CREATE TABLE snapshot (
    id INTEGER PRIMARY KEY CHECK (id = 1),
    episodes INTEGER NOT NULL,
    state BLOB NOT NULL,
    rng TEXT NOT NULL,
    environment TEXT
);
CREATE TABLE runs (
    id INTEGER PRIMARY KEY,
    started TEXT NOT NULL,
    episodes_at_start INTEGER NOT NULL,
    backend_options TEXT NOT NULL,
    note TEXT NOT NULL
);
"""
_TABLES = {"meta", "episodes", "snapshot", "runs"}
_ADVICE = ("to continue that run, give the same machine, command, options, seed and backend; "
           "to start a new one, use another database file")


# -- the lock ----------------------------------------------------------------------------

class _Lock:
    """An exclusive advisory lock on `FILE.lock`, released by the OS if the process dies."""

    def __init__(self, db: Path) -> None:
        self.path = db.with_name(db.name + ".lock")
        for _ in range(100):  # a lock file removed while we locked it is not a lock: again
            self.made = not self.path.exists()
            try:
                self.fd: int | None = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise StoreError(f"{db}: cannot create the lock file {self.path.name}: "
                                 f"{exc.strerror}") from None
            self._take(db)
            if _names(self.path, self.fd):
                break
            self.release()
        else:
            raise StoreError(f"{db}: its lock file {self.path.name} keeps being removed by "
                             f"another program")
        try:
            os.ftruncate(self.fd, 0)
            os.lseek(self.fd, 0, os.SEEK_SET)
            os.write(self.fd, str(os.getpid()).encode("ascii"))
        except OSError:
            pass  # the pid is only informative

    def _take(self, db: Path) -> None:
        assert self.fd is not None
        try:
            _lock_fd(self.fd)
        except OSError:
            holder = ""
            try:
                os.lseek(self.fd, 0, os.SEEK_SET)
                text = os.read(self.fd, 64).decode("ascii", "replace").strip()
                holder = f" (process {text})" if text.isdigit() else ""
            except OSError:
                pass
            os.close(self.fd)
            self.fd = None
            raise StoreError(f"{db} is in use by another run{holder}: one run at a time "
                             f"may learn into a database; wait for it to finish or stop it") \
                from None

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)  # closing drops the lock
            self.fd = None


def _names(path: Path, fd: int) -> bool:
    """Whether `path` still names the open file `fd` (not removed or replaced since)."""
    try:
        a, b = os.stat(path), os.fstat(fd)
    except OSError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def _lock_fd(fd: int) -> None:
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        import msvcrt

        msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)  # type: ignore[attr-defined]
        return
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)


_LOG_COLUMNS = ("idx, believed, reported, true_state, task, derivation, actions, outcomes, "
                "aborted, action_costs, production_costs, wall_time, finished")


# -- the store -----------------------------------------------------------------------------

class Store:
    """An open learning database: resume a learner from it, commit episodes, read the log.

    Make one with `Store.open` (to learn: validates and locks) or `Store.read`
    (to look: no lock, no writes). Close it (or use it as a context manager).
    """

    def __init__(self, conn: sqlite3.Connection, path: Path, info: StoreInfo,
                 layout: Layout | None, lock: _Lock | None) -> None:
        self._conn = conn
        self.path = path
        self.info = info
        self._layout = layout
        self._lock = lock
        self._episodes = self._read_episodes()
        #: How the file was before `open` made it a new database: None (it was one already),
        #: "absent" or "empty"; `abandon` puts it back so.
        self.made_from: str | None = None

    # -- opening ----------------------------------------------------------------------

    @classmethod
    def open(cls, path: str | Path, machine: Machine | Layout, *, command: str | None = None,
             options: Options | None = None, seed: int = 0, backend: str = "python",
             backend_options: dict[str, Any] | None = None, note: str = "") -> Store:
        """Open (or create) the database of a run, to learn into it.

        A new file (or an empty one) becomes a new database of this run; an
        existing database must be of the same machine (sha256), command,
        options, seed and backend, else StoreError says what differs (and the
        file is not changed). `backend_options` and `note` are recorded for
        this session in the `runs` table; they may change between sessions.
        """
        layout = Layout.of(machine)
        m = layout.machine
        opts = Options() if options is None else options
        if not isinstance(opts, Options):
            raise OptionsError(f"options must be hlsa.Options, not {type(options).__name__}")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise OptionsError(f"seed must be a non-negative whole number, not {seed!r}")
        cmd = layout.commands[layout.command_index(command)]
        bopts = dict(backend_options or {})
        p = Path(path)
        _check_file(p, must_exist=False)
        lock = _Lock(p)
        conn = None
        before = "absent" if not p.exists() else ("empty" if p.stat().st_size == 0 else None)
        try:
            _check_file(p, must_exist=False)  # it may have appeared while we waited
            if before is None and p.with_name(p.name + "-wal").exists():
                _look(p, layout, identity(m, cmd, opts, seed, backend))
            with _sqlite(p, "open"):
                conn = _connect(str(p))
                given = identity(m, cmd, opts, seed, backend)
                tables = table_names(conn)
                if tables:  # look before writing anything: a foreign file stays untouched
                    stored = _read_meta(conn, p, tables)
                    _info(p, stored)  # damaged before different
                    _refuse_other_runs(p, stored, given)
                mode = _str(conn.execute("PRAGMA journal_mode=WAL").fetchone()[0])
                if str(mode).lower() != "wal":
                    raise StoreError(f"{p}: SQLite cannot use its WAL journal here "
                                     f"(journal mode {mode}); use a local file system")
                conn.execute("PRAGMA synchronous=FULL")
                conn.execute("BEGIN IMMEDIATE")
                try:
                    tables = table_names(conn)
                    if not tables:
                        _create(conn, m, given, bopts)
                    stored = _read_meta(conn, p, tables or _TABLES)
                    info = _info(p, stored)
                    _refuse_other_runs(p, stored, given)
                    if tables:  # an existing database: all of it sound before any write
                        _check_sound(conn, p)
                    _check_resumable(conn, p, layout)  # a damaged snapshot: nothing written
                    conn.execute("INSERT INTO runs (started, episodes_at_start, "
                                 "backend_options, note) VALUES (?, ?, ?, ?)",
                                 (now(), _snapshot_episodes(conn), dumps(bopts), note))
                    conn.execute("COMMIT")
                except BaseException:
                    if conn.in_transaction:
                        conn.execute("ROLLBACK")
                    raise
                store = cls(conn, p, info, layout, lock)
                store.made_from = before if not tables else None
            return store
        except BaseException:
            if conn is not None:
                conn.close()
            if before is not None:  # a file that this call made (or filled): as it was
                _put_back(p, before, lock)
            elif lock.made:  # a refused database: not even a lock file left behind
                with suppress(OSError):
                    lock.path.unlink()
            lock.release()
            raise

    @classmethod
    def read(cls, path: str | Path) -> Store:
        """Open an existing database to look at it (no lock, never written)."""
        p = Path(path)
        _check_file(p, must_exist=True)
        conn = None
        try:
            with _sqlite(p, "read"):
                conn = _connect_reading(p)
                conn.execute("BEGIN")
                tables = table_names(conn)
                stored = _read_meta(conn, p, tables)
                _check_sound(conn, p)
                conn.execute("COMMIT")
                store = cls(conn, p, _info(p, stored), None, None)
            return store
        except BaseException:
            if conn is not None:
                conn.close()
            raise

    def abandon(self) -> bool:
        """Close; if `open` made this database (from no file, or an empty one) and no episode
        was committed, put the file back as it was (removed, or empty) with the side files
        it made: a run that failed before its first episode leaves nothing. True if so."""
        made = self.made_from if self._episodes == 0 and self._lock is not None else None
        lock = self._lock
        try:
            self._conn.close()
            if made is not None and lock is not None:
                _put_back(self.path, made, lock)
        finally:
            self.close()
        return made is not None

    def close(self) -> None:
        """Close the database and release the run's lock (idempotent)."""
        try:
            self._conn.close()
        finally:
            if self._lock is not None:
                self._lock.release()
                self._lock = None

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- reading --------------------------------------------------------------------------

    @property
    def episodes(self) -> int:
        """Completed episodes the database holds."""
        return self._episodes

    @property
    def layout(self) -> Layout:
        """The machine's layout (from the database's own machine when opened with `read`)."""
        if self._layout is None:
            self._layout = Layout.of(self.info.machine)
        return self._layout

    def refresh(self) -> int:
        """Re-read how many episodes the database holds (after an interrupted commit)."""
        self._episodes = self._read_episodes()
        return self._episodes

    def _read_episodes(self) -> int:
        with _sqlite(self.path, "read"):
            return _snapshot_episodes(self._conn, self.path)

    def _snapshot(self) -> Snapshot | None:
        with _sqlite(self.path, "read"):
            return snapshot_row(self._conn, self.path)

    def state(self) -> LearningState:
        """The learning state after the last committed episode (initial if none), checked:
        a state that does not fit the machine, or whose values cannot be learned from (not
        finite, weights that are not positive, groups that are not distributions, ...),
        is StoreDamagedError."""
        snap = self._snapshot()
        if snap is None:
            return LearningState.initial(self.layout, 1)
        return _checked_state(self.path, snap, self.layout)

    def learner(self) -> Learner:
        """A learner at the last committed episode: its state and random generator restored
        (a new database: the initial state and the seed's learner stream)."""
        info = self.info
        snap = self._snapshot()
        if snap is None:
            return Learner(self.layout, info.command, info.options,
                           seed=seed_streams(info.seed)[0])
        state = _checked_state(self.path, snap, self.layout)
        try:
            rng = generator_from_state(snap.rng)
        except StoreRefusedError as exc:
            raise damaged(self.path, "snapshot", "1", "rng", str(exc)) from None
        return Learner(self.layout, info.command, info.options, seed=rng, state=state)

    def environment_snapshot(self) -> Any:
        """The environment's snapshot saved with the last committed episode, or None."""
        snap = self._snapshot()
        return None if snap is None else snap.environment

    def restore_environment(self, env: Any) -> bool:
        """Give the saved environment snapshot to `env.restore` (if any); True if restored."""
        data = self.environment_snapshot()
        if data is None:
            return False
        restore = getattr(env, "restore", None)
        if not callable(restore):
            raise StoreRefusedError(f"{self.path} holds a snapshot of its environment, but this "
                                    f"environment ({type(env).__name__}) has no restore() hook to "
                                    f"continue from it")
        try:
            restore(data)
        except HlsaError as exc:
            raise StoreRefusedError(f"{self.path}: the environment cannot continue from the saved "
                                    f"snapshot: {exc}") from None
        except (TypeError, ValueError, KeyError, IndexError, OverflowError,
                RecursionError) as exc:  # a damaged snapshot that restore() did not expect
            raise damaged(self.path, "snapshot", "1", "environment",
                          f"the environment cannot continue from it "
                          f"({type(exc).__name__}: {str(exc)[:120]})") from None
        return True

    def log(self, last: int | None = None) -> list[LogEntry]:
        """The episode log, oldest first (only the `last` ones when given)."""
        with _sqlite(self.path, "read"):
            if last is None:
                rows = self._conn.execute(
                    f"SELECT {LOG_SELECT} FROM episodes ORDER BY idx").fetchall()
            else:
                rows = self._conn.execute(
                    f"SELECT {LOG_SELECT} FROM episodes ORDER BY idx DESC LIMIT ?",
                    (max(0, int(last)),)).fetchall()[::-1]
            return list(episode_rows(rows, self.path, self.layout))

    def runs(self) -> list[dict[str, Any]]:
        """Every session that opened the database to learn: start time, episodes then,
        backend options and note."""
        with _sqlite(self.path, "read"):
            return run_rows(self._conn, self.path)

    # -- writing ------------------------------------------------------------------------

    def commit(self, learner: Learner, record: EpisodeRecord, *, env_snapshot: Any = None,
               reported: str | None = None, true_state: str | None = None,
               wall_time: float = 0.0) -> None:
        """Store a completed episode atomically: its log row and the learner's new snapshot.

        `learner` must be the store's run just after `record` was learned
        (one episode past the database); `env_snapshot` is the environment's
        JSON-able `snapshot()` after the episode, if it has one.
        """
        if self._lock is None:
            raise StoreError(f"{self.path} was opened to read (Store.read): it cannot learn")
        if record.index != self._episodes or learner.episodes != self._episodes + 1:
            raise StoreError(f"{self.path}: cannot commit episode {record.index} of a learner "
                             f"that has learned {learner.episodes} episodes: the database "
                             f"holds {self._episodes}, so the next is episode {self._episodes}")
        if learner.layout is not self.layout and not learner.layout.same_machine(self.layout):
            raise StoreError(f"{self.path}: the learner is of another machine")
        if learner.open_episode is not None:
            raise StoreError(f"{self.path}: episode {learner.open_episode.index} is open")
        try:
            env_text = None if env_snapshot is None else dumps(env_snapshot)
            rng_text = dumps(generator_state(learner.rng))
        except (TypeError, ValueError) as exc:
            raise StoreError(f"the environment's snapshot() is not JSON data: {exc}") from None
        ex = record.executions
        row = (record.index, record.state, reported, true_state, dumps(list(record.task)),
               dumps(list(record.derivation)), dumps([x.action for x in ex]),
               dumps([x.success for x in ex]), int(record.aborted),
               dumps(record.action_costs), dumps(record.production_costs),
               float(wall_time), now())
        blob = learner.state.to_bytes()
        conn = self._conn
        try:
            with _sqlite(self.path, "write"):
                conn.execute("BEGIN IMMEDIATE")
                conn.execute(f"INSERT INTO episodes ({_LOG_COLUMNS}) VALUES "
                             "(?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", row)
                conn.execute("INSERT OR REPLACE INTO snapshot (id, episodes, state, rng, "
                             "environment) VALUES (1, ?, ?, ?, ?)",
                             (self._episodes + 1, blob, rng_text, env_text))
                conn.execute("COMMIT")
        except BaseException:
            try:
                if conn.in_transaction:
                    conn.execute("ROLLBACK")
                self._episodes = self._read_episodes()
            except Exception:  # the original error says more
                pass
            raise
        self._episodes += 1


# -- helpers ---------------------------------------------------------------------------------

@contextmanager
def _sqlite(path: Path, what: str) -> Iterator[None]:
    """sqlite3 errors as StoreErrors that name the file: the file system's problems (busy,
    no access, disk full) as StoreError; everything else SQLite says about the file (not a
    database, malformed, a table or column missing from an edited schema) as damage."""
    try:
        yield
    except UnicodeDecodeError:  # sqlite3 could not even decode SQLite's message: a schema
        raise damaged(path, "sqlite_master", None, None,  # with names that are not UTF-8
                      "SQLite's own record of the tables is damaged") from None
    except sqlite3.Error as exc:
        msg = str(exc)
        kind = problem_of(exc)
        if kind == "busy":
            raise StoreError(f"{path} is busy (another program holds it): {msg}") from None
        if kind == "file system":
            raise StoreError(f"{path}: cannot {what} the learning database: {msg}") from None
        if what == "write":  # the transaction was rolled back
            raise damaged(path, None, None, None, f"SQLite says: {msg}",
                          advice="the episode in flight was not stored; restore the file "
                                 "from a copy, or use another database file") from None
        if kind == "not a database":
            raise StoreRefusedError(f"{path} is not a usable learning database ({msg}); it was not "
                                    f"changed: use another database file") from None
        raise damaged(path, None, None, None, f"SQLite says: {msg}") from None


def _put_back(p: Path, before: str, lock: _Lock) -> None:
    """The database file as it was before this run made it, its SQLite side files gone."""
    with suppress(OSError):
        if before == "absent":
            p.unlink()
        else:
            os.truncate(p, 0)
    for suffix in ("-wal", "-shm", "-journal"):
        with suppress(FileNotFoundError, OSError):
            p.with_name(p.name + suffix).unlink()
    if lock.made:
        with suppress(OSError):
            lock.path.unlink()


def _check_file(p: Path, must_exist: bool) -> None:
    if p.is_dir():
        raise StoreError(f"{p} is a directory, not a learning database")
    try:
        with open(p, "rb") as f:
            head = f.read(len(_SQLITE_MAGIC))
    except FileNotFoundError:
        if must_exist:
            raise StoreError(f"{p}: no such learning database") from None
        if not p.parent.is_dir():
            raise StoreError(f"{p}: cannot create the learning database: no directory "
                             f"{p.parent}") from None
        return
    except OSError as exc:
        raise StoreError(f"{p}: cannot read: {exc.strerror}") from None
    if head and head != _SQLITE_MAGIC:
        raise StoreRefusedError(f"{p} is not a learning database (not an SQLite file); it was not "
                                f"changed: use another database file")
    if not head and must_exist:
        raise StoreRefusedError(f"{p} is empty: not a learning database yet")


def _refuse_other_runs(p: Path, stored: dict[str, Any], given: dict[str, Any]) -> None:
    try:
        diffs = differences(stored, given)
    except StoreRefusedError as exc:
        raise StoreRefusedError(f"{p}: {exc}") from None
    if diffs:
        raise StoreRefusedError(f"{p} belongs to another run and was not changed:\n  "
                                + "\n  ".join(diffs) + f"\n{_ADVICE}")


def _create(conn: sqlite3.Connection, m: Machine, given: dict[str, Any],
            backend_options: dict[str, Any]) -> None:
    conn.execute(f"PRAGMA application_id = {APPLICATION_ID}")
    for stmt in _SCHEMA.split(";"):
        if stmt.strip():
            conn.execute(stmt)
    meta = {"format": FORMAT, "version": VERSION, "machine": m.to_data(), **given,
            "backend_options": backend_options, "created": now(), "hlsa_version": __version__}
    conn.executemany("INSERT INTO meta (key, value) VALUES (?, ?)",
                     [(k, dumps(v)) for k, v in meta.items()])


def _read_meta(conn: sqlite3.Connection, p: Path, tables: set[str]) -> dict[str, Any]:
    if "meta" not in tables:
        listed = ", ".join(sorted(tables)) or "none"
        raise StoreRefusedError(f"{p} is an SQLite database but not a learning database (its "
                                f"tables: {listed[:200]}); it was not changed: use another "
                                f"database file")
    if _format_of(conn) != FORMAT:  # another program's table `meta`: not damage
        raise StoreRefusedError(f"{p} is an SQLite database but not a learning database (its "
                                f"table meta is not hlsa's); it was not changed: use another "
                                f"database file")
    meta = meta_values(conn, p)
    if meta.get("format") != FORMAT:
        raise StoreRefusedError(f"{p} is not a learning database (format "
                                f"{str(meta.get('format'))[:40]!r})")
    version = meta.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise damaged(p, "meta", "'version'", "value", f"{str(version)[:40]} is not a version")
    if version > VERSION:
        raise StoreRefusedError(f"{p} was written by a newer hlsa (database format version "
                                f"{version}; this one reads version {VERSION}): upgrade grammarc, "
                                f"or use another database file")
    missing = _TABLES - tables
    if missing:
        raise damaged(p, None, None, None, f"incomplete learning database (no table "
                                           f"{', '.join(sorted(missing))})")
    return meta


def _format_of(conn: sqlite3.Connection) -> Any:
    """The `format` value of table meta, or None where there is no such JSON value."""
    try:
        row = conn.execute("SELECT value FROM meta WHERE key = 'format'").fetchone()
    except sqlite3.OperationalError:  # a table meta of other columns
        return None
    if row is None or not isinstance(row[0], bytes):
        return None
    try:
        return json.loads(row[0])
    except (ValueError, RecursionError):  # not JSON, not UTF-8, nested too deeply
        return None


def _info(p: Path, meta: dict[str, Any]) -> StoreInfo:
    return store_info(p, meta)


def _snapshot_episodes(conn: sqlite3.Connection, p: Path | None = None) -> int:
    row = conn.execute("SELECT episodes, typeof(episodes) FROM snapshot WHERE id = 1").fetchone()
    if row is None:
        return 0
    if row[1] != b"integer" or type(row[0]) is not int or row[0] < 0:
        raise damaged(p or Path("the database"), "snapshot", "1", "episodes",
                      "not a whole number of episodes")
    return row[0]


def _look(p: Path, layout: Layout, given: dict[str, Any]) -> None:
    """The checks `open` makes of an existing database, on a read-only connection: where a
    killed run left its journal (-wal), a read-write connection would fold it into the file
    when it closes, even to refuse the file."""
    with _sqlite(p, "open"):
        conn = _connect_reading(p)
        try:
            tables = table_names(conn)
            if tables:
                stored = _read_meta(conn, p, tables)
                _info(p, stored)
                _refuse_other_runs(p, stored, given)
                _check_sound(conn, p)
                _check_resumable(conn, p, layout)
        finally:
            conn.close()


def _connect_reading(p: Path) -> sqlite3.Connection:
    """A connection that only reads `p`. Where a journal (-wal) was left by a run that was
    killed, read-only, so that the file and its journal stay as they are (a read-write
    connection would fold the journal into the file at close); else read-write without
    creating, which removes at close the side files SQLite makes to read."""
    uri = p.absolute().as_uri()
    if p.with_name(p.name + "-wal").exists():
        conn = _connect(uri + "?mode=ro", uri=True)
        try:
            conn.execute("SELECT count(*) FROM sqlite_master").fetchone()
            return conn
        except sqlite3.OperationalError:  # SQLite cannot read it so here
            conn.close()
    return _connect(uri + "?mode=rw", uri=True)


def _check_sound(conn: sqlite3.Connection, p: Path) -> None:
    """StoreDamagedError unless SQLite's own check passes and the log holds exactly the
    snapshot's episodes, numbered 0, 1, 2, ...: a database with a damaged page or a missing
    log row is never learned on, logged or exported as if it were sound."""
    report = [_str(r[0]) for r in conn.execute("PRAGMA quick_check(3)").fetchall()]
    if report != ["ok"]:
        raise damaged(p, None, None, None, "SQLite's check of the file: " + "; ".join(report))
    count, low, high = conn.execute("SELECT count(*), min(idx), max(idx) FROM episodes").fetchone()
    held = _snapshot_episodes(conn, p)
    if count != held:
        raise damaged(p, "episodes", None, None,
                      f"{count:,} rows, but the snapshot holds {held:,} episodes")
    if count and (low != 0 or high != count - 1):
        raise damaged(p, "episodes", None, "idx", "the log must hold episodes 0, 1, 2, ... "
                      "with none missing")


def _connect(target: str, uri: bool = False) -> sqlite3.Connection:
    """A connection that returns text as bytes (decoded, and checked, by hlsa.durable.rows)."""
    conn = sqlite3.connect(target, uri=uri, timeout=10.0, isolation_level=None)
    conn.text_factory = bytes
    return conn


def _str(x: Any) -> str:
    return x.decode("utf-8", "replace") if isinstance(x, bytes) else str(x)


def _check_resumable(conn: sqlite3.Connection, p: Path, layout: Layout) -> None:
    """StoreDamagedError unless the snapshot can be learned on from: its learning state,
    its random generator, its environment's snapshot (JSON)."""
    snap = snapshot_row(conn, p)
    if snap is not None:
        _checked_state(p, snap, layout)
        try:
            generator_from_state(snap.rng)
        except StoreRefusedError as exc:
            raise damaged(p, "snapshot", "1", "rng", str(exc)) from None


def _checked_state(path: Path, snap: Snapshot, layout: Layout) -> LearningState:
    """The snapshot's learning state, fitting the machine and usable (StoreDamagedError)."""
    try:
        state = LearningState.from_bytes(snap.state, layout)
        if state.n_replicas != 1:
            raise StoreError(f"it holds {state.n_replicas} replicas, not 1")
        state.validate(layout)
    except StoreError as exc:
        raise damaged(path, "snapshot", "1", "state", str(exc)) from None
    held = int(state.episodes.sum())
    if held != snap.episodes:
        raise damaged(path, "snapshot", "1", "state", f"the learning state holds {held} "
                      f"episodes, the row says {snap.episodes}")
    return state
