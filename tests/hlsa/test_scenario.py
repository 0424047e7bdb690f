"""Scenario files: what they mean, and every kind of error, with its line."""

from __future__ import annotations

import textwrap

import hlsa
import numpy as np
import pytest
from hlsa import Scenario, ScenarioError

from .conftest import act, machine, prod

GOOD = textwrap.dedent("""\
    [scenario]
    episodes = 400
    initial_state = "on"
    switches = [ { at = 150, to = "off", observed = false },
                 { at = 300, to = "on" } ]

    [reliability]
    a1 = 0.97
    a2 = { on = 0.95, off = 0.45 }
    a3 = 1
    """)


@pytest.fixture(scope="module")
def m() -> hlsa.Machine:
    return machine({"e1": [act("a1", 0.1)], "e2": [act("a2", 0.1), act("a3", 0.2)]},
                   {"go": {"S": [prod("e1", "e2")]}}, states=("on", "off"))


def errors(text: str, m: hlsa.Machine) -> list[str]:
    with pytest.raises(ScenarioError) as err:
        Scenario.parse(textwrap.dedent(text), m, "sc.toml")
    return str(err.value).splitlines()


def test_a_good_scenario(m) -> None:
    sc = Scenario.parse(GOOD, m, "sc.toml")
    assert sc.episodes == 400 and sc.initial_state == "on"
    assert sc.switches == (hlsa.Switch(150, "off", False), hlsa.Switch(300, "on", True))
    assert sc.reliability.tolist() == [[0.97, 0.95, 1.0], [0.97, 0.45, 1.0]]
    assert sc.transitions is None and sc.switch_episodes() == (150, 300)
    assert sc.action_primitives == ("e1", "e2", "e2")
    again = Scenario.from_data(sc.to_dict(), m)
    assert np.array_equal(again.reliability, sc.reliability) and again.switches == sc.switches


def test_defaults(m) -> None:
    sc = Scenario.parse("[scenario]\nepisodes = 5\n[reliability]\na1 = 0\na2 = 1\na3 = 0.5\n",
                        m)
    assert sc.initial_state == "on" and sc.switches == () and sc.name == "<scenario>"


def test_syntax_error_has_the_line(m) -> None:
    (msg,) = errors("[scenario]\nepisodes = 4\n[reliability]\na1 = = 3\n", m)
    assert msg.startswith("sc.toml:4: TOML syntax error: ") and "line 4" in msg


def test_unknown_action_suggests_the_missing_one(m) -> None:
    msgs = errors("""\
        [scenario]
        episodes = 4
        [reliability]
        a1 = 0.5
        a2 = 0.5
        a4 = 0.5
        """, m)
    assert msgs == ["sc.toml:6: reliability.a4: unknown action 'a4' (did you mean a3?)",
                    "sc.toml:3: reliability: missing action a3 "
                    "(every action needs a true reliability)"]


def test_missing_action_and_missing_tables(m) -> None:
    assert errors("[scenario]\nepisodes = 4\n", m) == ["sc.toml:1: missing table [reliability]"]
    assert errors("[reliability]\na1 = 1\na2 = 1\na3 = 1\n", m) == [
        "sc.toml:1: missing table [scenario]"]
    assert errors("[scenario]\nepisodes = 4\n\n[reliability]\na2 = 1\n", m) == [
        "sc.toml:4: reliability: missing action a1, a3 (every action needs a true reliability)"]


@pytest.mark.parametrize(("line", "value", "message"), [
    (4, "a1 = 1.5", "reliability.a1: a reliability (or a table of one per state) 1.5 is out "
                    "of range: it must lie in [0, 1]"),
    (4, "a1 = -0.1", "out of range"),
    (4, "a1 = 'high'", "reliability.a1: a reliability (or a table of one per state) must be a "
                       "number in [0, 1], not a string ('high')"),
    (4, "a1 = true", "must be a number in [0, 1], not a boolean (true)"),
    (4, "a1 = { on = 0.5, off = 2 }", "reliability.a1.off: a reliability 2 is out of range"),
    (4, "a1 = { on = 0.5 }", "reliability.a1: missing state off: a per-state reliability "
                             "names every state exactly once"),
    (4, "a1 = { on = 0.5, of = 0.5 }", "reliability.a1.of: unknown state 'of' "
                                       "(did you mean off?)"),
])
def test_bad_reliabilities(m, line: int, value: str, message: str) -> None:
    text = f"[scenario]\nepisodes = 4\n[reliability]\n{value}\na2 = 0.5\na3 = 0.5\n"
    msgs = errors(text, m)
    assert any(msg.startswith(f"sc.toml:{line}: ") and message in msg for msg in msgs), msgs


@pytest.mark.parametrize(("scenario", "line", "message"), [
    ("episodes = 0", 2, "scenario.episodes: 0 is out of range: from 1 to 1,000,000,000 episodes"),
    ("episodes = 2.5", 2, "scenario.episodes: must be a whole number, not a number (2.5)"),
    ("episodes = 4\ninitial_state = 'of'", 3,
     "scenario.initial_state: unknown state 'of' (did you mean off?)"),
    ("episodes = 4\ninitial_state = 3", 3,
     "scenario.initial_state: must be a state name (a string), not a number (3)"),
    ("episodes = 4\nswitches = [ { at = 4, to = 'off' } ]", 3,
     "scenario.switches[0].at: bad episode index 4: episodes count from 0 and this scenario "
     "has 4 (0..3)"),
    ("episodes = 4\nswitches = [ { at = -1, to = 'off' } ]", 3, "bad episode index -1"),
    ("episodes = 4\nswitches = [\n  { at = 1, to = 'off' },\n  { at = 1, to = 'on' } ]", 5,
     "scenario.switches[1].at: a second switch at episode 1 (the first is switches[0])"),
    ("episodes = 4\nswitches = [ { at = 1, to = 'dark' } ]", 3,
     "scenario.switches[0].to: unknown state 'dark'"),
    ("episodes = 4\nswitches = [ { at = 1 } ]", 3,
     "scenario.switches[0]: missing key to (the state the environment switches to)"),
    ("episodes = 4\nswitches = [ { to = 'on' } ]", 3, "scenario.switches[0]: missing key at"),
    ("episodes = 4\nswitches = [ { at = 1, to = 'on', observed = 'no' } ]", 3,
     "scenario.switches[0].observed: must be true or false, not a string ('no')"),
    ("episodes = 4\nswitches = [ { at = 1, to = 'on', seen = true } ]", 3,
     "scenario.switches[0].seen: unknown key (known: at, to, observed)"),
    ("episodes = 4\nswitches = { at = 1 }", 3, "scenario.switches: must be an array of tables"),
    ("episodes = 4\nepisode = 3", 3, "scenario.episode: unknown key (did you mean episodes?)"),
    ("initial_state = 'on'", 1, "scenario: missing key episodes"),
])
def test_bad_scenario_table(m, scenario: str, line: int, message: str) -> None:
    text = f"[scenario]\n{scenario}\n[reliability]\na1 = 0.5\na2 = 0.5\na3 = 0.5\n"
    msgs = errors(text, m)
    assert any(msg.startswith(f"sc.toml:{line}: ") and message in msg for msg in msgs), msgs


def test_unknown_table_and_wrong_table_type(m) -> None:
    msgs = errors("[scenario]\nepisodes = 4\n[reliabilty]\na1 = 1\n", m)
    assert msgs[0] == "sc.toml:3: reliabilty: unknown table [reliabilty] (did you mean " \
                      "reliability?)"
    msgs = errors("reliability = 3\n[scenario]\nepisodes = 4\n", m)
    assert msgs == ["sc.toml:1: reliability: must be a table, not a number (3)"]


def test_all_problems_are_reported_at_once(m) -> None:
    msgs = errors("""\
        [scenario]
        episodes = 10
        initial_state = "dark"
        [reliability]
        a1 = 2
        a2 = 0.5
        """, m)
    assert [m.split(":")[1] for m in msgs] == ["3", "5", "4"]


def test_markov_transitions(m) -> None:
    sc = Scenario.parse(GOOD + "[transitions]\nobserved = false\non = { off = 0.25 }\n", m)
    assert sc.transitions.tolist() == [[0.75, 0.25], [0.0, 1.0]]
    assert not sc.transitions_observed
    assert Scenario.from_data(sc.to_dict(), m).transitions.tolist() == sc.transitions.tolist()


@pytest.mark.parametrize(("table", "line", "message"), [
    ("on = { off = 1.5 }", 12, "transitions.on.off: a transition probability 1.5 is out of "
                               "range"),
    ("on = { on = 0.5 }", 12, "transitions.on.on: a state's own entry is implied"),
    ("on = { dark = 0.5 }", 12, "transitions.on.dark: unknown state 'dark'"),
    ("onn = { off = 0.5 }", 12, "transitions.onn: unknown state 'onn' (did you mean on?)"),
    ("on = 0.5", 12, "transitions.on: must be a table { other_state = probability, ... }"),
    ("observed = 1", 12, "transitions.observed: must be true or false"),
])
def test_bad_transitions(m, table: str, line: int, message: str) -> None:
    msgs = errors(GOOD + "[transitions]\n" + table + "\n", m)
    assert any(msg.startswith(f"sc.toml:{line}: ") and message in msg for msg in msgs), msgs


def test_transition_rows_must_not_exceed_one() -> None:
    m3 = machine({"e1": [act("a1", 0.1)]}, {"go": {"S": [prod("e1")]}},
                 states=("x", "y", "z"))
    text = ("[scenario]\nepisodes = 3\n[reliability]\na1 = 1\n"
            "[transitions]\nx = { y = 0.6, z = 0.5 }\n")
    (msg,) = errors(text, m3)
    assert msg == "sc.toml:6: transitions.x: switch probabilities out of x sum to 1.1, above 1"


def test_load_from_a_file(tmp_path, m) -> None:
    path = tmp_path / "s.toml"
    path.write_text(GOOD, encoding="utf-8")
    assert Scenario.load(path, m).name == str(path)
    with pytest.raises(ScenarioError, match="cannot read the scenario file"):
        Scenario.load(tmp_path / "missing.toml", m)
    path.write_bytes(b"\xff\xfe")
    with pytest.raises(ScenarioError, match="not UTF-8"):
        Scenario.load(path, m)


def test_a_scenario_fits_only_its_machine(m, paper) -> None:
    sc = Scenario.parse(GOOD, m)
    with pytest.raises(ScenarioError, match="validated for another machine"):
        hlsa.simulate(paper, sc)
