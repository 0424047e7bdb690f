"""Damage below the rows: pages of the file, another program's database, a killed writer.

A learning database that SQLite itself finds damaged, or whose log does not
hold exactly the snapshot's episodes, is refused by every command that would
use it, before anything is written; reading never changes a file.
"""

from __future__ import annotations

import hashlib
import shlex
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest
from hlsa.durable.verify import verify

from .harness import ROOT, SPECS, cli

PAPER = str(SPECS / "grab_strut.hgd")
LIGHTS_ON = str(SPECS / "grab_strut_lights_on.toml")
PEER = ROOT / "examples" / "robot_peer.py"
PAGE = 4096


def _digest(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())
            if p.is_file()}


def _killed_run(db: Path) -> Path:
    """`db` as a run of 30 episodes (seed 1) killed before it closed leaves it: with the
    journal (-wal) SQLite had not yet folded into the file."""
    code = f"""
import os
from hlsa import Machine
from hlsa.durable.store import Store
from hlsa.model.machine import EXAMPLE
store = Store.open({str(db)!r}, Machine.model_validate(EXAMPLE), seed=1)
learner = store.learner()
for _ in range(30):
    store.commit(learner, learner.run_episode(lambda e, a: True))
os._exit(0)  # as if killed: no checkpoint, no close
"""
    subprocess.run([sys.executable, "-c", code], check=True, cwd=db.parent)
    assert db.with_name(db.name + "-wal").exists()
    return db


@pytest.fixture(scope="module")
def long_run(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """A database of 150 episodes: a log over many pages."""
    db = tmp_path_factory.mktemp("long") / "learn.db"
    status, err = cli(["run", PAPER, "--scenario", LIGHTS_ON, "--db", str(db), "--episodes",
                       "150", "--seed", "2"])
    assert status == 0, err
    data = db.read_bytes()
    assert len(data) % PAGE == 0 and len(data) // PAGE > 8
    return data


def test_a_zeroed_page_is_refused_or_harmless(long_run: bytes, tmp_path: Path) -> None:
    """Zero each page in turn: a command either refuses the file (exit 1, unchanged) or
    finds it sound, and then `log --verify` finds it sound too."""
    pages = len(long_run) // PAGE
    refused = 0
    for page in range(1, pages):  # page 0 holds the header: "not a database"
        folder = tmp_path / f"p{page}"
        folder.mkdir()
        db = folder / "learn.db"
        data = long_run[:page * PAGE] + bytes(PAGE) + long_run[(page + 1) * PAGE:]
        db.write_bytes(data)
        sound = verify(db).ok
        assert db.read_bytes() == data
        for args in (["run", PAPER, "--scenario", LIGHTS_ON, "--db", str(db), "--episodes",
                      "152", "--seed", "2"],
                     ["export", "--db", str(db), "-o", str(folder / "out.hgd")],
                     ["log", "--db", str(db), "--last", "2"]):
            db.write_bytes(data)
            before = _digest(folder)
            status, err = cli(args)
            assert "Traceback" not in err and "internal error" not in err, err
            if sound:
                assert status == 0, (page, args[0], err)
            else:
                assert status == 1, (page, args[0], err)
                assert "is damaged" in err, (page, args[0], err)
                assert _digest(folder) == before, (page, args[0])  # no file changed or made
        refused += not sound
    assert refused > pages // 2  # most pages hold the log: zeroing them is damage


def test_a_deleted_log_row_is_not_resumed(long_run: bytes, tmp_path: Path) -> None:
    db = tmp_path / "learn.db"
    db.write_bytes(long_run)
    with sqlite3.connect(db) as conn:
        conn.execute("DELETE FROM episodes WHERE idx = 70")
    conn.close()
    before = db.read_bytes()
    status, err = cli(["run", PAPER, "--scenario", LIGHTS_ON, "--db", str(db), "--episodes",
                       "152", "--seed", "2"])
    assert status == 1 and "table episodes: 149 rows, but the snapshot holds 150 episodes" in err
    assert db.read_bytes() == before


def test_another_programs_meta_table_is_not_damage(tmp_path: Path) -> None:
    db = tmp_path / "other.db"
    with sqlite3.connect(db) as conn:
        conn.execute("CREATE TABLE meta (key TEXT, value TEXT)")
        conn.execute("INSERT INTO meta VALUES ('format', 'someone else''s, not JSON')")
    conn.close()
    before = db.read_bytes()
    for args in (["log", "--db", str(db)], ["export", "--db", str(db)],
                 ["run", PAPER, "--scenario", LIGHTS_ON, "--db", str(db), "--episodes", "2"]):
        status, err = cli(args)
        assert status == 1, err
        assert "not a learning database" in err and "damaged" not in err, err
    assert db.read_bytes() == before


def test_reading_after_a_killed_run_changes_nothing(tmp_path: Path) -> None:
    """A run killed mid-way leaves SQLite's journal: verify, log and export read it as it is
    (a read-write reader would fold the journal into the file when it closes)."""
    db = _killed_run(tmp_path / "learn.db")
    before = {k: v for k, v in _digest(tmp_path).items() if not k.endswith("-shm")}
    result = verify(db)
    assert result.ok and result.episodes == 30, result.problems
    for args in (["log", "--db", str(db)], ["export", "--db", str(db), "-o", "-"]):
        status, err = cli(args)
        assert status == 0, err
    after = {k: v for k, v in _digest(tmp_path).items() if not k.endswith("-shm")}
    assert after == before  # the index file (-shm) is SQLite's to rebuild


def test_verify_names_a_damaged_snapshot_once(long_run: bytes, tmp_path: Path) -> None:
    db = tmp_path / "learn.db"
    db.write_bytes(long_run)
    with sqlite3.connect(db) as conn:
        conn.execute("UPDATE snapshot SET rng = 'x'")
    conn.close()
    result = verify(db)
    named = [p for p in result.problems if "snapshot" in p]
    assert len(named) == 1 and named[0].startswith("table snapshot, row 1, column rng: not "
                                                   "JSON"), result.problems


def test_an_empty_database_file_is_left_as_it_was(tmp_path: Path) -> None:
    """A run that fails before its first episode puts an empty file back as it was, with no
    lock or journal beside it."""
    db = tmp_path / "empty.db"
    db.write_bytes(b"")
    command = shlex.join([sys.executable, str(PEER), "--fault", "bad-version"])
    status, err = cli(["run", PAPER, "--backend", "process", "--backend-arg",
                       f"command={command}", "--episodes", "3", "--db", str(db)])
    assert status == 2, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.db"]
    assert db.read_bytes() == b""


def test_files_over_the_limits_are_refused_without_being_read(tmp_path: Path) -> None:
    """A machine JSON over 256 MiB and a scenario over 64 MiB (sparse files here) are
    refused from their size, by the API and by the command line."""
    import hlsa
    import hlsa.model.machine as machine_module
    import hlsa.simulation.scenario as scenario_module

    machine = tmp_path / "huge.json"
    with open(machine, "wb") as f:
        f.truncate(machine_module.MAX_BYTES + 1)
    scenario = tmp_path / "huge.toml"
    with open(scenario, "wb") as f:
        f.truncate(scenario_module.MAX_BYTES + 1)
    with pytest.raises(hlsa.MachineError, match="more than the 256 MiB a compiled machine"):
        hlsa.Machine.load(machine)
    with pytest.raises(hlsa.MachineError, match="more than the 256 MiB"):
        hlsa.Machine.loads(b" " * (machine_module.MAX_BYTES + 1))
    paper = hlsa.Machine.load(ROOT / "tests" / "hlsa" / "data" / "grab_strut.machine.json")
    with pytest.raises(hlsa.ScenarioError, match="more than the 64 MiB a scenario may have"):
        hlsa.Scenario.load(scenario, paper)
    for args in (["run", str(machine), "--scenario", LIGHTS_ON],
                 ["run", PAPER, "--scenario", str(scenario)]):
        status, err = cli(args)
        assert status == 1 and "MiB, more than the" in err, err


def test_refusing_a_killed_runs_database_changes_nothing(tmp_path: Path) -> None:
    """A database a killed run left with its journal, refused (another seed), keeps every
    byte of the file and of the journal (the lock file holds whoever holds the lock)."""
    db = _killed_run(tmp_path / "learn.db")
    before = {k: v for k, v in _digest(tmp_path).items() if not k.endswith(("-shm", ".lock"))}
    import hlsa
    from hlsa.durable.store import Store
    from hlsa.model.machine import EXAMPLE

    machine = hlsa.Machine.model_validate(EXAMPLE)
    with pytest.raises(hlsa.StoreRefusedError, match="seed"):
        Store.open(db, machine, seed=2)
    after = {k: v for k, v in _digest(tmp_path).items() if not k.endswith(("-shm", ".lock"))}
    assert after == before
    with Store.open(db, machine, seed=1) as store:  # the same run resumes from it
        assert store.episodes == 30


def test_a_schema_with_a_word_of_the_file_system_is_damage(learned_small: Path) -> None:
    """SQLite's error code decides: an edited schema whose message holds the word `access`
    is damage (exit 1), not a problem of the disk (exit 2)."""
    with sqlite3.connect(learned_small) as conn:
        conn.execute("PRAGMA writable_schema = ON")
        conn.execute("UPDATE sqlite_master SET sql = 'CREATE TABLE runs (x) access' "
                     "WHERE name = 'runs'")
    conn.close()
    for args in (["log", "--db", str(learned_small)], ["export", "--db", str(learned_small)]):
        status, err = cli(args)
        assert status == 1 and "is damaged" in err and "access" in err, err


@pytest.fixture
def learned_small(tmp_path: Path) -> Path:
    db = tmp_path / "learn.db"
    status, err = cli(["run", PAPER, "--scenario", LIGHTS_ON, "--db", str(db), "--episodes",
                       "4"])
    assert status == 0, err
    return db
