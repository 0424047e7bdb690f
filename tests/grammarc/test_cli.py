"""The command line: exit statuses, formats, compile, tasks."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from hlsa import Machine

from grammarc.cli import main

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "specs" / "grab_strut.hgd"
BAD = "primitive e1 { action a1 cost 0.1 }\ncommand go { S -> e1 e2 }\n"
WARN = "primitive e1 { action a1 cost 0.1 }\nprimitive e2 { action a2 cost 0.1 }\n" \
       "command go { S -> e1 }\n"


def run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    status = main(args)
    out = capsys.readouterr()
    return status, out.out, out.err


def write(tmp_path: Path, name: str, text: str) -> str:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return str(p)


def test_check_ok_summary(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, _ = run(["check", str(PAPER)], capsys)
    assert status == 0
    assert "ok" in out and "2 conflicting subsets" in out and "4 tasks" in out


def test_check_error_exit_1_and_rustc_layout(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    f = write(tmp_path, "bad.hgd", BAD)
    status, out, _ = run(["check", "--color", "never", f], capsys)
    assert status == 1
    first = out.splitlines()[0]
    assert first == f"{f}:2:22: error[E102]: unknown symbol `e2`: it is neither a primitive " \
                    "task nor a nonterminal of command `go`"
    assert "2 | command go { S -> e1 e2 }" in out
    assert "  |                      ^^" in out
    assert "= hint: did you mean `e1`?" in out
    assert "\x1b[" not in out


def test_colour_only_when_asked(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = write(tmp_path, "bad.hgd", BAD)
    _, out, _ = run(["check", "--color", "always", f], capsys)
    assert "\x1b[1;31merror[E102]" in out


def test_strict_turns_warnings_into_failure(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    f = write(tmp_path, "warn.hgd", WARN)
    assert run(["check", f], capsys)[0] == 0
    assert run(["check", "--strict", f], capsys)[0] == 1


def test_missing_file_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    status, _, err = run(["check", str(tmp_path / "nope.hgd")], capsys)
    assert status == 2 and "No such file" in err
    status, _, err = run(["check", str(tmp_path)], capsys)  # a directory of no .hgd file
    assert status == 2 and f"no .hgd files in {tmp_path}" in err


def test_bad_arguments_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["check", "--format", "xml", str(PAPER)])
    assert exc.value.code == 2
    capsys.readouterr()


def test_json_one_object_and_list(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = write(tmp_path, "bad.hgd", BAD)
    status, out, _ = run(["check", "--format", "json", bad], capsys)
    obj = json.loads(out)
    assert status == 1 and obj["file"] == bad and obj["ok"] is False
    (d,) = obj["diagnostics"]
    assert d == {"code": "E102", "severity": "error", "message": d["message"], "line": 2,
                 "column": 22, "end_line": 2, "end_column": 24, "hint": "did you mean `e1`?",
                 "related": []}
    status, out, _ = run(["check", "--format", "json", str(PAPER), bad], capsys)
    objs = json.loads(out)
    assert isinstance(objs, list) and [o["ok"] for o in objs] == [True, False]
    assert objs[0]["summary"]["commands"][0]["learning_automata"] == 4


def test_compile_writes_a_loadable_machine(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "m.json"
    status, _, err = run(["compile", str(PAPER), "-o", str(out)], capsys)
    assert status == 0 and "compiled" in err
    m = Machine.load(out)
    assert m.name == "grab_strut_cell" and m.command().name == "grab_strut"


def test_compile_refuses_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = write(tmp_path, "bad.hgd", BAD)
    out = tmp_path / "m.json"
    status, _, err = run(["compile", f, "-o", str(out)], capsys)
    assert status == 1 and "error[E102]" in err and not out.exists()


def test_compile_to_stdout(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, _ = run(["compile", str(PAPER), "-o", "-"], capsys)
    assert status == 0 and Machine.loads(out).name == "grab_strut_cell"


def test_tasks_paper(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, _ = run(["tasks", str(PAPER), "--format", "json"], capsys)
    obj = json.loads(out)
    assert status == 0 and obj["complete"] and obj["mass_listed"] == pytest.approx(1.0)
    assert next(t["task"] for t in obj["tasks"]) == ["e3", "e4", "e1", "e2"]
    assert {t["length"] for t in obj["tasks"]} == {3, 4}
    assert obj["tasks"][2]["cost"]["lights_on"] == pytest.approx(0.0 + 0.495 + 0.175)


def test_tasks_infinite_language_best_first(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    f = write(tmp_path, "loop.hgd", "primitive a { action x cost 0.1 } primitive b { action y "
              "cost 0.1 }\ncommand go { S -> a S [0.75] | b [0.25] }\n")
    status, out, _ = run(["tasks", f, "--top", "3", "--format", "json"], capsys)
    obj = json.loads(out)
    assert status == 0 and not obj["complete"]
    assert [t["task"] for t in obj["tasks"]] == [["b"], ["a", "b"], ["a", "a", "b"]]
    assert obj["mass_listed"] == pytest.approx(0.25 + 0.1875 + 0.140625)
    status, out, _ = run(["tasks", f, "--top", "2"], capsys)
    assert "first 2 tasks" in out


def test_tasks_sorted_by_state(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = write(tmp_path, "st.hgd", "states u, v primitive a { action x cost 0.1 } primitive b "
              "{ action y cost 0.1 }\ncommand go { S -> a [u=0.9, v=0.2] | b [u=0.1, v=0.8] }\n")
    _, out, _ = run(["tasks", f, "--state", "v", "--format", "json"], capsys)
    assert [t["task"] for t in json.loads(out)["tasks"]] == [["b"], ["a"]]
    status, _, err = run(["tasks", f, "--state", "w"], capsys)
    assert (status == 2 and "did you mean `v`?" in err) or "the states are" in err
    status, _, err = run(["tasks", f, "--command", "og"], capsys)
    assert status == 2 and "did you mean `go`?" in err


def test_console_script_runs_in_a_fresh_process() -> None:
    proc = subprocess.run([sys.executable, "-m", "grammarc", "check", str(PAPER)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "grab_strut_cell" in proc.stdout


def test_json_related_places(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    dup = write(tmp_path, "dup.hgd", "primitive e1 { action a1 cost 0.1 }\n"
                                     "primitive e1 { action a2 cost 0.1 }\n"
                                     "command go { S -> e1 }\n")
    _, out, _ = run(["check", "--format", "json", dup], capsys)
    (d,) = [x for x in json.loads(out)["diagnostics"] if x["code"] == "E101"]
    assert (d["line"], d["column"], d["end_line"], d["end_column"]) == (2, 11, 2, 13)
    assert d["related"] == [{"message": "first declared here", "line": 1, "column": 11,
                             "end_line": 1, "end_column": 13}]


LIGHTS_ON = ROOT / "specs" / "grab_strut_lights_on.toml"


@pytest.mark.xdist_group("numba")   # with the compiled engine's tests: one compilation
def test_run_on_the_compiled_engine(capsys: pytest.CaptureFixture[str]) -> None:
    from hlsa.engines.compiled import available

    if not available():
        pytest.skip("numba is not installed")
    status, out, err = run(["run", str(PAPER), "--scenario", str(LIGHTS_ON), "--engine",
                            "compiled", "-n", "60", "-r", "30", "--format", "json"], capsys)
    assert status == 0, err
    obj = json.loads(out)
    assert obj["engine"] == "compiled" and obj["replicas"] == 30 and obj["episodes"] == 60
    status, out, err = run(["run", str(PAPER), "--scenario", str(LIGHTS_ON), "--engine",
                            "compiled", "-n", "20", "-r", "5"], capsys)
    assert status == 0 and "seed 0 (compiled engine)" in out.splitlines()[0]
    status, out, err = run(["run", str(PAPER), "--scenario", str(LIGHTS_ON), "-n", "20",
                            "-r", "5", "--format", "json"], capsys)
    assert status == 0 and json.loads(out)["engine"] == "numpy"


@pytest.mark.parametrize("extra, off, words", [
    (["--scheme", "lri"], ("SCHEMES", "lri"),
     "--engine compiled: the compiled engine does not cover scheme 'lri'"),
    (["--valuation", "task"], ("VALUATIONS", "task"), "valuation 'task'"),
    (["--estimates", "context"], ("ESTIMATORS", "context"),
     "estimates 'context' (it runs 'action')"),
    (["--db", "x.db", "-n", "3"], None,
     "--engine compiled runs the vectorised simulator's replicas"),
])
def test_run_compiled_engine_refuses_what_it_does_not_cover(
        extra: list[str], off: tuple[str, str] | None, words: str, tmp_path: Path,
        capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    """The compiled engine runs every scheme, valuation and estimator of the package; one
    whose `compiled` flag is off (a scheme registered from outside, say) is refused up
    front."""
    import hlsa.learning

    if off is not None:
        monkeypatch.setattr(getattr(hlsa.learning, off[0])[off[1]], "compiled", False)
    monkeypatch.chdir(tmp_path)
    status, _, err = run(["run", str(PAPER), "--scenario", str(LIGHTS_ON), "--engine",
                            "compiled", *extra], capsys)
    assert status == 2 and words in err and "Traceback" not in err
    assert not (tmp_path / "x.db").exists()


def test_run_compiled_engine_without_numba(capsys: pytest.CaptureFixture[str],
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    from hlsa.engines import compiled

    monkeypatch.setattr(compiled, "available", lambda: False)
    status, _, err = run(["run", str(PAPER), "--scenario", str(LIGHTS_ON), "--engine",
                            "compiled", "-n", "5"], capsys)
    assert status == 2 and "pip install 'grammarc[compiled]'" in err
