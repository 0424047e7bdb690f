"""Every crash fuzzing found, kept: the inputs in tests/fuzz/fixtures and damaged databases.

Each input gets the project's own answer (diagnostics with a place, an error
that says where and why, an exit status of 1 or 2), never a traceback.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Callable
from pathlib import Path

import pytest
from hlsa import Machine, MachineError, Scenario, ScenarioError

import grammarc

from .harness import FIXTURES, SPECS, cli, target_database, target_hgd, target_machine

PAPER = str(SPECS / "grab_strut.hgd")
LIGHTS_ON = str(SPECS / "grab_strut_lights_on.toml")

#: fixture -> (codes of the report, or a fragment of the error)
HGD = {
    "command_declared_twice.hgd": ["E101"],
    "command_named_like_the_implicit_state.hgd": ["E101"],
    "action_named_like_the_implicit_state.hgd": ["E101"],
    "lone_cr_line_ends.hgd": ["E102"],
    "byte_order_mark.hgd": ["E102"],
    "only_a_comment_with_trailing_blanks.hgd": ["E106", "E107"],  # grammarc fmt refused it
    "action_as_a_state_name_in_a_prior.hgd": ["E104"],  # grammarc fmt crashed on it
}
MACHINE = {
    "nested_1000_deep.json": "nested_1000_deep.json:1:548: not a machine: arrays or objects "
                             "nested too deeply to read",
    "integer_of_4301_digits.json": "primitives[0].actions[0].cost: Input should be a finite "
                                   "number",
    "lone_surrogate_in_a_description.json": "primitive e1: description is not Unicode text",
    "byte_order_mark.json": None,
}
SCENARIO = {
    "array_nested_1000_deep.toml": ":15: arrays or inline tables nested too deeply to read",
    "integer_of_4301_digits.toml": ":19: a number too long to read (over 4300 digits)",
    "probability_of_400_digits.toml": ":19: reliability.a11: a reliability (or a table of one "
                                      "per state) 999999999999... (400 digits) is out of range",
    "huge_hex_switch_at.toml": "scenario.switches[0].at: bad episode index an integer of "
                               "16,000 bits",
    "huge_hex_initial_state.toml": "scenario.initial_state: must be a state name (a string), "
                                   "not a number (an integer of 16,000 bits)",
    "byte_order_mark.toml": None,
}


def test_every_fixture_is_listed() -> None:
    listed = {f"hgd/{k}" for k in HGD} | {f"machine/{k}" for k in MACHINE} | {
        f"scenario/{k}" for k in SCENARIO}
    found = {str(p.relative_to(FIXTURES)) for p in FIXTURES.rglob("*") if p.is_file()}
    assert found == listed


@pytest.mark.parametrize("name", list(HGD))
def test_hgd_fixture(name: str) -> None:
    data = (FIXTURES / "hgd" / name).read_bytes()
    target_hgd(data)
    report = grammarc.check_bytes(data, name)
    assert [d.code for d in report.diagnostics] == HGD[name]
    status, err = cli(["check", str(FIXTURES / "hgd" / name)])
    assert status == 1 and "Traceback" not in err
    status, err = cli(["fmt", "--diff", str(FIXTURES / "hgd" / name)])
    assert status in (0, 1) and "bug in grammarc" not in err, err


def test_a_lone_surrogate_through_the_api() -> None:
    text = "primitive e { action a cost 0.1 }  command go { S -> e }  # \ud800\n"
    assert [d.code for d in grammarc.check_text(text).diagnostics] == ["E000"]
    with pytest.raises(grammarc.CompileError):
        grammarc.compile_text(text)


@pytest.mark.parametrize("name", list(MACHINE))
def test_machine_fixture(name: str, tmp_path: Path) -> None:
    path = FIXTURES / "machine" / name
    target_machine(path.read_bytes())
    expected = MACHINE[name]
    if expected is None:
        Machine.load(path).sha256()
    else:
        with pytest.raises(MachineError) as info:
            Machine.load(path)
        assert expected in str(info.value)
    for durable in ([], ["--db", str(tmp_path / "learn.db")]):  # --db hashes the machine
        status, err = cli(["run", str(path), "--scenario", LIGHTS_ON, "--episodes", "2",
                           *durable])
        assert status == (0 if expected is None else 1), err
        assert "Traceback" not in err and "internal error" not in err


@pytest.mark.parametrize("name", list(SCENARIO))
def test_scenario_fixture(name: str) -> None:
    path = FIXTURES / "scenario" / name
    expected = SCENARIO[name]
    machine = grammarc.compile_file(PAPER)
    if expected is None:
        Scenario.load(path, machine)
    else:
        with pytest.raises(ScenarioError) as info:
            Scenario.load(path, machine)
        assert expected in str(info.value)
    status, err = cli(["run", PAPER, "--scenario", str(path), "--episodes", "2"])
    assert status == (0 if expected is None else 1), err
    assert "Traceback" not in err and "internal error" not in err


# -- damaged learning databases ---------------------------------------------------------------

def _state_header(edit: Callable[[list[dict]], None]) -> Callable[[sqlite3.Connection], None]:
    def change(conn: sqlite3.Connection) -> None:
        blob = conn.execute("SELECT state FROM snapshot").fetchone()[0]
        start = blob.index(b"\n") + 1
        end = blob.index(b"\n", start)
        header = json.loads(blob[start:end])
        edit(header)
        conn.execute("UPDATE snapshot SET state = ?",
                     (blob[:start] + json.dumps(header).encode() + blob[end:],))
    return change


def _state_array(name: str, value: float) -> Callable[[sqlite3.Connection], None]:
    def change(conn: sqlite3.Connection) -> None:
        from hlsa import LearningState

        blob = conn.execute("SELECT state FROM snapshot").fetchone()[0]
        state = LearningState.from_bytes(blob)
        getattr(state, name).flat[0] = value
        conn.execute("UPDATE snapshot SET state = ?", (state.to_bytes(),))
    return change


def _sql(statement: str, *params: object) -> Callable[[sqlite3.Connection], None]:
    return lambda conn: conn.execute(statement, params)


def _shape(header: list[dict]) -> None:
    header[0]["shape"] = [2**31, 2**31, 1]


def _dtype(header: list[dict]) -> None:
    header[0]["dtype"] = "f8,("


def _bad_table_name(conn: sqlite3.Connection) -> None:
    conn.execute("PRAGMA writable_schema = ON")
    conn.execute("UPDATE sqlite_master SET name = CAST(X'8E41' AS TEXT) WHERE name = 'runs'")


#: (what was done, the change, where the damage must be said to be, the commands that read
#: the damaged part and so must refuse it: L log, E export, R a resumed run; default all)
DAMAGE = [
    ("meta value not JSON", _sql("UPDATE meta SET value = '{' WHERE key = 'options'"),
     "table meta, row 'options', column value: not JSON", "LER"),
    ("meta JSON nested 2000 deep", _sql("UPDATE meta SET value = ? WHERE key = 'options'",
                                        "[" * 2000 + "]" * 2000),
     "table meta, row 'options', column value: JSON nested too deeply", "LER"),
    ("meta integer of 5000 digits", _sql("UPDATE meta SET value = ? WHERE key = 'seed'",
                                         "9" * 5000),
     "table meta, row 'seed', column value: JSON that cannot be read", "LER"),
    ("forgetting factor of 400 digits",
     _sql("UPDATE meta SET value = replace(value, '\"f_R\":1.0', ?) WHERE key = 'options'",
          '"f_R":' + "9" * 400),
     "table meta, row 'options', column value: forgetting factor f_R must lie in (0, 1]", "LER"),
    ("seed negative", _sql("UPDATE meta SET value = '-2' WHERE key = 'seed'"),
     "table meta, row 'seed', column value: -2 is negative", "LER"),
    ("machine edited", _sql("UPDATE meta SET value = json_set(value, '$.settings.rho', 0.5) "
                            "WHERE key = 'machine'"),
     "table meta, row 'machine_sha256', column value:", "LER"),
    ("meta row gone", _sql("DELETE FROM meta WHERE key = 'command'"),
     "table meta: no row 'command'", "LER"),
    ("state shape of 2^62", _state_header(_shape), "table snapshot, row 1, column state: ", "ER"),
    ("state dtype garbled", _state_header(_dtype),
     "column state: corrupt serialised learning state: header: R: dtype 'f8,('", "ER"),
    ("state truncated", _sql("UPDATE snapshot SET state = substr(state, 1, 300)"),
     "table snapshot, row 1, column state: ", "ER"),
    ("state as text", _sql("UPDATE snapshot SET state = 'HLSA'"),
     "table snapshot, row 1, column state: holds text, not bytes", "ER"),
    ("weights of 0", _state_array("W_p", 0.0),
     "column state: learning state with unusable values: W_p[state lights_on, nonterminal S, "
     "replica 0] = 0.0: a weight that is not positive", "ER"),
    ("an infinite estimate", _state_array("R", float("inf")), "R[state lights_on, action a11",
     "ER"),
    ("q not a distribution", _state_array("q", 0.25),
     "the action probabilities of the group sum to this, not 1", "ER"),
    ("rng not JSON", _sql("UPDATE snapshot SET rng = 'x'"),
     "table snapshot, row 1, column rng: not JSON", "R"),
    ("rng with a garbled dtype",
     _sql("UPDATE snapshot SET rng = ?", json.dumps({"bit_generator": "MT19937", "state": {
         "key": {"__ndarray__": [1, 2], "dtype": "f8,("}, "pos": 1}})),
     "table snapshot, row 1, column rng: corrupt random generator state", "R"),
    ("episodes cell not a number", _sql("UPDATE snapshot SET episodes = 'six'"),
     "table snapshot, row 1, column episodes", "LER"),
    ("outcomes not a list", _sql("UPDATE episodes SET outcomes = '3' WHERE idx = 2"),
     "table episodes, row idx=2, column outcomes: 3 is not a list of true and false", "L"),
    ("an unknown action in the log", _sql("UPDATE episodes SET actions = '[\"zz\"]', "
                                          "outcomes = '[true]' WHERE idx = 1"),
     "table episodes, row idx=1, column actions: 'zz' is not one of the machine's", "L"),
    ("a believed state that is not one", _sql("UPDATE episodes SET believed = 'x' "
                                              "WHERE idx = 0"),
     "table episodes, row idx=0, column believed:", "L"),
    ("text that is not UTF-8", _sql("UPDATE episodes SET finished = CAST(X'FF41' AS TEXT) "
                                    "WHERE idx = 3"),
     "table episodes, row idx=3, column finished: text that is not UTF-8", "L"),
    ("a table whose name is not UTF-8", _bad_table_name, "is damaged", "LER"),
    ("a table dropped", _sql("DROP TABLE runs"), "incomplete learning database (no table runs)",
     "LER"),
    ("a production cost of 400 digits in the log",
     _sql("UPDATE episodes SET production_costs = replace(production_costs, '0.5', ?) "
          "WHERE idx = 1", "9" * 400),
     "table episodes, row idx=1, column production_costs:", "L"),
    ("a log row deleted", _sql("DELETE FROM episodes WHERE idx = 2"),
     "table episodes: 5 rows, but the snapshot holds 6 episodes", "LER"),
    ("a log row renumbered", _sql("UPDATE episodes SET idx = 9 WHERE idx = 5"),
     "table episodes, column idx: the log must hold episodes 0, 1, 2, ...", "LER"),
    ("a log row too many", _sql("INSERT INTO episodes SELECT 6, believed, reported, true_state, "
                                "task, derivation, actions, outcomes, aborted, action_costs, "
                                "production_costs, wall_time, finished FROM episodes "
                                "WHERE idx = 5"),
     "table episodes: 7 rows, but the snapshot holds 6 episodes", "LER"),
]


@pytest.fixture(scope="module")
def learned(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    db = tmp_path_factory.mktemp("learned") / "learn.db"
    status, err = cli(["run", PAPER, "--scenario", LIGHTS_ON, "--db", str(db), "--episodes", "6",
                       "--seed", "3"])
    assert status == 0, err
    return db.read_bytes()


@pytest.mark.parametrize(("what", "change", "where", "readers"), DAMAGE,
                         ids=[d[0] for d in DAMAGE])
def test_a_damaged_database_is_said_to_be(what: str, change: Callable[[sqlite3.Connection],
                                                                      None],
                                          where: str, readers: str, learned: bytes,
                                          tmp_path: Path) -> None:
    db = tmp_path / "learn.db"
    db.write_bytes(learned)
    conn = sqlite3.connect(db, isolation_level=None)
    change(conn)
    conn.close()
    before = db.read_bytes()
    target_database((before, PAPER, LIGHTS_ON))  # no crash anywhere
    out = tmp_path / "out.hgd"
    runs = {
        "L": ["log", "--db", str(db)],
        "E": ["export", "--db", str(db), "-o", str(out)],
        "R": ["run", PAPER, "--scenario", LIGHTS_ON, "--db", str(db), "--episodes", "9",
              "--seed", "3"],
    }
    for name in readers:
        status, err = cli(runs[name])
        assert status == 1, (name, err)
        assert where in err, (name, err)
        assert "Traceback" not in err
    if "E" in readers:
        assert not out.exists()
    status, found = cli(["log", "--db", str(db), "--verify"])  # finds it too
    assert status == 1, found
    assert db.read_bytes() == before  # never changed


def test_integers_beyond_any_float_where_a_number_is_read(tmp_path: Path) -> None:
    """A number of 400 digits in a study file, a run report or a policy's parameters is
    refused with its place, not an OverflowError."""
    import contextlib
    import io
    import re

    from hlsa import OptionsError
    from hlsa.baselines.policies import EpsilonGreedy

    from grammarc.cli import main

    huge = "9" * 400
    study = tmp_path / "study.toml"
    study.write_text(f'[study]\nspec = "{PAPER}"\nscenarios = ["{LIGHTS_ON}"]\nreplicas = 2\n'
                     f'episodes = 3\n[grid]\n"prior.a31" = [{huge}]\n', encoding="utf-8")
    status, err = cli(["sweep", str(study)])
    assert status == 2 and "prior.a31=999999999999... (400 digits): a number too large" in err

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["run", PAPER, "--scenario", LIGHTS_ON, "--replicas", "3", "--episodes",
                     "3", "--format", "json"]) == 0
    text, n = re.subn(r'("S -> A": )0\.[0-9]+', lambda m: m.group(1) + huge, out.getvalue(),
                      count=1)
    assert n == 1
    report = tmp_path / "run.json"
    report.write_text(text, encoding="utf-8")
    status, err = cli(["graph", PAPER, "--run", str(report)])
    assert status == 1 and "is not a probability" in err, err

    with pytest.raises(OptionsError, match="must be a number"):
        EpsilonGreedy._params({next(iter(EpsilonGreedy.defaults)): int(huge)})
