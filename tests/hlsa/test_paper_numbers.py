"""The numbers docs/paper.md reports for the paper's scheme, reproduced exactly.

The paper's scheme is the default and must stay exactly reproducible: the
same seed gives the same runs. These are a few of the page's numbers
(computed by benchmarks/paper/*.py), recomputed with `simulate`.
"""

from __future__ import annotations

import hlsa
import numpy as np
from hlsa import Options, simulate

from .conftest import SPECS


def _first(x: np.ndarray, threshold: float) -> int | None:
    hit = np.flatnonzero(x >= threshold)
    return int(hit[0]) + 1 if hit.size else None


def test_fig3_plain_50_replicas(paper, lights_on) -> None:
    run = simulate(paper, lights_on, replicas=50, seed=0)
    p = run.trajectories.p_mean[:, 0, 0]          # p(S -> e3 A), lights on
    assert [round(float(p[k - 1]), 3) for k in (10, 25, 50, 100, 150)] == \
        [0.633, 0.695, 0.750, 0.813, 0.843]
    last = run.state.p[0, 0]
    assert round(float((last >= 0.9).mean()), 3) == 0.700
    assert round(float((last <= 0.1).mean()), 3) == 0.080
    assert round(run.at_optimum["lights_on"], 3) == 0.280


def test_fig3_plain_1000_replicas_crossing(paper) -> None:
    sc = hlsa.Scenario.load(SPECS / "grab_strut_lights_on.toml", paper)
    run = simulate(paper, sc, replicas=1000, episodes=1000, seed=0, record=["p"])
    p = run.trajectories.p_mean[:, 0, 0]
    assert _first(p, 0.9) == 626
    assert round(float(p[149]), 3) == 0.819


def test_fig4_switch_sample(paper, lights_off) -> None:
    run = simulate(paper, lights_off, replicas=1, seed=0, options=Options(f_R=0.95, f_q=0.95))
    p = run.trajectories.p_mean[:, 0]
    assert round(float(p[149, 0]), 3) == 0.831          # p(S -> e3 A) after run 150
    assert _first(p[150:, 1], 0.5000001) == 255 - 150   # p(S -> A) > 0.5 first at run 255
    assert round(float(p[-1, 1]), 3) == 0.682
