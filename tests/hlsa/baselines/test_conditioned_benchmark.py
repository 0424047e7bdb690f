"""The benchmark of conditioned estimates runs on a tiny configuration, deterministically."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
SCRIPT = ROOT / "benchmarks" / "learning" / "conditioned.py"
TINY = ["--replicas", "4", "--episodes", "25", "--machines", "cell,chain_refine"]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)


def _numbers(path: Path) -> dict[str, object]:
    data = json.loads(path.read_text())
    for machine in data["machines"].values():
        for m in machine.values():
            m.pop("seconds")
    return data["machines"]


def test_a_tiny_run_prints_the_goals_and_is_deterministic(tmp_path: Path) -> None:
    out = _run(*TINY, "--json", str(tmp_path / "a.json"))
    assert out.returncode == 0, out.stderr
    data = json.loads((tmp_path / "a.json").read_text())
    assert list(data["machines"]) == ["cell", "chain_refine"] and data["replicas"] == 4
    cell = data["machines"]["cell"]
    assert "thompson/task context" in cell and "bandit thompson" in cell
    assert cell["thompson/task context"]["options"]["estimates"] == "context"
    assert "false_alarms" in cell["thompson/task context detect=error"]
    assert "paper/production" not in data["machines"]["chain_refine"]
    goals = [g["goal"] for g in data["goals"]]
    assert any(g.startswith("dependent outcomes") for g in goals)
    assert "== the goals" in out.stdout
    again = _run(*TINY, "--json", str(tmp_path / "b.json"))
    assert again.returncode == 0, again.stderr
    assert _numbers(tmp_path / "a.json") == _numbers(tmp_path / "b.json")


def test_bad_arguments_are_clear_errors() -> None:
    out = _run("--machines", "nowhere")
    assert out.returncode == 2 and "unknown machine nowhere" in out.stderr
    out = _run("--machines", "worn", "--episodes", "300")
    assert out.returncode == 2 and "must be above it" in out.stderr


def test_merge_joins_an_earlier_run_and_checks_its_seed(tmp_path: Path) -> None:
    one = "thompson/task context depth=3 explore=2 detect=error scaled"
    first = _run("--replicas", "4", "--episodes", "25", "--machines", "cell", "--only", one,
                 "--json", str(tmp_path / "a.json"))
    assert first.returncode == 0, first.stderr
    out = _run("--replicas", "3", "--episodes", "25", "--machines", "chain_refine", "--only",
               one, "--merge", str(tmp_path / "a.json"), "--json", str(tmp_path / "b.json"))
    assert out.returncode == 0, out.stderr
    data = json.loads((tmp_path / "b.json").read_text())
    assert list(data["machines"]) == ["cell", "chain_refine"]
    assert data["machines"]["cell"][one]["replicas"] == 4
    assert data["machines"]["chain_refine"][one]["replicas"] == 3
    assert data["machines"]["chain_refine"][one]["options"]["ph_scale"] == "estimate"
    # the dependent goal names machines that did not run: not met
    dep = next(g for g in data["goals"] if g["goal"].startswith("dependent outcomes"))
    assert dep["met"] is False and "not run: cell_dependent" in dep["detail"]
    other = _run("--seed", "1", "--machines", "cell", "--merge", str(tmp_path / "a.json"))
    assert other.returncode == 2 and "measured with seed 0, not 1" in other.stderr


def test_figures_draws_one_png_per_machine_run_with_the_same_bytes(tmp_path: Path) -> None:
    figures: dict[str, dict[str, bytes]] = {}
    for run in ("a", "b"):
        out = _run("--replicas", "3", "--episodes", "25", "--machines", "cell,chain_refine",
                   "--only", "thompson/task context,bandit thompson",
                   "--json", str(tmp_path / f"{run}.json"), "--figures", str(tmp_path / run))
        assert out.returncode == 0, out.stderr
        figures[run] = {p.name: p.read_bytes() for p in (tmp_path / run).iterdir()}
    assert sorted(figures["a"]) == ["conditioned_cell.png", "conditioned_chain_refine.png"]
    assert all(png[:8] == b"\x89PNG\r\n\x1a\n" for png in figures["a"].values())
    assert figures["a"] == figures["b"]
