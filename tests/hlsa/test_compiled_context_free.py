"""Context-free commands on the compiled engine: the stack derivation, as the reference.

Each replica's trace of a compiled run on the context-free machines of specs/
is replayed through `Learner` and must give the same bits, for every scheme
and option the kernel runs, both valuations (whole tasks by the hulls of
derivation trees); derivations and hulls that outgrow the scratch run again
with more room; the derivation limit stops a run whose learned grammar drifts
towards a supercritical one, and says so; the listeners (metrics, recorded
trajectories) are checked against independent computations; the random
choices are compared statistically with independent learners.
"""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import hlsa
import numpy as np
import pytest
from hlsa import Options, simulate
from hlsa.engines import compiled

from .conftest import SPECS
from .test_compiled_engine import assert_same_bits, replayed
from .test_compiled_schemes import _replay
from .test_context_free_runtime import (
    DRIFT,
    DRIFT_SCENARIO,
    N_STAT,
    T_STAT,
    _sequential,
    _switch_scenario,
    _worst,
)
from .test_equivalence import ALPHA
from .test_schemes import SCHEMES

pytestmark = [pytest.mark.skipif(not compiled.available(), reason="numba is not installed"),
              pytest.mark.xdist_group("numba")]


def _context_free(name: str) -> tuple[hlsa.Machine, hlsa.Scenario]:
    """A context-free machine of specs/ and a scenario: the rack's lights-off switch (at 15),
    also with an outcome that depends on an earlier one; the tidying table with Markov
    changes of state (unobserved); the others' own scenarios."""
    import grammarc

    spec, _, variant = name.partition("-")
    m = grammarc.compile_file(SPECS / f"{spec}.hgd")
    if spec == "strut_rack":
        text = (SPECS / "strut_rack_lights_off.toml").read_text().replace("at = 150", "at = 15")
        if variant == "dependent":
            text += ('\n[[when]]\nafter = "e3"\noutcome = "failure"\n'
                     'reliability = { a11 = 0.6, a12 = 0.9 }\n')
        return m, hlsa.Scenario.parse(text, m)
    text = (SPECS / f"{spec}.toml").read_text()
    if variant == "markov":
        text = text.replace('switches = [ { at = 200, to = "cluttered", observed = true } ]\n',
                            "")
        text += ("\n[transitions]\nobserved = false\nclear = { cluttered = 0.2 }\n"
                 "cluttered = { clear = 0.3 }\n")
    return m, hlsa.Scenario.parse(text, m)


#: context-free machines, each with options the kernel runs on them
CASES = {
    "rack-paper": ("strut_rack", Options()),
    "rack-forgetting-compact": ("strut_rack", Options(f_R=0.95, f_q=0.95, f_p=0.9,
                                                      precision="compact")),
    "rack-pursuit-greedy": ("strut_rack", Options(scheme="pursuit", step=0.2,
                                                  propagation="greedy")),
    "rack-lri-task-abort": ("strut_rack", SCHEMES["lri-task-abort"]),
    "rack-thompson": ("strut_rack", SCHEMES["thompson"]),
    "rack-detect": ("strut_rack", SCHEMES["detect"]),
    "rack-dependent-abort": ("strut_rack-dependent", Options(on_failure="abort")),
    "tidy-markov-lri": ("tidy-markov", SCHEMES["lri"]),
    "tidy-markov-pursuit-compact": ("tidy-markov", Options(scheme="pursuit", step=0.2,
                                                           f_p=0.95, precision="compact")),
    "subassembly-pursuit-discrete": ("subassembly", Options(scheme="pursuit", resolution=5)),
    "subassembly-detect-lri-compact": ("subassembly", Options(
        scheme="lri", detect="page-hinkley", ph_threshold=1.0, precision="compact")),
    "cabinet-abort": ("cabinet", Options(on_failure="abort", f_q=0.8)),
    # lri's realised J of a production's own primitive tasks, some of them not run
    "cabinet-lri-abort": ("cabinet", Options(scheme="lri", step=0.2, on_failure="abort")),
    "cabinet-thompson-task-abort-detect": ("cabinet", Options(scheme="thompson", f_R=0.9,
                                                              valuation="task",
                                                              on_failure="abort",
                                                              detect="page-hinkley",
                                                              ph_threshold=1.5)),
    # whole tasks valued by the hulls of derivation trees
    "rack-paper-task": ("strut_rack", SCHEMES["paper-task"]),
    "rack-thompson-task-compact": ("strut_rack", Options(scheme="thompson", valuation="task",
                                                         f_R=0.9, precision="compact")),
    "tidy-markov-pursuit-discrete-task": ("tidy-markov", SCHEMES["pursuit-discrete-task"]),
    "tidy-markov-thompson-task": ("tidy-markov", SCHEMES["thompson-task"]),
    "subassembly-task-abort-greedy": ("subassembly", Options(valuation="task",
                                                             on_failure="abort",
                                                             propagation="greedy")),
    "subassembly-task-detect": ("subassembly", Options(
        valuation="task", detect="page-hinkley", ph_threshold=1.5)),
    "cabinet-thompson-task-abort": ("cabinet", Options(scheme="thompson", valuation="task",
                                                       on_failure="abort")),
    "cabinet-pursuit-task-compact": ("cabinet", Options(scheme="pursuit", step=0.2,
                                                        valuation="task",
                                                        precision="compact")),
    # the detector on prediction errors
    "cabinet-task-error": ("cabinet", Options(valuation="task", detect="page-hinkley",
                                              ph_on="error", ph_threshold=0.8)),
    "rack-thompson-task-error-scaled": ("strut_rack", Options(
        scheme="thompson", valuation="task", detect="page-hinkley", ph_on="error",
        ph_scale="estimate", ph_threshold=0.8)),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_replay_through_the_reference_learner(case: str) -> None:
    """Each replica's trace replayed through `Learner` gives the same bits on every array
    (the detector's statistics included), and its task is the derivation's yield."""
    name, options = CASES[case]
    m, sc = _context_free(name)
    assert compiled.covers(options, hlsa.Layout.of(m)) is None
    rows = _replay(m, sc, options, N=8, episodes=30)
    lay = hlsa.Layout.of(m)
    texts = list(lay.production_text)
    in_order = [[lay.primitives[e] for t in row["derivation"]
                 for e in lay.production_terminals[texts.index(t)]] for row in rows]
    # nested derivations occur (a production's terminals lie apart in the task, or a
    # nonterminal is rewritten inside another's production)
    assert any(got != row["task"] or len(row["derivation"]) > 3
               for got, row in zip(in_order, rows, strict=True))
    if options.on_failure == "abort":
        assert any(len(row["actions"]) < len(row["task"]) for row in rows)


DEEP = """machine deep
primitive open { action o1 cost 0.3 action o2 cost 0.2 }
primitive close { action c1 cost 0.3 }
primitive work { action w1 cost 0.2 action w2 cost 0.1 }
primitive stop { action s1 cost 0.1 }
command go context_free {
  S -> open S close [0.6] | work S [0.37] | stop [0.03]
}
"""


def _deep() -> tuple[hlsa.Machine, hlsa.Scenario]:
    import grammarc

    m = grammarc.compile_text(DEEP, "deep.hgd")
    sc = hlsa.Scenario.parse("[scenario]\nepisodes = 3\n[reliability]\no1 = 0.6\no2 = 0.9\n"
                             "c1 = 0.95\nw1 = 0.7\nw2 = 0.5\ns1 = 0.9\n", m)
    return m, sc


@pytest.mark.parametrize("options", [Options(on_failure="abort"),
                                     Options(valuation="task", on_failure="abort"),
                                     Options(scheme="thompson", valuation="task")],
                         ids=["paper-abort", "paper-task-abort", "thompson-task"])
def test_deep_derivations_outgrow_the_scratch(monkeypatch, options: Options) -> None:
    """Derivations of about 33 productions, nested 20 deep, with a scratch of 4 and hulls
    of 1 point at first: the replicas run again with more room (the stack and its trees'
    hulls grow with it) and give the reference's bits, and the bits of a run with room
    enough. (Thompson's whole tasks soon stop at once: there only the hulls grow.)"""
    m, sc = _deep()
    monkeypatch.setattr(compiled, "SCRATCH", 4)
    monkeypatch.setattr(compiled, "HULL_POINTS", 1)
    grown: list[str] = []
    for name in ("grow", "grow_hulls"):
        original = getattr(compiled._Scratch, name)
        monkeypatch.setattr(compiled._Scratch, name,
                            lambda self, n, _f=original, _name=name: (grown.append(_name),
                                                                       _f(self, n))[1])
    run, learners = replayed(m, sc, options, 12)
    if options.scheme != "thompson":
        assert run.state.uses.sum() > 12 * 3 * 8            # long derivations did happen
        assert grown.count("grow") > 1                      # past the first scratch
    if options.valuation == "task":
        assert grown.count("grow_hulls") > 1                # and past one point per hull
    assert_same_bits(run, learners, "deep")
    monkeypatch.setattr(compiled, "SCRATCH", 4096)
    monkeypatch.setattr(compiled, "HULL_POINTS", 64)
    roomy = simulate(m, sc, replicas=12, seed=5, engine="compiled", record=False,
                     options=options)
    assert roomy.state.equals(run.state)


def test_the_limit_stops_a_drift_to_a_supercritical_grammar(tmp_path: Path) -> None:
    """Learning makes `S -> grow S S` ever more probable, past 1/2: the derivation limit
    stops the compiled run too, and its error says what learning did to the grammar (in
    the API and from `grammarc run --engine compiled`, exit 1)."""
    import grammarc
    from grammarc.cli import main

    m = grammarc.compile_text(DRIFT, "drift.hgd")
    sc = hlsa.Scenario.parse(DRIFT_SCENARIO, m)
    with pytest.raises(hlsa.DerivationLimitError,
                       match=r"more than 500 productions .* learned in state .* the grammar "
                             r"has become supercritical"):
        simulate(m, sc, replicas=8, seed=1, options=Options(max_derivation=500),
                 engine="compiled")
    (tmp_path / "drift.hgd").write_text(DRIFT)
    (tmp_path / "drift.toml").write_text(DRIFT_SCENARIO)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        status = main(["run", str(tmp_path / "drift.hgd"), "--scenario",
                       str(tmp_path / "drift.toml"), "--replicas", "4", "--max-derivation",
                       "500", "--engine", "compiled"])
    assert status == 1 and "Traceback" not in err.getvalue()
    assert "the grammar has become supercritical" in err.getvalue(), err.getvalue()


def test_metrics_and_trajectories_against_independent_computations() -> None:
    """At the optimum, the preference for the optimal task (both criteria), the regret from
    the traced executions, and the recorded means of p, q and J from snapshots."""
    from .test_engine_large import _prefers

    m, sc = _context_free("tidy-markov")
    N, T = 30, 40
    out = io.StringIO()
    run = simulate(m, sc, replicas=N, episodes=T, seed=8, snapshots=[20, T], trace=out,
                   trace_replicas=range(N), engine="compiled")
    traj, truth, lay = run.trajectories, run.truth, run.layout
    assert traj is not None and truth is not None
    st = run.snapshots[T]
    for s in range(lay.n_states):
        assert traj.at_optimum[-1, s] == pytest.approx(float(run.optimal_in(s, s).mean()))
    for c, crit in enumerate(("production", "task")):
        assert traj.prefers_optimum[-1, c] == pytest.approx(_prefers(run, st, crit).mean())
    per_episode: dict[int, list[float]] = {}
    for line in out.getvalue().splitlines():
        row = json.loads(line)
        t = lay.state_index(row["true"])
        R, C = 1.0, 0.0
        for a_name in row["actions"]:
            a = lay.actions.index(a_name)
            R *= float(sc.reliability[t, a])
            C += float(lay.cost[a])
        per_episode.setdefault(row["episode"], []).append((1.0 - R) + lay.rho * C
                                                          - truth.optimum(t, "task")[2])
    want = np.array([np.mean(per_episode[k]) for k in range(T)])
    np.testing.assert_allclose(traj.regret, want, rtol=1e-9, atol=1e-12)
    assert traj.p_mean is not None and traj.q_mean is not None and traj.J_mean is not None
    prods = lay.command_productions(0)
    for k in (20, T):
        snap = run.snapshots[k]
        np.testing.assert_allclose(traj.p_mean[k - 1],
                                   snap.p[:, prods.start:prods.stop].mean(-1), rtol=0,
                                   atol=1e-12)
        np.testing.assert_allclose(traj.q_mean[k - 1], snap.q.mean(-1), rtol=0, atol=1e-12)
        for i in prods:
            if not lay.production_terminals[i]:
                continue
            for s in range(lay.n_states):
                J = [hlsa.learning.estimates.production_cost(lay, snap.R[s, :, r],
                                                             snap.q[s, :, r], i, "expected")
                     for r in range(N)]
                assert traj.J_mean[k - 1, s, i - prods.start] == pytest.approx(np.mean(J),
                                                                               abs=1e-12)


@pytest.mark.slow
def test_statistically_indistinguishable_from_independent_learners() -> None:
    """The paper's unobserved switch on the context-free rack: independent `Learner`s
    against one compiled run (its own random streams); a run that learns otherwise is told
    apart, so the comparison can fail."""
    m, _ = _context_free("strut_rack")
    sc = _switch_scenario(m, T_STAT, 25)
    options = Options(f_R=0.95, f_q=0.95)
    seq = _sequential(m, sc, options)
    got = simulate(m, sc, replicas=N_STAT, seed=9, options=options, record=False,
                   engine="compiled").state
    assert _worst(seq, got) >= ALPHA
    other = simulate(m, sc, replicas=N_STAT, seed=9, options=Options(f_R=0.95, f_q=0.5),
                     record=False, engine="compiled").state
    assert _worst(seq, other) < ALPHA


def test_context_free_commands_use_the_context_free_compiled_kernel(paper, lights_off) -> None:
    """A context-free command calls the kernel with the context-free variant's argument
    types (`compiled.variant`), whatever its options: one signature for all of them, beside
    the regular command's plain one."""
    from hlsa.engines import _jit, compiled

    simulate(paper, lights_off, replicas=3, episodes=3, engine="compiled")
    m, sc = _context_free("strut_rack-dependent")
    assert compiled.variant(Options(), context_free=True) == "context-free"
    for options in (Options(), Options(scheme="thompson", precision="compact"),
                    Options(scheme="lri", valuation="task", detect="page-hinkley"),
                    Options(scheme="thompson", valuation="task")):
        simulate(m, sc, replicas=3, episodes=3, options=options, engine="compiled")
    found = {compiled._variant_of(sig[5].types) for sig in _jit.run_chunks.signatures}
    assert {"plain", "context-free"} <= found <= set(compiled.VARIANTS), found
    assert len(_jit.run_chunks.signatures) == len(found), _jit.run_chunks.signatures


def test_a_compiled_sweep_of_a_context_free_machine(tmp_path: Path) -> None:
    """A study on the compiled engine runs a context-free machine, with both valuations:
    each point gives what it gives as its own run."""
    from .test_study_engines import _alone

    m, sc = _context_free("tidy")
    st = hlsa.Study(m, sc, grid={"scheme": ["paper", "lri"], "valuation": ["production", "task"]},
                    seeds=[0], replicas=10, episodes=20, metrics=["at_optimum", "regret"],
                    engine="compiled")
    result = st.run(workers=1, db=tmp_path / "tidy.db")
    assert result.done == 4 and not result.failures
    for rec in result.records:
        assert rec.values == _alone(st, rec.index)



#: a context-free command without a cycle (its derivation cannot come back to a
#: nonterminal), on which forced exploration runs
ACYCLIC = """machine fork
primitive reach { action r1 cost 0.2 action r2 cost 0.3 }
primitive grip { action g1 cost 0.2 action g2 cost 0.1 }
primitive turn { action t1 cost 0.1 action t2 cost 0.3 }
command fork context_free {
  S -> A B [0.5] | B A [0.5]
  A -> reach [0.6] | turn grip [0.4]
  B -> grip [0.3] | reach turn [0.7]
}
"""


@pytest.mark.slow
@pytest.mark.parametrize("valuation", ["production", "task"])
def test_forced_exploration_as_independent_learners(valuation: str) -> None:
    """Thompson sampling with forced exploration on a context-free command (a forced
    production or action skips the sample): the compiled replicas against independent
    `Learner`s, and told apart from the same run unforced."""
    import grammarc

    from .test_equivalence import corrected_worst

    m = grammarc.compile_text(ACYCLIC, "fork.hgd")
    sc = hlsa.Scenario.parse("[scenario]\nepisodes = 60\n[reliability]\nr1 = 0.7\nr2 = 0.9\n"
                             "g1 = 0.5\ng2 = 0.8\nt1 = 0.95\nt2 = 0.6\n", m)
    options = Options(scheme="thompson", valuation=valuation, explore=3.0)
    seq = _sequential(m, sc, options)
    got = simulate(m, sc, replicas=N_STAT, episodes=T_STAT, seed=9, options=options,
                   record=False, engine="compiled").state
    assert corrected_worst(seq, got) >= ALPHA
    free = simulate(m, sc, replicas=N_STAT, episodes=T_STAT, seed=9, record=False,
                    engine="compiled",
                    options=Options(scheme="thompson", valuation=valuation)).state
    assert corrected_worst(seq, free) < ALPHA


def test_top_two_is_refused_on_a_context_free_command() -> None:
    """As in the other engines: top-two compares the tasks two samples make best along a
    regular command's chain."""
    m, sc = _context_free("cabinet")
    with pytest.raises(hlsa.OptionsError, match="covers regular commands only"):
        simulate(m, sc, replicas=4, episodes=2, options=Options(scheme="top-two"),
                 engine="compiled")
