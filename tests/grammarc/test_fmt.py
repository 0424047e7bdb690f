"""`grammarc fmt`: canonical, idempotent, keeps every comment, never changes meaning."""

from __future__ import annotations

import io
import re
from contextlib import redirect_stderr, redirect_stdout
from fractions import Fraction
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import grammarc
from grammarc.cli import main
from grammarc.formatter import WIDTH, format_text
from grammarc.tokens import tokenize

ROOT = Path(__file__).resolve().parents[2]
SPECS = sorted((ROOT / "specs").glob("*.hgd"))
GOLDEN = sorted((ROOT / "tests" / "grammarc" / "golden").glob("*.hgd"))
FAST = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def cli(*args: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        status = main(list(args))
    return status, out.getvalue(), err.getvalue()


def comments(text: str) -> list[str]:
    return [t.text for t in tokenize(text) if t.kind == "comment"]


def meaning(text: str) -> object:
    """What a file means: its compiled machine without its source, or its diagnostic codes."""
    report = grammarc.check_text(text, "same.hgd")
    if report.ok:
        data = grammarc.compile_text(text, "same.hgd").to_data()
        data.pop("source")
        return data
    return sorted(d.code for d in report.diagnostics)


def assert_sound_formatting(text: str) -> str:
    once = format_text(text)
    assert format_text(once) == once, "not idempotent"
    assert comments(once) == comments(text)
    assert meaning(once) == meaning(text)
    return once


@pytest.mark.parametrize("spec", SPECS, ids=[p.stem for p in SPECS])
def test_specs_format_soundly_and_are_formatted(spec: Path) -> None:
    text = spec.read_text("utf-8")
    assert assert_sound_formatting(text) == text, f"run `grammarc fmt {spec.name}`"


@pytest.mark.parametrize("case", [g for g in GOLDEN if not g.stem.startswith(("e000", "e001"))],
                         ids=lambda p: p.stem)
def test_golden_inputs_with_semantic_errors_format_soundly(case: Path) -> None:
    assert_sound_formatting(case.read_text("utf-8"))


def test_canonical_layout() -> None:
    messy = ('machine   m\nsettings{rho=1 null_cost=0}\nstates a ,b\n'
             'primitive e1 "d" { action x cost 0.1 prior [ a = 0.5 , b=0.6 ]\n'
             'action longer cost 1/3 [a=1,b=1] }\n'
             'command go { start S  S -> e1 A [0.5] | A [0.5]  Abc -> e1 | eps }\n')
    assert format_text(messy) == (
        "machine m\n\n"
        "settings { rho = 1  null_cost = 0 }\n\n"
        "states a, b\n\n"
        'primitive e1 "d" {\n'
        "    action x      cost 0.1 prior [a=0.5, b=0.6]\n"
        "    action longer cost 1/3 [a=1, b=1]\n"
        "}\n\n"
        "command go {\n"
        "    start S\n"
        "    S   -> e1 A [0.5] | A [0.5]\n"
        "    Abc -> e1 | eps\n"
        "}\n")


def test_comments_stay_where_they_belong() -> None:
    text = ("# head\n\nmachine m # after m\n"
            "command go { # after brace\n"
            "  S -> e1 A [0.5] # first alternative\n"
            "     | A [0.5]\n"
            "  # before A\n\n"
            "  A -> e1 # middle of an alternative\n"
            "          e1\n"
            "  # before the end\n"
            "}\n# tail\n")
    assert format_text(text) == (
        "# head\n\n"
        "machine m  # after m\n\n"
        "command go {         # after brace\n"
        "    S -> e1 A [0.5]  # first alternative\n"
        "       | A    [0.5]\n"
        "    # before A\n\n"
        "    A -> e1  # middle of an alternative\n"
        "         e1\n"
        "    # before the end\n"
        "}\n"
        "# tail\n")


def test_long_productions_and_actions_are_broken() -> None:
    names = " ".join(f"e{i % 3 + 1}" for i in range(14))
    long_action = ("primitive e1 { action a cost 0.1 prior [s0=0.25, s1=0.25, s2=0.25, s3=0.25] "
                   "confidence [s0=10, s1=10, s2=10, s3=10] [s0=1, s1=1, s2=1, s3=1] }")
    text = ("states s0, s1, s2, s3\n" + long_action + "\n"
            "primitive e2 { action b cost 0.1 } primitive e3 { action c cost 0.1 }\n"
            f"command go {{ S -> {names} [0.5] | {names} e1 [0.5] }}\n")
    out = assert_sound_formatting(text)
    assert max(len(line) for line in out.splitlines()) <= WIDTH
    lines = out.splitlines()
    assert any(line.strip().startswith("| ") for line in lines)
    assert any(line.strip().startswith("confidence") or line.strip().startswith("[s0=1")
               for line in lines)


def test_crlf_and_bom_are_handled() -> None:
    text = "\ufeffcommand go {\r\n  S -> e1\r\n}\r\nprimitive e1 { action a cost 0 }\r\n"
    out = format_text(text)
    assert out.startswith("command go {\r\n") and "\n" not in out.replace("\r\n", "")
    assert format_text(out) == out


def test_syntax_errors_are_not_formatted() -> None:
    with pytest.raises(grammarc.GrammarcError, match="cannot format"):
        format_text("command go { S -> e1 ")


@st.composite
def machines(draw: st.DrawFn) -> str:
    """Random machines in random layouts, with comments and blank lines anywhere."""
    def gap() -> str:
        parts = draw(st.lists(st.sampled_from([" ", "  ", "\n", "\n\n", "\t", " # c\n",
                                               "\n# own line\n"]), min_size=1, max_size=3))
        return "".join(parts)

    n_prims = draw(st.integers(1, 3))
    states = draw(st.sampled_from([[], ["u"], ["u", "v"]]))
    out: list[str] = []
    if states:
        out += ["states", gap(), f"{states[0]}"]
        for s in states[1:]:
            out += [gap(), ",", gap(), s]
    for i in range(n_prims):
        out += [gap(), "primitive", gap(), f"p{i}", gap(), '"desc"' if draw(st.booleans()) else "",
                gap(), "{"]
        for a in range(draw(st.integers(1, 3))):
            out += [gap(), "action", gap(), f"a{i}_{a}", gap(), "cost", gap(),
                    draw(st.sampled_from(["0", "0.1", "1/3"]))]
            if draw(st.booleans()):
                out += [gap(), "prior", gap(), draw(st.sampled_from(["0.5", "[0.7]"]))]
        out += [gap(), "}"]
    out += [gap(), "command", gap(), "c", gap(), "{"]
    n_nts = draw(st.integers(1, 4))
    for x in range(n_nts):
        k = draw(st.integers(1, 3))
        weights = [draw(st.integers(1, 5)) for _ in range(k)]
        out += [gap(), f"N{x}", gap(), "->"]
        for j in range(k):
            if j:
                out += [gap(), "|"]
            syms = [f"p{draw(st.integers(0, n_prims - 1))}" for _ in range(draw(st.integers(0, 3)))]
            if draw(st.booleans()) and x + 1 < n_nts:
                syms.append(f"N{draw(st.integers(x + 1, n_nts - 1))}")
            for s in syms or [draw(st.sampled_from(["eps", "ε"]))]:
                out += [gap(), s]
            out += [gap(), f"[{Fraction(weights[j], sum(weights))}]"]
    out += [gap(), "}", gap()]
    return "".join(out)


@FAST
@given(machines())
def test_generated_machines_format_soundly(text: str) -> None:
    assert_sound_formatting(text)


def test_cli_check_lists_files_and_fails(tmp_path: Path) -> None:
    good = tmp_path / "good.hgd"
    good.write_text(format_text("primitive e1 { action a cost 0 } command go { S -> e1 }"))
    bad = tmp_path / "sub" / "bad.hgd"
    bad.parent.mkdir()
    bad.write_text("primitive e1 {action a cost 0}\ncommand go {S->e1}\n")
    status, out, _ = cli("fmt", "--check", str(tmp_path))
    assert status == 1
    assert out == f"would reformat {bad}\n"
    assert bad.read_text() == "primitive e1 {action a cost 0}\ncommand go {S->e1}\n"
    assert cli("fmt", "--check", str(good))[0] == 0


def test_cli_rewrites_in_place_and_diff_writes_nothing(tmp_path: Path) -> None:
    f = tmp_path / "m.hgd"
    f.write_text("command go {S->e1}\n")
    status, out, _ = cli("fmt", "--diff", str(f))
    assert status == 0 and "-command go {S->e1}" in out and "+    S -> e1" in out
    assert f.read_text() == "command go {S->e1}\n"
    status, _, err = cli("fmt", str(f))
    assert status == 0 and "reformatted" in err
    assert f.read_text() == "command go {\n    S -> e1\n}\n"
    assert cli("fmt", str(f))[2] == ""  # already formatted: nothing said


def test_cli_bad_input(tmp_path: Path) -> None:
    broken = tmp_path / "broken.hgd"
    broken.write_text("command go { S -> e1 ")
    status, _, err = cli("fmt", str(broken))
    assert status == 1 and "error[E001]" in err and "not formatted" in err
    assert broken.read_text() == "command go { S -> e1 "
    binary = tmp_path / "bin.hgd"
    binary.write_bytes(b"\x00\x01")
    assert cli("fmt", str(binary))[0] == 1
    status, _, err = cli("fmt", str(tmp_path / "missing.hgd"))
    assert status == 2 and re.search(r"cannot read .*missing\.hgd", err)
    empty = tmp_path / "empty"
    empty.mkdir()
    status, _, err = cli("fmt", str(empty))
    assert status == 2 and "no .hgd files" in err


def test_a_formatter_that_changed_a_token_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    """The formatter checks its result's tokens against the original's: a layout bug that
    changed one is an error, never a silently different file."""
    from grammarc import formatter
    from grammarc.source import Source

    text = "primitive e { action a cost 0.1 }\ncommand go { S -> e }\n"
    assert formatter.format_source(Source("x.hgd", text)).text is not None
    real = formatter._Formatter.run
    monkeypatch.setattr(formatter._Formatter, "run",
                        lambda self: real(self).replace("0.1", "0.2"))
    with pytest.raises(formatter.FormatError, match="changed the tokens"):
        formatter.format_source(Source("x.hgd", text))
