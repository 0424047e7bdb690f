"""The numpy policies against MABWiser's, the anchor: the same decisions where the policies
are deterministic, the same distributions where they are random.

Deterministic (UCB1 after one pull of every arm, epsilon-greedy with epsilon = 0): both
are given the same history (the numpy policy's own choices and their outcomes) and must
choose the same arm at every step, except where two arms' scores agree to 1e-9 (the two
compute the mean reward in a different order of floating-point operations). Random
(Thompson sampling, epsilon-greedy): from the same history, the distribution of the
choices of many numpy replicas against that of many MABWiser draws (chi-square), and
whole runs on the paper's cell (Welch and Kolmogorov-Smirnov on every replica's
cumulative regret). Each check is shown to reject a deliberately different policy.
"""

from __future__ import annotations

import hlsa
import numpy as np
import pytest
from hlsa import OptionsError
from hlsa.baselines.anchor import MabwiserPolicy
from hlsa.baselines.policies import UCB1, EpsilonGreedy, ThompsonSampling

from .conftest import homogeneity_p, ks_p, welch_p

pytest.importorskip("mabwiser")

ALPHA = 1e-3
RC = np.array([0.35, 0.05, 0.20, 0.05, 0.15])
THETA = np.array([0.9, 0.5, 0.7, 0.55, 0.8])


def _lockstep(numpy_pol: UCB1 | EpsilonGreedy, anchor: MabwiserPolicy, steps: int,
              skip: int, seed: int) -> tuple[int, int]:
    """Feed both the numpy policy's choices and outcomes; (steps compared, mismatches)."""
    rng = np.random.default_rng(seed)
    N = numpy_pol.N
    z = np.zeros(N, dtype=np.int64)
    compared = mismatches = 0
    for t in range(steps):
        mine = numpy_pol.choose(z)
        theirs = anchor.choose(z)
        if t >= skip:
            scores = _scores(numpy_pol)
            top2 = np.sort(scores, axis=1)[:, -2:]
            clear = (top2[:, 1] - top2[:, 0]) > 1e-9
            compared += int(clear.sum())
            mismatches += int((mine != theirs)[clear].sum())
        ok = rng.random(N) < THETA[mine]
        numpy_pol.update(z, mine, ok)
        anchor.update(z, mine, ok)
    return compared, mismatches


def _scores(pol: UCB1 | EpsilonGreedy) -> np.ndarray:
    n, k = pol.n[0].astype(np.float64), pol.s[0].astype(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        mean = np.where(n > 0, k / n - pol.rc, 0.0)
        if isinstance(pol, UCB1):
            mean = mean + pol.params["alpha"] * np.sqrt(2 * np.log(pol.t[0])[:, None] / n)
    return mean


def test_ucb1_decides_as_mabwiser_given_the_same_history() -> None:
    N = 4
    pol = UCB1(RC, N, np.random.default_rng(1), alpha=0.5)
    anchor = MabwiserPolicy("ucb1", RC, N, np.random.default_rng(2), alpha=0.5)
    compared, mismatches = _lockstep(pol, anchor, 80, skip=RC.size, seed=3)
    assert compared > 250 and mismatches == 0


def test_the_ucb1_check_rejects_another_exploration_weight() -> None:
    N = 4
    pol = UCB1(RC, N, np.random.default_rng(1), alpha=2.0)
    anchor = MabwiserPolicy("ucb1", RC, N, np.random.default_rng(2), alpha=0.5)
    _, mismatches = _lockstep(pol, anchor, 80, skip=RC.size, seed=3)
    assert mismatches > 0


def test_greedy_decides_as_mabwiser_from_the_first_episode() -> None:
    N = 4
    pol = EpsilonGreedy(RC, N, np.random.default_rng(1), epsilon=0.0)
    anchor = MabwiserPolicy("epsilon_greedy", RC, N, np.random.default_rng(2), epsilon=0.0)
    compared, mismatches = _lockstep(pol, anchor, 60, skip=0, seed=4)
    assert compared > 150 and mismatches == 0
    broken = EpsilonGreedy(np.zeros_like(RC), N, np.random.default_rng(1), epsilon=0.0)
    anchor = MabwiserPolicy("epsilon_greedy", RC, N, np.random.default_rng(2), epsilon=0.0)
    _, mismatches = _lockstep(broken, anchor, 60, skip=0, seed=4)
    assert mismatches > 0                         # costs ignored: caught


#: a history: (arm, success) pairs, the same for every replica
HISTORY = [(0, 1), (0, 1), (0, 0), (1, 1), (1, 0), (2, 1), (2, 1), (3, 0), (4, 1), (4, 1),
           (4, 0), (4, 1)]


def _fed(pol: ThompsonSampling | EpsilonGreedy | MabwiserPolicy) -> None:
    N = pol.N
    z = np.zeros(N, dtype=np.int64)
    for arm, ok in HISTORY:
        pol.update(z, np.full(N, arm), np.full(N, bool(ok)))


def _anchor_draws(name: str, draws: int, **params: float) -> np.ndarray:
    anchor = MabwiserPolicy(name, RC, 1, np.random.default_rng(5), **params)
    _fed(anchor)
    z = np.zeros(1, dtype=np.int64)
    return np.bincount([int(anchor.choose(z)[0]) for _ in range(draws)], minlength=RC.size)


def _numpy_draws(pol: ThompsonSampling | EpsilonGreedy) -> np.ndarray:
    _fed(pol)
    return np.bincount(pol.choose(np.zeros(pol.N, dtype=np.int64)), minlength=RC.size)


def test_thompson_sampling_chooses_as_mabwiser_from_the_same_posterior() -> None:
    draws = 2000
    theirs = _anchor_draws("thompson", draws)
    mine = _numpy_draws(ThompsonSampling(RC, draws, np.random.default_rng(6)))
    assert homogeneity_p(mine, theirs) > ALPHA
    assert (theirs > 50).sum() >= 3               # a real choice between arms
    costless = _numpy_draws(ThompsonSampling(np.zeros_like(RC), draws, np.random.default_rng(6)))
    assert homogeneity_p(costless, theirs) < ALPHA


def test_epsilon_greedy_chooses_as_mabwiser_from_the_same_history() -> None:
    draws = 2000
    theirs = _anchor_draws("epsilon_greedy", draws, epsilon=0.3)
    mine = _numpy_draws(EpsilonGreedy(RC, draws, np.random.default_rng(7), epsilon=0.3))
    assert homogeneity_p(mine, theirs) > ALPHA
    other = _numpy_draws(EpsilonGreedy(RC, draws, np.random.default_rng(7), epsilon=0.1))
    assert homogeneity_p(other, theirs) < ALPHA


@pytest.mark.parametrize("policy, params", [("thompson", {}), ("ucb1", {"alpha": 0.3}),
                                            ("epsilon_greedy", {"epsilon": 0.2})])
def test_whole_runs_on_the_cell_agree_with_mabwiser(paper: hlsa.Machine,
                                                    lights_on: hlsa.Scenario, policy: str,
                                                    params: dict[str, float]) -> None:
    runs = {impl: hlsa.bandit(paper, lights_on, policy, replicas=60, episodes=50, seed=11,
                              implementation=impl, **params)
            for impl in ("numpy", "mabwiser")}
    a, b = (runs[i].cumulative_regret for i in ("numpy", "mabwiser"))
    assert min(welch_p(a, b), ks_p(a, b)) > ALPHA / 6
    pa, pb = (runs[i].trajectories.prefers_optimum[-1, 1] for i in ("numpy", "mabwiser"))
    assert abs(pa - pb) < 0.25


def test_the_whole_run_check_rejects_another_policy(paper: hlsa.Machine,
                                                    lights_on: hlsa.Scenario) -> None:
    mine = hlsa.bandit(paper, lights_on, "ucb1", replicas=60, episodes=50, seed=11, alpha=0.3)
    theirs = hlsa.bandit(paper, lights_on, "epsilon_greedy", replicas=60, episodes=50,
                         seed=11, implementation="mabwiser", epsilon=0.2)
    a, b = mine.cumulative_regret, theirs.cumulative_regret
    assert min(welch_p(a, b), ks_p(a, b)) < ALPHA / 6


def test_the_anchor_refuses_an_arm_of_known_value() -> None:
    fixed = np.array([np.nan, 0.5, np.nan, np.nan, np.nan])
    with pytest.raises(OptionsError, match="cannot take an arm without actions"):
        MabwiserPolicy("thompson", RC, 2, np.random.default_rng(0), fixed=fixed)
