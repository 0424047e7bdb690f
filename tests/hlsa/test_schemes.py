"""Every learning scheme and valuation: one semantics in both engines.

For each scheme (and whole-task valuation, conditioned estimates, and the
change detector), every replica's trace of a vectorised run is replayed
through the reference learner's `end()` (R, weights, conditioned estimates
and counters bit for bit, p and q to 1e-12), on
the paper's machine (whole-row steps) and on a generated machine (gathered
steps, Markov changes of state); and independent learners are compared with
vectorised replicas statistically (their choices: sampling from p and q, or
Thompson's posterior samples). Then what each scheme should do: the
whole-task valuation learns the task of least true J.
"""

from __future__ import annotations

import io
import json

import hlsa
import numpy as np
import pytest
from hlsa import Learner, Options, simulate
from hlsa.learning.valuation import enumerate_tasks, task_value
from hlsa.simulation.generate import layered

from .conftest import replay
from .test_equivalence import ALPHA, corrected_worst

SCHEMES = {
    "paper-task": Options(valuation="task"),
    "pursuit": Options(scheme="pursuit", step=0.2),
    "pursuit-discrete-task": Options(scheme="pursuit", resolution=5, valuation="task"),
    "lri": Options(scheme="lri", step=0.2),
    "lri-task-abort": Options(scheme="lri", step=0.2, valuation="task", on_failure="abort"),
    "thompson": Options(scheme="thompson", step=0.3),
    "thompson-task": Options(scheme="thompson", valuation="task", f_R=0.9),
    "detect": Options(detect="page-hinkley", ph_threshold=1.5, f_R=0.9),
    "detect-lri": Options(scheme="lri", detect="page-hinkley", ph_threshold=1.0),
    "top-two-task": Options(scheme="top-two", valuation="task", explore=1.5, leader=0.3),
    "context": Options(estimates="context", f_q=0.9),
    "thompson-task-context": Options(scheme="thompson", valuation="task", estimates="context",
                                     f_R=0.9, explore=1.0),
    "lri-task-abort-context": Options(scheme="lri", step=0.2, valuation="task",
                                      on_failure="abort", estimates="context"),
    "top-two-context": Options(scheme="top-two", estimates="context", context_depth=2,
                               shrinkage=2.0),
    "detect-error-context": Options(scheme="pursuit", propagation="greedy", valuation="task",
                                    estimates="context", detect="page-hinkley", ph_on="error",
                                    ph_threshold=1.0),
    "detect-error-scaled-context": Options(scheme="thompson", valuation="task",
                                           estimates="context", context_depth=2,
                                           detect="page-hinkley", ph_on="error",
                                           ph_scale="estimate", ph_threshold=0.8),
    "detect-error-scaled": Options(detect="page-hinkley", ph_on="error", ph_scale="estimate",
                                   ph_threshold=0.8, f_R=0.9),
}


def _replay_check(m: hlsa.Machine, sc: hlsa.Scenario, options: Options, N: int) -> None:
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
        for k in ("R", "W_R", "executions", "successes", "uses", "episodes", "belief",
                  "R_ctx", "W_ctx"):
            assert np.array_equal(getattr(got, k), getattr(want, k)), (k, r)
        for k in ("q", "p", "W_q", "W_p"):
            np.testing.assert_allclose(getattr(got, k), getattr(want, k), rtol=1e-12,
                                       atol=1e-13, err_msg=f"{k} of replica {r}")
        if options.detect != "none":
            np.testing.assert_allclose(got.detector, want.detector, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("case", sorted(SCHEMES))
def test_replay_on_the_paper_machine(paper, lights_off, case: str) -> None:
    _replay_check(paper, lights_off, SCHEMES[case], N=10)


@pytest.mark.parametrize("case", sorted(SCHEMES))
def test_replay_on_a_generated_machine(case: str) -> None:
    m, sc = layered(primitives=8, actions=3, layers=4, width=3, alternatives=3, states=2,
                    episodes=25, markov=0.2, seed=3)
    _replay_check(m, sc, SCHEMES[case], N=12)


@pytest.mark.slow
@pytest.mark.parametrize("case", ["pursuit", "lri", "thompson", "thompson-task", "paper-task",
                                  "top-two-task", "thompson-task-context"])
def test_engines_choose_alike(paper, lights_on, case: str) -> None:
    options = SCHEMES[case]
    N, T = 160, 60
    states = []
    for i in range(N):
        learner = Learner(paper, options=options, seed=31_000 + i)
        learner.run(hlsa.Simulator(lights_on, seed=37_000 + i), T)
        states.append(learner.state)
    a = hlsa.LearningState.stack(states)
    b = simulate(paper, lights_on, replicas=N, episodes=T, seed=4, options=options,
                 record=False).state
    worst = corrected_worst(a, b)
    assert worst >= ALPHA, f"{case}: corrected p = {worst:.2g}"


def _exact_learner(m: hlsa.Machine, truth: np.ndarray, options: Options) -> Learner:
    """A learner whose reliability estimates are the truth and stay there."""
    lay = hlsa.Layout.of(m)
    st = hlsa.LearningState.initial(lay, 1)
    st.R[:, :, 0] = truth
    st.W_R[:, :, 0] = 1e15
    return Learner(m, options=options, seed=1, state=st)


def _greedy_task(learner: Learner) -> tuple[int, ...] | None:
    lay, st = learner.layout, learner.state
    x, task, seen = lay.command_start[0], [], set()
    while x >= 0:
        if x in seen:
            return None
        seen.add(x)
        prods = lay.nonterminal_productions[x]
        i = prods.start + int(np.argmax(st.p[0, prods.start:prods.stop, 0]))
        task.extend(lay.production_terminals[i])
        x = int(lay.production_next[i])
    return tuple(task)


@pytest.mark.parametrize("seed", range(6))
def test_task_valuation_learns_the_least_J_task(seed: int) -> None:
    """Under the true reliabilities, the most probable derivation becomes the task of least
    whole-task J (checked by enumerating the language), on random layered machines."""
    m, sc = layered(primitives=6, actions=1, layers=3, width=2, alternatives=2, states=1,
                    episodes=10, seed=100 + seed)
    lay = hlsa.Layout.of(m)
    learner = _exact_learner(m, sc.reliability[0], Options(valuation="task"))
    for _ in range(400):
        learner.run_episode(lambda e, a: True)   # outcomes are not learned from (W huge)
    values = {e: (float(sc.reliability[0, lay.primitive_actions[e].start]),
                  float(lay.cost[lay.primitive_actions[e].start]))
              for e in range(lay.n_primitives)}
    tasks = [t for t, _ in enumerate_tasks(lay, 0, lay.n_nonterminals)]
    best = min(task_value(lay, t, values) for t in tasks)
    got = _greedy_task(learner)
    assert got is not None and task_value(lay, got, values) == pytest.approx(best, abs=1e-12)


def test_a_retry_loop_does_not_run_away() -> None:
    """`S -> e1 S` (retry) against `S -> e2`: valued locally, a reliable retry looks best
    and the derivation never ends; valued as whole tasks, the exit is learned."""
    from .conftest import act, machine, prod, scenario

    m = machine({"e1": [act("a1", 0.05)], "e2": [act("a2", 0.3)]},
                {"go": {"S": [prod("e1", "S"), prod("e2")]}})
    sc = scenario(m, {"a1": 0.99, "a2": 0.8}, episodes=200)
    truth = hlsa.GroundTruth.compute(hlsa.Layout.of(m), sc.reliability)
    assert truth.optimum(0, "production") is None          # the local optimum never ends
    assert truth.optimum(0, "task")[0] == (1,)             # e2 alone
    run = simulate(m, sc, replicas=200, seed=1, options=Options(valuation="task",
                                                              max_derivation=500))
    assert run.trajectories.prefers_optimum[-1, 1] > 0.95


@pytest.fixture(scope="module")
def refined(paper) -> hlsa.Scenario:
    from .conftest import SPECS

    return hlsa.Scenario.load(SPECS / "grab_strut_refined_pose.toml", paper)


@pytest.mark.parametrize("case", ["paper", "lri-task-abort", "thompson-task",
                                  "thompson-task-context", "top-two-context",
                                  "detect-error-context"])
def test_dependent_outcomes_replay(paper, refined, case: str) -> None:
    _replay_check(paper, refined, SCHEMES.get(case, Options()), N=10)


@pytest.mark.slow
def test_dependent_outcomes_are_drawn_alike(paper, refined) -> None:
    """The grasp succeeds more often after a successful locate, in both engines."""
    N, T = 160, 60
    states = []
    for i in range(N):
        learner = Learner(paper, seed=41_000 + i)
        learner.run(hlsa.Simulator(refined, seed=43_000 + i), T)
        states.append(learner.state)
    a = hlsa.LearningState.stack(states)
    b = simulate(paper, refined, replicas=N, episodes=T, seed=4, record=False).state
    worst = corrected_worst(a, b)
    assert worst >= ALPHA, f"corrected p = {worst:.2g}"


def test_dependent_outcomes_change_what_succeeds(paper, refined) -> None:
    lay = hlsa.Layout.of(paper)
    env = hlsa.BatchSimulator(refined, 4000, seed=3)
    env.observe()
    a23, a31 = lay.actions.index("a23"), lay.actions.index("a31")
    rough = env.execute(np.full(4000, a23)).mean()            # no locate yet this episode
    located = env.execute(np.full(4000, a31))
    after = env.execute(np.full(4000, a23))
    assert rough == pytest.approx(0.35, abs=0.03)
    assert after[located].mean() == pytest.approx(0.99, abs=0.01)
    assert after[~located].mean() == pytest.approx(0.35, abs=0.06)
    truth = hlsa.GroundTruth.compute(lay, refined.reliability, 0,
                                     hlsa.simulation.dependence.Dependence(refined))
    assert [lay.primitives[e] for e in truth.optimum(0, "task")[0]] == ["e3", "e4", "e1", "e2"]
    assert [lay.primitives[e] for e in truth.optimum(0, "production")[0]] == ["e4", "e1", "e2"]


def test_dependent_rules_errors(paper) -> None:
    text = ("[scenario]\nepisodes = 5\n[reliability]\n" +
            "".join(f"{a} = 0.5\n" for a in hlsa.Layout.of(paper).actions) +
            "[[when]]\nafter = \"e9\"\noutcome = \"maybe\"\nreliability = { a99 = 2 }\n")
    with pytest.raises(hlsa.ScenarioError) as err:
        hlsa.Scenario.parse(text, paper, "x.toml")
    msg = str(err.value)
    assert "x.toml:15: when[0].after: unknown primitive task 'e9'" in msg
    assert "when[0].outcome: must be 'none', 'success', 'failure', not 'maybe'" in msg
    assert "unknown action 'a99'" in msg
