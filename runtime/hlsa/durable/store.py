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
exclusive lock (on the side file `FILE.lock`, removed when the store closes)
until it closes the store; readers (`Store.read`, `grammarc log`, `grammarc
export`) need no lock. A session is recorded in the table `runs` with its
first episode: a session that learns nothing changes no byte of the file.

`Learner.save`/`Learner.load` (`hlsa.learning.saved`) keep one learner in a single
snapshot file instead, written atomically.

>>> import tempfile, pathlib
>>> from hlsa.model.machine import EXAMPLE, Machine
>>> m = Machine.model_validate(EXAMPLE)
>>> folder = tempfile.TemporaryDirectory()
>>> db = pathlib.Path(folder.name) / "learn.db"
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
>>> sorted(p.name for p in db.parent.iterdir())      # no lock file, no journal left
['learn.db']
>>> folder.cleanup()
"""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..engines.learner import EpisodeRecord, Learner
from ..errors import HlsaError, OptionsError, StoreError, StoreRefusedError
from ..learning.options import Options
from ..learning.saved import differences, identity
from ..learning.state import LearningState
from ..model.layout import Layout
from ..model.machine import Machine
from ..rng import generator_from_state, generator_state, seed_streams
from ..storage.cells import dumps, now
from ..storage.files import Writing, check_file, open_to_write
from ..storage.sqlite import (
    check_ours,
    check_pages,
    check_tables,
    check_version,
    connect_reading,
    mapped,
    table_names,
)
from .rows import (
    LOG_SELECT,
    TERMS,
    LogEntry,
    Snapshot,
    StoreInfo,
    damaged,
    episode_rows,
    meta_values,
    run_rows,
    snapshot_row,
    store_info,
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
#: What a failed commit says to do.
_IN_FLIGHT = ("the episode in flight was not stored; restore the file from a copy, or use "
              "another database file")


_LOG_COLUMNS = ("idx, believed, reported, true_state, task, derivation, actions, outcomes, "
                "aborted, action_costs, production_costs, wall_time, finished")


# -- the store -----------------------------------------------------------------------------

class Store:
    """An open learning database: resume a learner from it, commit episodes, read the log.

    Make one with `Store.open` (to learn: validates and locks) or `Store.read`
    (to look: no lock, no writes). Close it (or use it as a context manager).
    """

    def __init__(self, conn: sqlite3.Connection, path: Path, info: StoreInfo,
                 layout: Layout | None, writing: Writing | None) -> None:
        self._conn = conn
        self.path = path
        self.info = info
        self._layout = layout
        self._writing = writing
        self._episodes = self._read_episodes()
        #: How the file was before `open` made it a new database: None (it was one already),
        #: "absent" or "empty"; `abandon` puts it back so.
        self.made_from: str | None = None if writing is None else writing.made_from
        #: This session's row of table `runs`, written with its first episode.
        self._run: tuple[str, int, str, str] | None = None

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
        this session in the `runs` table with its first committed episode;
        they may change between sessions. Opening writes nothing into an
        existing database: only a committed episode does.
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
        given = identity(m, cmd, opts, seed, backend)
        info: StoreInfo | None = None

        def check(conn: sqlite3.Connection, tables: set[str]) -> None:
            nonlocal info
            stored = _read_meta(conn, p, tables)
            info = _info(p, stored)  # damaged before different
            _refuse_other_runs(p, stored, given)
            _check_sound(conn, p)
            _resumable(conn, p, layout)  # a damaged snapshot: nothing written

        writing = open_to_write(p, TERMS, check, lambda conn: _create(conn, m, given, bopts))
        try:
            with mapped(p, TERMS, "open"):
                if info is None:  # a new database
                    info = _info(p, _read_meta(writing.conn, p, table_names(writing.conn)))
                store = cls(writing.conn, p, info, layout, writing)
        except BaseException:
            writing.abandon(kept=False)
            raise
        store._run = (now(), store.episodes, dumps(bopts), note)
        return store

    @classmethod
    def read(cls, path: str | Path) -> Store:
        """Open an existing database to look at it (no lock, never written)."""
        p = Path(path)
        check_file(p, TERMS, must_exist=True)
        conn = None
        try:
            with mapped(p, TERMS, "read"):
                conn = connect_reading(p)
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
        writing, self._writing = self._writing, None
        if writing is None:
            self._conn.close()
            return False
        return writing.abandon(kept=self._episodes > 0)

    def close(self) -> None:
        """Close the database and release the run's lock, removing the lock file
        (idempotent)."""
        writing, self._writing = self._writing, None
        if writing is not None:
            writing.close()
        else:
            self._conn.close()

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
        with mapped(self.path, TERMS, "read"):
            return _snapshot_episodes(self._conn, self.path)

    def _snapshot(self) -> Snapshot | None:
        with mapped(self.path, TERMS, "read"):
            return snapshot_row(self._conn, self.path)

    def state(self) -> LearningState:
        """The learning state after the last committed episode (initial if none), checked:
        a state that does not fit the machine, or whose values cannot be learned from (not
        finite, weights that are not positive, groups that are not distributions, ...),
        is StoreDamagedError."""
        snap = self._snapshot()
        if snap is None:
            return LearningState.initial(self.layout, 1,
                                         compact=self.info.options.precision == "compact")
        return _checked_state(self.path, snap, self.layout, self.info.options.precision)

    def learner(self) -> Learner:
        """A learner at the last committed episode: its state and random generator restored
        (a new database: the initial state and the seed's learner stream)."""
        info = self.info
        snap = self._snapshot()
        if snap is None:
            return Learner(self.layout, info.command, info.options,
                           seed=seed_streams(info.seed)[0])
        state = _checked_state(self.path, snap, self.layout, info.options.precision)
        rng = _checked_rng(self.path, snap)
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
        with mapped(self.path, TERMS, "read"):
            if last is None:
                rows = self._conn.execute(
                    f"SELECT {LOG_SELECT} FROM episodes ORDER BY idx").fetchall()
            else:
                rows = self._conn.execute(
                    f"SELECT {LOG_SELECT} FROM episodes ORDER BY idx DESC LIMIT ?",
                    (max(0, int(last)),)).fetchall()[::-1]
            return list(episode_rows(rows, self.path, self.layout))

    def runs(self) -> list[dict[str, Any]]:
        """Every session that learned into the database (recorded with its first episode):
        start time, episodes then, backend options and note."""
        with mapped(self.path, TERMS, "read"):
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
        if self._writing is None:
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
            with mapped(self.path, TERMS, "write", written=_IN_FLIGHT):
                conn.execute("BEGIN IMMEDIATE")
                if self._run is not None:  # this session's first episode: the session too
                    conn.execute("INSERT INTO runs (started, episodes_at_start, "
                                 "backend_options, note) VALUES (?, ?, ?, ?)", self._run)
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
        self._run = None
        self._episodes += 1


# -- helpers ---------------------------------------------------------------------------------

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
    """The meta values of a learning database of a version this runtime reads, every table
    there (else refused, or damaged)."""
    check_ours(conn, p, TERMS, tables, _ours)
    meta = meta_values(conn, p)
    check_version(p, TERMS, meta.get("version"), VERSION)
    check_tables(p, TERMS, tables, _TABLES)
    return meta


def _ours(text: str | None) -> bool:
    """Whether the text of a `format` row is a learning database's (JSON, as all its meta
    values are)."""
    try:
        return text is not None and json.loads(text) == FORMAT
    except (ValueError, RecursionError):  # not JSON, nested too deeply
        return False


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


def _check_sound(conn: sqlite3.Connection, p: Path) -> None:
    """StoreDamagedError unless SQLite's own check passes and the log holds exactly the
    snapshot's episodes, numbered 0, 1, 2, ...: a database with a damaged page or a missing
    log row is never learned on, logged or exported as if it were sound."""
    check_pages(conn, p, TERMS)
    count, low, high = conn.execute("SELECT count(*), min(idx), max(idx) FROM episodes").fetchone()
    held = _snapshot_episodes(conn, p)
    if count != held:
        raise damaged(p, "episodes", None, None,
                      f"{count:,} rows, but the snapshot holds {held:,} episodes")
    if count and (low != 0 or high != count - 1):
        raise damaged(p, "episodes", None, "idx", "the log must hold episodes 0, 1, 2, ... "
                      "with none missing")


def _resumable(conn: sqlite3.Connection, p: Path, layout: Layout) -> Snapshot | None:
    """The snapshot (None when no episode was committed), StoreDamagedError unless it can
    be learned on from: its learning state and its random generator."""
    snap = snapshot_row(conn, p)
    if snap is not None:
        _checked_state(p, snap, layout)
        _checked_rng(p, snap)
    return snap


def _checked_rng(path: Path, snap: Snapshot) -> np.random.Generator:
    """The snapshot's random generator (StoreDamagedError if it cannot be made)."""
    try:
        return generator_from_state(snap.rng)
    except StoreRefusedError as exc:
        raise damaged(path, "snapshot", "1", "rng", str(exc)) from None


def _checked_state(path: Path, snap: Snapshot, layout: Layout,
                   precision: str | None = None) -> LearningState:
    """The snapshot's learning state, fitting the machine (and the options' precision, when
    given) and usable (StoreDamagedError)."""
    try:
        state = LearningState.from_bytes(snap.state, layout)
        if state.n_replicas != 1:
            raise StoreError(f"it holds {state.n_replicas} replicas, not 1")
        if precision is not None and state.precision != precision:
            raise StoreError(f"it is a {state.precision} learning state, the run's options "
                             f"say precision {precision!r}")
        state.validate(layout)
    except StoreError as exc:
        raise damaged(path, "snapshot", "1", "state", str(exc)) from None
    held = int(state.episodes.sum())
    if held != snap.episodes:
        raise damaged(path, "snapshot", "1", "state", f"the learning state holds {held} "
                      f"episodes, the row says {snap.episodes}")
    return state
