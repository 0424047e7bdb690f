"""The command line at its edges: a reader that goes away, output names, small truths."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from grammarc.cli import main

ROOT = Path(__file__).resolve().parents[2]
PAPER = str(ROOT / "specs" / "grab_strut.hgd")
LIGHTS = str(ROOT / "specs" / "grab_strut_lights_on.toml")
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(ROOT / "runtime")])}


def many_errors(tmp_path: Path) -> Path:
    f = tmp_path / "bad.hgd"
    f.write_text("primitive e { action a cost 0.1 }\ncommand go {\n"
                 + "".join(f"N{i} -> e X{i}\n" for i in range(3000)) + "}\n", encoding="utf-8")
    return f


@pytest.mark.parametrize("fmt", ["json", "text"])
def test_a_failing_check_fails_whatever_happens_to_its_output(fmt: str, tmp_path: Path) -> None:
    """`grammarc check --format json bad.hgd | head -c 10`: the reader closes the pipe long
    before the output (far more than a pipe holds) is written; the status is still 1."""
    bad = many_errors(tmp_path)
    proc = subprocess.Popen([sys.executable, "-m", "grammarc", "check", "--format", fmt,
                             "--max-diagnostics", "0", str(bad)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=ENV, cwd=tmp_path)
    assert proc.stdout is not None and proc.stderr is not None
    assert proc.stdout.read(10)
    proc.stdout.close()  # the reader goes away
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 1, err
    assert "Traceback" not in err and "BrokenPipe" not in err and "Exception ignored" not in err


def test_plot_without_a_suffix_writes_and_names_a_png(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("matplotlib")
    target = tmp_path / "myplot"
    assert main(["run", PAPER, "--scenario", LIGHTS, "--episodes", "20", "--replicas", "5",
                 "--plot", str(target)]) == 0
    err = capsys.readouterr().err
    assert f"wrote {target}.png" in err
    assert (tmp_path / "myplot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["myplot.png"]


def test_a_run_that_fails_midway_leaves_no_trace_file(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    loop = tmp_path / "loop.hgd"
    loop.write_text("primitive e { action a cost 0.1 }\n"
                    "command go { S -> e S [0.999] | e [0.001] }\n", encoding="utf-8")
    scenario = tmp_path / "s.toml"
    scenario.write_text("[scenario]\nepisodes = 50\n[reliability]\na = 0.5\n", encoding="utf-8")
    before = {p.name for p in tmp_path.iterdir()}
    status = main(["run", str(loop), "--scenario", str(scenario), "--max-derivation", "3",
                   "--trace", str(tmp_path / "t.jsonl")])
    assert status == 1, capsys.readouterr().err
    assert {p.name for p in tmp_path.iterdir()} == before


@pytest.mark.parametrize(("value", "message"), [
    ("-5", "must be a whole number of at least 1, not -5"),
    ("0", "must be a whole number of at least 1, not 0"),
    ("x", "not a whole number: 'x'"),
])
def test_episodes_says_what_it_needs(value: str, message: str,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["run", PAPER, "--scenario", LIGHTS, "--episodes", value])
    assert exc.value.code == 2 and message in capsys.readouterr().err


def test_a_backend_simulator_run_says_whose_seed_is_whose(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", PAPER, "--backend", "simulator", "--backend-arg", f"scenario={LIGHTS}",
                 "--backend-arg", "seed=1", "--episodes", "5"]) == 0
    head = capsys.readouterr().out.splitlines()[0]
    assert head.endswith("seed 0, backend simulator (its own seed 1; --seed 0 is the learner's)")


def test_a_backend_failure_names_the_episode_once(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    command = f"{sys.executable} {ROOT / 'examples' / 'robot_peer.py'} --fault timeout " \
              f"--fault-at 13"
    assert main(["run", PAPER, "--backend", "process", "--backend-arg", f"command={command}",
                 "--backend-arg", "timeout=0.3", "--episodes", "20"]) == 3
    err = capsys.readouterr().err
    line = next(x for x in err.splitlines() if x.startswith("grammarc: error: "))
    assert line.startswith("grammarc: error: episode 2, step 0: executing action a41 of "
                           "primitive task e4: process peer 'strut-cell' (")
    assert line.count("episode 2") == 1 and "no reply to execute within 0.3 s" in line


def test_compile_to_a_directory_leaves_nothing(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["compile", PAPER, "-o", str(tmp_path)]) == 2
    assert "it is a directory" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_outputs_through_a_link_or_into_a_fifo(tmp_path: Path) -> None:
    """An output path that is a symbolic link keeps the link (the file it points to is
    written); one that is a FIFO (or /dev/stdout) is written directly, not replaced."""
    import threading

    real = tmp_path / "real"
    real.mkdir()
    (real / "t.jsonl").write_text("old\n")
    link = tmp_path / "link.jsonl"
    link.symlink_to(real / "t.jsonl")
    assert main(["run", PAPER, "--scenario", LIGHTS, "--episodes", "3", "--replicas", "2",
                 "--trace", str(link)]) == 0
    assert link.is_symlink() and (real / "t.jsonl").read_text().startswith('{"episode": 0')
    assert sorted(p.name for p in real.iterdir()) == ["t.jsonl"]  # no twin left

    fifo = tmp_path / "trace.fifo"
    os.mkfifo(fifo)
    got: list[bytes] = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()))
    reader.start()
    assert main(["run", PAPER, "--scenario", LIGHTS, "--episodes", "3", "--replicas", "2",
                 "--trace", str(fifo)]) == 0
    reader.join(10)
    assert got == [(real / "t.jsonl").read_bytes()]  # the same run, the same trace
    assert fifo.exists() and not fifo.is_file()
