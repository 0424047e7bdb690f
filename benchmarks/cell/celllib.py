"""Shared helpers of the cell's benchmarks: paths, the calibration, preferences, figures.

A replica *prefers* a task in a state when, in the automata of that state,
its most probable production at every conflicting subset along the derivation
(ties: the first) and its most probable action of every primitive task of it
give that task with those actions (as `hlsa.RunResult.preferred`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import hlsa
import numpy as np

import grammarc

ROOT = Path(__file__).resolve().parents[2]
SPECS = ROOT / "specs"
IMAGES = ROOT / "docs" / "images"
RESULTS = ROOT / "benchmarks" / "results"
#: The calibrated twin of the cell (written by `grammarc calibrate`, committed).
SCENARIO = SPECS / "grab_strut_cell.toml"
#: Everything the calibration measured (`grammarc calibrate ... --json`).
CALIBRATION = RESULTS / "cell_calibration.json"
S_E3A, S_A = "S -> e3 A", "S -> A"


def rel(path: Path) -> str:
    """`path` relative to the repository when it lies inside it."""
    try:
        return str(path.resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def machine() -> hlsa.Machine:
    """The paper's machine, specs/grab_strut.hgd."""
    return grammarc.compile_file(SPECS / "grab_strut.hgd")


def optima(m: hlsa.Machine, calibration: Path | None, scenario: hlsa.Scenario
           ) -> dict[str, str]:
    """The whole-task optimum of every state: the measured one of the calibration's JSON
    when there is one, else the calibrated scenario's."""
    if calibration is not None and calibration.exists():
        data = json.loads(calibration.read_text("utf-8"))
        return {s: v["optimum"] for s, v in data["states"].items() if v}
    lay = hlsa.Layout.of(m)
    arms = hlsa.Arms.of(m)
    from hlsa.simulation.dependence import Dependence

    J = arms.true_J(scenario.reliability, Dependence(scenario) if scenario.rules else None)
    J = np.where(arms.learnable[None, :], J, np.inf)
    return {s: arms.name(int(np.argmin(J[i]))) for i, s in enumerate(lay.states)}


def preferred(lay: hlsa.Layout, st: hlsa.LearningState, s: int, command: int = 0
              ) -> list[str]:
    """Per replica, the task (with actions, `e3:a31 e4:a41 ...`) its automata of state s
    prefer."""
    start = lay.command_start[command]
    best_p = {x: lay.nonterminal_productions[x].start +
              np.argmax(st.p[s, lay.nonterminal_productions[x].start:
                             lay.nonterminal_productions[x].stop], axis=0)
              for x in lay.reachable(command)}
    best_a = {e: lay.primitive_actions[e].start +
              np.argmax(st.q[s, lay.primitive_actions[e].start:
                             lay.primitive_actions[e].stop], axis=0)
              for e in lay.used_primitives(command)}
    out = []
    for r in range(st.n_replicas):
        x, parts, seen = start, [], set()
        while x >= 0 and x not in seen:
            seen.add(x)
            i = int(best_p[x][r])
            for e in lay.production_terminals[i]:
                parts.append(f"{lay.primitives[e]}:{lay.actions[int(best_a[e][r])]}")
            x = int(lay.production_next[i])
        out.append(" ".join(parts) if x < 0 else "(no end)")
    return out


def production_share(lay: hlsa.Layout, st: hlsa.LearningState, s: int, text: str
                     ) -> np.ndarray:
    """[replicas] p of production `text` in state s."""
    i = lay.production_text.index(text)
    return st.p[s, i].copy()


def prefers_production(lay: hlsa.Layout, st: hlsa.LearningState, s: int, text: str
                       ) -> np.ndarray:
    """[replicas] True where `text` is the most probable production of its nonterminal."""
    i = lay.production_text.index(text)
    x = int(lay.production_nonterminal[i])
    rows = lay.nonterminal_productions[x]
    block = st.p[s, rows.start:rows.stop]
    return block[i - rows.start] > np.delete(block, i - rows.start, axis=0).max(axis=0)


def first(series: np.ndarray, level: float, start: int = 0) -> int | None:
    """The first episode count k > start (1-based) with series[k-1] >= level, or None."""
    hit = np.flatnonzero(series[start:] >= level)
    return int(hit[0]) + start + 1 if hit.size else None


def save_json(path: Path, data: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
