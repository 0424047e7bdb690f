"""The learning benchmark runs on a tiny configuration, deterministically, with clear errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[3]
SCRIPT = ROOT / "benchmarks" / "learning" / "run.py"
#: every machine but the cell's switch (its scenario switches at 150: too long a run here;
#: the generated switch takes the same paths)
TINY = ["--replicas", "8", "--cell-episodes", "30", "--paper-episodes", "40",
        "--large-episodes", "20", "--large-bandit-episodes", "25", "--large-layers", "3",
        "--large-pool", "3", "--nonstationary-episodes", "30", "--nonstationary-switch", "15",
        "--window", "10", "--alarm-episodes", "20", "--throughput-replicas", "20",
        "--throughput-episodes", "2", "--throughput-repeats", "1",
        "--machines", "cell,cell_dependent,large,nonstationary"]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)


def _without_times(data: Any) -> Any:
    if isinstance(data, dict):
        return {k: _without_times(v) for k, v in data.items()
                if k not in ("seconds", "episodes_per_second", "throughput", "goals")}
    if isinstance(data, list):
        return [_without_times(v) for v in data]
    return data


def test_a_tiny_run_prints_writes_and_draws(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    out = _run(*TINY, "--json", str(tmp_path / "l.json"), "--figures", str(tmp_path))
    assert out.returncode == 0, out.stderr
    data = json.loads((tmp_path / "l.json").read_text())
    machines = data["machines"]
    assert list(machines) == ["cell", "cell_dependent", "large", "nonstationary"]
    cell = machines["cell"]
    assert cell["arms"] == 30 and cell["tasks"] == 4 and cell["switch"] is None
    names = set(cell["contenders"])
    import hlsa
    from hlsa.learning.options import SCHEMES
    for scheme in SCHEMES:                        # every scheme the runtime accepts
        assert f"{scheme}/production" in names and f"{scheme}/task" in names
    for policy in hlsa.BANDIT_POLICIES:
        assert f"bandit {policy}" in names
    assert cell["contenders"]["paper/production"]["episodes"] == 40
    assert cell["contenders"]["thompson/task detect=page-hinkley"]["episodes"] == 20
    assert "false_alarms" in cell["contenders"]["thompson/task detect=page-hinkley"]
    switch = machines["nonstationary"]
    assert switch["switch"] == 15 and switch["changed_subsets"] == ["S"]
    m = switch["contenders"]["thompson/production forget"]
    assert set(m["subsets95"]) == {"S"} and m["window"] == 10
    assert "after_switch95" in m and len(switch["curves"]["thompson/production"]["regret"]) == 30
    assert "detection" in switch["contenders"]["paper/task detect=page-hinkley"]
    if "pending" in machines["cell_dependent"]:
        assert "not there yet" in machines["cell_dependent"]["pending"]
    assert machines["large"]["tasks"] == 27
    goals = data["goals"]
    assert len(goals) >= 6 and all(g["met"] in (True, False, None) for g in goals)
    for key in ("cell", "large", "nonstationary"):
        assert (tmp_path / f"learning_{key}.png").stat().st_size > 10_000
    assert "the goals of issue 8" in out.stdout and "paper/production" in out.stdout


def test_the_same_seed_gives_the_same_numbers(tmp_path: Path) -> None:
    runs = []
    for k in range(2):
        path = tmp_path / f"{k}.json"
        out = _run(*TINY[:-2], "--machines", "cell", "--no-figures", "--no-throughput",
                   "--json", str(path))
        assert out.returncode == 0, out.stderr
        runs.append(_without_times(json.loads(path.read_text())))
    assert runs[0] == runs[1]


@pytest.mark.parametrize("args, message", [
    (["--replicas", "0"], "must be at least 1"),
    (["--machines", "cell,moon"], "unknown machine moon"),
    (["--seed", "x"], "not a whole number"),
    (["--nonstationary-switch", "40", "--nonstationary-episodes", "30"], "must come before"),
    (["--json", "docs"], "is a folder, not a file"),
])
def test_bad_arguments_are_clear_errors(args: list[str], message: str) -> None:
    out = _run(*args)
    assert out.returncode == 2
    assert message in out.stderr and "Traceback" not in out.stderr
