"""The ask/tell learner: hand-computed episodes, options, misuse, determinism."""

from __future__ import annotations

import hlsa
import pytest
from hlsa import DerivationLimitError, Learner, Options, OptionsError

from .conftest import act, machine, prod


def hand_machine(c3: float = 0.125) -> hlsa.Machine:
    """S -> e1 A [1] | e2 [0]; A -> e2 [1]: the first episode's choices are forced."""
    return machine(
        {"e1": [act("a1", 0.25, p=1.0), act("a2", 0.5, prior=0.75, confidence=2, p=0.0)],
         "e2": [act("a3", c3)]},
        {"go": {"S": [prod("e1", "A", p=1.0), prod("e2", p=0.0)], "A": [prod("e2")]}})


def run_forced(m: hlsa.Machine, outcomes: dict[str, bool], **options) -> Learner:
    learner = Learner(m, options=Options(**options), seed=0)
    ep = learner.begin()
    while (step := ep.next()) is not None:
        ep.report(outcomes[step.action])
    ep.end()
    return learner


def test_one_episode_by_hand() -> None:
    # a1 fails, a3 succeeds; all numbers below are exact in binary
    learner = run_forced(hand_machine(), {"a1": False, "a3": True})
    st = learner.state
    # a. R and its weight: confidence 0, so the first observation replaces the prior
    assert st.R[0, :, 0].tolist() == [0.0, 0.75, 1.0]
    assert st.W_R[0, :, 0].tolist() == [1.0, 2.0, 1.0]
    assert st.executions[0, :, 0].tolist() == [1, 0, 1]
    assert st.successes[0, :, 0].tolist() == [0, 0, 1]
    # b. J(a1) = 1 - 0 + 0.25 = 1.25 > J(a2) = 1 - 0.75 + 0.5 = 0.75: lambda = (0, 1), W_q = 2
    assert st.q[0, :2, 0].tolist() == [0.5, 0.5]
    assert st.W_q[0, :, 0].tolist() == [2.0, 1.0]
    # c. J(S -> e1 A) = 1 - (0.5*0 + 0.5*0.75) + (0.5*0.25 + 0.5*0.5) = 1.0
    #    > J(S -> e2) = 1 - 1 + 0.125: lambda = (0, 1), W_p = 2
    assert st.p[0, :, 0].tolist() == [0.5, 0.5, 1.0]
    assert st.W_p[0, :, 0].tolist() == [2.0, 1.0]
    assert st.uses[0, :, 0].tolist() == [1, 0, 1]
    assert st.episodes[0, 0] == 1
    probs = learner.production_probabilities()
    assert probs == {"S": {"S -> e1 A": 0.5, "S -> e2": 0.5}, "A": {"A -> e2": 1.0}}
    assert learner.reliabilities() == {"a1": 0.0, "a2": 0.75, "a3": 1.0}
    assert learner.action_costs() == {"a1": 1.25, "a2": 0.75, "a3": 0.125}
    assert learner.production_costs()["S"] == {"S -> e1 A": 1.0, "S -> e2": 0.125}


def test_episode_record() -> None:
    learner = Learner(hand_machine(), seed=0)
    ep = learner.begin()
    assert (ep.index, ep.state, ep.task, ep.derivation) == (
        0, "nominal", ("e1", "e2"), ("S -> e1 A", "A -> e2"))
    assert ep.next() == hlsa.Step("e1", "a1")
    ep.report(False)
    assert ep.next() == hlsa.Step("e2", "a3")
    ep.report(True)
    assert ep.next() is None and ep.done
    rec = ep.end()
    assert rec.index == 0 and rec.command == "go" and not rec.aborted
    assert rec.executions == (hlsa.Execution("e1", "a1", False), hlsa.Execution("e2", "a3", True))
    assert rec.action_costs == {"a1": 1.25, "a2": 0.75, "a3": 0.125}
    assert rec.production_costs == {"S": {"S -> e1 A": 1.0, "S -> e2": 0.125}}
    assert rec.to_dict()["executions"][0] == {"primitive": "e1", "action": "a1",
                                              "success": False}
    assert learner.begin().index == 1


def test_greedy_propagation_changes_the_choice() -> None:
    # J(S -> e2) = 0 + 0.875 lies between the expected 1.0 and the greedy 0.75 of S -> e1 A
    m = hand_machine(c3=0.875)
    expected = run_forced(m, {"a1": False, "a3": True})
    greedy = run_forced(m, {"a1": False, "a3": True}, propagation="greedy")
    assert expected.state.p[0, :2, 0].tolist() == [0.5, 0.5]
    assert greedy.state.p[0, :2, 0].tolist() == [1.0, 0.0]
    assert greedy.production_costs()["S"] == {"S -> e1 A": 0.75, "S -> e2": 0.875}


def test_exact_ties_share_lambda() -> None:
    # J(S -> e1 A) = 1.0 = J(S -> e2) = 0 + 1.0: lambda = (1/2, 1/2)
    learner = run_forced(hand_machine(c3=1.0), {"a1": False, "a3": True})
    assert learner.state.p[0, :2, 0].tolist() == [0.75, 0.25]


def test_forgetting_of_reliability_and_probabilities() -> None:
    m = machine({"e1": [act("a1", 0.0)],
                 "e2": [act("a2", 0.0), act("a3", 0.5, prior=0.0, confidence=1)]},
                {"go": {"S": [prod("e1", "e2", "e1", "e2", "e1", "e2")]}})
    learner = Learner(m, options=Options(f_R=0.5, f_q=0.5), seed=3)
    ep = learner.begin()
    e1_outcomes = iter([True, False, True])
    while (step := ep.next()) is not None:
        ep.report(next(e1_outcomes) if step.primitive == "e1" else True)
    ep.end()
    st = learner.state
    # W: 0 -> 1 -> 1.5 -> 1.75; R = (1*0.25 + 0*0.5 + 1*1) / 1.75 = 5/7
    assert st.W_R[0, 0, 0] == 1.75
    assert st.R[0, 0, 0] == pytest.approx(5 / 7, abs=1e-15)
    # three q updates of e2 with f_q = 0.5: W_q = 0.5*(0.5*(0.5*1 + 1) + 1) + 1 = 1.875
    assert st.W_q[0, 1, 0] == 1.875
    R = st.R[0, :, 0]
    J2, J3 = (1 - R[1]) + 0.0, (1 - R[2]) + 0.5
    lam = 1.0 if J2 < J3 else (0.5 if J2 == J3 else 0.0)
    # q_k = (f^k W0 q0 + lam * (1 + f + f^2)) / W_k with q0 = 1/2, W0 = 1
    assert st.q[0, 1, 0] == pytest.approx((0.125 * 0.5 + lam * 1.75) / 1.875, abs=1e-15)
    assert st.q[0, 1, 0] + st.q[0, 2, 0] == pytest.approx(1.0, abs=1e-15)


def test_abort_stops_the_task_and_learns_what_ran() -> None:
    m = machine({"e1": [act("a1", 0.1)], "e2": [act("a2", 0.1)], "e3": [act("a3", 0.1)]},
                {"go": {"S": [prod("e1", "e2", "A"), prod("e3", "A")], "A": [prod("e3")]}})
    learner = Learner(m, options=Options(on_failure="abort"), seed=0)
    while True:
        ep = learner.begin()
        if ep.task == ("e1", "e2", "e3"):
            break
        while ep.next() is not None:
            ep.report(True)
        ep.end()
    before = learner.state.copy()
    assert ep.next() == hlsa.Step("e1", "a1")
    ep.report(False)
    assert ep.done and ep.next() is None
    rec = ep.end()
    assert rec.aborted and len(rec.executions) == 1
    st = learner.state
    assert st.executions[0, :, 0].tolist() == (before.executions[0, :, 0] + [1, 0, 0]).tolist()
    assert st.R[0, 0, 0] == 0.0                      # learned from the failure
    assert (st.R[0, 1:, 0] == before.R[0, 1:, 0]).all()  # not executed: no signal
    # every use of a conflicting nonterminal in the derivation still updates p
    assert st.W_p[0, 0, 0] == before.W_p[0, 0, 0] + 1


def test_continue_applies_the_whole_task() -> None:
    m = machine({"e1": [act("a1", 0.1)], "e2": [act("a2", 0.1)]},
                {"go": {"S": [prod("e1", "e2")]}})
    learner = Learner(m, seed=0)
    ep = learner.begin()
    ep.next()
    ep.report(False)
    assert not ep.done and ep.next() == hlsa.Step("e2", "a2")


def test_derivation_limit_learns_nothing() -> None:
    m = machine({"e1": [act("a1", 0.1)], "e2": [act("a2", 0.1)]},
                {"loop": {"S": [prod("e1", "S", p=1.0), prod("e2", p=0.0)]}})
    learner = Learner(m, options=Options(max_derivation=50), seed=0)
    before = learner.state.to_bytes()
    with pytest.raises(DerivationLimitError,
                       match=r"command loop: .* more than 50 productions .max_derivation."):
        learner.begin()
    assert learner.state.to_bytes() == before
    with pytest.raises(DerivationLimitError):   # no episode was left open
        learner.begin()


def test_learning_can_push_a_cycle_into_the_limit() -> None:
    # valued by its own terminals, the reliable S -> e1 S beats the failing S -> e2:
    # derivations grow until one exceeds the limit (the compiler's warning W503)
    m = machine({"e1": [act("a1", 0.1)], "e2": [act("a2", 0.1)]},
                {"loop": {"S": [prod("e1", "S", p=0.5), prod("e2", p=0.5)]}})
    learner = Learner(m, options=Options(max_derivation=2000), seed=1)
    lengths = []
    with pytest.raises(DerivationLimitError, match="more than 2000 productions"):
        for _ in range(500):
            lengths.append(len(learner.run_episode(lambda e, a: e == "e1").task))
    assert max(lengths) > 100 and learner.episodes == len(lengths)


@pytest.mark.parametrize("options, words", [
    (Options(scheme="thompson", max_derivation=300),
     "scheme 'thompson' draws one sample per episode and values each production by its own "
     "terminals"),
    (Options(scheme="thompson", valuation="task", explore=1e9, max_derivation=300),
     "forced exploration (explore 1e+09) counts the choices as the episode began"),
])
def test_a_sampled_cycle_says_why_it_reached_the_limit(options: Options, words: str) -> None:
    # under one sample per episode, the reliable S -> e1 S wins at every return to S; with
    # forced exploration, the least taken production is the same at every return
    m = machine({"e1": [act("a1", 0.1)], "e2": [act("a2", 0.1)]},
                {"loop": {"S": [prod("e1", "S", p=0.5), prod("e2", p=0.5)]}})
    learner = Learner(m, options=options, seed=1)
    with pytest.raises(DerivationLimitError, match="more than 300 productions") as err:
        for _ in range(200):
            learner.run_episode(lambda e, a: e == "e1")
    assert "command loop can come back to nonterminal S, and " + words in str(err.value)


def test_unit_and_empty_productions() -> None:
    m = machine({"e1": [act("a1", 0.1)]},
                {"go": {"S": [prod("A"), prod()], "A": [prod("e1"), prod()]}})
    learner = Learner(m, seed=2)
    tasks = {learner.run_episode(lambda e, a: True).task for _ in range(60)}
    assert tasks == {(), ("e1",)}
    assert learner.production_costs()["S"]["S -> ε"] == 0.5   # null: 1 - 0.5 + 0


def test_several_commands_share_the_bottom_stage() -> None:
    m = machine({"e1": [act("a1", 0.1), act("a2", 0.2)], "e2": [act("a3", 0.1)]},
                {"go": {"S": [prod("e1")]}, "back": {"T": [prod("e2", "e1")]}})
    learner = Learner(m, command="back", seed=0)
    rec = learner.run_episode(lambda e, a: True)
    assert rec.command == "back" and rec.task == ("e2", "e1")
    ep = learner.begin(command="go")
    assert ep.task == ("e1",)
    while ep.next() is not None:
        ep.report(True)
    ep.end()
    assert learner.state.executions[0, :2, 0].sum() == 2   # e1 ran once in each command
    assert set(learner.production_probabilities()) == {"T"}


def test_state_belief() -> None:
    m = machine({"e1": [act("a1", 0.1)]}, {"go": {"S": [prod("e1")]}}, states=("on", "off"))
    learner = Learner(m, seed=0)
    assert learner.belief == "on"
    learner.run_episode(lambda e, a: True, state="off")
    assert learner.belief == "off"
    rec = learner.run_episode(lambda e, a: True)           # nothing reported: keep the belief
    assert rec.state == "off"
    assert learner.state.episodes[:, 0].tolist() == [0, 2]
    with pytest.raises(OptionsError, match=r"no state 'dusk' .it has: on, off"):
        learner.begin("dusk")


def test_misuse_is_reported_clearly() -> None:
    learner = Learner(hand_machine(), seed=0)
    ep = learner.begin()
    with pytest.raises(OptionsError, match="no action is pending: call next"):
        ep.report(True)
    with pytest.raises(OptionsError, match="episode 0 is still open"):
        learner.begin()
    with pytest.raises(OptionsError, match="the task is not done: 0 of 2"):
        ep.end()
    ep.next()
    with pytest.raises(OptionsError, match="report the outcome of e1/a1 before"):
        ep.next()
    with pytest.raises(OptionsError, match="was not reported"):
        ep.end()
    with pytest.raises(OptionsError, match="must be True or False, not 1"):
        ep.report(1)  # type: ignore[arg-type]
    ep.report(True)
    ep.next()
    ep.report(True)
    ep.end()
    with pytest.raises(OptionsError, match="episode 0 has ended"):
        ep.next()
    with pytest.raises(OptionsError, match="episode 0 has ended"):
        ep.end()
    with pytest.raises(OptionsError, match="seed must be"):
        Learner(hand_machine(), seed=-1)
    with pytest.raises(OptionsError, match="has no command"):
        Learner(hand_machine(), command="nope")
    with pytest.raises(OptionsError, match="holds one replica"):
        Learner(hand_machine(), state=hlsa.LearningState.initial(hlsa.Layout.of(hand_machine()),
                                                                 2))


def test_deterministic_given_the_seeds(paper, lights_on) -> None:
    def run(seed: int) -> tuple[bytes, list]:
        learner = Learner(paper, seed=seed)
        env = hlsa.Simulator(lights_on, seed=seed + 100)
        records = learner.run(env, 60)
        return learner.state.to_bytes(), [r.to_dict() for r in records]

    assert run(4) == run(4)
    assert run(4)[0] != run(5)[0]


def test_continue_from_a_saved_state(paper, lights_on) -> None:
    a = Learner(paper, seed=1)
    env = hlsa.Simulator(lights_on, seed=2)
    a.run(env, 20)
    saved = hlsa.LearningState.from_bytes(a.state.to_bytes())
    b = Learner(paper, seed=a.rng, state=saved)
    assert b.episodes == 20
    assert b.begin().index == 20
