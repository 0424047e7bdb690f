"""Both SQLite stores get the same protections: every case runs against each.

A learning database (`hlsa.Store`) and a study's results (`StudyStore`) are
built of one storage layer (`hlsa.storage`); these tests hold them to it:
cells of every kind damaged, files that are not theirs, damaged pages, a
killed writer's journal, a busy file, the lock and its side file, numbers too
large for a float. A refusal leaves the file, and the folder, as they were.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sqlite3
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from hlsa import (
    Machine,
    Store,
    StoreDamagedError,
    StoreError,
    StoreRefusedError,
    StudyDamagedError,
    StudyError,
    StudyRefusedError,
)
from hlsa.durable.rows import TERMS as LEARNING
from hlsa.durable.verify import verify
from hlsa.errors import DamagedError
from hlsa.model.machine import EXAMPLE
from hlsa.storage import cells, files, lock, sqlite
from hlsa.storage.terms import Terms
from hlsa.studies.metrics import Metric
from hlsa.studies.points import Point
from hlsa.studies.store import TERMS as STUDY
from hlsa.studies.store import PointRecord, StudyStore

DATA = Path(__file__).parent / "data"
MACHINE = Machine.model_validate(EXAMPLE)
IDENTITY = {"machine": "m", "seeds": [0, 1], "space": {"grids": [[]]}}
POINTS = [Point(0, '{"f_R":0.9}', 0, 0, 10, 20), Point(1, '{"f_R":0.9}', 0, 1, 10, 20)]
METRICS = [Metric("at_optimum", 0, column="at_optimum(s)"), Metric("regret", column="regret")]
GOOD = {"at_optimum(s)": {"value": 0.25, "sd": 0.1}, "regret": {"value": 3.5, "sd": 1.0}}


@dataclass(frozen=True)
class Kind:
    """One store, as these tests drive it."""

    name: str
    terms: Terms
    #: Make the database of a few rows at the path, and close it.
    make: Callable[[Path], None]
    #: Open it to write, as its own run (study) would.
    open: Callable[[Path], Any]
    #: Open it as another run (study): refused.
    other: Callable[[Path], Any]
    #: One write into an open store.
    write: Callable[[Any], None]
    #: Read every row of it (what a resumed run, `log` or a rerun would read).
    read: Callable[[Path], None]
    #: cell kind -> (table, column, the row's WHERE clause)
    cells: dict[str, tuple[str, str, str]]
    #: A cell of JSON numbers given one too large for a float: (table, column, where, text,
    #: what the store says)
    huge: tuple[str, str, str, str, str]
    #: Python run as a writer killed after a few rows: it leaves the journal.
    killed: str


def _learning_make(db: Path) -> None:
    with Store.open(db, MACHINE, seed=1) as store:
        for _ in range(3):
            _learning_write(store)


def _learning_write(store: Store) -> None:
    learner = store.learner()
    store.commit(learner, learner.run_episode(lambda e, a: a != "a3"))


def _learning_read(db: Path) -> None:
    with Store.read(db) as store:
        store.log()
        store.runs()
        store.learner()


def _study_make(db: Path) -> None:
    with StudyStore.open(db, IDENTITY, {}) as store:
        _study_write(store)
        p = POINTS[1]
        store.put(PointRecord(p.key, 1, p.config, 0, 1, "failed", None, "boom", 2, 1, 0.5))


def _study_write(store: StudyStore) -> None:
    p = POINTS[0]
    store.put(PointRecord(p.key, 0, p.config, 0, 0, "done", GOOD, None, 1, 1, 0.5))


def _study_read(db: Path) -> None:
    with StudyStore.open(db, IDENTITY, {}, points=POINTS, metrics=METRICS) as store:
        store.records(POINTS, METRICS)


KINDS = [
    Kind("learning", LEARNING, _learning_make, lambda db: Store.open(db, MACHINE, seed=1),
         lambda db: Store.open(db, MACHINE, seed=2), _learning_write, _learning_read,
         {"text": ("episodes", "finished", "idx = 1"), "json": ("episodes", "outcomes", "idx = 1"),
          "integer": ("episodes", "aborted", "idx = 1"),
          "seconds": ("episodes", "wall_time", "idx = 1")},
         ("episodes", "action_costs", "idx = 1", '{"a1": 1' + "0" * 400 + "}",
          "is not a JSON object of finite numbers"),
         """
import os
from hlsa import Machine, Store
from hlsa.model.machine import EXAMPLE
store = Store.open("DB", Machine.model_validate(EXAMPLE), seed=1)
learner = store.learner()
for _ in range(5):
    store.commit(learner, learner.run_episode(lambda e, a: True))
os._exit(0)
"""),
    Kind("study", STUDY, _study_make, lambda db: StudyStore.open(db, IDENTITY, {}),
         lambda db: StudyStore.open(db, {**IDENTITY, "seeds": [5]}, {}), _study_write,
         _study_read,
         {"text": ("points", "config", "idx = 0"), "json": ("points", "result", "idx = 0"),
          "integer": ("points", "attempts", "idx = 0"),
          "seconds": ("points", "seconds", "idx = 0")},
         ("points", "result", "idx = 0",
          '{"at_optimum(s)": {"value": 0.25, "sd": 0.1}, "regret": {"value": 1' + "0" * 400
          + ', "sd": 1.0}}', "is too large a number"),
         f"""
import os
from hlsa.studies.points import Point
from hlsa.studies.store import PointRecord, StudyStore
store = StudyStore.open("DB", {IDENTITY!r}, {{}})
p = Point(0, '{{"f_R":0.9}}', 0, 0, 10, 20)
store.put(PointRecord(p.key, 0, p.config, 0, 0, "done", {GOOD!r}, None, 1, 1, 0.5))
os._exit(0)
"""),
]
STORES = pytest.mark.parametrize("kind", KINDS, ids=[k.name for k in KINDS])


def _folder(path: Path) -> dict[str, str]:
    """Every file of the folder with the sha256 of its bytes."""
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(path.iterdir())}


def _edit(db: Path, sql: str, *params: object) -> None:
    conn = sqlite3.connect(db)
    conn.execute("PRAGMA ignore_check_constraints = ON")  # as a hand edit might
    conn.execute(sql, params)
    conn.commit()
    conn.close()


def _made(kind: Kind, tmp_path: Path) -> Path:
    db = tmp_path / "x.db"
    kind.make(db)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.db"]  # closed: nothing beside it
    return db


def _refused(kind: Kind, db: Path, opener: Callable[[Path], Any],
             error: type[Exception]) -> Exception:
    """What `opener` raises on `db`, which it leaves as it was, with nothing beside it."""
    before = _folder(db.parent)
    with pytest.raises(error) as info:
        opener(db)
    assert isinstance(info.value, kind.terms.refused)
    assert _folder(db.parent) == before
    return info.value


# -- cells ------------------------------------------------------------------------------------

#: (cell kind, SQL for the new value, what is said of it)
CELLS = [
    ("text", "x'41'", "holds a blob, not text"),
    ("text", "CAST(x'ff41' AS TEXT)", "text that is not UTF-8 (byte 0xff at byte 0)"),
    ("json", "'{'", "not JSON (Expecting property name enclosed in double quotes"),
    ("json", "'" + "[" * 2000 + "]" * 2000 + "'", "JSON nested too deeply"),
    ("json", "'" + "9" * 5000 + "'", "JSON that cannot be read"),
    ("json", "x'5b5d'", "holds a blob, not text"),
    ("integer", "'six'", "holds text, not a whole number"),
    ("integer", "2.5", "holds a real number, not a whole number"),
    ("integer", "-1", "-1 is below"),
    ("seconds", "9e999", "inf is not a finite number of seconds"),
    ("seconds", "-1.5", "-1.5 is not a finite number of seconds"),
    ("seconds", "'soon'", "holds text, not a number"),
]


@STORES
@pytest.mark.parametrize(("cell", "value", "problem"), CELLS,
                         ids=[f"{c}-{p.split(' (')[0]}" for c, _, p in CELLS])
def test_a_damaged_cell_is_named_and_the_file_kept(kind: Kind, cell: str, value: str,
                                                   problem: str, tmp_path: Path) -> None:
    db = _made(kind, tmp_path)
    table, column, where = kind.cells[cell]
    _edit(db, f"UPDATE {table} SET {column} = {value} WHERE {where}")
    exc = _refused(kind, db, kind.read, kind.terms.damaged)
    assert isinstance(exc, DamagedError)
    assert (exc.table, exc.column) == (table, column) and problem in exc.problem, str(exc)
    assert str(exc).startswith(f"{db} is damaged: table {table}, row ")
    assert "it was not changed;" in str(exc) and "restore" in str(exc)


@STORES
def test_a_number_too_large_for_a_float_is_damage(kind: Kind, tmp_path: Path) -> None:
    db = _made(kind, tmp_path)
    table, column, where, text, problem = kind.huge
    _edit(db, f"UPDATE {table} SET {column} = ? WHERE {where}", text)
    exc = _refused(kind, db, kind.read, kind.terms.damaged)
    assert isinstance(exc, DamagedError)
    assert (exc.table, exc.column) == (table, column) and problem in exc.problem, str(exc)


@STORES
@pytest.mark.parametrize(("sql", "row", "column", "problem"), [
    ("UPDATE meta SET key = x'ff' WHERE key = 'created'", "rowid=", "key",
     "holds a blob, not text"),
    ("UPDATE meta SET value = CAST(x'ff' AS TEXT) WHERE key = 'created'", "'created'", "value",
     "text that is not UTF-8"),
    ("DELETE FROM meta WHERE key = 'version'", "'version'", "value",
     "null is not a version number"),
    ("UPDATE meta SET value = '0' WHERE key = 'version'", "'version'", "value",
     "0 is not a version number"),
], ids=["key", "value", "no version", "version 0"])
def test_a_damaged_meta_row_is_named(kind: Kind, sql: str, row: str, column: str,
                                     problem: str, tmp_path: Path) -> None:
    db = _made(kind, tmp_path)
    _edit(db, sql)
    exc = _refused(kind, db, kind.open, kind.terms.damaged)
    assert isinstance(exc, DamagedError)
    if kind.name == "study" and row == "'version'" and "null" in problem:
        problem, column, row = "no row 'version'", None, None  # its meta says what it lacks
    assert (exc.table, exc.column) == ("meta", column) and problem in exc.problem, str(exc)
    assert row is None or (exc.row or "").startswith(row)


@STORES
def test_a_newer_version_is_refused_not_damaged(kind: Kind, tmp_path: Path) -> None:
    db = _made(kind, tmp_path)
    _edit(db, "UPDATE meta SET value = '2' WHERE key = 'version'")
    exc = _refused(kind, db, kind.open, kind.terms.refused)
    assert not isinstance(exc, DamagedError)
    assert "was written by a newer hlsa (database format version 2; this one reads version " \
           "1): upgrade grammarc" in str(exc)


@STORES
def test_a_missing_table_is_damage(kind: Kind, tmp_path: Path) -> None:
    db = _made(kind, tmp_path)
    table = kind.cells["json"][0]
    _edit(db, f"DROP TABLE {table}")
    exc = _refused(kind, db, kind.open, kind.terms.damaged)
    assert f"incomplete {kind.terms.name} (no table {table})" in str(exc)


# -- whole files ------------------------------------------------------------------------------

@STORES
def test_a_file_that_is_not_sqlite_is_refused(kind: Kind, tmp_path: Path) -> None:
    db = tmp_path / "notes.db"
    db.write_text("my precious notes\n" * 10)
    exc = _refused(kind, db, kind.open, kind.terms.refused)
    assert f"is not a {kind.terms.name} (not an SQLite file); it was not changed" in str(exc)
    assert not isinstance(exc, DamagedError)


@STORES
def test_another_programs_database_is_refused_not_damaged(kind: Kind, tmp_path: Path) -> None:
    db = tmp_path / "other.db"
    with sqlite3.connect(db) as conn:
        conn.execute("CREATE TABLE customers (name TEXT)")
    conn.close()
    exc = _refused(kind, db, kind.open, kind.terms.refused)
    assert f"is not a {kind.terms.name} (an SQLite database, its tables: customers)" in str(exc)
    assert not isinstance(exc, DamagedError)
    with sqlite3.connect(db) as conn:  # its own table meta, of other columns or values
        conn.execute("CREATE TABLE meta (key TEXT, value TEXT)")
        conn.execute("INSERT INTO meta VALUES ('format', 'someone else''s')")
    conn.close()
    exc = _refused(kind, db, kind.open, kind.terms.refused)
    assert "(its table meta is not hlsa's)" in str(exc) and not isinstance(exc, DamagedError)


@STORES
def test_a_truncated_file_is_damage(kind: Kind, tmp_path: Path) -> None:
    db = _made(kind, tmp_path)
    data = db.read_bytes()
    db.write_bytes(data[:len(data) // 2])
    exc = _refused(kind, db, kind.open, kind.terms.damaged)
    assert "is damaged: SQLite says: database disk image is malformed; it was not changed" \
        in str(exc)


@STORES
def test_a_zeroed_page_is_refused_before_anything_is_written(kind: Kind, tmp_path: Path) -> None:
    """Each page but the first (the header: not a database) zeroed in turn: reading the
    whole database refuses it as damaged (what SQLite says, or its check of the file),
    and changes no byte."""
    db = _made(kind, tmp_path)
    data = db.read_bytes()
    page = 4096
    assert len(data) % page == 0
    for n in range(1, len(data) // page):
        db.write_bytes(data[:n * page] + bytes(page) + data[(n + 1) * page:])
        exc = _refused(kind, db, kind.read, kind.terms.damaged)
        assert "SQLite" in str(exc), (n, str(exc))


@STORES
def test_a_killed_writers_journal_is_kept_when_refused(kind: Kind, tmp_path: Path) -> None:
    """A writer killed before it closed leaves SQLite's journal (-wal): another run (study)
    refused on that file changes no byte of it or of its journal; the same one resumes."""
    db = tmp_path / "x.db"
    subprocess.run([sys.executable, "-c", kind.killed.replace("DB", str(db))], check=True,
                   cwd=tmp_path)
    wal = db.with_name("x.db-wal")
    assert wal.exists()

    def digests() -> dict[str, str]:
        return {k: v for k, v in _folder(tmp_path).items() if not k.endswith(("-shm", ".lock"))}

    before = digests()
    with pytest.raises(kind.terms.refused):
        kind.other(db)
    assert digests() == before
    kind.read(db)
    store = kind.open(db)
    try:
        kind.write(store)
    finally:
        store.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.db"]


@STORES
def test_a_busy_file_is_not_damage(kind: Kind, tmp_path: Path,
                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """Another program holding SQLite's write lock makes a write wait, then fail as busy (the
    store's error, exit 2 for the command line), and the store can write once it is free."""
    monkeypatch.setattr(sqlite, "TIMEOUT", 0.05)
    db = _made(kind, tmp_path)
    store = kind.open(db)
    try:
        other = sqlite3.connect(db, isolation_level=None)
        other.execute("BEGIN IMMEDIATE")
        with pytest.raises(kind.terms.error) as info:
            kind.write(store)
        assert not isinstance(info.value, kind.terms.refused)
        assert f"{db} is busy (another program holds it): database is locked" in str(info.value)
        other.execute("ROLLBACK")
        other.close()
        kind.write(store)
    finally:
        store.close()


@STORES
@pytest.mark.parametrize(("exc", "said"), [
    (sqlite3.OperationalError("disk I/O error"), "cannot write the"),
    (sqlite3.OperationalError("database or disk is full"), "cannot write the"),
    (sqlite3.OperationalError("unable to open database file"), "cannot write the"),
    (sqlite3.DatabaseError("file is not a database"), "is not a"),
    (sqlite3.DatabaseError("database disk image is malformed"), "is damaged"),
], ids=["io", "full", "open", "not a database", "malformed"])
def test_what_sqlite_says_is_the_stores_error(kind: Kind, exc: sqlite3.Error, said: str) -> None:
    path = Path("x.db")
    with pytest.raises(kind.terms.error) as info, sqlite.mapped(path, kind.terms, "write"):
        raise exc
    assert said in str(info.value) and str(info.value).startswith("x.db")
    refused = said in ("is not a", "is damaged")
    assert isinstance(info.value, kind.terms.refused) == refused
    assert isinstance(info.value, kind.terms.damaged) == (said == "is damaged")


# -- the lock ---------------------------------------------------------------------------------

@STORES
def test_one_writer_at_a_time_and_no_lock_file_after(kind: Kind, tmp_path: Path) -> None:
    db = _made(kind, tmp_path)
    store = kind.open(db)
    try:
        assert (tmp_path / "x.db.lock").read_text() == str(os.getpid())
        with pytest.raises(kind.terms.error) as info:
            kind.open(db)
        assert not isinstance(info.value, kind.terms.refused)
        assert f"{db} is in use by another {kind.terms.holder} (process {os.getpid()}): " \
               f"{kind.terms.wait}" in str(info.value)
    finally:
        store.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.db"]
    kind.open(db).close()  # released


@STORES
def test_a_killed_writers_lock_file_is_taken_and_then_removed(kind: Kind,
                                                              tmp_path: Path) -> None:
    """The lock file a killed writer leaves holds its process id; nobody holds its lock, so
    the next writer takes it, and removes it when it closes."""
    db = _made(kind, tmp_path)
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    (tmp_path / "x.db.lock").write_text(dead)
    store = kind.open(db)
    try:
        assert (tmp_path / "x.db.lock").read_text() == str(os.getpid())
        kind.write(store)
    finally:
        store.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.db"]


@STORES
def test_a_lock_file_removed_while_it_was_locked_is_taken_again(
        kind: Kind, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A writer that locks a lock file another just removed (closing, or refusing a file)
    would hold a lock nobody else sees: it locks the file at the path instead."""
    real = lock.lock_fd
    calls = []

    def removed_first(fd: int) -> None:
        calls.append(fd)
        if len(calls) == 1:
            (tmp_path / "x.db.lock").unlink()
        real(fd)

    monkeypatch.setattr(lock, "lock_fd", removed_first)
    held = lock.FileLock(tmp_path / "x.db", kind.terms)
    try:
        assert len(calls) == 2 and held.fd is not None and lock.names(held.path, held.fd)
    finally:
        held.release()
    assert not held.path.exists()


@STORES
def test_a_lock_file_that_cannot_be_written_still_locks(
        kind: Kind, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The process id in the lock file only says who holds it: a full disk that refuses it
    refuses no lock (and the next writer is told it is in use, without an id)."""
    def full(fd: int, length: int) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "ftruncate", full)
    held = lock.FileLock(tmp_path / "x.db", kind.terms)
    try:
        with pytest.raises(kind.terms.error, match=f"is in use by another "
                                                   f"{kind.terms.holder}: "):
            lock.FileLock(tmp_path / "x.db", kind.terms)
    finally:
        held.release()


def test_releasing_leaves_a_lock_file_that_another_made_since(tmp_path: Path) -> None:
    held = lock.FileLock(tmp_path / "x.db", LEARNING)
    held.path.unlink()
    held.path.write_text("someone else's")
    held.release()
    assert held.path.read_text() == "someone else's"


# -- what a failed start leaves ---------------------------------------------------------------

@STORES
@pytest.mark.parametrize("was", ["absent", "empty"])
def test_a_store_that_kept_nothing_leaves_the_file_as_it_was(kind: Kind, was: str,
                                                             tmp_path: Path) -> None:
    db = tmp_path / "x.db"
    if was == "empty":
        db.touch()
    store = kind.open(db)
    assert store.abandon() is True
    assert sorted(p.name for p in tmp_path.iterdir()) == ([] if was == "absent" else ["x.db"])
    assert was == "absent" or db.read_bytes() == b""


@STORES
def test_a_store_that_kept_something_is_kept(kind: Kind, tmp_path: Path) -> None:
    db = tmp_path / "x.db"
    store = kind.open(db)
    kind.write(store)
    assert store.abandon() is False
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.db"]
    kind.read(db)


def test_putting_back_removes_every_side_file(tmp_path: Path) -> None:
    db = tmp_path / "x.db"
    for name in ("x.db", "x.db-wal", "x.db-shm", "x.db-journal"):
        (tmp_path / name).write_bytes(b"x")
    files.put_back(db, "empty")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.db"] and db.read_bytes() == b""
    files.put_back(db, "absent")
    assert list(tmp_path.iterdir()) == []


# -- what is written --------------------------------------------------------------------------

def test_json_is_written_compact_in_order_and_never_nan() -> None:
    assert cells.dumps({"z": [1, 0.5], "a": {"é": None}}) == '{"z":[1,0.5],"a":{"é":null}}'
    for bad in (float("nan"), float("inf"), {"x": [float("-inf")]}):
        with pytest.raises(ValueError):
            cells.dumps(bad)


def test_a_huge_integer_of_seconds_is_said_without_overflowing() -> None:
    for value in (10 ** 400, 2 ** 2000):
        with pytest.raises(cells.Bad, match="is not a finite number of seconds"):
            cells.seconds(value, "integer", "seconds")
    assert not cells.finite(10 ** 400) and not cells.finite(True) and cells.finite(10 ** 300)


# -- databases written by an earlier version --------------------------------------------------

def test_a_learning_database_of_an_earlier_version_is_read_and_resumed(tmp_path: Path) -> None:
    """A database written by grammarc 0.1.0 (5 episodes of the paper's cell, seed 3): verify,
    read and resume it; the session that resumes is recorded with its episode."""
    db = tmp_path / "learn.db"
    shutil.copy(DATA / "learning-v1.db", db)
    found = verify(db)
    assert found.ok and (found.episodes, found.runs) == (5, 1), found.problems
    with Store.read(db) as store:
        info = store.info
        assert [e.episode for e in store.log()] == [0, 1, 2, 3, 4]
        assert store.environment_snapshot() is not None
    with Store.open(db, info.machine, command=info.command, options=info.options,
                    seed=info.seed, backend=info.backend) as store:
        learner = store.learner()
        assert learner.episodes == 5
        store.commit(learner, learner.run_episode(lambda e, a: True))
    found = verify(db)
    assert found.ok and (found.episodes, found.runs) == (6, 2), found.problems
    assert sorted(p.name for p in tmp_path.iterdir()) == ["learn.db"]


def test_a_study_database_of_an_earlier_version_is_read_and_resumed(tmp_path: Path) -> None:
    """A results database written by grammarc 0.1.0 (two points, their keys in sorted
    order as it wrote them): read back, and written on, as the study it holds."""
    import json

    db = tmp_path / "study.db"
    shutil.copy(DATA / "study-v1.db", db)
    conn = sqlite3.connect(db)
    identity = json.loads(conn.execute("SELECT value FROM meta WHERE key = 'identity'")
                          .fetchone()[0])
    conn.close()
    with StudyStore.open(db, identity, {}) as store:
        got = store.records()
        assert [(r.index, r.status) for r in got] == [(0, "done"), (1, "done")]
        assert all(list(r.values or {}) == sorted(r.values or {}) for r in got)
        store.put(got[1])
        assert store.records() == got
    with pytest.raises(StudyRefusedError, match="holds another study"):
        StudyStore.open(db, {**identity, "seeds": [9]}, {})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study.db"]


def test_options_added_since_leave_an_earlier_study_the_same_study() -> None:
    """The options the earlier version's study holds are the identity's; those added since
    are marked, and their defaults left out of it."""
    import json

    from hlsa.learning.options import FIELDS
    from hlsa.studies.study import option_defaults

    conn = sqlite3.connect(DATA / "study-v1.db")
    identity = json.loads(conn.execute("SELECT value FROM meta WHERE key = 'identity'")
                          .fetchone()[0])
    conn.close()
    assert option_defaults() == identity["option_defaults"]
    added = {p.name for p in FIELDS if p.added}
    assert added and not added & set(identity["option_defaults"])


def test_the_kinds_cover_both_stores() -> None:
    assert {k.terms.damaged for k in KINDS} == {StoreDamagedError, StudyDamagedError}
    assert {k.terms.error for k in KINDS} == {StoreError, StudyError}
    assert {k.terms.refused for k in KINDS} == {StoreRefusedError, StudyRefusedError}
