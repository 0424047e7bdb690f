"""The engine on generated machines: one semantics on gathered and whole-row paths, at scale.

Generated layered machines have replicas at different nonterminals at every
step, so the engine runs its gathered steps there (the paper's machine runs
whole rows); these tests replay every replica's trace through the reference
learner, compare statistically, check that learning on rows and on gathered
pairs gives the same bits, and check the per-episode metrics against
independent computations.
"""

from __future__ import annotations

import io
import json
import math

import hlsa
import numpy as np
import pytest
from hlsa import Layout, Learner, Options, simulate
from hlsa.engines import _learn
from hlsa.learning.valuation import task_value
from hlsa.simulation.generate import layered

from .conftest import replay
from .test_equivalence import ALPHA, corrected_worst


def small(markov: float = 0.0, seed: int = 3, episodes: int = 30):
    return layered(primitives=8, actions=3, layers=4, width=3, alternatives=3, states=2,
                   episodes=episodes, markov=markov, seed=seed)


CASES = {
    "plain": (0.0, Options()),
    "markov": (0.2, Options(f_q=0.9)),
    "abort-greedy": (0.0, Options(on_failure="abort", propagation="greedy")),
    "forgetting": (0.1, Options(f_R=0.8, f_q=0.7, f_p=0.9)),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_replay_through_the_reference_learner(case: str) -> None:
    markov, options = CASES[case]
    m, sc = small(markov)
    N = 16
    out = io.StringIO()
    run = simulate(m, sc, replicas=N, seed=5, options=options, trace=out,
                   trace_replicas=range(N))
    rows = [json.loads(line) for line in out.getvalue().splitlines()]
    learners = [Learner(m, options=options) for _ in range(N)]
    for row in rows:
        replay(learners[row["replica"]], None, row["believed"], row["derivation"],
               list(zip(row["actions"], row["outcomes"], strict=True)))
    for r, learner in enumerate(learners):
        got, want = run.state.replica(r), learner.state
        for k in ("R", "W_R", "executions", "successes", "uses", "episodes", "belief"):
            assert np.array_equal(getattr(got, k), getattr(want, k)), (case, k, r)
        for k in ("q", "p", "W_q", "W_p"):
            np.testing.assert_allclose(getattr(got, k), getattr(want, k), rtol=1e-12,
                                       atol=1e-13, err_msg=f"{case}: {k} of replica {r}")


@pytest.mark.parametrize("markov", [0.0, 0.2])
def test_rows_and_pairs_learn_the_same_bits(monkeypatch, markov: float) -> None:
    """Whether a primitive is learned on whole rows or on gathered pairs changes nothing."""
    m, sc = small(markov, episodes=70)
    states = []
    for dense in (0.0, math.inf):
        monkeypatch.setattr(_learn.Learning, "DENSE", dense)
        states.append(simulate(m, sc, replicas=200, seed=2, record=False).state)
    assert states[0].equals(states[1])


@pytest.mark.slow
def test_statistically_indistinguishable_on_a_generated_machine() -> None:
    m, sc = small(0.15, seed=9, episodes=40)
    N = 160
    seq = []
    for i in range(N):
        learner = Learner(m, seed=11_000 + i)
        learner.run(hlsa.Simulator(sc, seed=13_000 + i), 40)
        seq.append(learner.state)
    a = hlsa.LearningState.stack(seq)
    b = simulate(m, sc, replicas=N, seed=4, record=False).state
    for s in (0, 1):
        worst = corrected_worst(a, b, s)
        assert worst >= ALPHA, f"state {s}: corrected p = {worst:.2g}"


def test_snapshots_are_the_states_shorter_runs_end_with() -> None:
    m, sc = small(0.1, episodes=100)
    long = simulate(m, sc, replicas=64, seed=1, episodes=100, snapshots=[1, 40, 100])
    for k in (1, 40):
        short = simulate(m, sc, replicas=64, seed=1, episodes=k, record=False)
        assert long.snapshots[k].equals(short.state), k
    assert long.snapshots[100].equals(long.state)
    with pytest.raises(hlsa.OptionsError, match="snapshots"):
        simulate(m, sc, replicas=4, episodes=5, snapshots=[6])


def _prefers(run: hlsa.RunResult, st: hlsa.LearningState, criterion: str) -> np.ndarray:
    """Per replica, by walking each replica's own automata (independent of the engine)."""
    lay, truth = run.layout, run.truth
    assert truth is not None and run.final_true is not None
    out = np.zeros(run.replicas, dtype=bool)
    for r in range(run.replicas):
        b, t = int(st.belief[r]), int(run.final_true[r])
        opt = truth.optimum(t, criterion)
        if opt is None:
            continue
        task, derivation, _ = opt
        ok, need = True, {}
        for i in derivation:
            x = int(lay.production_nonterminal[i])
            rows = lay.nonterminal_productions[x]
            if len(rows) < 2:
                continue
            want = set(truth.optimal_productions[t][x]) if criterion == "production" else {i}
            if need.setdefault(x, want) != want:
                ok = False
            p = st.p[b, rows.start:rows.stop, r]
            ok &= all(j + rows.start in want for j in np.flatnonzero(p == p.max()))
        for e in task:
            acts = lay.primitive_actions[e]
            if len(acts) < 2:
                continue
            q = st.q[b, acts.start:acts.stop, r]
            ok &= all(a + acts.start in truth.optimal_actions[t][e]
                      for a in np.flatnonzero(q == q.max()))
        out[r] = ok
    return out


@pytest.mark.parametrize("markov", [0.0, 0.3])
def test_metrics_against_independent_computations(markov: float) -> None:
    m, sc = small(markov, seed=4, episodes=60)
    out = io.StringIO()
    N = 40
    run = simulate(m, sc, replicas=N, seed=8, snapshots=[60], trace=out,
                   trace_replicas=range(N))
    traj, truth = run.trajectories, run.truth
    assert traj is not None and truth is not None
    st = run.snapshots[60]
    # at the optimum, per state, after the last episode
    want_at = {s: float(run.optimal_in(s, s).mean()) for s in range(2)}
    got_at = {s: float(traj.at_optimum[-1, s]) for s in range(2)}
    assert got_at == pytest.approx(want_at)
    # preference for the optimal task, both criteria
    for c, crit in enumerate(("production", "task")):
        assert traj.prefers_optimum[-1, c] == pytest.approx(_prefers(run, st, crit).mean())
    # regret from the trace: the true J of what each replica ran, minus the optimum
    lay = Layout.of(m)
    rows = [json.loads(line) for line in out.getvalue().splitlines()]
    per_episode: dict[int, list[float]] = {}
    for row in rows:
        t = lay.state_index(row["true"])
        values = {}
        R, C = 1.0, 0.0
        for a_name in row["actions"]:
            a = lay.actions.index(a_name)
            R *= float(sc.reliability[t, a])
            C += float(lay.cost[a])
        J = task_value(lay, (), values) if not row["actions"] else (1.0 - R) + lay.rho * C
        per_episode.setdefault(row["episode"], []).append(J - truth.optimum(t, "task")[2])
    want = np.array([np.mean(per_episode[k]) for k in range(60)])
    np.testing.assert_allclose(traj.regret, want, rtol=1e-9, atol=1e-12)
    assert run.cumulative_regret is not None and run.cumulative_regret.shape == (N,)
    assert run.cumulative_regret.mean() == pytest.approx(want.sum())


def test_recording_kinds() -> None:
    m, sc = small()
    run = simulate(m, sc, replicas=8, record=["p", "metrics"])
    traj = run.trajectories
    assert traj is not None and traj.p_mean is not None and traj.at_optimum is not None
    assert traj.J_mean is None and traj.q_mean is None
    assert simulate(m, sc, replicas=8, record=False).trajectories is None
    with pytest.raises(hlsa.OptionsError, match="unknown kind 'x'"):
        simulate(m, sc, replicas=8, record=["p", "x"])
