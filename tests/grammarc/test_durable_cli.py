"""`grammarc run --db / --backend`, `grammarc export`, `grammarc log`: behaviour and exit codes.

Exit status: 0 ok, 1 a refused database (or input problems), 2 the command
could not run (bad arguments, unreadable files, a database in use), 3 the
environment failed during the run, 130 interrupted.
"""

from __future__ import annotations

import json
import re
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from fractions import Fraction
from pathlib import Path
from typing import Any

import hlsa
import pytest
from hlsa import Layout, LearningState, Store

from grammarc import check_file, check_text, compile_file, compile_text
from grammarc.cli import main
from grammarc.export import export_hgd, round_group

ROOT = Path(__file__).resolve().parents[2]
SPEC = str(ROOT / "specs" / "grab_strut.hgd")
SCENARIO = str(ROOT / "specs" / "grab_strut_lights_off.toml")


def cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    status = main(args)
    out, err = capsys.readouterr()
    return status, out, err


def durable(db: Path, episodes: int, *extra: str) -> list[str]:
    return ["run", SPEC, "--scenario", SCENARIO, "--db", str(db), "--episodes", str(episodes),
            "--seed", "3", "--forgetting", "0.95", *extra]


def log_rows(db: Path) -> list[tuple[Any, ...]]:
    conn = sqlite3.connect(db)
    try:
        return conn.execute("SELECT idx, believed, true_state, task, actions, outcomes, "
                            "action_costs FROM episodes ORDER BY idx").fetchall()
    finally:
        conn.close()


# -- run -----------------------------------------------------------------------------------

def test_durable_run_reports_like_the_vectorised_run(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    status, out, _ = cli(durable(tmp_path / "a.db", 40, "--format", "json"), capsys)
    assert status == 0
    single = json.loads(out)
    status, out, _ = cli(["run", SPEC, "--scenario", SCENARIO, "--episodes", "40",
                          "--replicas", "3", "--format", "json"], capsys)
    many = json.loads(out)
    assert single.keys() == many.keys()
    assert single["replicas"] == 1 and single["episodes"] == 40
    assert single["final"].keys() == many["final"].keys()
    assert single["final"]["lights_on"].keys() == many["final"]["lights_on"].keys()
    assert single["optimal"] == many["optimal"]
    assert set(single["at_optimum"].values()) <= {0.0, 1.0}
    status, out, _ = cli(durable(tmp_path / "b.db", 40), capsys)
    assert status == 0
    assert "grab_strut_cell / grab_strut: 1 learner x 40 episodes, seed 3" in out
    assert "R est" in out and "J true" in out and "optimal task" in out


def test_resume_until_the_database_holds_n(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    db = tmp_path / "run.db"
    status, _, err = cli(durable(db, 20), capsys)
    assert status == 0, err
    status, out, err = cli(durable(db, 45, "--format", "json"), capsys)
    assert status == 0 and "resuming at episode 20 (until it holds 45)" in err
    assert json.loads(out)["episodes"] == 45
    status, out2, err = cli(durable(db, 45, "--format", "json"), capsys)
    assert status == 0 and "already holds 45 episodes (asked for 45): nothing to run" in err
    assert out2 == out
    status, _, err = cli(durable(db, 30), capsys)
    assert status == 0 and "already holds 45 episodes (asked for 30)" in err
    whole = tmp_path / "whole.db"
    assert cli(durable(whole, 45), capsys)[0] == 0
    assert log_rows(db) == log_rows(whole)


@pytest.mark.parametrize(("args", "message"), [
    (["run", SPEC], "give --scenario FILE"),
    (["run", SPEC, "--scenario", SCENARIO, "--backend", "python"], "--scenario runs the built-in"),
    (["run", SPEC, "--scenario", SCENARIO, "--backend-arg", "a=b"], "--backend-arg goes with"),
    (["run", SPEC, "--scenario", SCENARIO, "--db", "x.db", "--replicas", "5"],
     "--db keeps one learner: --replicas must be 1"),
    (["run", SPEC, "--scenario", SCENARIO, "--retries", "2"], "--retries applies to runs"),
    (["run", SPEC, "--scenario", SCENARIO, "--db", "x.db", "--trace", "t.jsonl"],
     "--trace works with the vectorised simulator"),
    (["run", SPEC, "--backend", "python", "--backend-arg", "novalue"], "expected KEY=VALUE"),
    (["run", SPEC, "--backend", "python", "--backend-arg", "a=1", "--backend-arg", "a=2"],
     "--backend-arg a is given twice"),
    (["run", SPEC, "--backend", "simulatr", "--episodes", "3"], "did you mean 'simulator'"),
    (["run", SPEC, "--backend", "simulator", "--backend-arg", "scenario=" + SCENARIO],
     "--episodes N is needed with --backend"),
])
def test_bad_combinations_exit_2(args: list[str], message: str, tmp_path: Path,
                                 capsys: pytest.CaptureFixture[str],
                                 monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    status, _, err = cli(args, capsys)
    assert status == 2 and message in err, err
    assert not (tmp_path / "x.db").exists()


def test_refused_and_busy_databases(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    db = tmp_path / "run.db"
    assert cli(durable(db, 5), capsys)[0] == 0
    status, _, err = cli(durable(db, 10, "--seed", "4"), capsys)
    assert status == 1 and "seed: the database has 3, this run 4" in err
    status, _, err = cli(durable(db, 10, "--forgetting", "1"), capsys)
    assert status == 1 and "option f_R: the database has 0.95, this run 1.0" in err
    notes = tmp_path / "notes.txt"
    notes.write_text("not a database")
    status, _, err = cli(durable(notes, 5), capsys)
    assert status == 1 and "not an SQLite file" in err and notes.read_text() == "not a database"
    machine = compile_file(SPEC)
    with Store.open(db, machine, command="grab_strut", seed=3, backend="simulator",
                    options=hlsa.Options(f_R=0.95, f_q=0.95)):
        status, _, err = cli(durable(db, 10), capsys)
        assert status == 2 and "in use by another run" in err
        status, out, _ = cli(["log", "--db", str(db), "--last", "2"], capsys)  # readers welcome
        assert status == 0 and "5 episodes (the last 2)" in out


def test_backend_simulator_knows_the_optimum(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    status, out, _ = cli(["run", SPEC, "--backend", "simulator", "--backend-arg",
                          f"scenario={SCENARIO}", "--episodes", "10", "--format", "json"], capsys)
    assert status == 0
    data = json.loads(out)
    assert data["replicas"] == 1 and data["optimal"] is not None


FLAKY = '''
"""A deterministic robot for the CLI tests: fails at episode FAIL_AT, TIMES times."""
import zlib

from hlsa import BackendError


class Robot:
    def __init__(self, fail_at, times):
        self.fail_at, self.times, self.episode, self.step = fail_at, times, -1, 0

    def set_episode(self, index):
        self.episode, self.step = index, 0

    def observe(self):
        return "lights_on" if self.episode == 0 else None

    def execute(self, primitive, action):
        if self.episode == self.fail_at and self.step == 1 and self.times > 0:
            self.times -= 1
            raise BackendError("the gripper controller timed out after 30 s")
        h = zlib.crc32(f"{self.episode}/{self.step}/{action}".encode())
        self.step += 1
        return h % 10 < 7

    def reconnect(self):
        pass

    def close(self):
        pass


def make(machine, fail_at="-1", times="1"):
    return Robot(int(fail_at), int(times))
'''


@pytest.fixture
def robot(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> str:
    name = f"flaky_robot_{abs(hash(str(tmp_path))) % 10**8}"
    (tmp_path / f"{name}.py").write_text(FLAKY)
    monkeypatch.syspath_prepend(str(tmp_path))
    return f"{name}:make"


def backend_run(db: Path | None, robot: str, episodes: int, *extra: str) -> list[str]:
    return ["run", SPEC, "--backend", robot, "--episodes", str(episodes), "--seed", "2",
            *(["--db", str(db)] if db else []), *extra]


def test_backend_failure_exits_3_and_resumes(tmp_path: Path, robot: str,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    db = tmp_path / "robot.db"
    status, out, err = cli(backend_run(db, robot, 8, "--backend-arg", "fail_at=3"), capsys)
    assert status == 3 and out == ""
    assert re.search(r"episode 3: executing action a\d+ of primitive task e\d: the gripper "
                     r"controller timed out after 30 s; nothing was learned from it", err), err
    assert f"{db} holds 3 completed episodes" in err
    with Store.read(db) as store:
        assert store.episodes == 3 and len(store.log()) == 3
    # the robot works again (backend options may change between sessions): resume
    status, out, err = cli(backend_run(db, robot, 8), capsys)
    assert status == 0 and "resuming at episode 3" in err
    assert "1 learner x 8 episodes, seed 2, backend" in out and "J true" not in out
    clean = tmp_path / "clean.db"
    assert cli(backend_run(clean, robot, 8), capsys)[0] == 0
    assert log_rows(db) == log_rows(clean)


def test_backend_retries(tmp_path: Path, robot: str, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["--backend-arg", "fail_at=2", "--backend-arg", "times=2"]
    status, _, err = cli(backend_run(tmp_path / "a.db", robot, 6, *args, "--retries", "2"),
                         capsys)
    assert status == 0, err
    status, _, err = cli(backend_run(tmp_path / "b.db", robot, 6, *args, "--retries", "1"),
                         capsys)
    assert status == 3 and "(2 attempts in a row)" in err
    # the retried episodes were the same episodes: as if nothing had failed
    assert cli(backend_run(tmp_path / "clean.db", robot, 6), capsys)[0] == 0
    assert log_rows(tmp_path / "a.db") == log_rows(tmp_path / "clean.db")
    status, _, err = cli(backend_run(None, robot, 6, *args), capsys)
    assert status == 3 and "add --db FILE to keep it" in err


def _hear_ctrl_c() -> None:
    """In the child: SIGINT as a terminal delivers it, even where the tests run in the
    background (a shell makes background jobs ignore SIGINT, and Python keeps that)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow
def test_ctrl_c_stops_at_once_and_the_database_resumes(tmp_path: Path) -> None:
    db = tmp_path / "run.db"
    cmd = [sys.executable, "-m", "grammarc", *durable(db, 1200)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=_hear_ctrl_c)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if db.exists():
                try:
                    with Store.read(db) as store:
                        if store.episodes >= 20:
                            break
                except hlsa.StoreError:
                    pass
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    assert out == ""
    held = re.search(r"interrupted: .* holds (\d+) completed episodes \(the one in flight was not "
                     r"learned\); run the same command again to resume", err)
    assert held, err
    with Store.read(db) as store:
        assert store.episodes == int(held.group(1)) == len(store.log())
        assert 20 <= store.episodes < 1200
        assert int(store.state().episodes.sum()) == store.episodes
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    whole = tmp_path / "whole.db"
    ref = subprocess.run([sys.executable, "-m", "grammarc", *durable(whole, 1200)], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert ref.returncode == 0 and ref.stdout == done.stdout
    assert log_rows(db) == log_rows(whole)


# -- export ----------------------------------------------------------------------------------

_VALUES = re.compile(r"\[([^\]]*)\]")


def _per_state(inner: str, states: list[str]) -> list[Fraction]:
    if "=" not in inner:
        return [Fraction(inner.strip())] * len(states)
    pairs = dict(item.split("=") for item in inner.replace(" ", "").split(","))
    return [Fraction(pairs[s]) for s in states]


@pytest.fixture(scope="module")
def learned(tmp_path_factory: pytest.TempPathFactory) -> Path:
    db = tmp_path_factory.mktemp("learned") / "learn.db"
    assert main([*durable(db, 300), "--format", "json"]) == 0
    return db


def test_export_round_trip(learned: Path, tmp_path: Path,
                           capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "learned.hgd"
    status, _, err = cli(["export", "--db", str(learned), "-o", str(out)], capsys)
    assert status == 0 and f"-> {out}" in err
    report = check_file(out)
    assert report.ok and not report.errors
    text = out.read_text()
    assert text.startswith("# Exported by grammarc")
    assert "learn.db" in text and "300 episodes of command grab_strut" in text
    assert re.search(r"on \d{4}-\d\d-\d\d", text) and str(learned.parent) not in text
    with Store.read(learned) as store:
        state = store.state()
    m2 = compile_file(out)
    lay = Layout.of(m2)
    # priors and confidences are exact; probabilities within rounding
    assert (lay.prior == state.R[..., 0]).all() and (lay.confidence == state.W_R[..., 0]).all()
    assert abs(lay.q0 - state.q[..., 0]).max() <= 4e-9
    assert abs(lay.p0 - state.p[..., 0]).max() <= 2e-9
    assert (lay.q0 >= 0).all() and (lay.p0 >= 0).all() and (lay.prior <= 1).all()
    # probabilities are written with exactly 9 decimals
    for line in text.splitlines():
        if "->" in line or line.lstrip().startswith("|"):
            for v in re.findall(r"[=\[]([0-9.]+)", _VALUES.findall(line)[-1].join("[]")):
                assert re.fullmatch(r"\d\.\d{9}", v), v
    # grammarc run starts from the learned values: the new run's initial state is them
    first = LearningState.initial(lay, 1)
    assert (first.R[..., 0] == state.R[..., 0]).all()
    status, _, _ = cli(["run", str(out), "--scenario", SCENARIO, "--episodes", "5",
                        "--replicas", "2"], capsys)
    assert status == 0
    fresh = tmp_path / "fresh.db"
    status, _, _ = cli(["run", str(out), "--scenario", SCENARIO, "--db", str(fresh),
                        "--episodes", "1"], capsys)
    assert status == 0
    with Store.read(fresh) as store:
        assert store.info.machine_sha256 == m2.sha256()


def test_exported_groups_sum_to_exactly_one(learned: Path) -> None:
    with Store.read(learned) as store:
        text = export_hgd(store.info.machine, store.state())
    assert check_text(text).ok
    # exactness in rationals is what E401 checks; check it independently here
    subsets: dict[str, list[list[Fraction]]] = {}
    premise = ""
    for line in text.splitlines():
        body = line.strip()
        if "->" in body:
            premise = body.split("->")[0].strip()
        if "->" in body or body.startswith("|"):
            subsets.setdefault(premise, []).append(
                _per_state(_VALUES.findall(body)[-1], ["lights_on", "lights_off"]))
    assert set(subsets) == {"S", "A", "B"}
    for rows in subsets.values():
        for s in range(2):
            assert sum(r[s] for r in rows) == 1
    prims: dict[str, list[list[Fraction]]] = {}
    name = ""
    for line in text.splitlines():
        body = line.strip()
        if body.startswith("primitive "):
            name = body.split()[1]
        found = re.search(r"confidence (?:\[[^\]]*\]|\S+) \[([^\]]*)\]$", body)
        if body.startswith("action ") and found:
            prims.setdefault(name, []).append(_per_state(found.group(1),
                                                         ["lights_on", "lights_off"]))
    assert set(prims) == {"e1", "e2", "e3"}
    for rows in prims.values():
        for s in range(2):
            assert sum(r[s] for r in rows) == 1


def test_export_to_stdout_and_its_errors(learned: Path, tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    status, out, _ = cli(["export", "--db", str(learned)], capsys)
    assert status == 0 and out.startswith("# Exported by") and check_text(out).ok
    status, _, err = cli(["export", "--db", str(learned), "-o", str(learned)], capsys)
    assert status == 2 and "refusing to overwrite it" in err
    status, _, err = cli(["export", "--db", str(tmp_path / "nope.db")], capsys)
    assert status == 2 and "no such learning database" in err
    bad = tmp_path / "bad.db"
    bad.write_text("hello")
    status, _, err = cli(["export", "--db", str(bad)], capsys)
    assert status == 1 and "not a learning database" in err


def test_export_refuses_a_learned_machine_that_fails_the_check(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    m = compile_text("primitive a { action x cost 0.1 }\n"
                     "command go { S -> a [1] | X [0]\n  X -> a X [1] }\n", "trap.hgd")
    db = tmp_path / "trap.db"
    with Store.open(db, m) as store:
        learner = store.learner()
        record = learner.run_episode(lambda e, a: True)
        learner.state.p[0, :2, 0] = [0.5, 0.5]  # as if learning had made S -> X likely
        store.commit(learner, record)
    out = tmp_path / "trap_learned.hgd"
    status, _, err = cli(["export", "--db", str(db), "-o", str(out)], capsys)
    assert status == 1 and "does not pass the check" in err and "nothing was written" in err
    assert not out.exists()


def test_round_group() -> None:
    import random

    rnd = random.Random(1)
    for _ in range(300):
        n = rnd.randint(1, 6)
        vals = [rnd.choice([0.0, 1e-15, 1e-10, rnd.random()]) for _ in range(n)]
        if not any(vals):
            vals[0] = 0.3
        units = round_group(vals)
        assert sum(units) == 10**9 and all(0 <= u <= 10**9 for u in units)
        total = sum(vals)
        for v, u in zip(vals, units, strict=True):
            assert (u > 0) == (v > 0)
            assert abs(u - v / total * 10**9) <= n
    with pytest.raises(ValueError):
        round_group([0.0, 0.0])


def test_export_of_a_fresh_machine_is_the_machine() -> None:
    m = compile_file(SPEC)
    m2 = compile_text(export_hgd(m), "again.hgd")
    assert m2.sha256() == m.sha256()
    with pytest.raises(hlsa.StoreError):
        export_hgd(m, LearningState.initial(Layout.of(compile_text(
            "primitive a { action x cost 0.1 } command go { S -> a }")), 1))


# -- log ------------------------------------------------------------------------------------

def test_log_text_and_json(learned: Path, capsys: pytest.CaptureFixture[str]) -> None:
    status, out, _ = cli(["log", "--db", str(learned), "--last", "3"], capsys)
    assert status == 0
    lines = out.splitlines()
    assert "machine grab_strut_cell, command grab_strut, seed 3, backend simulator: 300 " \
           "episodes (the last 3)" in lines[0]
    assert lines[1].split() == ["episode", "believed", "true", "task", "actions", "ok", "ms"]
    assert [ln.split()[0] for ln in lines[2:]] == ["297", "298", "299"]
    assert all("lights_on" in ln and "lights_off" in ln for ln in lines[2:])
    assert re.search(r"a\d\d[+-]", lines[2])
    status, out, _ = cli(["log", "--db", str(learned), "--format", "json"], capsys)
    entries = json.loads(out)
    assert status == 0 and len(entries) == 300 and entries[0]["episode"] == 0
    assert set(entries[0]) == {"episode", "believed", "reported", "true_state", "task",
                               "derivation", "actions", "outcomes", "aborted", "action_costs",
                               "production_costs", "wall_time", "finished"}
    assert entries[0]["reported"] == "lights_on" and entries[1]["reported"] is None
    assert entries[200]["true_state"] == "lights_off"
    assert len(entries[0]["actions"]) == len(entries[0]["outcomes"])


def test_log_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    status, _, err = cli(["log", "--db", str(tmp_path / "missing.db")], capsys)
    assert status == 2 and "no such learning database" in err
    assert not (tmp_path / "missing.db").exists()
    with pytest.raises(SystemExit) as info:
        main(["log", "--db", "x.db", "--last", "0"])
    assert info.value.code == 2
    capsys.readouterr()


def test_the_ask_tell_example_in_the_docs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """docs/durability.md's complete example runs as written."""
    doc = (ROOT / "docs" / "durability.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", doc, re.S)
    assert blocks, "docs/durability.md has a python example"
    monkeypatch.chdir(tmp_path)
    (tmp_path / "specs").symlink_to(ROOT / "specs")
    for block in blocks:
        exec(compile(textwrap.dedent(block), "durability.md", "exec"), {"__name__": "doc"})
