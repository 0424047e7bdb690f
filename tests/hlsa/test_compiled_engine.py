"""The compiled engine (`simulate(engine="compiled")`): one semantics with the reference.

Every replica's trace is replayed through the reference `Learner` and must give
the same bits on every array (p and q included: the kernel follows the
reference's arithmetic operation for operation); the random parts are compared
statistically with independent learners; the recorded trajectories and metrics
are checked against independent computations from snapshots; and what the
engine does not cover is refused with a message.
"""

from __future__ import annotations

import io
import json
import re
import subprocess
import sys

import hlsa
import numpy as np
import pytest
from hlsa import Learner, Options, simulate
from hlsa.engines import compiled

from .conftest import act, machine, prod, replay
from .test_engine_large import CASES, small
from .test_equivalence import ALPHA, corrected_worst

pytestmark = [pytest.mark.skipif(not compiled.available(), reason="numba is not installed"),
              # one worker compiles the kernels (or loads numba's cache), not every worker
              pytest.mark.xdist_group("numba")]

ARRAYS = ("R", "W_R", "q", "W_q", "p", "W_p", "executions", "successes", "uses", "episodes",
          "belief")


def long_loop() -> tuple[hlsa.Machine, hlsa.Scenario]:
    """A first derivation of about 100 productions (S -> e1 S is taken 99 times in 100);
    S -> e2 is better, so learning soon makes them short."""
    m = machine({"e1": [act("a1", 0.1), act("a2", 0.2)], "e2": [act("a3", 0.0)]},
                {"go": {"S": [prod("e1", "S", p=0.99), prod("e2", p=0.01)]}})
    text = "[scenario]\nepisodes = 12\n[reliability]\na1 = 0.3\na2 = 0.2\na3 = 0.9\n"
    return m, hlsa.Scenario.parse(text, m)


def replayed(m: hlsa.Machine, sc: hlsa.Scenario, options: Options, N: int, seed: int = 5
             ) -> tuple[hlsa.RunResult, list[Learner]]:
    """A compiled run tracing every replica, and the reference learners fed its traces."""
    out = io.StringIO()
    run = simulate(m, sc, replicas=N, seed=seed, options=options, trace=out,
                   trace_replicas=range(N), engine="compiled")
    learners = [Learner(m, options=options) for _ in range(N)]
    for line in out.getvalue().splitlines():
        row = json.loads(line)
        replay(learners[row["replica"]], None, row["believed"], row["derivation"],
               list(zip(row["actions"], row["outcomes"], strict=True)))
    return run, learners


def assert_same_bits(run: hlsa.RunResult, learners: list[Learner], what: str) -> None:
    for r, learner in enumerate(learners):
        got, want = run.state.replica(r), learner.state
        for k in ARRAYS:
            assert np.array_equal(getattr(got, k), getattr(want, k)), (what, k, r)


@pytest.mark.parametrize("case", sorted(CASES))
def test_replay_gives_the_reference_bits_on_a_generated_machine(case: str) -> None:
    markov, options = CASES[case]
    m, sc = small(markov)
    run, learners = replayed(m, sc, options, 16)
    assert run.engine == "compiled"
    assert_same_bits(run, learners, case)


def test_replay_gives_the_reference_bits_on_the_paper_machine(paper, lights_off) -> None:
    """The lights go off unobserved at episode 150: the learners keep believing lights_on."""
    run, learners = replayed(paper, lights_off, Options(f_R=0.95, f_q=0.95), 8)
    assert_same_bits(run, learners, "paper")
    assert run.state.executions.sum() > 0


def test_derivations_longer_than_the_scratch(monkeypatch) -> None:
    """A replica whose derivation outgrows the scratch buffers runs again from its own
    stream, with twice the room: the same bits as the reference, and as with more room."""
    m, sc = long_loop()
    monkeypatch.setattr(compiled, "SCRATCH", 4)
    run, learners = replayed(m, sc, Options(), 6)
    assert run.state.uses.sum() > 6 * 40                # long derivations did happen
    assert_same_bits(run, learners, "long")
    monkeypatch.setattr(compiled, "SCRATCH", 4096)
    roomy = simulate(m, sc, replicas=6, seed=5, engine="compiled", record=False)
    assert roomy.state.equals(run.state)


def test_a_seed_reproduces_a_run_whatever_the_threads() -> None:
    import numba

    m, sc = small(0.2, episodes=25)
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = simulate(m, sc, replicas=300, seed=7, engine="compiled")
    finally:
        numba.set_num_threads(threads)
    many = simulate(m, sc, replicas=300, seed=7, engine="compiled")
    assert one.state.equals(many.state)
    assert one.trajectories is not None and many.trajectories is not None
    for name in ("p_mean", "q_mean", "J_mean", "at_optimum", "prefers_optimum", "regret"):
        assert np.array_equal(getattr(one.trajectories, name),
                              getattr(many.trajectories, name)), name
    other = simulate(m, sc, replicas=300, seed=8, engine="compiled", record=False)
    assert not other.state.equals(many.state)


def test_tracing_changes_nothing() -> None:
    """Traced replicas run alone, each in its own chunk's place: the same bits."""
    m, sc = small(0.2, episodes=25)
    plain = simulate(m, sc, replicas=300, seed=7, engine="compiled")
    traced = simulate(m, sc, replicas=300, seed=7, engine="compiled", trace=io.StringIO(),
                      trace_replicas=[0, 31, 32, 150, 299])
    assert plain.state.equals(traced.state)
    assert plain.trajectories is not None and traced.trajectories is not None
    for name in ("p_mean", "p_std", "q_mean", "J_mean", "J_std", "at_optimum",
                 "prefers_optimum", "regret"):
        assert np.array_equal(getattr(plain.trajectories, name),
                              getattr(traced.trajectories, name)), name


def test_statistically_indistinguishable_from_independent_learners(paper, lights_on) -> None:
    N, T = 160, 80
    seq = []
    for i in range(N):
        learner = Learner(paper, seed=21_000 + i)
        learner.run(hlsa.Simulator(lights_on, seed=23_000 + i), T)
        seq.append(learner.state)
    a = hlsa.LearningState.stack(seq)
    b = simulate(paper, lights_on, replicas=N, episodes=T, seed=4, record=False,
                 engine="compiled").state
    worst = corrected_worst(a, b)
    assert worst >= ALPHA, f"corrected p = {worst:.2g}"
    # the same comparison rejects a run that learns otherwise (the test can fail)
    c = simulate(paper, lights_on, replicas=N, episodes=T, seed=4, record=False,
                 engine="compiled", options=Options(f_q=0.5)).state
    assert corrected_worst(a, c) < ALPHA


def test_trajectories_are_the_means_of_the_snapshots() -> None:
    m, sc = small(0.3, seed=4, episodes=40)
    keep = [1, 17, 40]
    run = simulate(m, sc, replicas=50, seed=2, snapshots=keep, engine="compiled")
    traj, lay = run.trajectories, run.layout
    assert traj is not None and traj.p_mean is not None and traj.q_mean is not None
    prods = lay.command_productions(0)
    for k in keep:
        st = run.snapshots[k]
        np.testing.assert_allclose(traj.p_mean[k - 1], st.p[:, prods.start:prods.stop].mean(-1),
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(traj.q_mean[k - 1], st.q.mean(-1), rtol=0, atol=1e-12)
        # J of each production with terminals, from the snapshot's own R and q
        assert traj.J_mean is not None
        for i in prods:
            if not lay.production_terminals[i]:
                continue
            for s in range(lay.n_states):
                J = [hlsa.learning.estimates.production_cost(lay, st.R[s, :, r], st.q[s, :, r], i,
                                                             "expected")
                     for r in range(run.replicas)]
                assert traj.J_mean[k - 1, s, i - prods.start] == pytest.approx(np.mean(J),
                                                                               abs=1e-12)


@pytest.mark.parametrize("markov", [0.0, 0.3])
def test_metrics_against_independent_computations(markov: float) -> None:
    from .test_engine_large import _prefers

    m, sc = small(markov, seed=4, episodes=60)
    out = io.StringIO()
    N = 40
    run = simulate(m, sc, replicas=N, seed=8, snapshots=[60], trace=out,
                   trace_replicas=range(N), engine="compiled")
    traj, truth = run.trajectories, run.truth
    assert traj is not None and truth is not None
    st = run.snapshots[60]
    for s in range(2):
        assert traj.at_optimum[-1, s] == pytest.approx(float(run.optimal_in(s, s).mean()))
    for c, crit in enumerate(("production", "task")):
        assert traj.prefers_optimum[-1, c] == pytest.approx(_prefers(run, st, crit).mean())
    lay = hlsa.Layout.of(m)
    per_episode: dict[int, list[float]] = {}
    for line in out.getvalue().splitlines():
        row = json.loads(line)
        t = lay.state_index(row["true"])
        R, C = 1.0, 0.0
        for a_name in row["actions"]:
            a = lay.actions.index(a_name)
            R *= float(sc.reliability[t, a])
            C += float(lay.cost[a])
        J = ((1.0 - lay.null_reliability) + lay.rho * lay.null_cost if not row["actions"]
             else (1.0 - R) + lay.rho * C)
        per_episode.setdefault(row["episode"], []).append(J - truth.optimum(t, "task")[2])
    want = np.array([np.mean(per_episode[k]) for k in range(60)])
    np.testing.assert_allclose(traj.regret, want, rtol=1e-9, atol=1e-12)
    assert run.cumulative_regret is not None
    assert run.cumulative_regret.mean() == pytest.approx(want.sum())


def test_one_replica_with_everything_recorded(paper, lights_off) -> None:
    run = simulate(paper, lights_off, replicas=1, episodes=30, seed=3, engine="compiled")
    assert run.trajectories is not None and run.cumulative_regret is not None
    assert run.trajectories.regret.shape == (30,) and np.isfinite(run.trajectories.regret).all()
    assert run.state.episodes.sum() == 30


@pytest.mark.parametrize("options", [Options(), Options(scheme="thompson", estimates="context")])
def test_snapshots_and_continuing_from_a_state(options: Options) -> None:
    """Snapshots are the states shorter runs end with (the context slots too), and a run
    continues from a state."""
    m, sc = small(0.1, episodes=50)
    long = simulate(m, sc, replicas=32, seed=1, episodes=50, snapshots=[20, 50],
                    engine="compiled", options=options)
    assert long.snapshots[50].equals(long.state)
    short = simulate(m, sc, replicas=32, seed=1, episodes=20, record=False, engine="compiled",
                     options=options)
    assert long.snapshots[20].equals(short.state)
    if options.estimates == "context":
        assert short.state.W_ctx is not None and short.state.W_ctx.sum() > 0
    more = simulate(m, sc, replicas=32, seed=9, episodes=10, state=short.state,
                    engine="compiled", record=False, options=options)
    assert (more.state.episodes.sum(axis=0) == 30).all()
    assert short.state.episodes.sum() == 32 * 20        # the state given is not touched


@pytest.mark.parametrize("family, name, options, words", [
    ("SCHEMES", "lri", Options(scheme="lri"), "scheme 'lri' (it runs 'paper' or 'pursuit' or "
                                              "'thompson' or 'top-two')"),
    ("VALUATIONS", "task", Options(valuation="task"), "valuation 'task'"),
    ("DETECTORS", "page-hinkley", Options(detect="page-hinkley"), "change detector"),
    ("ESTIMATORS", "context", Options(estimates="context"),
     "estimates 'context' (it runs 'action')"),
])
def test_what_it_does_not_cover_is_refused(monkeypatch, family: str, name: str,
                                           options: Options, words: str) -> None:
    """Every scheme, valuation, estimator and detector runs compiled; one that says it does
    not is refused, by `covers`, with what to do."""
    import hlsa.learning as learning

    m, sc = small()
    assert compiled.covers(options) is None
    monkeypatch.setattr(getattr(learning, family)[name], "compiled", False)
    with pytest.raises(hlsa.OptionsError, match=re.escape(words)):
        simulate(m, sc, replicas=4, options=options, engine="compiled")
    why = compiled.covers(options)
    assert why is not None and words in why and why.endswith("run with engine 'numpy'")


def test_refusals_are_one_table(monkeypatch) -> None:
    """An option the kernel does not run is refused by adding one entry to the table."""
    m, sc = small()
    monkeypatch.setattr(compiled, "REFUSALS", (*compiled.REFUSALS, lambda opt: (
        "forgetting f_p below 1" if opt.f_p < 1 else None)))
    simulate(m, sc, replicas=4, engine="compiled", record=False)
    with pytest.raises(hlsa.OptionsError, match="does not cover forgetting f_p below 1; run "):
        simulate(m, sc, replicas=4, options=Options(f_p=0.5), engine="compiled")


def test_other_environments_and_bad_names_are_refused() -> None:
    m, sc = small()

    class Env:
        replicas = 4

        def observe(self):
            return np.zeros(4, dtype=np.int64)

        def execute(self, actions, replicas):
            return np.ones(actions.size, dtype=bool)

        def close(self):
            pass

    with pytest.raises(hlsa.OptionsError, match="batch environment Env"):
        simulate(m, Env(), episodes=3, engine="compiled")
    with pytest.raises(hlsa.OptionsError, match="engine must be one of numpy, compiled"):
        simulate(m, sc, replicas=4, engine="fast")


def test_derivation_limit() -> None:
    m, sc = long_loop()
    with pytest.raises(hlsa.DerivationLimitError, match="more than 20 productions"):
        simulate(m, sc, replicas=8, options=Options(max_derivation=20), engine="compiled")


def test_without_numba_the_error_says_what_to_install() -> None:
    code = ("import sys; sys.modules['numba'] = None\n"
            "import hlsa\n"
            "from hlsa.simulation.generate import layered\n"
            "m, sc = layered(primitives=4, actions=2, layers=2, width=2, alternatives=2, "
            "states=1, episodes=2, seed=0)\n"
            "try:\n"
            "    hlsa.simulate(m, sc, replicas=2, engine='compiled')\n"
            "except hlsa.OptionsError as exc:\n"
            "    print(exc)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert "needs numba" in out and "grammarc[compiled]" in out


def test_the_compiled_variants_serve_every_option(paper, lights_off) -> None:
    """The ahead-of-time warm-up compiles (or loads) each variant; then options, precisions,
    estimators, recording and dependent outcomes call the kernel with the argument types of
    one of them (`compiled.variant`): numba compiles no other signature (which would cost
    another minute on first use)."""
    from hlsa.engines import _jit

    from .conftest import SPECS

    said: list[str] = []
    compiled.main(said.append)               # `python -m hlsa.engines`: every variant
    assert len(said) == 2 * len(compiled.VARIANTS), said
    for line, name in zip(said[::2], compiled.VARIANTS, strict=True):
        assert re.fullmatch(rf"hlsa: (loading|compiling) the compiled engine's {name} "
                            r"kernels \.\.\.", line), said
    assert all(line.startswith("hlsa: ready in ") for line in said[1::2]), said
    assert all(compiled.kernels_cached(name) for name in compiled.VARIANTS)
    refined = hlsa.Scenario.load(SPECS / "grab_strut_refined_pose.toml", paper)
    for options, sc, record, which in [
        (Options(), lights_off, True, "plain"), (Options(), lights_off, False, "plain"),
        (Options(scheme="thompson", valuation="task", precision="compact"), lights_off, True,
         "general"),
        (Options(detect="page-hinkley", scheme="lri"), refined, False, "general"),
        (Options(), refined, True, "general"), (Options(scheme="pursuit"), lights_off, True,
                                                "plain"),
        (Options(estimates="context"), lights_off, True, "conditioned"),
        (Options(estimates="context", scheme="top-two", valuation="task", precision="compact",
                 detect="page-hinkley"), refined, False, "conditioned"),
    ]:
        assert compiled.variant(options, sc.dependent) == which
        simulate(paper, sc, replicas=3, episodes=3, options=options, record=record,
                 engine="compiled")
    found = sorted(compiled._variant_of(sig[5].types) for sig in _jit.run_chunks.signatures)
    assert found == sorted(compiled.VARIANTS), _jit.run_chunks.signatures
