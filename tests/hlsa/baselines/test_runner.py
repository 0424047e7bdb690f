"""`hlsa.bandit`: the same simulator, information and metrics as the HLSA; clear errors."""

from __future__ import annotations

import json

import hlsa
import numpy as np
import pytest
from hlsa import Arms, BatchSimulator, Layout, Options, OptionsError, ScenarioError

from ..conftest import act, machine, prod, scenario


class Recording(BatchSimulator):
    """The built-in simulator, keeping every execution: (episode, replicas, actions, o)."""

    def __init__(self, *args: object, **kw: object) -> None:
        super().__init__(*args, **kw)  # type: ignore[arg-type]
        self.log: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = []

    def execute(self, actions: np.ndarray, replicas: np.ndarray | None = None) -> np.ndarray:
        out = super().execute(actions, replicas)
        who = np.arange(self.replicas) if replicas is None else np.asarray(replicas)
        self.log.append((self.episode, who.copy(), np.asarray(actions).copy(), out.copy()))
        return out


def _pulled(env: Recording, arms: Arms, T: int, N: int) -> tuple[np.ndarray, np.ndarray]:
    """[T, N] the arm each replica ran (from its executed actions), and [T, N] executions."""
    ran: list[list[list[int]]] = [[[] for _ in range(N)] for _ in range(T)]
    for t, who, acts, _ in env.log:
        for r, a in zip(who.tolist(), acts.tolist(), strict=True):
            ran[t][r].append(a)
    index = {tuple(arms.actions[k, :arms.length[k]].tolist()): k for k in range(len(arms))}
    pulled = np.full((T, N), -1)
    count = np.zeros((T, N), dtype=np.int64)
    for t in range(T):
        for r in range(N):
            count[t, r] = len(ran[t][r])
            prefix = tuple(ran[t][r])
            pulled[t, r] = index.get(prefix, -1)
    return pulled, count


def test_every_action_of_the_arm_runs_in_order_and_regret_is_its_true_J(
        paper: hlsa.Machine, lights_off: hlsa.Scenario) -> None:
    N, T = 40, 200
    env = Recording(lights_off, N, np.random.default_rng(0))
    res = hlsa.bandit(paper, env, "thompson", episodes=T, seed=3)
    arms = res.arms
    pulled, _ = _pulled(env, arms, T, N)
    assert (pulled >= 0).all()                    # each episode ran exactly one arm's actions
    J = arms.true_J(lights_off.reliability)
    truth = hlsa.GroundTruth.compute(Layout.of(paper), lights_off.reliability)
    true = np.where(np.arange(T) >= 150, 1, 0)[:, None].repeat(N, axis=1)
    star = np.array([truth.optimum(s, "task")[2] for s in range(2)])
    regret = J[true, pulled] - star[true]
    assert np.allclose(res.trajectories.regret, regret.mean(axis=1), atol=1e-12)
    assert np.allclose(res.cumulative_regret, regret.sum(axis=0), atol=1e-9)
    assert (res.trajectories.regret >= -1e-12).all()


def test_abort_stops_the_task_at_its_first_failure(paper: hlsa.Machine,
                                                   lights_on: hlsa.Scenario) -> None:
    N, T = 30, 60
    for mode in ("continue", "abort"):
        env = Recording(lights_on, N, np.random.default_rng(1))
        res = hlsa.bandit(paper, env, "epsilon_greedy", episodes=T, seed=2,
                          options=Options(on_failure=mode), epsilon=0.5)
        arms = res.arms
        lengths = np.zeros((T, N), dtype=np.int64)
        failed_before = np.zeros((T, N), dtype=bool)
        after_failure = 0
        for t, who, _, out in env.log:
            lengths[t, who] += 1
            after_failure += int(failed_before[t, who].sum())
            failed_before[t, who] |= ~out
        if mode == "continue":
            assert set(lengths.ravel().tolist()) <= set(arms.length.tolist())
            assert after_failure > 0                   # the rest of the task ran
        else:
            assert after_failure == 0                  # nothing ran after a failure
            assert not set(lengths[failed_before].tolist()) <= set(arms.length.tolist())


def test_the_same_seed_gives_the_same_run_and_another_seed_another(
        paper: hlsa.Machine, lights_on: hlsa.Scenario) -> None:
    a = hlsa.bandit(paper, lights_on, "thompson", replicas=20, episodes=50, seed=4)
    b = hlsa.bandit(paper, lights_on, "thompson", replicas=20, episodes=50, seed=4)
    c = hlsa.bandit(paper, lights_on, "thompson", replicas=20, episodes=50, seed=5)
    assert np.array_equal(a.trajectories.regret, b.trajectories.regret)
    assert np.array_equal(a.policy.n, b.policy.n)
    assert not np.array_equal(a.policy.n, c.policy.n)


def test_preference_is_judged_against_the_state_the_replicas_are_really_in(
        paper: hlsa.Machine, lights_off: hlsa.Scenario) -> None:
    res = hlsa.bandit(paper, lights_off, "thompson", replicas=200, episodes=160, seed=6,
                      history=True)
    pref = res.trajectories.prefers_optimum
    arms = res.arms
    truth = res.truth
    opt = arms.optimal(truth)
    assert res.history is not None and res.history.shape == (160, 200)
    for t in (149, 150, 159):
        s = 0 if t < 150 else 1                   # the switch is unobserved: belief stays 0
        h = res.history[t]
        for col in (0, 1):
            want = ((h >= 0) & opt[col, s, np.maximum(h, 0)]).mean()
            assert pref[t, col] == pytest.approx(want)
    # e4 e1 e2 is the whole-task optimum in both states, the per-production one only after
    assert pref[149, 0] < 0.2 and pref[150, 0] > 0.6
    assert (res.belief == 0).all() and (res.final_true == 1).all()


def test_a_bandit_per_believed_state() -> None:
    m = machine({"e1": [act("a1", 0.1), act("a2", 0.1)]}, {"go": {"S": [prod("e1")]}},
                states=("dry", "wet"))
    sc = scenario(m, {"a1": {"dry": 0.9, "wet": 0.2}, "a2": {"dry": 0.3, "wet": 0.8}},
                  episodes=80, extra='switches = [ { at = 40, to = "wet", observed = true } ]')
    res = hlsa.bandit(m, sc, "ucb1", replicas=30, seed=1)
    n = res.policy.n
    assert n[0].sum() == 40 * 30 and n[1].sum() == 40 * 30
    assert (res.belief == 1).all()
    assert res.trajectories.believed[39].tolist() == [1.0, 0.0]
    assert res.trajectories.believed[40].tolist() == [0.0, 1.0]
    assert res.trajectories.prefers_optimum[-1, 1] > 0.8


def test_one_arm_is_preferred_from_its_first_pull_with_no_regret() -> None:
    m = machine({"e1": [act("a1", 0.2)]}, {"go": {"S": [prod("e1")]}})
    sc = scenario(m, {"a1": 0.7}, episodes=5)
    for policy in hlsa.BANDIT_POLICIES:
        res = hlsa.bandit(m, sc, policy, replicas=4, seed=0)
        assert (res.trajectories.prefers_optimum == 1.0).all()
        assert (res.trajectories.regret == 0.0).all()


def test_summary_is_json(paper: hlsa.Machine, lights_on: hlsa.Scenario) -> None:
    res = hlsa.bandit(paper, lights_on, "epsilon_greedy", replicas=10, episodes=30, seed=1,
                      epsilon=0.05)
    data = json.loads(json.dumps(res.summary()))
    assert data["policy"] == "epsilon_greedy" and data["params"] == {"epsilon": 0.05}
    assert data["arms"] == 30 and data["replicas"] == 10
    assert 0.0 < data["most_preferred"]["replicas"] <= 1.0


def test_bad_arguments_are_clear_errors(paper: hlsa.Machine, lights_on: hlsa.Scenario) -> None:
    def bad(match: str, exc: type[Exception] = OptionsError, **kw: object) -> None:
        args = {"machine": paper, "scenario": lights_on, "policy": "thompson", **kw}
        with pytest.raises(exc, match=match):
            hlsa.bandit(args.pop("machine"), args.pop("scenario"),  # type: ignore[arg-type]
                        args.pop("policy"), **args)  # type: ignore[arg-type]

    bad("unknown bandit policy 'greedy'", policy="greedy")
    bad("implementation must be", implementation="sklearn")
    bad("episodes must be", episodes=0)
    bad("replicas must be", replicas=-3)
    bad("seed must be", seed=-1)
    bad("options must be hlsa.Options", options={"on_failure": "abort"})
    bad("over the cap of 10", cap=10)
    bad("has no parameter 'alpha'", alpha=1.0)
    bad("must be an hlsa.Scenario", ScenarioError, scenario="specs/x.toml")
    bad("replicas=5 but the BatchSimulator holds 3", scenario=BatchSimulator(lights_on, 3),
        replicas=5)
    other = machine({"e1": [act("a1", 0.1)]}, {"go": {"S": [prod("e1")]}})
    bad("validated for another machine", ScenarioError, machine=other)
    loop = machine({"e1": [act("a1", 0.1)]}, {"go": {"S": [prod("e1", "S"), prod("e1")]}})
    bad("infinitely many tasks", machine=loop, scenario=scenario(loop, {"a1": 0.5}))
    with pytest.raises(OptionsError, match=r"expected an hlsa\.Machine"):
        hlsa.bandit("machine.json", lights_on)  # type: ignore[arg-type]
