"""Both engines, one semantics: sequential ask/tell learners against a vectorised run.

The replay test (test_vectorized.py) shows that the vectorised engine learns
exactly what the reference learner learns from the same episodes; this test
covers the rest, the random parts: sampling of derivations and actions, and
the simulator's outcomes. N independent `Learner`s, each with its own
`Simulator`, against one `simulate` run of N replicas on the same scenario:
for every final quantity (p, q, R, W and the counters of executions, successes
and uses, per replica), a two-sample Welch test and a two-sample
Kolmogorov-Smirnov test; with Bonferroni over all of them, equivalence is
rejected when any corrected p-value falls below 0.001. Seeds are fixed, so the
outcome is reproducible; `test_the_test_can_fail` breaks one update rule at a
time and checks that the same comparison then rejects.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import hlsa
import numpy as np
import pytest
from hlsa.engines import _kernel, _learn

N = 160          # learners on each side
EPISODES = 80
ALPHA = 0.001    # family-wise

#: On one worker: the sequential reference (a module fixture) is computed once.
pytestmark = pytest.mark.xdist_group("equivalence")


def _welch_p(a: np.ndarray, b: np.ndarray) -> float:
    va, vb = a.var(ddof=1) / a.size, b.var(ddof=1) / b.size
    if va + vb == 0.0:
        return 1.0 if a.mean() == b.mean() else 0.0
    z = abs(a.mean() - b.mean()) / math.sqrt(va + vb)
    return math.erfc(z / math.sqrt(2.0))      # normal approximation (n = 160)


def _ks_p(a: np.ndarray, b: np.ndarray) -> float:
    both = np.concatenate([a, b])
    fa = np.searchsorted(np.sort(a), both, side="right") / a.size
    fb = np.searchsorted(np.sort(b), both, side="right") / b.size
    d = float(np.abs(fa - fb).max())
    if d == 0.0:
        return 1.0
    en = math.sqrt(a.size * b.size / (a.size + b.size))
    lam = (en + 0.12 + 0.11 / en) * d        # Kolmogorov distribution, asymptotic series
    p = 2.0 * sum((-1) ** (k - 1) * math.exp(-2.0 * k * k * lam * lam) for k in range(1, 101))
    return min(1.0, max(0.0, p))


def _quantities(st: hlsa.LearningState, s: int) -> dict[str, np.ndarray]:
    out = {}
    for name in ("p", "q", "R", "W_R", "executions", "successes", "uses"):
        # the engines round differently in the last bits; KS must not see those
        a = np.round(getattr(st, name)[s].astype(np.float64), 9)
        for row in range(a.shape[0]):
            if a[row].std() > 0 or a[row].mean() != a[row, 0]:
                out[f"{name}[{row}]"] = a[row].astype(np.float64)
    return out


def corrected_worst(a: hlsa.LearningState, b: hlsa.LearningState, s: int = 0) -> float:
    """Smallest Bonferroni-corrected p-value (Welch and Kolmogorov-Smirnov) over the
    quantities of state s that vary in both states."""
    qa, qb = _quantities(a, s), _quantities(b, s)
    names = [n for n in qa if n in qb]
    return min(min(_welch_p(qa[n], qb[n]), _ks_p(qa[n], qb[n])) * 2 * len(names)
               for n in names)


def _row(st: hlsa.LearningState, name: str) -> np.ndarray:
    field, row = name[:-1].split("[")
    return np.round(getattr(st, field)[0, int(row)].astype(np.float64), 9)


def compare(seq: hlsa.LearningState, vec: hlsa.LearningState) -> tuple[float, str]:
    """Smallest Bonferroni-corrected p-value over all quantities, and which one."""
    qa, qb = _quantities(seq, 0), _quantities(vec, 0)
    names = sorted(set(qa) | set(qb))
    worst, which = 1.0, ""
    tests = 2 * len(names)
    for name in names:
        a = qa.get(name, _row(seq, name))
        b = qb.get(name, _row(vec, name))
        for test in (_welch_p, _ks_p):
            p = min(1.0, test(a, b) * tests)
            if p < worst:
                worst, which = p, f"{name} ({test.__name__[1:-2]})"
    return worst, which


def sequential(paper: hlsa.Machine, sc: hlsa.Scenario, options: hlsa.Options,
               seed: int) -> hlsa.LearningState:
    states = []
    for i in range(N):
        learner = hlsa.Learner(paper, options=options, seed=seed * 100003 + i)
        learner.run(hlsa.Simulator(sc, seed=seed * 100003 + N + i), EPISODES)
        states.append(learner.state)
    return hlsa.LearningState.stack(states)


def vectorised(paper: hlsa.Machine, sc: hlsa.Scenario, options: hlsa.Options,
               seed: int) -> hlsa.LearningState:
    return hlsa.simulate(paper, sc, replicas=N, episodes=EPISODES, seed=seed, options=options,
                         record=False).state


@pytest.fixture(scope="module")
def reference(paper, lights_on) -> hlsa.LearningState:
    return sequential(paper, lights_on, hlsa.Options(), seed=1)


@pytest.mark.slow
def test_both_engines_are_statistically_indistinguishable(paper, lights_on, reference) -> None:
    p, which = compare(reference, vectorised(paper, lights_on, hlsa.Options(), seed=2))
    assert p >= ALPHA, f"engines differ in {which}: corrected p = {p:.2g}"


def _stale_lambda(original: Callable) -> Callable:
    """Break the lambdas of groups of more than 2: the first choice, whatever J says."""
    def broken(J):
        lam = original(J)
        if J.shape[0] > 2:
            lam = np.zeros_like(J)
            lam[0] = 1.0
        return lam
    return broken


def _slow_step(original: Callable) -> Callable:
    """Break the closed form: every q/p step half as long as it should be."""
    def broken(self, w, k, f, which):
        return original(self, w, k, f, which) * 0.5
    return broken


def _biased_choice(original: Callable) -> Callable:
    """Break the sampling: a uniform draw in [0, 0.9) instead of [0, 1)."""
    def broken(u, rows):
        return original(u * 0.9, rows)
    return broken


@pytest.mark.slow
@pytest.mark.parametrize("breakage", ["stale_lambda", "slow_step", "biased_choice"])
def test_the_test_can_fail(paper, lights_on, reference, monkeypatch, breakage: str) -> None:
    if breakage == "stale_lambda":
        monkeypatch.setattr(_learn, "tie_block", _stale_lambda(_learn.tie_block))
    elif breakage == "slow_step":
        monkeypatch.setattr(_learn.Learning, "_step", _slow_step(_learn.Learning._step))
    else:
        monkeypatch.setattr(_kernel, "_pick_rows", _biased_choice(_kernel._pick_rows))
    p, _ = compare(reference, vectorised(paper, lights_on, hlsa.Options(), seed=2))
    assert p < ALPHA, f"a broken engine passed ({breakage}): corrected p = {p:.2g}"


@pytest.mark.slow
def test_equivalent_on_a_cyclic_grammar_with_markov_states_and_abort() -> None:
    """Mixed derivations (per-replica nonterminals), grouped believed states, aborts."""
    from .conftest import act, machine, prod

    # e1 costs more than the null production S -> T can lose: the loop never looks best
    m = machine({"e1": [act("a1", 0.6), act("a2", 0.55)], "e2": [act("a3", 0.2)],
                 "e3": [act("a4", 0.1), act("a5", 0.3), act("a6", 0.0)]},
                {"go": {"S": [prod("e1", "S"), prod("e2", "T"), prod("T")],
                        "T": [prod("e3"), prod("e3", "e1")]}}, states=("calm", "windy"))
    text = ("[scenario]\nepisodes = 60\n[reliability]\na1 = { calm = 0.4, windy = 0.2 }\n"
            "a2 = 0.3\na3 = 0.9\na4 = 0.8\na5 = { calm = 0.6, windy = 0.95 }\na6 = 0.5\n"
            "[transitions]\ncalm = { windy = 0.1 }\nwindy = { calm = 0.2 }\n")
    sc = hlsa.Scenario.parse(text, m)
    opts = hlsa.Options(on_failure="abort", f_q=0.9)
    states = []
    for i in range(N):
        learner = hlsa.Learner(m, options=opts, seed=7_000 + i)
        learner.run(hlsa.Simulator(sc, seed=9_000 + i), 60)
        states.append(learner.state)
    seq = hlsa.LearningState.stack(states)
    vec = hlsa.simulate(m, sc, replicas=N, seed=3, options=opts, record=False).state
    for s in (0, 1):
        worst = 1.0
        qa, qb = _quantities(seq, s), _quantities(vec, s)
        tests = 2 * len(qa)
        for name in qa:
            if name in qb:
                for test in (_welch_p, _ks_p):
                    worst = min(worst, test(qa[name], qb[name]) * tests)
        assert worst >= ALPHA, f"state {s}: corrected p = {worst:.2g}"
    assert seq.episodes[1].sum() > 0 and vec.episodes[1].sum() > 0
