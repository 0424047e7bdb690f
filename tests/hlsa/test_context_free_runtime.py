"""Context-free commands at run time: the numpy engine against the reference `Learner` (bit
for bit on replayed traces, statistically on fresh runs, including the paper's switch on the
rack), whole-task valuation against brute-force enumeration, and a learned grammar that
drifts towards a critical one."""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import random
from pathlib import Path

import hlsa
import numpy as np
import pytest
from hlsa import DerivationLimitError, Layout, Learner, Options, simulate
from hlsa.engines import _kernel
from hlsa.learning.tree_hulls import TreeHulls, TreeStack

from .conftest import SPECS, replay
from .test_equivalence import ALPHA, _ks_p, _quantities, _welch_p


def _compiled(name: str) -> hlsa.Machine:
    import grammarc

    return grammarc.compile_file(SPECS / f"{name}.hgd")


def _switch_scenario(m: hlsa.Machine, episodes: int, at: int) -> hlsa.Scenario:
    """The rack's lights-off scenario, shortened: the same reliabilities, the switch at `at`."""
    text = (SPECS / "strut_rack_lights_off.toml").read_text()
    text = text.replace("episodes = 400", f"episodes = {episodes}")
    text = text.replace("at = 150", f"at = {at}")
    return hlsa.Scenario.parse(text, m)


# -- replayed through the reference learner: the same bits ---------------------------------------

CASES = {
    "rack-switch-forgetting": ("strut_rack", None, Options(f_R=0.95, f_q=0.95)),
    "rack-abort-task": ("strut_rack", None, Options(on_failure="abort", valuation="task")),
    "rack-greedy": ("strut_rack", None, Options(propagation="greedy", f_p=0.9)),
    "tidy-task": ("tidy", "tidy", Options(valuation="task")),
    "subassembly": ("subassembly", "subassembly", Options()),
    "cabinet-abort": ("cabinet", "cabinet", Options(on_failure="abort", f_q=0.8)),
    # Thompson sampling's choices, by each production's own terminals and by whole tasks
    "rack-thompson-task": ("strut_rack", None, Options(scheme="thompson", valuation="task")),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_replay_through_the_reference_learner(case: str) -> None:
    """Every replica's trace of a context-free command, learned by `Learner.end()`, gives
    the numpy engine's state."""
    spec, scenario, options = CASES[case]
    m = _compiled(spec)
    sc = (_switch_scenario(m, 40, 15) if scenario is None else
          hlsa.Scenario.load(SPECS / f"{scenario}.toml", m))
    _replayed_alike(m, sc, options, 10, 30)


DEEP = """machine deep
primitive open { action o1 cost 0.3 action o2 cost 0.2 }
primitive close { action c1 cost 0.3 }
primitive work { action w1 cost 0.2 action w2 cost 0.1 }
primitive lift { action l1 cost 0.3 }
primitive drop { action d1 cost 0.3 action d2 cost 0.2 }
command go context_free {
  S -> open S close [0.45] | lift S drop [0.4] | work [0.15]
}
"""


def test_replay_with_a_few_deep_derivations() -> None:
    """Most replicas' derivations are short, a few go deep (their stacks outgrow the
    engine's first rows, and the stack keeps only the columns still deriving): the same
    bits as the reference learner."""
    import grammarc

    m = grammarc.compile_text(DEEP, "deep.hgd")
    sc = hlsa.Scenario.parse("[scenario]\nepisodes = 2\n[reliability]\no1 = 0.6\no2 = 0.9\n"
                             "c1 = 0.95\nw1 = 0.7\nw2 = 0.5\nl1 = 0.8\nd1 = 0.6\nd2 = 0.9\n",
                             m)
    rows = _replayed_alike(m, sc, Options(), 200, 2)
    assert max(len(row["derivation"]) for row in rows) > 24     # past the first rows
    assert sum(len(row["derivation"]) > 16 for row in rows) < len(rows) / 4


def _replayed_alike(m: hlsa.Machine, sc: hlsa.Scenario, options: Options, N: int, T: int
                    ) -> list[dict]:
    out = io.StringIO()
    run = simulate(m, sc, replicas=N, episodes=T, seed=5, options=options, trace=out,
                   trace_replicas=range(N))
    rows = [json.loads(line) for line in out.getvalue().splitlines()]
    assert len(rows) == T * N
    assert any(len(row["derivation"]) > 3 for row in rows)       # nested derivations occur
    learners = [Learner(m, options=options) for _ in range(N)]
    for row in rows:
        replay(learners[row["replica"]], None, row["believed"], row["derivation"],
               list(zip(row["actions"], row["outcomes"], strict=True)))
    for r, learner in enumerate(learners):
        got, want = run.state.replica(r), learner.state
        for k in ("R", "W_R", "executions", "successes", "uses", "episodes", "belief"):
            assert np.array_equal(getattr(got, k), getattr(want, k)), (k, r)
        for k in ("q", "p", "W_q", "W_p"):
            np.testing.assert_allclose(getattr(got, k), getattr(want, k), rtol=1e-12,
                                       atol=1e-13, err_msg=f"{k} of replica {r}")
    return rows


# -- statistically: fresh learners against a fresh vectorised run --------------------------------

N_STAT, T_STAT = 120, 60


def _sequential(m: hlsa.Machine, sc: hlsa.Scenario, options: Options) -> hlsa.LearningState:
    states = []
    for i in range(N_STAT):
        learner = Learner(m, options=options, seed=40_000 + i)
        learner.run(hlsa.Simulator(sc, seed=50_000 + i), T_STAT)
        states.append(learner.state)
    return hlsa.LearningState.stack(states)


def _worst(a: hlsa.LearningState, b: hlsa.LearningState) -> float:
    """Smallest Bonferroni-corrected p-value over both states' quantities."""
    worst = 1.0
    for s in (0, 1):
        qa, qb = _quantities(a, s), _quantities(b, s)
        names = [n for n in qa if n in qb]
        for name in names:
            for test in (_welch_p, _ks_p):
                worst = min(worst, test(qa[name], qb[name]) * 2 * len(names) * 2)
    return worst


@pytest.fixture(scope="module")
def rack_switch() -> tuple[hlsa.Machine, hlsa.Scenario, Options, hlsa.LearningState]:
    m = _compiled("strut_rack")
    sc = _switch_scenario(m, T_STAT, 25)
    options = Options(f_R=0.95, f_q=0.95)
    return m, sc, options, _sequential(m, sc, options)


@pytest.mark.slow
def test_both_engines_are_indistinguishable_on_the_rack_switch(rack_switch) -> None:
    """The paper's unobserved switch on the context-free rack: N Learners, each with its own
    Simulator, against one vectorised run of N replicas."""
    m, sc, options, seq = rack_switch
    vec = simulate(m, sc, replicas=N_STAT, seed=9, options=options, record=False).state
    assert seq.uses[0].sum() > 0 and vec.uses[0].sum() > 0
    p = _worst(seq, vec)
    assert p >= ALPHA, f"corrected p = {p:.2g}"


@pytest.mark.slow
def test_thompson_chooses_as_independent_learners() -> None:
    """Thompson sampling valuing whole tasks on the context-free cabinet: the numpy
    engine's replicas against independent `Learner`s, and told apart from a run whose
    estimates forget."""
    from .test_equivalence import corrected_worst

    m = _compiled("cabinet")
    sc = hlsa.Scenario.load(SPECS / "cabinet.toml", m)
    options = Options(scheme="thompson", valuation="task")
    seq = _sequential(m, sc, options)
    vec = simulate(m, sc, replicas=N_STAT, episodes=T_STAT, seed=9, options=options,
                   record=False).state
    assert corrected_worst(seq, vec) >= ALPHA
    other = simulate(m, sc, replicas=N_STAT, episodes=T_STAT, seed=9, record=False,
                     options=Options(scheme="thompson", valuation="task", f_R=0.5)).state
    assert corrected_worst(seq, other) < ALPHA


@pytest.mark.slow
def test_the_comparison_sees_a_biased_derivation(rack_switch, monkeypatch) -> None:
    """The same comparison rejects a numpy engine whose stack derivation samples with a
    uniform draw in [0, 0.8) instead of [0, 1)."""
    m, sc, options, seq = rack_switch
    original = _kernel._pick_rows
    monkeypatch.setattr(_kernel, "_pick_rows", lambda u, rows: original(u * 0.8, rows))
    vec = simulate(m, sc, replicas=N_STAT, seed=9, options=options, record=False).state
    p = _worst(seq, vec)
    assert p < ALPHA, f"a broken engine passed: corrected p = {p:.2g}"


# -- whole-task valuation against brute-force enumeration ----------------------------------------

GRAMMARS = {
    "branching": "S -> e1 S S [0.3] | e2 [0.7]",
    "nested": "S -> e1 P R e2\n  R -> e1 P R e2 [0.4] | e3 [0.6]\n  P -> e4 | e5",
    "empty": "S -> A B | e1\n  A -> e2 A [0.3] | ε [0.7]\n  B -> e3 | A e4",
    "mutual": "S -> e1 T [0.4] | e2 [0.6]\n  T -> S S e3 [0.3] | e4 [0.7]",
}


def _machine_of(grammar: str, rng: random.Random) -> hlsa.Machine:
    import grammarc

    prims = "".join(f"primitive e{k} {{ action a{k} cost {rng.uniform(0, 0.3):.3f} }}\n"
                    for k in range(1, 6))
    return grammarc.compile_text(f"machine brute\n{prims}command go context_free {{\n  "
                                 f"{grammar}\n}}\n", "brute.hgd")


def _tasks(lay: Layout, height: int) -> dict[int, set[tuple[int, ...]]]:
    """Every task of every nonterminal by a derivation tree of height at most `height`."""
    out: dict[int, set[tuple[int, ...]]] = {x: set() for x in range(lay.n_nonterminals)}
    for _ in range(height):
        new: dict[int, set[tuple[int, ...]]] = {}
        for x in out:
            got: set[tuple[int, ...]] = set()
            for i in lay.nonterminal_productions[x]:
                got |= _string(lay.production_symbols[i], out)
            new[x] = got
        out = new
    return out


def _string(symbols: tuple[int, ...], tasks: dict[int, set[tuple[int, ...]]]
            ) -> set[tuple[int, ...]]:
    parts = [{(s,)} if s >= 0 else tasks[~s] for s in symbols]
    return {tuple(e for t in combo for e in t) for combo in itertools.product(*parts)}


def _J(lay: Layout, values: dict[int, tuple[float, float]], prefix: tuple[int, ...],
       task: tuple[int, ...]) -> float:
    whole = prefix + task
    if not whole:
        return (1.0 - lay.null_reliability) + lay.rho * lay.null_cost
    R = float(np.prod([values[e][0] for e in whole]))
    C = sum(values[e][1] for e in whole)
    return (1.0 - R) + lay.rho * C


@pytest.mark.parametrize("name", sorted(GRAMMARS))
def test_whole_task_values_are_the_best_of_every_enumerated_task(name: str) -> None:
    """At every use of a nonterminal along random derivations, each production's whole-task
    J (`TreeStack.alternatives`) is the least J of every task through it: the prefix, a task
    of the production's symbols, a task of the rest of the stack, enumerated over derivation
    trees of bounded height (the optimum needs no nonterminal below itself)."""
    rng = random.Random(name)
    for _ in range(4):
        lay = Layout.of(_machine_of(GRAMMARS[name], rng))
        values = {e: (rng.uniform(0.5, 1.0), rng.uniform(0.0, 0.4))
                  for e in range(len(lay.primitives))}
        trees = TreeHulls(lay, 0, values)
        tasks = _tasks(lay, lay.n_nonterminals + 2)
        best = trees.best()
        assert best is not None
        brute = min(_J(lay, values, (), t) for t in tasks[lay.command_start[0]])
        assert abs(best.J - brute) <= 1e-12
        assert _J(lay, values, (), best.task) == pytest.approx(best.J, abs=1e-12)
        for _ in range(3):
            walk = TreeStack(trees, lay.command_start[0])
            prefix: list[int] = []
            stack: list[int] = [~lay.command_start[0]]
            for _ in range(12):
                while stack and stack[-1] >= 0:
                    prefix.append(stack.pop())
                x = walk.next()
                if x < 0:
                    assert not stack
                    break
                assert stack.pop() == ~x
                rest = list(reversed(stack))
                got = walk.alternatives(x)
                for k, i in enumerate(lay.nonterminal_productions[x]):
                    through = _string(tuple(lay.production_symbols[i]) + tuple(rest), tasks)
                    want = min((_J(lay, values, tuple(prefix), t) for t in through),
                               default=float("inf"))
                    assert got[k] == pytest.approx(want, abs=1e-12), (x, i, prefix, rest)
                prods = lay.nonterminal_productions[x]
                i = rng.choice([j for j in prods if len(lay.production_nonterminals[j]) < 2
                                or rng.random() < 0.3] or list(prods))
                walk.expand(i)
                stack.extend(reversed(lay.production_symbols[i]))


# -- a learned grammar that drifts towards a critical one ----------------------------------------

DRIFT = """machine drift
primitive grow "grow the structure" { action g1 cost 0.0 }
primitive stop "stop" { action s1 cost 0.6 }
command go context_free {
  S -> grow S S [0.3] | stop [0.7]
}
"""
DRIFT_SCENARIO = "[scenario]\nepisodes = 400\n[reliability]\ng1 = 1.0\ns1 = 0.0\n"


def test_a_drift_to_a_supercritical_grammar_stops_at_the_limit_and_says_so(
        tmp_path: Path) -> None:
    """Growing always works and costs nothing, stopping always fails: learning makes
    `S -> grow S S` ever more probable, past 1/2, where derivations may not end. The
    derivation limit stops the run, and its error says what learning did to the grammar."""
    import grammarc

    m = grammarc.compile_text(DRIFT, "drift.hgd")
    sc = hlsa.Scenario.parse(DRIFT_SCENARIO, m)
    options = Options(max_derivation=500)
    with pytest.raises(DerivationLimitError, match=r"learned in state .* the grammar has "
                                                   r"become supercritical"):
        simulate(m, sc, replicas=8, seed=1, options=options)
    learner = Learner(m, options=options, seed=1)
    with pytest.raises(DerivationLimitError, match="the grammar has become supercritical"):
        learner.run(hlsa.Simulator(sc, seed=2), 400)
    assert learner.state.p[0, 0, 0] > 0.5
    (tmp_path / "drift.hgd").write_text(DRIFT)
    (tmp_path / "drift.toml").write_text(DRIFT_SCENARIO)
    from grammarc.cli import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        status = main(["run", str(tmp_path / "drift.hgd"), "--scenario",
                       str(tmp_path / "drift.toml"), "--replicas", "4",
                       "--max-derivation", "500"])
    assert status == 1 and "Traceback" not in err.getvalue()
    assert "the grammar has become supercritical" in err.getvalue(), err.getvalue()


def test_a_report_warns_of_a_near_critical_learned_grammar() -> None:
    """A run that ends with learned probabilities just below 1/2 finishes, and the report
    and the JSON give the learned grammar's termination probability and expected length per
    state, with a warning."""
    import grammarc

    m = grammarc.compile_text(DRIFT, "drift.hgd")
    sc = hlsa.Scenario.parse(DRIFT_SCENARIO.replace("400", "1"), m)
    start = hlsa.LearningState.initial(Layout.of(m), 6)
    start.p[0, 0], start.p[0, 1] = 0.497, 0.503
    start.W_p[0] = 1e6                       # the one episode barely moves them
    run = simulate(m, sc, replicas=6, seed=1, state=start)
    g = run.grammar("nominal")
    assert g is not None and g["kind"] == "near-critical" and g["termination"] == 1.0
    p = float(run.state.p[0, 0].mean())      # S -> S S: 1/(1 - 2p) productions on average
    assert g["expected_productions"] == pytest.approx(1 / (1 - 2 * p), rel=1e-9)
    assert g["expected_length"] == pytest.approx(1 / (1 - 2 * p), rel=1e-9)
    assert g["spectral_radius"] == pytest.approx(2 * p, rel=1e-12)
    assert g["replicas"]["near-critical"] == 1.0
    assert "near-critical" in g["warning"] and "against a limit of" in g["warning"]
    text = hlsa.format_report(run)
    assert f"warning: {g['warning']}" in text
    assert "learned grammar (near-critical): a derivation ends with probability 1;" in text
    assert run.to_json()["grammar"] == {"nominal": g}
    rack = _compiled("strut_rack")
    fine = simulate(rack, _switch_scenario(rack, 20, 10), replicas=6, seed=1)
    for state in ("lights_on", "lights_off"):
        g = fine.grammar(state)
        assert g is not None and g["kind"] == "subcritical" and g["warning"] is None
        assert g["expected_length"] is not None and g["expected_length"] > 3   # e4 e1 B at least
    assert "warning:" not in hlsa.format_report(fine)
