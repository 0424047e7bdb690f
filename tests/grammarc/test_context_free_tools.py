"""Context-free commands in the tools: tasks, graph, fmt, export, the language server and the
command line (check, compile, run)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hlsa import Machine
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import grammarc
from grammarc.cli import main
from grammarc.diagram import Diagram, to_dot, to_mermaid
from grammarc.export import export_hgd
from grammarc.formatter import format_text
from grammarc.lsp.analysis import Analysis

ROOT = Path(__file__).resolve().parents[2]
TIDY = ROOT / "specs" / "tidy.hgd"
NEST = ("primitive open { action o1 cost 0.1 }\nprimitive close { action c1 cost 0.2 }\n"
        "primitive work { action w1 cost 0.3 }\n"
        'command nest "Nest" context_free {\n'
        "  S -> open S close [0.3] | S S [0.1] | work [0.6]\n}\n")


def run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    status = main(args)
    out = capsys.readouterr()
    return status, out.out, out.err


def test_tasks_of_a_context_free_command_best_first(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, _ = run(["tasks", str(TIDY), "--state", "cluttered", "--top", "4",
                          "--format", "json"], capsys)
    assert status == 0
    tasks = json.loads(out)["tasks"]
    assert [t["task"] for t in tasks[:2]] == [["look", "suction", "done", "place"],
                                              ["look", "gripper", "done", "place"]]
    fs = [t["f"]["cluttered"] for t in tasks]
    assert fs == sorted(fs, reverse=True) and fs[0] == pytest.approx(0.3)
    assert tasks[0]["derivation"] == ["T -> look Pick Rest place", "Pick -> suction",
                                      "Rest -> done"]
    two = [t for t in tasks if t["length"] == 7]
    assert two and two[0]["task"][-2:] == ["place", "place"]  # n picks, then n places


def test_tasks_note_only_for_the_command_that_is_ambiguous(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "two.hgd"
    path.write_text(NEST + "command plain context_free { T -> open T close [0.5] | work [0.5] }\n")
    _, out, _ = run(["tasks", str(path), "--command", "plain", "--top", "3"], capsys)
    assert "ambiguous" not in out
    _, out, _ = run(["tasks", str(path), "--command", "nest", "--top", "3"], capsys)
    assert "the grammar is ambiguous" in out


def test_graph_draws_a_production_with_nonterminals_inside() -> None:
    m = grammarc.compile_text(NEST, "nest.hgd")
    d = Diagram.of(m)
    boxes = [e for e in d.edges if e.branches]
    assert [e.symbols for e in boxes] == [("open", "S", "close"), ("S", "S")]
    assert [e.children for e in boxes] == [("S",), ("S", "S")]
    dot = to_dot(d)
    assert '"p:0" [shape=box' in dot and 'label="open 1:S close"' in dot
    assert '"p:1" -> "nt:S" [label="2"' in dot
    mermaid = to_mermaid(d)
    assert 'q1["1:S 2:S"]' in mermaid and "q1 -.->|2| n0" in mermaid
    assert d.best_task == ("work",) and d.best_probability == pytest.approx(0.6)


def test_the_most_probable_derivation_tree_is_found() -> None:
    text = ("primitive a { action a1 cost 0.1 }\nprimitive b { action b1 cost 0.1 }\n"
            "command go context_free {\n  S -> A B [0.9] | b [0.1]\n  A -> a A [0.4] | a [0.6]\n"
            "  B -> b [0.7] | A [0.3]\n}\n")
    d = Diagram.of(grammarc.compile_text(text, "go.hgd"))
    assert d.best_task == ("a", "b") and d.best_probability == pytest.approx(0.9 * 0.6 * 0.7)


def test_export_writes_a_context_free_command_back() -> None:
    m = grammarc.compile_file(TIDY)
    text = export_hgd(m)
    assert 'command tidy "Tidy the table" context_free {' in text
    again = grammarc.compile_text(text, "tidy.hgd")
    a, b = m.to_data(), again.to_data()
    a.pop("source")
    b.pop("source")
    assert a == b


def test_compile_writes_version_2_and_run_learns_with_it(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "tidy.json"
    status, _, _ = run(["compile", str(TIDY), "-o", str(out)], capsys)
    assert status == 0
    m = Machine.load(out)
    assert m.version == 2 and m.command().context_free
    assert m.command().expected_length == pytest.approx([6.0, 6.0])
    status, text, err = run(["run", str(out), "--scenario", str(ROOT / "specs" / "tidy.toml"),
                             "--episodes", "3", "--replicas", "4"], capsys)
    assert status == 0, err
    assert "learned grammar (subcritical): a derivation ends with probability 1" in text
    status, text, err = run(["run", str(out), "--scenario", str(ROOT / "specs" / "tidy.toml"),
                             "--episodes", "3", "--replicas", "4", "--engine", "compiled",
                             "--valuation", "task"], capsys)
    assert status == 0 and "Traceback" not in err, err
    assert "learned grammar (subcritical): a derivation ends with probability 1" in text


@pytest.mark.parametrize("extra, words", [
    (["--estimates", "context"], "conditioned estimates (estimates 'context') cover regular "
                                 "commands only; use estimates 'action'"),
    (["--scheme", "top-two"], "scheme 'top-two' covers regular commands only; use scheme "
                              "'thompson'"),
])
def test_what_covers_regular_commands_only_is_refused_up_front(
        extra: list[str], words: str, capsys: pytest.CaptureFixture[str]) -> None:
    status, out, err = run(["run", str(TIDY), "--scenario", str(ROOT / "specs" / "tidy.toml"),
                            "--episodes", "3", *extra], capsys)
    assert status == 2 and out == ""
    assert f"grammarc: error: command tidy is context-free: {words}" in err
    assert "Traceback" not in err


def test_check_json_summary_of_a_context_free_command(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, _ = run(["check", "--format", "json", str(TIDY)], capsys)
    assert status == 0
    c = json.loads(out)["summary"]["commands"][0]
    assert c["context_free"] is True and c["ambiguity"] == "unambiguous"
    assert c["expected_length"] == {"clear": pytest.approx(6.0), "cluttered": pytest.approx(6.0)}
    assert c["expected_productions"]["clear"] == pytest.approx(2 + 1 / 0.6 + 0.4 / 0.6)
    regular = json.loads(run(["check", "--format", "json", str(ROOT / "specs" /
                                                              "grab_strut.hgd")], capsys)[1])
    assert regular["summary"]["commands"][0]["context_free"] is False
    assert "expected_length" not in regular["summary"]["commands"][0]


def test_the_language_server_knows_the_keyword() -> None:
    a = Analysis.of(TIDY.read_text("utf-8"))
    at = a.text.index("context_free {")
    text, where = a.hover(at + 3)  # type: ignore[misc]
    assert "**context_free** (version 2)" in text and a.text[slice(*where)] == "context_free"
    labels = [c.label for c in a.completions(at - 1)]  # after `command tidy "Tidy the table"`
    assert labels == ["context_free"]
    assert a.completions(at + len("context_free") + 1) == []  # before `{`
    cmd = a.hover(a.text.index("tidy \"Tidy"))[0]  # type: ignore[index]
    assert "context-free" in cmd and "| clear | 4.333 | 6 |" in cmd
    assert [c.label for c in Analysis.of("command go ").completions(11)] == ["context_free"]


def test_the_language_server_reports_e503() -> None:
    a = Analysis.of("primitive a { action a1 cost 0.1 }\n"
                    "command go context_free { S -> S S [1/2] | a [1/2] }\n")
    assert "E503" in [d.code for d in a.report.diagnostics]


@st.composite
def context_free_machines(draw: st.DrawFn) -> str:
    """Context-free commands in random layouts: nonterminals anywhere, comments between."""
    def gap() -> str:
        return "".join(draw(st.lists(st.sampled_from([" ", "\n", "  ", " # c\n", "\n\n"]),
                                     min_size=1, max_size=2)))

    n = draw(st.integers(1, 3))
    out = ["primitive", gap(), "p", gap(), "{ action a cost 0.1 }", gap(), "command", gap(), "c",
           gap()]
    if draw(st.booleans()):
        out += ['"title"', gap()]
    out += ["context_free", gap(), "{"]
    for x in range(n):
        out += [gap(), f"N{x}", gap(), "->"]
        for k in range(draw(st.integers(1, 3))):
            if k:
                out += [gap(), "|"]
            syms = [draw(st.sampled_from(["p", *[f"N{y}" for y in range(n)]]))
                    for _ in range(draw(st.integers(0, 4)))]
            for s in syms or ["ε"]:
                out += [gap(), s]
    out += [gap(), "}", gap()]
    return "".join(out)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(context_free_machines())
def test_fmt_keeps_context_free_commands(text: str) -> None:
    once = format_text(text)
    assert format_text(once) == once
    assert "context_free" in once.split("{", 2)[1]  # in the command's header
    before, after = grammarc.check_text(text), grammarc.check_text(once)
    assert [d.code for d in before.diagnostics] == [d.code for d in after.diagnostics]
    if before.ok:
        a = grammarc.compile_text(text, "m.hgd").to_data()
        b = grammarc.compile_text(once, "m.hgd").to_data()
        a.pop("source")
        b.pop("source")
        assert a == b


def _context_free_scenarios() -> list[tuple[Path, Path]]:
    out = []
    for toml in sorted((ROOT / "specs").glob("*.toml")):
        for stem in (toml.stem, toml.stem.rsplit("_lights", 1)[0]):
            hgd = ROOT / "specs" / f"{stem}.hgd"
            if hgd.exists():
                if grammarc.compile_file(hgd).command().context_free:
                    out.append((hgd, toml))
                break
    return out


@pytest.mark.parametrize("spec", _context_free_scenarios(), ids=lambda p: p[1].stem)
def test_run_learns_every_context_free_spec_end_to_end(
        spec: tuple[Path, Path], capsys: pytest.CaptureFixture[str]) -> None:
    """`grammarc run` on each context-free spec with its scenario: the report and the JSON
    give the learned grammar per state, on both engines and with both valuations."""
    hgd, toml = spec
    args = ["run", str(hgd), "--scenario", str(toml), "--episodes", "15", "--replicas", "4"]
    status, text, err = run(args, capsys)
    assert status == 0 and "Traceback" not in err, err
    machine = grammarc.compile_file(hgd)
    assert 1 <= text.count("learned grammar (") <= len(machine.states)  # states believed
    status, out, err = run([*args, "--format", "json"], capsys)
    assert status == 0, err
    grammar = json.loads(out)["grammar"]
    assert set(grammar) == set(machine.states)
    for g in grammar.values():
        assert 0.0 <= g["termination"] <= 1.0 and g["kind"] in (
            "subcritical", "near-critical", "critical", "supercritical")
        assert g["expected_length"] is None or g["expected_length"] > 0
    for extra in (["--engine", "compiled"], ["--engine", "compiled", "--valuation", "task"]):
        status, text, err = run([*args, *extra], capsys)
        assert status == 0 and "Traceback" not in err, err
        assert 1 <= text.count("learned grammar (") <= len(machine.states)

