"""Metrics reduced from a run, and the exact combination of a point's tasks.

Each metric is checked against the run's own arrays (and against
independent computations where the runtime has none), and on synthetic
arrays put in every slot of a run, so that each reads its own.
"""

from __future__ import annotations

import dataclasses
import math

import hlsa
import numpy as np
import pytest
from hlsa import Layout, LearningState, StudyError
from hlsa.studies.metrics import parse_metrics
from hlsa.studies.reduction import Curve, Moments, point_values, reduce_run
from hlsa.studies.reduction import plan as red_plan


def test_moments_combine_exactly_in_any_split() -> None:
    x = np.random.default_rng(1).normal(3.0, 2.0, 1000)
    whole = Moments.of(x)
    for cuts in ([1, 300], [500], [10, 20, 30, 999]):
        parts = [Moments.of(c) for c in np.split(x, cuts)]
        got = Moments.combine(parts)
        assert got.n == whole.n
        assert got.mean == pytest.approx(whole.mean, rel=1e-14)
        assert got.m2 == pytest.approx(whole.m2, rel=1e-12)
        assert got.sd == pytest.approx(float(x.std()), rel=1e-12)
    assert Moments.combine([whole]) is whole
    assert Moments.combine([Moments(0, math.nan, 0.0), whole]) == whole
    unknown = Moments.combine([Moments(2, 1.0, None), Moments(2, 3.0, 0.0)])
    assert (unknown.mean, unknown.m2, unknown.sd) == (2.0, None, None)


def test_a_fraction_has_the_moments_of_its_indicators() -> None:
    ind = np.array([1.0] * 7 + [0.0] * 13)
    frac = Moments.fraction(20, 7 / 20)
    assert frac.mean == Moments.of(ind).mean
    assert frac.m2 == pytest.approx(Moments.of(ind).m2, rel=1e-12)


def test_curves_combine_by_weight_then_give_the_first_crossing() -> None:
    a, b = Curve(1, (0.0, 0.2, 0.9, 1.0)), Curve(3, (0.0, 0.6, 0.8, 0.8))
    c = Curve.combine([a, b])
    assert c.n == 4 and c.values == pytest.approx((0.0, 0.5, 0.825, 0.85))
    assert c.first(0.8) == 2 and c.first(0.0) == 0 and c.first(0.9) is None
    assert Curve(2, (math.nan, 0.5)).first(0.1) == 1


@pytest.fixture(scope="module")
def run(paper: hlsa.Machine, lights_on: hlsa.Scenario) -> hlsa.RunResult:
    return hlsa.simulate(paper, lights_on, episodes=60, replicas=40, seed=5)


def values(run: hlsa.RunResult, *texts: str) -> dict[str, dict[str, object]]:
    metrics = parse_metrics(list(texts), run.layout, run.command)
    return point_values(metrics, [reduce_run(run, metrics)])


def test_final_metrics_are_the_run_results_own(run: hlsa.RunResult) -> None:
    got = values(run, "at_optimum", "where_used", "p", "q", "R(a31)",
                 "most_probable(S -> e3 A, lights_on)")
    for state, frac in (run.at_optimum or {}).items():
        assert got[f"at_optimum({state})"]["value"] == frac
    used = run.where_used() or {}
    assert got["where_used(lights_on)"]["value"] == used["lights_on"]["at_optimum"]
    assert got["where_used(lights_off)"]["value"] is None      # nobody believes it
    final = run.final()
    for state in run.states:
        for subset in final[state]["productions"].values():
            for text, mean in subset.items():
                assert got[f"p({text}, {state})"]["value"] == pytest.approx(mean, abs=1e-15)
    s, a = run.layout.state_index("lights_on"), run.layout.actions.index("a31")
    R = run.state.R[s, a]
    assert got["R(a31, lights_on)"]["value"] == pytest.approx(R.mean(), abs=1e-15)
    assert got["R(a31, lights_on)"]["sd"] == pytest.approx(R.std(), abs=1e-14)
    p = run.state.p[s]
    lay = run.layout
    i, j = (lay.production_text.index(t) for t in ("S -> e3 A", "S -> A"))
    assert got["most_probable(S -> e3 A, lights_on)"]["value"] == (p[i] > p[j]).mean()


def test_metrics_of_the_trajectories(run: hlsa.RunResult) -> None:
    traj = run.trajectories
    assert traj is not None
    lay = run.layout
    s, j = lay.state_index("lights_on"), lay.production_text.index("S -> e3 A")
    got = values(run, "p(S -> e3 A, lights_on)@20", "reach(p(S -> e3 A, lights_on), 0.8)",
                 "reach(q(a12, lights_on), 0.5)")
    assert got["p(S -> e3 A, lights_on)@20"]["value"] == traj.p_mean[19, s, j]
    assert got["p(S -> e3 A, lights_on)@20"]["sd"] == pytest.approx(traj.p_std[19, s, j])
    curve = np.concatenate([[lay.p0[s, j]], traj.p_mean[:, s, j]])
    hits = np.flatnonzero(curve >= 0.8)
    assert got["reach(p(S -> e3 A, lights_on), 0.8)"]["value"] == (
        int(hits[0]) if hits.size else None)
    assert got["reach(q(a12, lights_on), 0.5)"]["value"] == 0    # q starts at 0.5


def test_metrics_of_the_runtimes_metrics_and_snapshots(paper: hlsa.Machine,
                                                        lights_on: hlsa.Scenario) -> None:
    """at_optimum, prefers_optimum and regret per episode, cumulative regret, snapshots: the
    study's values are the runtime's arrays, and the snapshots agree with the per-episode
    fraction at the optimum the runtime computes on its own."""
    run = hlsa.simulate(paper, lights_on, episodes=60, replicas=40, seed=5, snapshots=(30,))
    traj = run.trajectories
    assert traj is not None and traj.at_optimum is not None and traj.regret is not None
    assert traj.prefers_optimum is not None and run.cumulative_regret is not None
    got = values(run, "at_optimum(lights_on)@30", "prefers_optimum@30", "regret", "regret@30",
                 "reach(at_optimum(lights_on), 0.25)", "reach(prefers_optimum(task), 0.5)",
                 "most_probable(S -> e3 A, lights_on)@30", "R(a31, lights_on)@30")
    assert got["at_optimum(lights_on)@30"]["value"] == traj.at_optimum[29, 0]
    assert got["prefers_optimum(production)@30"]["value"] == traj.prefers_optimum[29, 0]
    assert got["prefers_optimum(task)@30"]["value"] == traj.prefers_optimum[29, 1]
    assert got["regret"]["value"] == pytest.approx(run.cumulative_regret.mean())
    assert got["regret"]["sd"] == pytest.approx(run.cumulative_regret.std())
    assert got["regret@30"]["value"] == pytest.approx(traj.regret[:30].sum())
    assert got["regret@30"]["sd"] is None
    hits = np.flatnonzero(traj.at_optimum[:, 0] >= 0.25)
    assert got["reach(at_optimum(lights_on), 0.25)"]["value"] == (
        int(hits[0]) + 1 if hits.size else None)
    lay = run.layout
    snap = run.snapshots[30]
    i, j = (lay.production_text.index(t) for t in ("S -> e3 A", "S -> A"))
    assert got["most_probable(S -> e3 A, lights_on)@30"]["value"] == (
        snap.p[0, i] > snap.p[0, j]).mean()
    assert got["R(a31, lights_on)@30"]["value"] == pytest.approx(
        snap.R[0, lay.actions.index("a31")].mean())


def test_synthetic_arrays_go_where_they_belong(run: hlsa.RunResult) -> None:
    """Each metric reads its own array: distinct synthetic series in every slot."""
    T, N = run.episodes, run.replicas
    assert run.trajectories is not None
    rng = np.random.default_rng(2)
    at_opt = np.linspace(0.0, 1.0, T)[:, None] * np.array([[1.0, 0.5]])
    prefers = np.stack([np.linspace(0, 1, T), np.linspace(0, 0.5, T)], axis=1)
    regret = rng.random(T)
    cumulative = rng.random(N) * 10
    lay = run.layout
    snap = LearningState.initial(lay, N)
    i, j = (lay.production_text.index(t) for t in ("S -> e3 A", "S -> A"))
    snap.p[0, i, :10], snap.p[0, j, :10] = 0.9, 0.1    # 10 of 40 prefer S -> e3 A
    snap.R[0, lay.actions.index("a31")] = np.arange(N) / N
    fake = dataclasses.replace(
        run, trajectories=dataclasses.replace(run.trajectories, at_optimum=at_opt,
                                              prefers_optimum=prefers, regret=regret),
        cumulative_regret=cumulative, snapshots={30: snap})
    got = values(fake, "prefers_optimum@30", "regret", "regret@30",
                 "reach(at_optimum(lights_off), 0.25)", "reach(prefers_optimum(task), 0.5)",
                 "most_probable(S -> e3 A, lights_on)@30", "R(a31, lights_on)@30")
    assert got["prefers_optimum(production)@30"]["value"] == prefers[29, 0]
    assert got["prefers_optimum(task)@30"]["value"] == prefers[29, 1]
    assert got["regret"]["value"] == pytest.approx(cumulative.mean())
    assert got["regret@30"]["value"] == pytest.approx(regret[:30].sum())
    first = int(np.flatnonzero(at_opt[:, 1] >= 0.25)[0]) + 1
    assert got["reach(at_optimum(lights_off), 0.25)"]["value"] == first
    assert got["reach(prefers_optimum(task), 0.5)"]["value"] == T
    assert got["most_probable(S -> e3 A, lights_on)@30"]["value"] == 10 / 40
    assert got["R(a31, lights_on)@30"]["value"] == pytest.approx((np.arange(N) / N).mean())
    with pytest.raises(StudyError, match="kept no learning state after episode 20"):
        values(fake, "most_probable(S -> e3 A, lights_on)@20")


def test_plan_asks_only_for_what_the_metrics_use(paper: hlsa.Machine) -> None:
    lay = Layout.of(paper)

    def plan(*texts: str, T: int = 100) -> tuple[tuple[str, ...], tuple[int, ...]]:
        return red_plan(parse_metrics(list(texts), lay, 0), T)

    assert plan("at_optimum", "where_used", "p", "q", "most_probable(S -> A)") == ((), ())
    assert plan("p(S -> A)@50", "q@3") == (("p", "q"), ())
    assert plan("most_probable(S -> A)@100", "p@100") == ((), ())
    assert plan("most_probable(S -> A)@50", "R@20", "at_optimum@10") == ((), (10, 20, 50))
    assert plan("regret") == plan("prefers_optimum@5") == (("metrics",), ())
    assert plan("reach(p(S), 0.9)", "reach(at_optimum, 0.9)") == (("metrics", "p"), ())
