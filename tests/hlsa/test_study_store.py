"""The results database: points as they finish, reopened, other studies refused."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest
from hlsa import StudyError, StudyRefusedError
from hlsa.studies.store import PointRecord, StudyStore

IDENTITY = {"machine": "m", "seeds": [0, 1], "space": {"grids": [[]]}}


def record(key: str, index: int, status: str = "done") -> PointRecord:
    values = {"at_optimum(s)": {"value": 0.25, "sd": 0.1}} if status == "done" else None
    return PointRecord(key, index, '{"f_R":0.9}', 0, index, status, values,
                       None if status == "done" else "boom", 1, 1, 0.5)


def test_points_are_kept_and_read_back(tmp_path: Path) -> None:
    db = tmp_path / "s.db"
    with StudyStore.open(db, IDENTITY, {"any": "thing"}) as store:
        assert store.records() == []
        store.put(record("b", 1, "failed"))
        store.put(record("a", 0))
    with StudyStore.open(db, IDENTITY, {"any": "thing"}) as store:
        got = store.records()
        assert [(r.key, r.status, r.error) for r in got] == [("a", "done", None),
                                                              ("b", "failed", "boom")]
        assert got[0] == record("a", 0)
        store.put(record("b", 1))   # a failed point computed again replaces its failure
        assert [r.status for r in store.records()] == ["done", "done"]
    conn = sqlite3.connect(db)
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    conn.close()


def test_another_study_is_refused_and_the_file_left_as_it_is(tmp_path: Path) -> None:
    db = tmp_path / "s.db"
    with StudyStore.open(db, IDENTITY, {}) as store:
        store.put(record("a", 0))
    before = db.read_bytes()
    other = {**IDENTITY, "seeds": [0, 1, 2]}
    with pytest.raises(StudyRefusedError, match=r"holds another study and was not changed:\n"
                                                r"  seeds: the database has \[0, 1\], this "
                                                r"study \[0, 1, 2\]\nto continue"):
        StudyStore.open(db, other, {})
    assert db.read_bytes() == before


def test_files_that_are_not_study_databases_are_refused(tmp_path: Path) -> None:
    text = tmp_path / "notes.db"
    text.write_text("hello, this is not SQLite\n" * 10)
    with pytest.raises(StudyRefusedError, match="is not a study database"):
        StudyStore.open(text, IDENTITY, {})
    other = tmp_path / "other.db"
    conn = sqlite3.connect(other)
    conn.execute("CREATE TABLE episodes (x)")
    conn.commit()
    conn.close()
    with pytest.raises(StudyRefusedError, match="is not a study database"):
        StudyStore.open(other, IDENTITY, {})
    with pytest.raises(StudyError, match="is a directory"):
        StudyStore.open(tmp_path, IDENTITY, {})
    with pytest.raises(StudyError, match="does not exist"):
        StudyStore.open(tmp_path / "no" / "s.db", IDENTITY, {})


def test_one_study_at_a_time(tmp_path: Path) -> None:
    db = tmp_path / "s.db"
    with StudyStore.open(db, IDENTITY, {}), \
            pytest.raises(StudyError, match="is in use by another study"):
        StudyStore.open(db, IDENTITY, {})
    with StudyStore.open(db, IDENTITY, {}):
        pass
