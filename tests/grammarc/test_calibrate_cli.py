"""`grammarc calibrate`: what it prints and writes, and its refusals."""

from __future__ import annotations

import json
from pathlib import Path

import hlsa
import pytest

import grammarc
from grammarc.cli import main

ROOT = Path(__file__).resolve().parents[2]
PAPER = str(ROOT / "specs" / "grab_strut.hgd")
REFINED = str(ROOT / "specs" / "grab_strut_refined_pose.toml")
BASE = ["calibrate", PAPER, "--backend", "simulator", "--backend-arg", f"scenario={REFINED}"]


def test_it_writes_a_scenario_the_simulator_runs_with_the_rule_it_found(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, js = tmp_path / "twin.toml", tmp_path / "twin.json"
    assert main([*BASE, "--trials", "40", "--episodes", "77", "-o", str(out), "--json", str(js),
                 "--unmeasured-as", "lights_on"]) == 0
    printed = capsys.readouterr()
    assert "state lights_on (1200 episodes)" in printed.out
    assert "state lights_off: not measured" in printed.out
    assert "measured optimum: e3:a31 e4:a41 e1:" in printed.out
    text = out.read_text("utf-8")
    assert text.startswith("# Calibrated by grammarc ")
    machine = grammarc.compile_file(PAPER)
    sc = hlsa.Scenario.load(out, machine)
    assert sc.episodes == 77 and sc.initial_state == "lights_on"
    assert [machine.primitives[r.after].name for r in sc.rules] == ["e3", "e3"]
    data = json.loads(js.read_text("utf-8"))
    assert data["trials"] == 40 and data["states"]["lights_off"] is None
    assert data["states"]["lights_on"]["actions"]["a23"]["depends_on"] == "e3"
    assert data["backend"] == {"name": "simulator", "options": {"scenario": REFINED},
                               "jobs": 1}
    assert data["states"]["lights_on"]["optimum"] == data["states"]["lights_on"]["tasks"][0][
        "task"]


def test_json_on_standard_output(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*BASE, "--trials", "2", "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert len(data["states"]["lights_on"]["tasks"]) == 30


def test_jobs_need_a_backend_with_replicas(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*BASE, "--jobs", "2"]) == 2
    assert "needs a backend with a replica option" in capsys.readouterr().err
