"""RunResult: the stable JSON schema, the at-optimum fraction, the most probable task."""

from __future__ import annotations

import json

import hlsa
import numpy as np
import pytest
from hlsa import simulate

from .conftest import SPECS, act, machine, prod, scenario


@pytest.fixture(scope="module")
def run(paper, lights_on) -> hlsa.RunResult:
    return simulate(paper, lights_on, replicas=30, seed=0)


def test_json_schema_is_exactly_the_documented_one(run) -> None:
    data = json.loads(json.dumps(run.to_json()))
    assert list(data) == ["command", "episodes", "replicas", "seed", "engine", "options",
                          "criterion", "final", "optimal", "at_optimum",
                          "at_optimum_where_used", "preferences", "judgements", "contexts",
                          "grammar"]
    assert data["grammar"] is None              # a regular command's grammar is what was checked
    assert data["contexts"] is None             # the estimates are per action
    assert data["engine"] == "numpy"
    assert data["criterion"] == "production"
    pref = data["preferences"]["lights_on"]
    assert list(pref) == ["state", "never_believed", "undecided", "task", "task_share",
                          "actions", "share", "judged_in", "true_J", "optimum"]
    judged = data["judgements"]
    assert list(judged) == ["lights_on"]        # the states some replica believed
    assert list(judged["lights_on"]) == ["judged_in", "criterion", "at_optimum", "starred"]
    assert judged["lights_on"]["judged_in"] == "lights_on"
    assert judged["lights_on"]["at_optimum"] == data["at_optimum"]["lights_on"]
    assert judged["lights_on"]["at_optimum"] == pref["optimum"]["production"]["share"]
    assert judged["lights_on"]["starred"] == {
        "productions": {"S": ["S -> e3 A"], "B": ["B -> e2"]},
        "actions": {"e1": ["a12"], "e2": ["a23"], "e3": ["a31"], "e4": ["a41"],
                    "e5": ["a51"]}}
    assert list(pref["optimum"]) == ["production", "task"]
    assert pref["optimum"]["task"]["task"] == ["e4", "e1", "e2"]
    assert pref["optimum"]["task"]["true_J"] == pytest.approx(0.707, abs=5e-4)
    assert data["preferences"]["lights_off"]["never_believed"] is True
    assert (data["command"], data["episodes"], data["replicas"], data["seed"]) == (
        "grab_strut", 150, 30, 0)
    assert data["options"] == hlsa.Options().to_dict()
    assert list(data["final"]) == ["lights_on", "lights_off"]
    on = data["final"]["lights_on"]
    assert list(on) == ["productions", "actions", "reliability"]
    assert {k: list(v) for k, v in on["productions"].items()} == {
        "S": ["S -> e3 A", "S -> A"], "B": ["B -> e2", "B -> e5"]}
    assert {k: list(v) for k, v in on["actions"].items()} == {
        "e1": ["a11", "a12"], "e2": ["a21", "a22", "a23", "a24"], "e3": ["a31", "a32"],
        "e4": ["a41"], "e5": ["a51"]}
    assert list(on["reliability"]) == list(hlsa.Layout.of(run.layout.machine).actions)
    for group in (*on["productions"].values(), *on["actions"].values()):
        assert abs(sum(group.values()) - 1.0) < 1e-12
    assert all(isinstance(v, float) for v in on["reliability"].values())
    assert data["optimal"]["lights_on"] == {
        "productions": {"S": "S -> e3 A", "B": "B -> e2"},
        "actions": {"e1": "a12", "e2": "a23", "e3": "a31", "e4": "a41", "e5": "a51"}}
    assert set(data["at_optimum"]) == {"lights_on", "lights_off"}
    assert all(0.0 <= v <= 1.0 for v in data["at_optimum"].values())
    # the final means are the means of the final per-replica arrays
    assert on["productions"]["S"]["S -> e3 A"] == pytest.approx(run.state.p[0, 0].mean())
    assert on["reliability"]["a31"] == pytest.approx(run.state.R[0, 6].mean())


def test_null_production_is_written_with_epsilon() -> None:
    m = machine({"e1": [act("a1", 0.1)]}, {"go": {"S": [prod("e1"), prod()]}})
    r = simulate(m, scenario(m, {"a1": 0.9}), replicas=2)
    assert "ε" in json.dumps(r.to_json(), ensure_ascii=False)
    assert list(r.final()["nominal"]["productions"]["S"]) == ["S -> e1", "S -> ε"]


def test_at_optimum_definition(paper, lights_on) -> None:
    r = simulate(paper, lights_on, replicas=4, episodes=1, seed=0)
    st = r.state
    on = 0
    # replica 0: every most probable choice at the optimum
    st.p[on, :, 0] = [0.9, 0.1, 1.0, 0.8, 0.2]
    st.q[on, :, 0] = [0.3, 0.7, 0.1, 0.1, 0.7, 0.1, 0.6, 0.4, 1.0, 1.0]
    # replica 1: the same, but e2's most probable action ties between a23 and a21
    st.p[on, :, 1] = st.p[on, :, 0]
    st.q[on, :, 1] = [0.3, 0.7, 0.4, 0.1, 0.4, 0.1, 0.6, 0.4, 1.0, 1.0]
    # replica 2: subset S prefers S -> A
    st.p[on, :, 2] = [0.4, 0.6, 1.0, 0.8, 0.2]
    st.q[on, :, 2] = st.q[on, :, 0]
    # replica 3: e1 prefers a11
    st.p[on, :, 3] = st.p[on, :, 0]
    st.q[on, :, 3] = [0.7, 0.3, 0.1, 0.1, 0.7, 0.1, 0.6, 0.4, 1.0, 1.0]
    assert r.at_optimum_replicas()[on].tolist() == [True, False, False, False]
    assert r.at_optimum["lights_on"] == 0.25


def test_most_probable_task_is_the_most_probable_string() -> None:
    # greedy per nonterminal would take S -> e1 A (0.6) then 0.5: 0.3 < 0.4 of S -> e2
    m = machine({"e1": [act("a1", 0.1)], "e2": [act("a2", 0.2)], "e3": [act("a3", 0.3)]},
                {"go": {"S": [prod("e1", "A", p=0.6), prod("e2", p=0.4)],
                        "A": [prod("e3", p=0.5), prod("e1", p=0.5)]}})
    r = simulate(m, scenario(m, {"a1": 1.0, "a2": 1.0, "a3": 1.0}), replicas=3, episodes=1)
    r.state.p[0] = np.array([[0.6], [0.4], [0.5], [0.5]])
    task = r.most_probable_task("nominal")
    assert task.task == ("e2",) and task.probability == pytest.approx(0.4)
    R = r.state.R[0, 1]
    assert task.J_mean == pytest.approx(float(np.mean(1 - R + 0.2)))


def test_switches_listed_up_to_the_run_length(paper, lights_off) -> None:
    assert simulate(paper, lights_off, replicas=2, episodes=100).switches == ()
    assert simulate(paper, lights_off, replicas=2, episodes=151).switches == (
        hlsa.Switch(150, "lights_off", False),)


def test_where_used_judges_automata_against_the_true_state() -> None:
    from hlsa import Options, Scenario

    import grammarc

    m = grammarc.compile_file(SPECS / "grab_strut.hgd")
    sc = Scenario.load(SPECS / "grab_strut_lights_off.toml", m)
    r = simulate(m, sc, replicas=40, seed=3, options=Options(f_R=0.95, f_q=0.95))
    used = r.where_used()
    assert used is not None and set(used) == {"lights_on"}
    assert used["lights_on"]["true"] == {"lights_off": 1.0}
    assert used["lights_on"]["believers"] == 1.0
    # by hand: the lights_on automata against the lights_off optimum (per production:
    # S -> A, then e4 e1 e2), choice by choice along it; e3, which it does not use, is not
    # judged
    lay, st, truth = r.layout, r.state, r.truth
    assert truth is not None
    assert truth.optimal_task_names(1) == ("e4", "e1", "e2")
    expected = np.ones(r.replicas, dtype=bool)
    for x in lay.learning_nonterminals(r.command):
        rows = lay.nonterminal_productions[x]
        top = st.p[0, rows.start:rows.stop].max(axis=0)
        for i in rows:
            if i not in truth.optimal_productions[1][x]:
                expected &= st.p[0, i] != top
    for e in lay.learning_primitives(r.command):
        if lay.primitives[e] == "e3":
            continue
        rows = lay.primitive_actions[e]
        top = st.q[0, rows.start:rows.stop].max(axis=0)
        for a in rows:
            if a not in truth.optimal_actions[1][e]:
                expected &= st.q[0, a] != top
    assert np.array_equal(r.optimal_in(0, 1), expected)
    assert used["lights_on"]["at_optimum"] == expected.mean()
    assert r.to_json()["at_optimum_where_used"] == {"lights_on": expected.mean()}
    assert np.array_equal(r.at_optimum_replicas()[0], r.optimal_in(0, 0))
