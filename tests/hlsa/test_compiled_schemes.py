"""Every scheme, valuation, detector and precision on the compiled engine: the reference's bits.

Each replica's trace of a compiled run is replayed through `Learner` (with the
same options, in the same precision) and must give the same bits on every
array, the detector's statistics included, on the paper's machine, on a
generated machine with Markov changes of state and with dependent outcomes.
Compiled replicas are compared statistically with independent learners (their
choices are random: sampling p and q, Thompson's posterior draws), and the
engine's own Beta sampler with numpy's distribution.
"""

from __future__ import annotations

import io
import json

import hlsa
import numpy as np
import pytest
from hlsa import Learner, Options, simulate
from hlsa.engines import compiled
from hlsa.simulation.generate import layered

from .conftest import SPECS, act, machine, prod, replay
from .test_equivalence import ALPHA, corrected_worst
from .test_schemes import SCHEMES

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is not installed")

ARRAYS = ("R", "W_R", "q", "W_q", "p", "W_p", "executions", "successes", "uses", "episodes",
          "belief")

#: the schemes of the numpy engine's tests that the kernel runs (the others are refused:
#: test_compiled_engine.py), the paper's defaults, and each in compact precision
CASES = {"paper": Options(), **{k: v for k, v in SCHEMES.items() if compiled.covers(v) is None},
         # the detector on prediction errors, as they are (SCHEMES has them scaled)
         "detect-error": Options(detect="page-hinkley", ph_on="error", ph_threshold=0.6,
                                 f_R=0.9),
         # forced exploration of Thompson sampling, valuing productions and whole tasks
         "thompson-explore": Options(scheme="thompson", explore=1.5),
         "thompson-task-explore": Options(scheme="thompson", valuation="task", explore=2.0,
                                          f_R=0.9),
         # top-two valuing productions (SCHEMES has it valuing whole tasks, with exploration)
         "top-two": Options(scheme="top-two", leader=0.1, challenges=3),
         # conditioned estimates sampled, valuing productions (SCHEMES: whole tasks), and
         # with forced exploration at depth 0
         "thompson-context": Options(scheme="thompson", estimates="context", f_q=0.8),
         "thompson-task-context-explore": Options(scheme="thompson", valuation="task",
                                                  estimates="context", context_depth=0,
                                                  explore=1.0, shrinkage=2.0),
         # top-two's challengers drawn from the sites' samples, valuing whole tasks
         "top-two-task-context": Options(scheme="top-two", valuation="task",
                                         estimates="context", leader=0.2, challenges=4)}
CASES |= {f"{k}-compact": Options.from_dict({**v.to_dict(), "precision": "compact"})
          for k, v in list(CASES.items())}


def _replay(m: hlsa.Machine, sc: hlsa.Scenario, options: Options, N: int,
            episodes: int | None = None) -> list[dict]:
    out = io.StringIO()
    run = simulate(m, sc, replicas=N, episodes=episodes, seed=5, options=options, trace=out,
                   trace_replicas=range(N), engine="compiled")
    assert run.engine == "compiled"
    learners = [Learner(m, options=options) for _ in range(N)]
    rows = [json.loads(line) for line in out.getvalue().splitlines()]
    for row in rows:
        record = replay(learners[row["replica"]], None, row["believed"], row["derivation"],
                        list(zip(row["actions"], row["outcomes"], strict=True)))
        assert list(record.task) == row["task"]
    for r, learner in enumerate(learners):
        got, want = run.state.replica(r), learner.state
        assert got.precision == want.precision == options.precision
        for k in ARRAYS:
            a, b = getattr(got, k), getattr(want, k)
            assert a.dtype == b.dtype and np.array_equal(a, b), (k, r)
        if options.detect != "none":
            assert np.array_equal(got.detector, want.detector), ("detector", r)
        if options.estimates != "action":
            for k in ("R_ctx", "W_ctx"):
                assert np.array_equal(getattr(got, k), getattr(want, k)), (k, r)
    return rows


@pytest.mark.parametrize("case", sorted(CASES))
def test_replay_on_the_paper_machine(paper, lights_off, case: str) -> None:
    _replay(paper, lights_off, CASES[case], N=8)


@pytest.mark.parametrize("case", sorted(CASES))
def test_replay_on_a_generated_machine(case: str) -> None:
    m, sc = layered(primitives=8, actions=3, layers=4, width=3, alternatives=3, states=2,
                    episodes=25, markov=0.2, seed=3)
    _replay(m, sc, CASES[case], N=10)


@pytest.mark.parametrize("case", ["paper", "lri-task-abort", "thompson-task", "detect-compact",
                                  "context", "thompson-task-context", "top-two-context"])
def test_replay_with_dependent_outcomes(paper, case: str) -> None:
    refined = hlsa.Scenario.load(SPECS / "grab_strut_refined_pose.toml", paper)
    _replay(paper, refined, CASES[case], N=8)


def _independent(paper: hlsa.Machine, sc: hlsa.Scenario, options: Options, N: int, T: int
                 ) -> hlsa.LearningState:
    states = []
    for i in range(N):
        learner = Learner(paper, options=options, seed=51_000 + i)
        learner.run(hlsa.Simulator(sc, seed=53_000 + i), T)
        states.append(learner.state)
    return hlsa.LearningState.stack(states)


def test_thompson_chooses_as_independent_learners(paper, lights_on) -> None:
    """Thompson's posterior draws come from the engine's own Beta sampler: the replicas'
    choices are distributed as independent learners' (and a scheme that learns otherwise
    is told apart, so the test can fail)."""
    options = CASES["thompson"]
    N, T = 120, 50
    a = _independent(paper, lights_on, options, N, T)
    b = simulate(paper, lights_on, replicas=N, episodes=T, seed=4, options=options,
                 record=False, engine="compiled").state
    assert corrected_worst(a, b) >= ALPHA
    c = simulate(paper, lights_on, replicas=N, episodes=T, seed=4, record=False,
                 engine="compiled", options=Options(scheme="thompson", f_R=0.5)).state
    assert corrected_worst(a, c) < ALPHA


@pytest.mark.slow
@pytest.mark.parametrize("case", ["thompson-context", "top-two-task-context"])
def test_sampled_contexts_choose_as_independent_learners(paper, case: str) -> None:
    """Where outcomes depend on what came before (the refined pose), the sites' samples
    (a context's Beta given its action's draw, top-two's challengers among them) make the
    replicas choose as independent learners do; the same scheme sampling the actions'
    own estimates is told apart (and a kernel choosing by the actions' draws at the sites
    was, p < 1e-4, when this test was written)."""
    refined = hlsa.Scenario.load(SPECS / "grab_strut_refined_pose.toml", paper)
    options = CASES[case]
    N, T = 120, 50
    a = _independent(paper, refined, options, N, T)
    b = simulate(paper, refined, replicas=N, episodes=T, seed=4, options=options,
                 record=False, engine="compiled").state
    assert corrected_worst(a, b) >= ALPHA
    plain = Options.from_dict({**options.to_dict(), "estimates": "action"})
    c = simulate(paper, refined, replicas=N, episodes=T, seed=4, options=plain,
                 record=False, engine="compiled").state
    assert corrected_worst(a, c) < ALPHA


def _spread(st: hlsa.LearningState, lay: hlsa.Layout) -> int:
    """The largest difference between the uses of two productions of one conflicting
    nonterminal, or the executions of two actions of one primitive, in a state of a
    replica."""
    out = 0
    for groups, counts in ((lay.nonterminal_productions, st.uses),
                           (lay.primitive_actions, st.executions)):
        for g in groups:
            if len(g) > 1:
                c = counts[:, g.start:g.stop, :]
                out = max(out, int((c.max(axis=1) - c.min(axis=1)).max()))
    return out


@pytest.mark.parametrize("valuation", ["production", "task"])
def test_forced_exploration_takes_the_least_taken(paper, lights_on, valuation: str) -> None:
    """With an exploration bound no count reaches, every choice after the first is the
    least taken so far: the productions of each nonterminal and the actions of each
    primitive are taken in turn (each primitive runs at most once a task on this machine),
    which Thompson's own choices, unforced, are far from."""
    lay = hlsa.Layout.of(paper)
    forced = Options(scheme="thompson", valuation=valuation, explore=1e9)
    st = simulate(paper, lights_on, replicas=40, episodes=30, seed=2, options=forced,
                  record=False, engine="compiled").state
    assert _spread(st, lay) <= 1
    free = Options(scheme="thompson", valuation=valuation)
    st = simulate(paper, lights_on, replicas=40, episodes=30, seed=2, options=free,
                  record=False, engine="compiled").state
    assert _spread(st, lay) > 5


@pytest.mark.parametrize("engine", ["numpy", "compiled"])
@pytest.mark.parametrize("options, words", [
    (Options(scheme="thompson", max_derivation=300), "use valuation 'task'"),
    (Options(scheme="thompson", valuation="task", explore=1e9, max_derivation=300),
     "use explore 0"),
])
def test_a_sampled_cycle_says_why_it_reached_the_limit(engine: str, options: Options,
                                                       words: str) -> None:
    """Both batch engines say why Thompson's derivation went round a cycle to the limit
    (as `Learner` does: test_learner.py)."""
    m = machine({"e1": [act("a1", 0.1)], "e2": [act("a2", 0.1)]},
                {"loop": {"S": [prod("e1", "S", p=0.5), prod("e2", p=0.5)]}})
    sc = hlsa.Scenario.parse("[scenario]\nepisodes = 200\n[reliability]\na1 = 1.0\n"
                             "a2 = 0.0\n", m)
    with pytest.raises(hlsa.DerivationLimitError, match="more than 300 productions") as err:
        simulate(m, sc, replicas=20, seed=1, options=options, record=False, engine=engine)
    assert "command loop can come back to nonterminal S, and " in str(err.value)
    assert words in str(err.value)


@pytest.mark.slow
@pytest.mark.parametrize("case", ["pursuit", "lri", "thompson-task", "paper-task", "detect",
                                  "thompson-compact", "thompson-task-explore", "top-two",
                                  "top-two-task"])
def test_engines_choose_alike(paper, lights_on, case: str) -> None:
    options = CASES[case]
    N, T = 160, 60
    a = _independent(paper, lights_on, options, N, T)
    b = simulate(paper, lights_on, replicas=N, episodes=T, seed=4, options=options,
                 record=False, engine="compiled").state
    assert corrected_worst(a, b) >= ALPHA, case


def _draws(kind: int, n: int, a: float = 1.0, b: float = 1.0, seed: int = 0) -> np.ndarray:
    from hlsa.engines import _jit_rng

    z, g = _jit_rng.seed_streams(np.random.SeedSequence(seed), 1)
    return _jit_rng.draws(kind, n, a, b, z[0], g[0])


def _ks(x: np.ndarray, y: np.ndarray) -> float:
    """The two-sample Kolmogorov-Smirnov statistic."""
    x, y = np.sort(x), np.sort(y)
    grid = np.concatenate((x, y))
    return float(np.abs(np.searchsorted(x, grid, "right") / x.size -
                        np.searchsorted(y, grid, "right") / y.size).max())


#: the KS statistic two samples of 20,000 exceed with probability 1e-4 under the same law
KS_LIMIT = 1.95 * np.sqrt(2 / 20_000)


@pytest.mark.parametrize("a, b", [(1.0, 1.0), (1.0, 7.5), (3.2, 1.0), (40.0, 12.0),
                                  (1.0 + 1e-9, 600.0)])
def test_beta_sampler_against_numpy(a: float, b: float) -> None:
    got = _draws(3, 20_000, a, b)
    want = np.random.default_rng(7).beta(a, b, 20_000)
    assert ((got > 0) & (got < 1)).all()
    assert _ks(got, want) < KS_LIMIT, (a, b)
    assert got.mean() == pytest.approx(a / (a + b), abs=4 * np.sqrt(
        a * b / ((a + b) ** 2 * (a + b + 1)) / 20_000))


@pytest.mark.parametrize("a, b", [(0.3, 0.7), (0.05, 2.0), (2.5, 0.4), (1e-3, 4.0),
                                  (0.25, 0.25), (5.0, 3.0)])
def test_beta_of_any_parameters_against_numpy(a: float, b: float) -> None:
    """Conditioned estimates sample a context's reliability from Beta(k*t + Wc*Rc, ...),
    whose parameters are often below 1 (a context with little data)."""
    got = _draws(4, 20_000, a, b)
    want = np.random.default_rng(7).beta(a, b, 20_000)
    assert ((got >= 0) & (got <= 1)).all()
    assert _ks(got, want) < KS_LIMIT, (a, b)
    assert got.mean() == pytest.approx(a / (a + b), abs=4 * np.sqrt(
        a * b / ((a + b) ** 2 * (a + b + 1)) / 20_000))


def test_beta_of_tiny_parameters_is_a_number() -> None:
    """A context with no data, of an action sampled near 0: Beta(k*1e-9, k*(1 - 1e-9))."""
    got = _draws(4, 2_000, 0.25e-9, 0.25)
    assert np.isfinite(got).all() and (got < 1e-6).mean() > 0.99


@pytest.mark.parametrize("kind, want", [
    (0, lambda rng, n: rng.random(n)),
    (1, lambda rng, n: rng.standard_normal(n)),
    (2, lambda rng, n: rng.gamma(2.5, size=n)),
])
def test_uniform_normal_gamma_against_numpy(kind: int, want) -> None:
    got = _draws(kind, 20_000, 2.5)
    assert _ks(got, want(np.random.default_rng(3), 20_000)) < KS_LIMIT


def test_the_ks_check_can_fail() -> None:
    """A Beta of other shapes, and a stream's draws against a shifted law, are told apart."""
    got = _draws(3, 20_000, 2.0, 5.0)
    assert _ks(got, np.random.default_rng(7).beta(2.0, 4.5, 20_000)) > KS_LIMIT
    assert _ks(_draws(1, 20_000), np.random.default_rng(3).standard_normal(20_000) + 0.05
               ) > KS_LIMIT


def test_streams_differ_and_repeat() -> None:
    a, b = _draws(0, 1000, seed=1), _draws(0, 1000, seed=2)
    assert not np.array_equal(a, b) and np.array_equal(a, _draws(0, 1000, seed=1))
