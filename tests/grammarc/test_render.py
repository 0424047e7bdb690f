"""Rendering many diagnostics: windows on long lines, repeats folded, a bound, JSON counts."""

from __future__ import annotations

import json

import pytest

import grammarc
from grammarc.cli import main
from grammarc.render import CONTEXT, LINE_WIDTH, REPEATS_SHOWN, Style, render_report

PRIM = "primitive e { action a cost 0.1 }\n"


def one_line(n: int) -> str:
    """n uses of one undefined name on one line."""
    return PRIM + "command go { S -> " + " | ".join(["e X"] * n) + " }\n"


def test_a_long_line_is_shown_as_a_window_around_the_span() -> None:
    names = " | ".join(f"e N{i}" for i in range(400))
    text = PRIM + "command go { S -> " + names + " | e Missing | " + names + "\n"
    text += "".join(f"N{i} -> e\n" for i in range(400)) + "}\n"
    report = grammarc.check_text(text, "long.hgd")
    assert len(report.errors) == 1
    out = render_report(report, Style(False)).splitlines()
    source_line, caret = out[1], out[2]
    assert source_line.startswith("2 | ...") and source_line.endswith("...")
    assert len(source_line) <= len("2 | ") + LINE_WIDTH + 6
    col = caret.index("^")
    assert caret[col:].strip() == "^" * len("Missing")
    assert source_line[col:col + len("Missing")] == "Missing"
    assert source_line.index("Missing") - len("2 | ...") == CONTEXT


def test_short_lines_are_shown_whole() -> None:
    report = grammarc.check_text(PRIM + "command go {\n\tS -> e\tX }\n", "t.hgd")
    out = render_report(report, Style(False)).splitlines()
    assert out[1] == "3 |     S -> e  X }"
    assert out[2] == "  |             ^"


def test_repeats_are_folded_into_a_count() -> None:
    n = 5000
    report = grammarc.check_text(one_line(n), "rep.hgd")
    assert len(report.errors) == n
    text = render_report(report, Style(False))
    assert text.count("error[E102]") == REPEATS_SHOWN
    assert f"= note: and {n - REPEATS_SHOWN:,} more like this (not shown; the last at line 2)" \
        in text
    assert text.splitlines()[-1] == f"rep.hgd: failed: {n:,} errors"
    assert len(text) < 10_000


def test_at_most_max_diagnostics_are_shown() -> None:
    text = PRIM + "command go {\n" + "".join(f"N{i} -> e X{i}\n" for i in range(300)) + "}\n"
    report = grammarc.check_text(text, "many.hgd")
    out = render_report(report, Style(False), max_diagnostics=10)
    assert out.count("error[E102]") == 10
    assert "... 290 more diagnostics not shown (at most 10 are; " in out
    assert render_report(report, Style(False)).count("error[E102]") == 300


def test_check_default_bound_and_json_counts(tmp_path: pytest.TempPathFactory,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "many.hgd"  # type: ignore[operator]
    f.write_text(PRIM + "command go {\n" + "".join(f"N{i} -> e X{i}\n" for i in range(300))
                 + "}\n", encoding="utf-8")
    assert main(["check", "--color", "never", str(f)]) == 1
    out = capsys.readouterr().out
    assert out.count("error[E102]") == 100 and "200 more diagnostics not shown" in out
    assert main(["check", "--max-diagnostics", "0", str(f)]) == 1
    assert capsys.readouterr().out.count("error[E102]") == 300
    assert main(["check", "--format", "json", str(f)]) == 1
    full = json.loads(capsys.readouterr().out)
    assert len(full["diagnostics"]) == 300 and full["omitted"] == 0
    assert full["counts"] == {"error": 300, "warning": 0, "note": 0}
    assert main(["check", "--format", "json", "--max-diagnostics", "7", str(f)]) == 1
    some = json.loads(capsys.readouterr().out)
    assert len(some["diagnostics"]) == 7 and some["omitted"] == 293
    assert some["counts"]["error"] == 300


def test_render_is_linear_in_the_diagnostics_not_in_the_line() -> None:
    """16,000 uses of one undefined name on one line: the output stays small when every
    diagnostic is shown (each echoes a window, not the whole line)."""
    report = grammarc.check_text(one_line(16_000), "line.hgd")
    out = render_report(report, Style(False), max_diagnostics=0)
    assert len(out) < 2_000
    unfolded = "\n".join(grammarc.render.render_diagnostic(d, report.source, Style(False))
                         for d in report.errors[:2000])
    assert len(unfolded) < 2000 * 600
