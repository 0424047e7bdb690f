"""Shared helpers of the paper-reproduction scripts (benchmarks/paper/fig*.py).

Paths relative to the repository, loading the case study's machines and
scenarios, the command-line options every script takes, small statistics on
the runtime's trajectories, and matplotlib drawing (Agg canvas, no pyplot and
no window). Iterations are counted as the paper counts task runs: x = 0 is the
machine before any run, x = k the estimates after k runs (trajectory row k-1).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import hlsa
import numpy as np

import grammarc

ROOT = Path(__file__).resolve().parents[2]
SPECS = ROOT / "specs"
IMAGES = ROOT / "docs" / "images"
RESULTS = ROOT / "benchmarks" / "results"
DPI = 100
COMMAND = "grab_strut"

#: Production texts of the case study, as the runtime spells them.
S_E3A, S_A = "S -> e3 A", "S -> A"
B_E2, B_E5 = "B -> e2", "B -> e5"


def rel(path: Path) -> str:
    """`path` relative to the repository when it lies inside it (for printing and JSON)."""
    try:
        return str(path.resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def machine(name: str) -> hlsa.Machine:
    """Compile `specs/NAME.hgd` with grammarc."""
    return grammarc.compile_file(SPECS / f"{name}.hgd")


def scenario(name: str, m: hlsa.Machine) -> hlsa.Scenario:
    """Load `specs/NAME.toml` for machine `m`."""
    return hlsa.Scenario.load(SPECS / f"{name}.toml", m)


def parser(doc: str | None, figure: str) -> argparse.ArgumentParser:
    """The options every script takes: --seed, --out (PNG), --json (numbers)."""
    first = (doc or "").strip().splitlines()[0] if doc else None
    ap = argparse.ArgumentParser(description=first)
    ap.add_argument("--seed", type=int, default=0, help="the run's seed (default 0)")
    ap.add_argument("--out", type=Path, default=IMAGES / f"paper_{figure}.png",
                    help=f"the PNG to write (default docs/images/paper_{figure}.png)")
    ap.add_argument("--json", type=Path, default=RESULTS / f"paper_{figure}.json",
                    help=f"the numbers plotted, as JSON (default "
                         f"benchmarks/results/paper_{figure}.json)")
    return ap


def production_id(result: hlsa.RunResult, text: str) -> int:
    """Flat id of production `text` of the run's command (a row of the state's p)."""
    lay = result.layout
    return next(i for i in result.productions if lay.production_text[i] == text)


def production_index(result: hlsa.RunResult, text: str) -> int:
    """Column of production `text` in the run's p/J trajectories."""
    return production_id(result, text) - result.productions.start


def action_index(lay: hlsa.Layout, name: str) -> int:
    """Flat id of action `name`."""
    return lay.actions.index(name)


def initial_estimates(m: hlsa.Machine, state: str) -> dict[str, tuple[float, float]]:
    """(p, J) of every production of the command before any run, from a fresh Learner."""
    learner = hlsa.Learner(m, COMMAND)
    probs = learner.production_probabilities(state)
    costs = learner.production_costs(state)
    return {text: (p, costs[x][text]) for x, subset in probs.items() for text, p in subset.items()}


def series(result: hlsa.RunResult, state: str, text: str,
           initial: dict[str, tuple[float, float]]) -> dict[str, np.ndarray]:
    """p and J mean/std of one production against x = 0..T (x = 0: before any run)."""
    traj = result.trajectories
    assert traj is not None, "run with record=True"
    s, j = result.layout.state_index(state), production_index(result, text)
    p0, J0 = initial[text]
    return {
        "p_mean": np.concatenate([[p0], traj.p_mean[:, s, j]]),
        "p_std": np.concatenate([[0.0], traj.p_std[:, s, j]]),
        "J_mean": np.concatenate([[J0], traj.J_mean[:, s, j]]),
        "J_std": np.concatenate([[0.0], traj.J_std[:, s, j]]),
    }


def first_reaching(values: np.ndarray, threshold: float, start: int = 0) -> int | None:
    """First x >= start with values[x] >= threshold (x indexes iterations), or None."""
    hits = np.flatnonzero(values[start:] >= threshold)
    return int(hits[0]) + start if hits.size else None


def fraction_most_probable(result: hlsa.RunResult, state: str, text: str) -> float:
    """Fraction of replicas whose final p of `text` is the largest of its subset (ties count
    against it)."""
    lay, st = result.layout, result.state
    s, i = lay.state_index(state), production_id(result, text)
    rows = lay.nonterminal_productions[int(lay.production_nonterminal[i])]
    others = [r for r in rows if r != i]
    best = np.all([st.p[s, i] > st.p[s, r] for r in others], axis=0)
    return float(best.mean())


def to_list(a: np.ndarray, digits: int = 6) -> list[float]:
    """A float array as a JSON-ready list, rounded (the JSON is for reading, not replaying)."""
    return [round(float(v), digits) for v in np.asarray(a).ravel()]


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Write `data` as indented JSON, creating the folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")


def print_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
    """A plain aligned text table on stdout."""
    cells = [[str(h) for h in headers]] + [[_fmt(v) for v in r] for r in rows]
    widths = [max(len(r[k]) for r in cells) for k in range(len(headers))]
    for n, r in enumerate(cells):
        print("  ".join(c.ljust(w) if k == 0 else c.rjust(w)
                        for k, (c, w) in enumerate(zip(r, widths, strict=True))).rstrip())
        if n == 0:
            print("  ".join("-" * w for w in widths))
    sys.stdout.flush()


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.3f}"
    return str(v)


# -- drawing -----------------------------------------------------------------------


def figure(rows: int, cols: int, size: tuple[float, float]) -> tuple[Any, np.ndarray]:
    """An Agg figure with a grid of axes sharing x (no pyplot, no window)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.array(fig.subplots(rows, cols, squeeze=False, sharex=True))
    return fig, axes


def band(ax: Any, x: np.ndarray, mean: np.ndarray, std: np.ndarray | None, color: str,
         label: str, clip: bool = False, **kw: Any) -> None:
    """A mean line with a ±1 standard deviation band (clipped to [0, 1] for probabilities)."""
    ax.plot(x, mean, color=color, lw=1.5, label=label, **kw)
    if std is not None:
        lo, hi = mean - std, mean + std
        if clip:
            lo, hi = np.clip(lo, 0.0, 1.0), np.clip(hi, 0.0, 1.0)
        ax.fill_between(x, lo, hi, color=color, alpha=0.18, lw=0)


def save(fig: Any, path: Path) -> None:
    """Save a PNG at the scripts' resolution, without version metadata (stable bytes)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, metadata={"Software": None})
