"""The exit status of every subcommand is what the table of docs/cli.md says, and a command
that fails leaves no file it created.

The table names, for each status, the subcommands that can return it; every one of those
pairs has a case here that produces it, and no case produces a status the table does not
give its subcommand.
"""

from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from grammarc.cli import main

ROOT = Path(__file__).resolve().parents[2]
SPECS = ROOT / "specs"
PAPER = str(SPECS / "grab_strut.hgd")
LIGHTS = str(SPECS / "grab_strut_lights_on.toml")
PEER = ROOT / "examples" / "robot_peer.py"
SUBCOMMANDS = ("check", "compile", "tasks", "run", "sweep", "export", "log", "fmt", "graph",
               "schema", "lsp", "calibrate")
REFINED = str(SPECS / "grab_strut_refined_pose.toml")
#: A tiny calibration of the table simulator: three trials of each of the 30 tasks.
CALIBRATE = ["calibrate", PAPER, "--backend", "simulator", "--backend-arg",
             f"scenario={REFINED}", "--trials", "3"]
#: A tiny study: one point of two replicas, three episodes, one metric, one worker.
SWEEP = ["sweep", PAPER, "--scenario", LIGHTS, "--replicas", "2", "--episodes", "3",
         "--metric", "at_optimum(lights_on)", "--workers", "1"]
BAD = "primitive e { action a cost 0.1 }\ncommand go { S -> e X }\n"
WARN = ("primitive e { action a cost 0.1 }\nprimitive f { action b cost 0.1 }\n"
        "command go { S -> e }\n")


def table() -> dict[int, set[str]]:
    """status -> the subcommands that can return it, from docs/cli.md."""
    text = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    section = text.split("## Exit status", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if re.match(r"\| \d+ \|", line)]
    head = next(line for line in section.splitlines() if line.startswith("| status"))
    names = [c.strip().strip("`") for c in head.strip("|").split("|")][2:]
    assert tuple(names) == SUBCOMMANDS, names
    out = {}
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        out[int(cells[0])] = {n for n, c in zip(names, cells[2:], strict=True) if c == "yes"}
    return out


def status_of(args: list[str]) -> int:
    try:
        return main(args)
    except SystemExit as exc:  # argparse
        return int(exc.code or 0)


Case = Callable[[Path], list[str]]


def learned(tmp: Path) -> Path:
    db = tmp / "learned.db"
    if not db.exists():
        assert status_of(["run", PAPER, "--scenario", LIGHTS, "--db", str(db), "--episodes",
                          "5"]) == 0
    return db


def damaged(tmp: Path) -> Path:
    import sqlite3

    db = tmp / "damaged.db"
    db.write_bytes(learned(tmp).read_bytes())
    conn = sqlite3.connect(db)
    conn.execute("UPDATE meta SET value = '{' WHERE key = 'options'")
    conn.commit()
    conn.close()
    return db


def damaged_study(tmp: Path) -> Path:
    """The results database of SWEEP, its one point's result cut short."""
    import sqlite3

    db = tmp / "study.db"
    assert status_of([*SWEEP, "--db", str(db)]) == 0
    conn = sqlite3.connect(db)
    conn.execute("UPDATE points SET result = substr(result, 1, 10)")
    conn.commit()
    conn.close()
    return db


def write(tmp: Path, name: str, text: str) -> str:
    (tmp / name).write_text(text, encoding="utf-8")
    return str(tmp / name)


def peer(*args: str) -> str:
    return "command=" + shlex.join([sys.executable, str(PEER), *args])


#: (subcommand, expected status, what, the arguments in a temporary folder)
CASES: list[tuple[str, int, str, Case]] = [
    ("check", 0, "a sound machine", lambda t: ["check", PAPER]),
    ("check", 1, "errors", lambda t: ["check", write(t, "bad.hgd", BAD)]),
    ("check", 1, "--strict and a warning", lambda t: ["check", "--strict",
                                                      write(t, "w.hgd", WARN)]),
    ("check", 2, "no such file", lambda t: ["check", str(t / "nope.hgd")]),
    ("check", 2, "a bad argument", lambda t: ["check", "--format", "xml", PAPER]),
    ("check", 2, "--max-diagnostics -1", lambda t: ["check", "--max-diagnostics", "-1", PAPER]),
    ("compile", 0, "a sound machine", lambda t: ["compile", PAPER, "-o", str(t / "m.json")]),
    ("compile", 1, "errors", lambda t: ["compile", write(t, "bad.hgd", BAD)]),
    ("compile", 2, "-o a directory", lambda t: ["compile", PAPER, "-o", str(t)]),
    ("compile", 2, "-o in no directory", lambda t: ["compile", PAPER, "-o",
                                                    str(t / "no" / "m.json")]),
    ("compile", 2, "no such file", lambda t: ["compile", str(t / "nope.hgd")]),
    ("tasks", 0, "a sound machine", lambda t: ["tasks", PAPER]),
    ("tasks", 1, "errors", lambda t: ["tasks", write(t, "bad.hgd", BAD)]),
    ("tasks", 2, "--command nosuch", lambda t: ["tasks", PAPER, "--command", "nosuch"]),
    ("tasks", 2, "--state nosuch", lambda t: ["tasks", PAPER, "--state", "nosuch"]),
    ("tasks", 2, "--top -1", lambda t: ["tasks", PAPER, "--top", "-1"]),
    ("run", 0, "the simulator", lambda t: ["run", PAPER, "--scenario", LIGHTS, "--episodes",
                                           "5", "--trace", str(t / "t.jsonl")]),
    ("run", 1, "errors in the machine", lambda t: ["run", write(t, "bad.hgd", BAD),
                                                   "--scenario", LIGHTS]),
    ("run", 1, "an invalid scenario", lambda t: ["run", PAPER, "--scenario",
                                                 write(t, "s.toml", "[scenario]\n")]),
    ("run", 1, "a damaged database", lambda t: ["run", PAPER, "--scenario", LIGHTS, "--db",
                                                str(damaged(t))]),
    ("run", 2, "--plot in no directory", lambda t: ["run", PAPER, "--scenario", LIGHTS,
                                                    "--plot", str(t / "no" / "x.png")]),
    ("run", 2, "--plot of an unknown format", lambda t: ["run", PAPER, "--scenario", LIGHTS,
                                                         "--plot", str(t / "x.bmp")]),
    ("run", 2, "--trace-replicas 99", lambda t: ["run", PAPER, "--scenario", LIGHTS, "--trace",
                                                 str(t / "t.jsonl"), "--trace-replicas",
                                                 "99"]),
    ("run", 2, "--trace in no directory", lambda t: ["run", PAPER, "--scenario", LIGHTS,
                                                     "--trace", str(t / "no" / "t.jsonl")]),
    ("run", 2, "--command nosuch", lambda t: ["run", PAPER, "--scenario", LIGHTS, "--command",
                                              "nosuch"]),
    ("run", 2, "--episodes -5", lambda t: ["run", PAPER, "--scenario", LIGHTS, "--episodes",
                                           "-5"]),
    ("run", 2, "no such scenario", lambda t: ["run", PAPER, "--scenario", str(t / "no.toml")]),
    ("run", 2, "a peer that refuses hello", lambda t: [
        "run", PAPER, "--backend", "process", "--backend-arg", peer("--fault", "bad-version"),
        "--episodes", "3", "--db", str(t / "new.db")]),
    ("run", 3, "a peer that exits before the first episode ends", lambda t: [
        "run", PAPER, "--backend", "process", "--backend-arg",
        peer("--fault", "exit", "--fault-at", "3"), "--episodes", "20", "--db",
        str(t / "new.db")]),
    ("sweep", 0, "a tiny study", lambda t: [*SWEEP, "--db", str(t / "s.db"), "--csv",
                                            str(t / "s.csv")]),
    ("sweep", 1, "errors in the machine", lambda t: ["sweep", write(t, "bad.hgd", BAD),
                                                     "--scenario", LIGHTS]),
    ("sweep", 1, "a point that fails", lambda t: [*SWEEP, "--grid", "max_derivation=1"]),
    ("sweep", 1, "a damaged results database", lambda t: [*SWEEP, "--db",
                                                          str(damaged_study(t))]),
    ("sweep", 2, "an unknown key", lambda t: [*SWEEP, "--grid", "f_rr=0.9"]),
    ("sweep", 2, "--csv in no directory", lambda t: [*SWEEP, "--csv", str(t / "no" / "s.csv")]),
    ("sweep", 2, "a malformed study file", lambda t: ["sweep", write(t, "s.toml", "[study\n")]),
    ("export", 0, "a learned database", lambda t: ["export", "--db", str(learned(t)), "-o",
                                                   str(t / "l.hgd")]),
    ("export", 1, "a damaged database", lambda t: ["export", "--db", str(damaged(t)), "-o",
                                                   str(t / "l.hgd")]),
    ("export", 1, "not a learning database", lambda t: ["export", "--db",
                                                        write(t, "x.db", "hello")]),
    ("export", 2, "no such database", lambda t: ["export", "--db", str(t / "none.db")]),
    ("export", 2, "-o in no directory", lambda t: ["export", "--db", str(learned(t)), "-o",
                                                   str(t / "no" / "l.hgd")]),
    ("log", 0, "a learned database", lambda t: ["log", "--db", str(learned(t))]),
    ("log", 0, "--verify, sound", lambda t: ["log", "--db", str(learned(t)), "--verify"]),
    ("log", 1, "a damaged database", lambda t: ["log", "--db", str(damaged(t))]),
    ("log", 1, "--verify, damaged", lambda t: ["log", "--db", str(damaged(t)), "--verify"]),
    ("log", 2, "no such database", lambda t: ["log", "--db", str(t / "none.db")]),
    ("log", 2, "--last 0", lambda t: ["log", "--db", str(learned(t)), "--last", "0"]),
    ("fmt", 0, "--check of a formatted file", lambda t: ["fmt", "--check", PAPER]),
    ("fmt", 1, "syntax errors", lambda t: ["fmt", write(t, "broken.hgd", "command go {")]),
    ("fmt", 1, "--check of a file to reformat", lambda t: [
        "fmt", "--check", write(t, "loose.hgd", "primitive e{action a cost 0.1}command go{S->e}")]),
    ("fmt", 2, "no such file", lambda t: ["fmt", str(t / "nope.hgd")]),
    ("graph", 0, "dot text", lambda t: ["graph", PAPER]),
    ("graph", 1, "errors in the machine", lambda t: ["graph", write(t, "bad.hgd", BAD)]),
    ("graph", 2, "--command nosuch", lambda t: ["graph", PAPER, "--command", "nosuch"]),
    ("graph", 2, "-o in no directory", lambda t: ["graph", PAPER, "-o", str(t / "no" / "g.dot")]),
    ("schema", 0, "the machine's", lambda t: ["schema", "machine", "-o", str(t / "m.json")]),
    ("schema", 2, "an unknown schema", lambda t: ["schema", "nosuch"]),
    ("schema", 2, "-o in no directory", lambda t: ["schema", "machine", "-o",
                                                   str(t / "no" / "m.json")]),
    ("calibrate", 0, "the simulator", lambda t: [*CALIBRATE, "-o", str(t / "c.toml"),
                                                 "--unmeasured-as", "lights_on", "--json",
                                                 str(t / "c.json")]),
    ("calibrate", 1, "errors in the machine", lambda t: [
        "calibrate", write(t, "bad.hgd", BAD), "--backend", "simulator"]),
    ("calibrate", 1, "a state never visited", lambda t: [*CALIBRATE, "-o", str(t / "c.toml"),
                                                         "--json", str(t / "c.json")]),
    ("calibrate", 2, "an unknown backend", lambda t: ["calibrate", PAPER, "--backend", "nope"]),
    ("calibrate", 2, "a backend option it lacks", lambda t: [*CALIBRATE, "--backend-arg",
                                                             "speed=2"]),
    ("calibrate", 2, "-o in no directory", lambda t: [*CALIBRATE, "-o",
                                                      str(t / "no" / "c.toml")]),
    ("calibrate", 3, "a peer that exits while measured", lambda t: [
        "calibrate", PAPER, "--backend", "process", "--backend-arg",
        peer("--fault", "exit", "--fault-at", "9"), "--trials", "2"]),
]
#: Statuses tested by their own test below (they need a process, or a missing extra), or in
#: test_lsp_exit.py (`exit` without `shutdown`).
ELSEWHERE = {("lsp", 0), ("lsp", 1), ("lsp", 2)}


def files(folder: Path) -> set[Path]:
    return {p for p in folder.rglob("*")}


@pytest.mark.parametrize(("sub", "expected", "what", "case"), CASES,
                         ids=[f"{c[0]}-{c[1]}-{c[2]}" for c in CASES])
def test_exit_status(sub: str, expected: int, what: str, case: Case, tmp_path: Path,
                     capsys: pytest.CaptureFixture[str]) -> None:
    assert sub in table()[expected], f"docs/cli.md gives {sub} no exit status {expected}"
    args = case(tmp_path)
    before = files(tmp_path)
    status = status_of(args)
    err = capsys.readouterr().err
    assert status == expected, err
    assert "Traceback" not in err and "internal error" not in err
    if status != 0:  # a failed command leaves no file it created
        assert files(tmp_path) - before == set(), sorted(map(str, files(tmp_path) - before))


@pytest.mark.parametrize("sub", SUBCOMMANDS)
def test_every_status_the_table_gives_is_tested(sub: str) -> None:
    tested = {status for s, status, _, _ in CASES if s == sub}
    tested |= {status for s, status in ELSEWHERE if s == sub}
    special = {70, 130, 143}  # tested below, for every subcommand that has them
    given = {status for status, subs in table().items() if sub in subs}
    assert given - special == tested, (sub, given, tested)


@pytest.mark.parametrize("sub", SUBCOMMANDS)
@pytest.mark.parametrize(("raised", "expected"), [(KeyboardInterrupt, 130),
                                                  (RuntimeError, 70)])
def test_interrupts_and_bugs(sub: str, raised: type[BaseException], expected: int,
                             monkeypatch: pytest.MonkeyPatch,
                             capsys: pytest.CaptureFixture[str]) -> None:
    import grammarc.cli as cli_package

    module = getattr(cli_package, sub if sub != "compile" else "compile_cmd")

    def boom(args: object) -> int:
        raise raised("boom")

    monkeypatch.setattr(module, "sweep" if sub == "sweep" else "run", boom)  # the handler
    args = {"check": ["check", PAPER], "compile": ["compile", PAPER], "tasks": ["tasks", PAPER],
            "run": ["run", PAPER, "--scenario", LIGHTS],
            "sweep": ["sweep", PAPER, "--scenario", LIGHTS], "export": ["export", "--db", "x.db"],
            "log": ["log", "--db", "x.db"], "fmt": ["fmt", PAPER], "graph": ["graph", PAPER],
            "schema": ["schema", "machine"], "lsp": ["lsp"],
            "calibrate": ["calibrate", PAPER, "--backend", "simulator"]}[sub]
    assert expected in table() and sub in table()[expected]
    assert status_of(args) == expected
    err = capsys.readouterr().err
    assert ("this is a bug in grammarc" in err) == (expected == 70)


def test_sigterm_stops_a_durable_run_with_143(tmp_path: Path) -> None:
    from hlsa import Store, StoreError

    assert "run" in table()[143]
    db = tmp_path / "run.db"
    cmd = [sys.executable, "-m", "grammarc", "run", PAPER, "--scenario", LIGHTS, "--db",
           str(db), "--episodes", "100000"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, "PYTHONPATH": os.pathsep.join(
                                [str(ROOT), str(ROOT / "runtime")])})
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                with Store.read(db) as store:
                    if store.episodes >= 5:
                        break
            except StoreError:
                pass
            time.sleep(0.02)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 143, err
    assert "terminated: " in err and "run the same command again to resume" in err


def _hear_ctrl_c() -> None:
    """In the child: SIGINT as a terminal delivers it, even where the tests run in the
    background (a shell makes background jobs ignore SIGINT, and Python keeps that)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize(("sig", "expected", "said"), [(signal.SIGTERM, 143, "terminated"),
                                                       (signal.SIGINT, 130, "interrupted")],
                         ids=["SIGTERM", "SIGINT"])
def test_a_signal_stops_a_vectorised_run_leaving_no_file(tmp_path: Path, sig: signal.Signals,
                                                         expected: int, said: str) -> None:
    """Stopped mid-run, a vectorised run with a trace and a plot leaves nothing behind: not
    the trace being written next to its name, not the plot."""
    assert "run" in table()[expected]
    cmd = [sys.executable, "-m", "grammarc", "run", PAPER, "--scenario", LIGHTS, "--episodes",
           "100000", "--trace", "t.jsonl", "--plot", "p.png"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, "PYTHONPATH": os.pathsep.join(
                                [str(ROOT), str(ROOT / "runtime")])},
                            preexec_fn=_hear_ctrl_c)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if any(p.stat().st_size > 0 for p in tmp_path.glob(".t.jsonl.*.tmp")):
                break
            time.sleep(0.02)
        assert proc.poll() is None, "the run ended before it could be stopped"
        assert files(tmp_path), "the trace was not being written"
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == expected, err
    assert f"grammarc: {said}" in err and "Traceback" not in err
    assert files(tmp_path) == set()


def _done_points(db: Path) -> int:
    import sqlite3

    try:
        conn = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5.0)
    except sqlite3.Error:
        return 0
    try:
        return int(conn.execute("SELECT count(*) FROM points WHERE status = 'done'")
                   .fetchone()[0])
    except sqlite3.Error:
        return 0
    finally:
        conn.close()


def test_sigterm_stops_a_sweep_with_143(tmp_path: Path) -> None:
    assert "sweep" in table()[143]
    db = tmp_path / "s.db"
    cmd = [sys.executable, "-m", "grammarc", "sweep", PAPER, "--scenario", LIGHTS, "--replicas",
           "5", "--episodes", "50", "--seeds", "0..999", "--metric", "at_optimum(lights_on)",
           "--workers", "1", "--db", str(db)]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True, env={
                                **os.environ, "PYTHONPATH": os.pathsep.join(
                                    [str(ROOT), str(ROOT / "runtime")])})
    try:
        deadline = time.monotonic() + 60
        while (db.exists() and _done_points(db)) < 1 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert proc.poll() is None, "the sweep ended before it could be stopped"
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 143, err
    assert f"terminated: {db} keeps the points finished so far" in err
    assert "Traceback" not in err
    assert {p.name for p in tmp_path.iterdir()} == {"s.db"}  # closed cleanly: no lock file
    assert 1 <= _done_points(db) < 1000


def test_lsp_ends_with_0_when_the_editor_goes_away(tmp_path: Path) -> None:
    assert "lsp" in table()[0]
    proc = subprocess.run([sys.executable, "-m", "grammarc", "lsp"], stdin=subprocess.DEVNULL,
                          capture_output=True, text=True, timeout=60, cwd=tmp_path,
                          env={**os.environ, "PYTHONPATH": os.pathsep.join(
                              [str(ROOT), str(ROOT / "runtime")])})
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr


def test_lsp_without_its_extra_ends_with_2(monkeypatch: pytest.MonkeyPatch,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    assert "lsp" in table()[2]
    for name in [n for n in sys.modules if n.startswith(("pygls.", "grammarc.lsp.server"))]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "pygls", None)
    assert status_of(["lsp"]) == 2
    assert "needs the lsp extra" in capsys.readouterr().err


def test_sigterm_before_a_sweeps_first_point_keeps_no_database(tmp_path: Path) -> None:
    db = tmp_path / "s.db"
    cmd = [sys.executable, "-m", "grammarc", "sweep", PAPER, "--scenario", LIGHTS, "--replicas",
           "2000", "--episodes", "100000", "--metric", "at_optimum(lights_on)", "--workers",
           "1", "--db", str(db)]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True, env={
                                **os.environ, "PYTHONPATH": os.pathsep.join(
                                    [str(ROOT), str(ROOT / "runtime")])})
    try:
        deadline = time.monotonic() + 60
        while not db.exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(0.5)
        assert proc.poll() is None and _done_points(db) == 0
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 143, err
    assert f"terminated: no point was finished, so {db} was not kept" in err, err
    assert list(tmp_path.iterdir()) == []
