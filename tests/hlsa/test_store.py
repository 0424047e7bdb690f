"""Learning databases and snapshot files: resume exactly, refuse what does not fit.

Refusals must name what differs and leave the file as it was; nothing that is
not a learning database is ever written to.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
from pathlib import Path
from typing import Any

import hlsa
import numpy as np
import pytest
from hlsa import (
    Learner,
    Options,
    Simulator,
    Store,
    StoreError,
    StoreRefusedError,
    run_session,
    seed_streams,
)
from hlsa.rng import generator_from_state, generator_state, set_generator_state
from hlsa.simulation.simulator import scenario_fingerprint

from .conftest import act, machine, prod, scenario


def tiny() -> hlsa.Machine:
    return machine({"e1": [act("a1", 0.1), act("a2", 0.3)], "e2": [act("a3", 0.2)]},
                   {"go": {"S": [prod("e1", "S"), prod("e2")]},
                    "come": {"T": [prod("e2", "e1")]}},
                   states=("on", "off"))


def other() -> hlsa.Machine:
    return machine({"e1": [act("a1", 0.1), act("a2", 0.4)], "e2": [act("a3", 0.2)]},
                   {"go": {"S": [prod("e1", "S"), prod("e2")]}}, states=("on", "off"))


def tiny_scenario(m: hlsa.Machine, extra: str = "") -> hlsa.Scenario:
    return scenario(m, {"a1": {"on": 0.9, "off": 0.2}, "a2": 0.6, "a3": 0.8}, episodes=60,
                    extra=extra or 'switches = [ { at = 25, to = "off", observed = false } ]')


def file_digest(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def dump(path: Path) -> tuple[Any, ...]:
    """Everything but times, read with sqlite3 itself."""
    conn = sqlite3.connect(path)
    try:
        snap = conn.execute("SELECT * FROM snapshot").fetchall()
        log = conn.execute("SELECT idx, believed, reported, true_state, task, derivation, "
                           "actions, outcomes, aborted, action_costs, production_costs "
                           "FROM episodes ORDER BY idx").fetchall()
    finally:
        conn.close()
    return snap, log


def durable_run(db: Path, m: hlsa.Machine, sc: hlsa.Scenario, episodes: int, seed: int = 4,
                **open_args: Any) -> None:
    """What `grammarc run --db` does: open, resume the learner and the simulator, run."""
    with Store.open(db, m, seed=seed, backend="simulator", **open_args) as store:
        learner = store.learner()
        env = Simulator(sc, seed_streams(seed)[1])
        store.restore_environment(env)
        run_session(learner, env, episodes - store.episodes, store=store)


def test_resume_in_pieces_equals_one_run(tmp_path: Path) -> None:
    m = tiny()
    sc = tiny_scenario(m)
    durable_run(tmp_path / "whole.db", m, sc, 60)
    for target in (1, 7, 7, 24, 25, 26, 59, 60):
        durable_run(tmp_path / "pieces.db", m, sc, target)
    assert dump(tmp_path / "pieces.db") == dump(tmp_path / "whole.db")
    with Store.read(tmp_path / "pieces.db") as store:
        assert store.episodes == 60 and len(store.log()) == 60
        assert [e.true_state for e in store.log()][24:26] == ["on", "off"]
        # a session is recorded with its first episode: the second 7 learned none
        assert [r["episodes_at_start"] for r in store.runs()] == [0, 1, 7, 24, 25, 26, 59]
        learner = store.learner()
    # the store's learner continues exactly as an uninterrupted learner would
    a = Learner(m, seed=seed_streams(4)[0])
    env = Simulator(sc, seed_streams(4)[1])
    run_session(a, env, 60)
    assert learner.state.equals(a.state)
    assert learner.rng.bit_generator.state == a.rng.bit_generator.state


def test_resume_without_restoring_the_simulator_is_caught(tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    """The equality above is not vacuous: forgetting the environment's state breaks it."""
    m = tiny()
    sc = tiny_scenario(m)
    durable_run(tmp_path / "whole.db", m, sc, 40)
    monkeypatch.setattr(Simulator, "restore", lambda self, data: None)
    for target in (10, 20, 40):
        durable_run(tmp_path / "broken.db", m, sc, target)
    assert dump(tmp_path / "broken.db") != dump(tmp_path / "whole.db")


def test_markov_transitions_resume_exactly(tmp_path: Path) -> None:
    m = tiny()
    sc = tiny_scenario(m, "[transitions]\nobserved = false\non = { off = 0.2 }\n"
                          "off = { on = 0.3 }\n")
    durable_run(tmp_path / "whole.db", m, sc, 50)
    for target in (13, 31, 50):
        durable_run(tmp_path / "pieces.db", m, sc, target)
    assert dump(tmp_path / "pieces.db") == dump(tmp_path / "whole.db")


@pytest.mark.parametrize(("change", "message"), [
    ({"machine": "other"}, "machine: the database has test"),
    ({"command": "come"}, "command: the database has go, this run come"),
    ({"options": Options(f_R=0.9)}, "option f_R: the database has 1.0, this run 0.9"),
    ({"seed": 8}, "seed: the database has 4, this run 8"),
    ({"backend": "tcp"}, "backend: the database has simulator, this run tcp"),
])
def test_another_run_is_refused_and_the_file_unchanged(tmp_path: Path, change: dict[str, Any],
                                                       message: str) -> None:
    m = tiny()
    db = tmp_path / "run.db"
    durable_run(db, m, tiny_scenario(m), 5)
    digest, content = file_digest(db), dump(db)
    args: dict[str, Any] = {"command": "go", "options": Options(), "seed": 4,
                            "backend": "simulator"}
    target = m
    for key, value in change.items():
        if key == "machine":
            target = other()
        else:
            args[key] = value
    with pytest.raises(StoreRefusedError) as info:
        Store.open(db, target, **args)
    text = str(info.value)
    assert "belongs to another run and was not changed" in text and message in text
    assert "use another database file" in text
    assert file_digest(db) == digest and dump(db) == content
    Store.open(db, m, command="go", seed=4, backend="simulator").close()  # still fine


def one_episode(store: Store) -> None:
    learner = store.learner()
    store.commit(learner, learner.run_episode(lambda e, a: True))


def test_backend_options_may_change_between_sessions(tmp_path: Path) -> None:
    m = tiny()
    db = tmp_path / "run.db"
    with Store.open(db, m, backend="tcp", backend_options={"port": "7070"}) as store:
        one_episode(store)
    with Store.open(db, m, backend="tcp", backend_options={"port": "7071"}) as store:
        one_episode(store)
        assert [r["backend_options"] for r in store.runs()] == [{"port": "7070"},
                                                                 {"port": "7071"}]
        assert store.info.backend_options == {"port": "7070"}


def test_a_session_that_learns_nothing_changes_no_byte(tmp_path: Path) -> None:
    """Opening a run's database, reading it and closing it (a `run --db` with nothing left to
    run) writes nothing: the file and the folder are as they were, the runs as many."""
    m = tiny()
    db = tmp_path / "run.db"
    durable_run(db, m, tiny_scenario(m), 5)
    before = sorted(tmp_path.iterdir()), file_digest(db)
    assert before[0] == [db]  # no lock file, no journal left by the run
    for _ in range(2):
        durable_run(db, m, tiny_scenario(m), 5)  # nothing to run
        with Store.open(db, m, seed=4, backend="simulator", note="only looking") as store:
            assert store.episodes == 5 and store.learner().episodes == 5
            store.restore_environment(Simulator(tiny_scenario(m)))
        assert (sorted(tmp_path.iterdir()), file_digest(db)) == before
    with Store.read(db) as store:
        assert len(store.runs()) == 1
    durable_run(db, m, tiny_scenario(m), 6)  # one more episode: its session is recorded
    with Store.read(db) as store:
        assert [r["episodes_at_start"] for r in store.runs()] == [0, 5]


class FailingInserts:
    """A connection whose inserts into the log fail as a full disk would, mid-transaction."""

    def __init__(self, conn: sqlite3.Connection) -> None:
        self.conn = conn

    def execute(self, sql: str, *args: Any) -> Any:
        if sql.startswith("INSERT INTO episodes"):
            raise sqlite3.OperationalError("database or disk is full")
        return self.conn.execute(sql, *args)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.conn, name)


def test_a_failed_first_commit_records_its_session_with_the_next(tmp_path: Path) -> None:
    """The session's row is written in the transaction of its first episode: a commit that
    fails leaves neither, and the next commit writes both."""
    m = tiny()
    db = tmp_path / "run.db"
    with Store.open(db, m) as store:
        one_episode(store)
    with Store.open(db, m, note="second") as store:
        learner = store.learner()
        record = learner.run_episode(lambda e, a: True)
        real = store._conn
        store._conn = FailingInserts(real)  # type: ignore[assignment]
        with pytest.raises(StoreError, match="cannot write the learning database: database "
                                             "or disk is full"):
            store.commit(learner, record)
        store._conn = real
        assert [r["note"] for r in store.runs()] == [""] and store.refresh() == 1
        store.commit(learner, record)
        assert [r["note"] for r in store.runs()] == ["", "second"]
        assert store.runs()[1]["episodes_at_start"] == 1


def test_files_that_are_not_learning_databases(tmp_path: Path) -> None:
    m = tiny()
    text = tmp_path / "notes.db"
    text.write_text("my precious notes\n" * 10)
    with pytest.raises(StoreRefusedError, match="not a learning database \\(not an SQLite"):
        Store.open(text, m)
    assert text.read_text() == "my precious notes\n" * 10
    foreign = tmp_path / "foreign.db"
    conn = sqlite3.connect(foreign)
    conn.execute("CREATE TABLE customers (name TEXT)")
    conn.execute("INSERT INTO customers VALUES ('ada')")
    conn.commit()
    conn.close()
    digest = file_digest(foreign)
    with pytest.raises(StoreRefusedError, match="is not a learning database \\(an SQLite "
                       "database, its tables: customers\\)"):
        Store.open(foreign, m)
    with pytest.raises(StoreRefusedError):
        Store.read(foreign)
    assert file_digest(foreign) == digest
    with pytest.raises(StoreError, match="no such learning database"):
        Store.read(tmp_path / "missing.db")
    assert not (tmp_path / "missing.db").exists()
    with pytest.raises(StoreError, match="no directory"):
        Store.open(tmp_path / "no" / "such.db", m)
    with pytest.raises(StoreError, match="is a directory"):
        Store.open(tmp_path, m)
    empty = tmp_path / "empty.db"
    empty.touch()
    with Store.open(empty, m) as store:  # an empty file is a new database
        assert store.episodes == 0


def test_a_corrupt_database_is_refused_without_a_traceback(tmp_path: Path) -> None:
    m = tiny()
    db = tmp_path / "run.db"
    durable_run(db, m, tiny_scenario(m), 20)
    data = bytearray(db.read_bytes())
    rnd = np.random.default_rng(0)
    data[100:] = rnd.integers(0, 256, len(data) - 100, dtype=np.uint8).tobytes()
    db.write_bytes(bytes(data))
    for suffix in ("-wal", "-shm"):
        db.with_name(db.name + suffix).unlink(missing_ok=True)
    digest = file_digest(db)
    with pytest.raises(StoreRefusedError) as info, \
            Store.open(db, m, seed=4, backend="simulator") as store:
        store.learner()
    assert str(db) in str(info.value)
    assert "is damaged: SQLite says: database disk image is malformed" in str(info.value)
    with pytest.raises(StoreRefusedError):
        Store.read(db)
    assert file_digest(db) == digest


def test_a_corrupt_snapshot_is_refused(tmp_path: Path) -> None:
    m = tiny()
    db = tmp_path / "run.db"
    durable_run(db, m, tiny_scenario(m), 3)
    conn = sqlite3.connect(db)
    conn.execute("UPDATE snapshot SET state = ?", (b"HLSA-STATE 1\n[]\n",))
    conn.commit()
    conn.close()
    digest = file_digest(db)
    with pytest.raises(StoreError, match=r"does not fit machine|inconsistent|corrupt"), \
            Store.open(db, m, seed=4, backend="simulator") as store:  # refused when opened
        store.learner()
    assert file_digest(db) == digest


def test_a_newer_format_is_refused(tmp_path: Path) -> None:
    m = tiny()
    db = tmp_path / "run.db"
    Store.open(db, m).close()
    conn = sqlite3.connect(db)
    conn.execute("UPDATE meta SET value = '2' WHERE key = 'version'")
    conn.commit()
    conn.close()
    digest = file_digest(db)
    for opener in (lambda: Store.open(db, m), lambda: Store.read(db)):
        with pytest.raises(StoreRefusedError, match="written by a newer hlsa \\(database format "
                           "version 2; this one reads version 1\\)"):
            opener()
    assert file_digest(db) == digest


def test_one_run_at_a_time_but_readers_are_welcome(tmp_path: Path) -> None:
    m = tiny()
    db = tmp_path / "run.db"
    with Store.open(db, m) as store:
        learner = store.learner()
        store.commit(learner, learner.run_episode(lambda e, a: True))
        with pytest.raises(StoreError, match="in use by another run") as info:
            Store.open(db, m)
        assert not isinstance(info.value, StoreRefusedError)
        with Store.read(db) as reader:
            assert reader.episodes == 1 and len(reader.log()) == 1
            with pytest.raises(StoreError, match="opened to read"):
                reader.commit(learner, learner.run_episode(lambda e, a: True))
    Store.open(db, m).close()  # released


def test_commit_checks_the_learner(tmp_path: Path) -> None:
    m = tiny()
    with Store.open(tmp_path / "a.db", m) as store:
        learner = store.learner()
        r1 = learner.run_episode(lambda e, a: True)
        r2 = learner.run_episode(lambda e, a: True)
        with pytest.raises(StoreError, match="cannot commit episode 1 of a learner that has "
                           "learned 2 episodes: the database holds 0"):
            store.commit(learner, r2)
        del r1


def test_generator_states_round_trip() -> None:
    for bits in (np.random.PCG64(3), np.random.MT19937(3), np.random.Philox(3),
                 np.random.SFC64(3), np.random.PCG64DXSM(3)):
        rng = np.random.Generator(bits)
        rng.random(5)
        data = json.loads(json.dumps(generator_state(rng)))
        copy = generator_from_state(data)
        assert copy.random(10).tolist() == rng.random(10).tolist()
    with pytest.raises(StoreRefusedError, match="not that of a PCG64"):
        set_generator_state(np.random.default_rng(), generator_state(
            np.random.Generator(np.random.MT19937(1))))
    with pytest.raises(StoreRefusedError, match="unknown random bit generator"):
        generator_from_state({"bit_generator": "Mystery"})


# -- the built-in simulator's snapshot -------------------------------------------------

def test_simulator_snapshot_continues_exactly() -> None:
    m = tiny()
    sc = tiny_scenario(m)
    a = Simulator(sc, seed=2)
    for _ in range(20):
        a.observe()
        a.execute("e1", "a1")
    snap = json.loads(json.dumps(a.snapshot()))
    assert snap["episode"] == 19 and snap["pending_switches"] == [
        {"at": 25, "to": "off", "observed": False}]
    b = Simulator(sc, seed=99)
    b.restore(snap)
    trail_a, trail_b = [], []
    for sim, trail in ((a, trail_a), (b, trail_b)):
        for _ in range(15):
            trail.append((sim.observe(), sim.true_state, sim.execute("e1", "a2")))
    assert trail_a == trail_b and trail_a[6][1] == "off"


def test_simulator_refuses_a_foreign_snapshot() -> None:
    m = tiny()
    a = Simulator(tiny_scenario(m), seed=2)
    other_sc = scenario(m, {"a1": 0.5, "a2": 0.6, "a3": 0.8})
    assert scenario_fingerprint(other_sc) != scenario_fingerprint(tiny_scenario(m))
    with pytest.raises(StoreError, match="taken with another scenario"):
        Simulator(other_sc).restore(a.snapshot())
    bad = a.snapshot()
    bad["true_state"] = "sideways"
    with pytest.raises(StoreError, match="unknown true state 'sideways'"):
        Simulator(tiny_scenario(m)).restore(bad)
    with pytest.raises(StoreError, match="not a snapshot"):
        Simulator(tiny_scenario(m)).restore([1, 2])


def test_restore_environment_wraps_refusals(tmp_path: Path) -> None:
    m = tiny()
    db = tmp_path / "run.db"
    durable_run(db, m, tiny_scenario(m), 5)
    with Store.open(db, m, seed=4, backend="simulator") as store:
        with pytest.raises(StoreRefusedError, match="cannot continue from the saved snapshot: "
                           "simulator snapshot: it was taken with another scenario"):
            store.restore_environment(Simulator(scenario(m, {"a1": 0.5, "a2": 0.6,
                                                             "a3": 0.8})))

        class Plain:
            def observe(self) -> None:
                return None

        with pytest.raises(StoreRefusedError, match="has no restore\\(\\) hook"):
            store.restore_environment(Plain())


# -- one learner in one file ------------------------------------------------------------

def test_save_and_load_a_learner(tmp_path: Path) -> None:
    m = tiny()
    sc = tiny_scenario(m)
    a = Learner(m, options=Options(f_R=0.9), seed=3)
    env = Simulator(sc, seed=1)
    run_session(a, env, 30)
    path = tmp_path / "robot.learner"
    a.save(path)
    assert [p.name for p in tmp_path.iterdir()] == ["robot.learner"]  # no temporary left
    b = Learner.load(path, m)
    assert b.state.equals(a.state) and b.options == a.options and b.episodes == 30
    env_b = Simulator(sc, seed=1)
    env_b.restore(env.snapshot())
    run_session(a, env, 20)
    run_session(b, env_b, 20)
    assert b.state.equals(a.state)
    a.save(path)  # overwrites atomically
    assert Learner.load(path, m, options=Options(f_R=0.9)).episodes == 50


def test_load_refuses_what_does_not_fit(tmp_path: Path) -> None:
    m = tiny()
    learner = Learner(m, seed=3)
    learner.run_episode(lambda e, a: True)
    path = tmp_path / "x.learner"
    learner.save(path)
    with pytest.raises(StoreRefusedError, match="is a learner of another run:\n  machine: the "
                       "file has test"):
        Learner.load(path, other())
    with pytest.raises(StoreRefusedError, match="command: the file has go, this run come"):
        Learner.load(path, m, command="come")
    with pytest.raises(StoreRefusedError, match="option on_failure"):
        Learner.load(path, m, options=Options(on_failure="abort"))
    data = bytearray(path.read_bytes())
    data[-3] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(StoreRefusedError, match="does not match its checksum"):
        Learner.load(path, m)
    path.write_bytes(b"HLSA-LEARNER 2\n{}\n")
    with pytest.raises(StoreRefusedError, match="saved by a newer hlsa"):
        Learner.load(path, m)
    path.write_bytes(b"hello")
    with pytest.raises(StoreRefusedError, match="not a saved learner"):
        Learner.load(path, m)
    with pytest.raises(StoreError, match="cannot read"):
        Learner.load(tmp_path / "missing", m)
    ep = learner.begin()
    with pytest.raises(hlsa.OptionsError, match="open: end\\(\\) or discard\\(\\) it"):
        learner.save(path)
    ep.discard()
    with pytest.raises(StoreError, match="cannot save"):
        learner.save(tmp_path / "no" / "dir" / "x.learner")


def test_a_compact_run_is_recorded_as_such_and_resumes_exactly(tmp_path: Path) -> None:
    """The options record the precision; the snapshot holds float32 estimates and int32
    counters; resuming in pieces gives the uninterrupted compact learner's bits; a full run
    on that file is another run, refused."""
    m = tiny()
    sc = tiny_scenario(m)
    compact = Options(precision="compact")
    for target in (0, 9, 30):
        durable_run(tmp_path / "c.db", m, sc, target, options=compact)
    with Store.read(tmp_path / "c.db") as store:
        assert store.info.options.precision == "compact"
        st = store.state()
        assert st.R.dtype == np.float32 and st.executions.dtype == np.int32
        learner = store.learner()
    a = Learner(m, options=compact, seed=seed_streams(4)[0])
    run_session(a, Simulator(sc, seed_streams(4)[1]), 30)
    assert learner.state.equals(a.state) and learner.state.precision == "compact"
    conn = sqlite3.connect(tmp_path / "c.db")
    try:
        (text,) = conn.execute("SELECT value FROM meta WHERE key = 'options'").fetchone()
    finally:
        conn.close()
    assert json.loads(text)["precision"] == "compact"
    with Store.open(tmp_path / "new.db", m, options=compact, seed=4) as store:
        assert store.state().precision == "compact"      # the initial state, compact too
    with pytest.raises(StoreRefusedError, match="precision"):
        Store.open(tmp_path / "c.db", m, options=Options(), seed=4, backend="simulator")
