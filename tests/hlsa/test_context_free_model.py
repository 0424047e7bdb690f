"""The compiled machine's version 2 (context-free commands) and what the Layout holds of it;
the runtime runs such commands, and the compiled engine refuses them from one place."""

from __future__ import annotations

import copy
import json
from typing import Any

import hlsa
import pytest
from hlsa import Layout, Learner, Machine, MachineError, simulate

from .conftest import DATA, SPECS

TIDY: dict[str, Any] = {
    "format": "hlsa-machine", "version": 2, "name": "tidy", "states": ["clear", "cluttered"],
    "primitives": [
        {"name": "pick", "actions": [{"name": "p1", "cost": 0.1, "prior": [0.5, 0.5],
                                      "confidence": [0.0, 0.0], "probability": [1.0, 1.0]}]},
        {"name": "place", "actions": [{"name": "q1", "cost": 0.2, "prior": [0.5, 0.5],
                                       "confidence": [0.0, 0.0], "probability": [1.0, 1.0]}]},
    ],
    "commands": [{"name": "tidy", "start": "T", "context_free": True,
                  "expected_length": [2.0, 1.5], "nonterminals": [
                      {"name": "T", "productions": [
                          {"terminals": ["pick", "place"], "symbols": ["pick", "T", "place"],
                           "probability": [0.4, 0.2]},
                          {"terminals": ["place"], "symbols": ["place"],
                           "probability": [0.6, 0.8]}]}]}],
}


def test_a_context_free_machine_loads_and_round_trips() -> None:
    m = Machine.from_data(copy.deepcopy(TIDY))
    assert m.version == 2 and m.command().context_free
    assert m.command().expected_length == [2.0, 1.5] and m.command().expected_cost is None
    assert m.command().nonterminals[0].productions[0].text("T") == "T -> pick T place"
    again = Machine.loads(m.to_json())
    assert again == m and again.sha256() == m.sha256()
    assert json.loads(m.to_json())["commands"][0]["context_free"] is True


def test_a_regular_machine_is_written_as_version_1_always_was() -> None:
    text = (DATA / "grab_strut.machine.json").read_text("utf-8")
    m = Machine.loads(text)
    assert m.version == 1
    data = m.to_data()
    for cmd in data["commands"]:
        assert "context_free" not in cmd and "expected_length" not in cmd
        for nt in cmd["nonterminals"]:
            assert all("symbols" not in p for p in nt["productions"])
    assert json.loads(m.to_json()) == json.loads(text) | {"source": json.loads(text)["source"]}


@pytest.mark.parametrize(("change", "message"), [
    (lambda d: d.update(version=1), "is context-free, so the machine's format version must be 2"),
    (lambda d: d["commands"][0].update(context_free=False),
     "version 2 is for machines with a context-free command"),
    (lambda d: d["commands"][0]["nonterminals"][0]["productions"][0].pop("symbols"),
     "needs its symbols"),
    (lambda d: d["commands"][0]["nonterminals"][0]["productions"][0].update(
        terminals=["place", "pick"]), "terminals must be the primitives of its symbols"),
    (lambda d: d["commands"][0]["nonterminals"][0]["productions"][0].update(
        symbols=["pick", "U", "place"]), "symbol 'U' is neither a primitive nor"),
    (lambda d: d["commands"][0]["nonterminals"][0]["productions"][0].update(next="T"),
     "next must be null in a context-free command"),
    (lambda d: d["commands"][0].update(expected_cost=[0.1]), "expected_cost has 1 values"),
    (lambda d: d.update(version=3), "version 3 is not supported"),
])
def test_inconsistent_context_free_machines_are_refused(change: Any, message: str) -> None:
    data = copy.deepcopy(TIDY)
    change(data)
    with pytest.raises(MachineError, match=message):
        Machine.from_data(data)


def test_symbols_and_expectations_belong_to_context_free_commands_only() -> None:
    data = json.loads((DATA / "grab_strut.machine.json").read_text("utf-8"))
    data["commands"][0]["nonterminals"][2]["productions"][0]["symbols"] = ["e2"]
    with pytest.raises(MachineError, match="symbols are only for the productions of context-"):
        Machine.from_data(copy.deepcopy(data))
    data["commands"][0]["nonterminals"][2]["productions"][0].pop("symbols")
    data["commands"][0]["expected_length"] = [1.0, 1.0]
    with pytest.raises(MachineError, match="expected_length is only for context-free"):
        Machine.from_data(data)


def test_the_layout_holds_the_symbols_in_order() -> None:
    lay = Layout.of(Machine.from_data(copy.deepcopy(TIDY)))
    assert lay.command_context_free == (True,)
    assert lay.production_symbols == ((0, ~0, 1), (1,))
    assert lay.production_nonterminals == ((0,), ())
    assert lay.production_terminals == ((0, 1), (1,))
    assert lay.production_next.tolist() == [-1, -1]
    assert lay.production_text == ("T -> pick T place", "T -> place")
    assert lay.reachable(0) == (0,)


def test_a_regular_layout_has_its_symbols_too(paper) -> None:
    lay = Layout.of(paper)
    assert lay.command_context_free == (False,)
    assert lay.production_symbols == ((2, ~1), (~1,), (3, 0, ~2), (1,), (4,))
    assert lay.production_nonterminals == ((1,), (1,), (2,), (), ())


def test_the_runtime_runs_context_free_commands_on_every_engine() -> None:
    from hlsa.engines.compiled import covers

    m = Machine.from_data(copy.deepcopy(TIDY))
    lay = Layout.of(m)
    assert Layout.of(lay) is lay
    learner = Learner(m, seed=1)
    for _ in range(20):                      # T -> pick T place | place: n picks, n + 1 places
        task = learner.run_episode(lambda e, a: True).task
        n = task.count("pick")
        assert task == ("pick",) * n + ("place",) * (n + 1)
    for options in (hlsa.Options(), hlsa.Options(valuation="task", scheme="thompson")):
        assert covers(options, lay) is None and covers(options, lay, 0) is None


def test_a_context_free_spec_and_its_scenario_run() -> None:
    import grammarc

    m = grammarc.compile_file(SPECS / "tidy.hgd")
    scenario = hlsa.Scenario.load(SPECS / "tidy.toml", m)
    run = simulate(m, scenario, replicas=2, episodes=2, seed=1)
    assert run.episodes == 2 and run.grammar("clear") is not None
    run = simulate(m, scenario, replicas=2, episodes=2, seed=1, engine="compiled",
                   options=hlsa.Options(valuation="task"))
    assert run.engine == "compiled" and run.grammar("clear") is not None
