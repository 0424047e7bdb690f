"""`grammarc graph`: what the pictures say, learned values, Graphviz present or not."""

from __future__ import annotations

import io
import json
import re
import shutil
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import hlsa
import pytest

import grammarc
from grammarc.cli import main
from grammarc.diagram import Diagram, to_dot, to_mermaid
from grammarc.tasks import enumerate_tasks

ROOT = Path(__file__).resolve().parents[2]
SPECS = sorted((ROOT / "specs").glob("*.hgd"))
GRAB = ROOT / "specs" / "grab_strut.hgd"
HAS_DOT = shutil.which("dot") is not None


def cli(*args: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        status = main(list(args))
    return status, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("spec", SPECS, ids=[p.stem for p in SPECS])
def test_best_task_is_the_most_probable_of_every_command_and_state(spec: Path) -> None:
    report = grammarc.check_file(spec)
    ir = report.machine
    assert ir is not None
    machine = grammarc.compile_file(spec)
    for c, cmd in enumerate(ir.commands):
        for s, state in enumerate(ir.states):
            lay = hlsa.Layout.of(machine)
            from grammarc.diagram import initial_values

            d = Diagram.of(machine, cmd.name, initial_values(lay, s))
            first = next(enumerate_tasks(ir, cmd, s))
            assert d.best_probability == pytest.approx(float(first.probability[s]))
            tied = [t for t in _top(ir, cmd, s) if t.probability[s] == first.probability[s]]
            assert d.best_tied == (len(tied) > 1), (cmd.name, state)
            if not d.best_tied:
                assert d.best_task == first.primitives
            assert c == machine.commands.index(machine.command(cmd.name))


@pytest.mark.parametrize("spec", SPECS, ids=[p.stem for p in SPECS])
def test_the_caption_counts_the_tasks_tied_with_the_best(spec: Path) -> None:
    from grammarc.diagram import initial_values

    ir = grammarc.check_file(spec).machine
    assert ir is not None
    machine = grammarc.compile_file(spec)
    lay = hlsa.Layout.of(machine)
    for cmd in ir.commands:
        for s, _ in enumerate(ir.states):
            d = Diagram.of(machine, cmd.name, initial_values(lay, s))
            if d.best_task is None:
                continue
            first = next(enumerate_tasks(ir, cmd, s))
            tied = {t.primitives for t in _top(ir, cmd, s)
                    if t.probability[s] == first.probability[s]}
            assert d.best_ties == len(tied) - 1, (cmd.name, s)


def test_the_caption_says_how_many_tasks_tie() -> None:
    d = Diagram.of(grammarc.compile_file(ROOT / "specs" / "grab_strut.hgd"), values=None)
    assert d.best_line() == "most probable task: e3 e4 e1 e2 (f = 0.25, tied with 3 other tasks)"
    two = grammarc.compile_text("primitive e1 { action a1 cost 0.1 }\n"
                                "primitive e2 { action a2 cost 0.1 }\n"
                                "command go { S -> e1 [0.4] | e2 [0.4] | e1 e2 [0.2] }")
    assert Diagram.of(two).best_line().endswith("(f = 0.4, tied with another task)")
    one = grammarc.compile_text("primitive e1 { action a1 cost 0.1 }\n"
                                "command go { S -> e1 [0.6] | e1 e1 [0.4] }")
    assert Diagram.of(one).best_line() == "most probable task: e1 (f = 0.6)"


def _top(ir: object, cmd: object, s: int) -> list:  # type: ignore[type-arg]
    out = []
    for t in enumerate_tasks(ir, cmd, s):  # type: ignore[arg-type]
        if out and t.probability[s] < out[0].probability[s]:
            break
        out.append(t)
    return out


def test_dot_shows_productions_subsets_and_primitives() -> None:
    d = Diagram.of(grammarc.compile_file(ROOT / "specs" / "docking.hgd"), values=None)
    text = to_dot(d)
    # every production is an edge, labelled with its terminals and probability (state clear)
    assert re.search(r'"nt:S" -> "nt:Align" \[label="navigate  1", color="#c53030"', text)
    assert re.search(r'"nt:S" -> "nt:Align" \[label="wait navigate  0".*style=dashed', text)
    assert re.search(r'"nt:Align" -> end \[label="align_visual dock  0.2"', text)
    assert text.count(" -> ") == 1 + 4  # start -> S, then one edge per production
    assert "2 alternatives" in text and "fillcolor=\"#dbe9f6\"" in text
    for action, cost in (("global_planner", "0.4"), ("wait_10s", "0.3")):
        assert re.search(rf"<td align=\"left\">{action}</td><td>{cost}</td>", text)
    assert "most probable task: navigate align_ir dock (f = 0.8)" in text


def test_state_changes_the_probabilities(tmp_path: Path) -> None:
    status, out, _ = cli("graph", str(ROOT / "specs" / "docking.hgd"), "--state", "crowded")
    assert status == 0
    assert 'label="wait navigate  0.5"' in out and "state crowded: initial probabilities" in out


def test_mermaid() -> None:
    d = Diagram.of(grammarc.compile_file(GRAB))
    text = to_mermaid(d)
    lines = text.splitlines()
    assert lines[0] == "flowchart LR"
    assert '  n0 -->|"e3  0.5"| n1' in lines and '  n2 -->|"e5  0.5"| finish' in lines
    assert "  class n0,n2 conflict" in lines
    # link 0 is start --> S; productions follow in order, the best task's in red
    assert "  linkStyle 1 stroke:#c53030,stroke-width:3.0px,color:#c53030" in lines
    assert "  linkStyle 2 stroke:#2b6cb0,stroke-width:3.0px,color:#2b6cb0" in lines


def test_learned_values_from_a_run_report(tmp_path: Path) -> None:
    machine = grammarc.compile_file(GRAB)
    scenario = hlsa.Scenario.load(ROOT / "specs" / "grab_strut_lights_on.toml", machine)
    result = hlsa.simulate(machine, scenario, replicas=8, episodes=150, seed=3)
    report = tmp_path / "run.json"
    report.write_text(json.dumps(result.to_json()))
    final = result.to_json()["final"]["lights_on"]
    p_e3 = final["productions"]["S"]["S -> e3 A"]
    q_a12 = final["actions"]["e1"]["a12"]
    status, out, _ = cli("graph", str(GRAB), "--run", str(report))
    assert status == 0
    assert f'label="e3  {p_e3:.3g}"' in out
    assert f"<td>{q_a12:.3g}</td>" in out
    assert "learned in 150 episodes, mean of 8 replicas, run.json" in out
    assert re.search(r"penwidth=(\d\.\d+)", out)
    widths = {lab: float(w) for lab, w in re.findall(r'label="(e3|ε)  [^"]*".*?penwidth=([\d.]+)',
                                                      out)}
    assert (widths["e3"] > widths["ε"]) == (p_e3 > 0.5)


def test_learned_values_from_a_database(tmp_path: Path) -> None:
    from hlsa.durable.store import Store

    machine = grammarc.compile_file(GRAB)
    db = tmp_path / "learn.db"
    with Store.open(db, machine, seed=1) as store:
        learner = store.learner()
        for _ in range(30):
            record = learner.run_episode(lambda e, a: a != "a31", state="lights_on")
            store.commit(learner, record)
        p = learner.state.p[0, :, 0]
    status, out, _ = cli("graph", str(GRAB), "--db", str(db))
    assert status == 0, out
    assert f'label="e3  {float(p[0]):.3g}"' in out
    assert "learned in 30 episodes (30 in this state), learn.db" in out
    other = tmp_path / "other.hgd"
    other.write_text(GRAB.read_text().replace("cost 0.55", "cost 0.5"))
    status, _, err = cli("graph", str(other), "--db", str(db))
    assert status == 1 and "learned another machine" in err


def test_bad_input(tmp_path: Path) -> None:
    status, _, err = cli("graph", str(GRAB), "--command", "grab_strat")
    assert status == 2 and "did you mean `grab_strut`?" in err
    status, _, err = cli("graph", str(GRAB), "--state", "lights")
    assert status == 2 and "no state `lights`" in err
    assert cli("graph", str(tmp_path / "none.hgd"))[0] == 2
    broken = tmp_path / "broken.hgd"
    broken.write_text("command go { S -> e9 }")
    assert cli("graph", str(broken))[0] == 1
    not_a_run = tmp_path / "run.json"
    not_a_run.write_text("[1, 2]")
    status, _, err = cli("graph", str(GRAB), "--run", str(not_a_run))
    assert status == 1 and "is not a run report" in err
    status, _, err = cli("graph", str(GRAB), "--run", str(tmp_path / "missing.json"))
    assert status == 2 and "cannot read" in err
    bad_numbers = tmp_path / "bad.json"
    bad_numbers.write_text(json.dumps({"command": "grab_strut", "final": {
        "lights_on": {"productions": {"S": {"S -> e3 A": 7}}}, "lights_off": {}}}))
    status, _, err = cli("graph", str(GRAB), "--run", str(bad_numbers))
    assert status == 1 and "7 is not a probability" in err


def test_without_graphviz_svg_and_png_say_so(tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))
    for fmt in ("svg", "png"):
        status, out, err = cli("graph", str(GRAB), "--format", fmt, "-o",
                               str(tmp_path / f"g.{fmt}"))
        assert status == 2 and out == ""
        assert f"--format {fmt} needs Graphviz's `dot` program" in err
        assert not (tmp_path / f"g.{fmt}").exists()
    status, _, err = cli("graph", str(GRAB), "-o", str(tmp_path / "g.svg"))  # from the suffix
    assert status == 2 and "needs Graphviz" in err
    assert cli("graph", str(GRAB), "-o", str(tmp_path / "g.mmd"))[0] == 0
    assert (tmp_path / "g.mmd").read_text().startswith("flowchart LR")


@pytest.mark.skipif(not HAS_DOT, reason="Graphviz's dot is not installed")
@pytest.mark.parametrize("spec", SPECS, ids=[p.stem for p in SPECS])
def test_svg_and_png_with_graphviz(spec: Path, tmp_path: Path) -> None:
    svg, png = tmp_path / "g.svg", tmp_path / "g.png"
    assert cli("graph", str(spec), "-o", str(svg))[0] == 0
    assert cli("graph", str(spec), "--format", "png", "-o", str(png))[0] == 0
    assert svg.read_text().lstrip().startswith(("<?xml", "<svg"))
    assert "most probable task" in svg.read_text()
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
