"""Reading text: line ends (CR, LF, CRLF), a byte-order mark, NUL bytes, lone surrogates."""

from __future__ import annotations

import pytest

import grammarc
from grammarc.render import Style, render_report

GOOD = "primitive e { action a cost 0.1 }\ncommand go {\n  S -> e X\n}\n"


def positions(report: grammarc.Report) -> list[tuple[int, int]]:
    return [(j["line"], j["column"]) for j in
            (d.to_json(report.source) for d in report.diagnostics)]


@pytest.mark.parametrize("newline", ["\n", "\r\n", "\r"], ids=["LF", "CRLF", "CR"])
def test_every_line_end_counts(newline: str) -> None:
    data = GOOD.replace("\n", newline).encode()
    report = grammarc.check_bytes(data, "x.hgd")
    assert positions(report) == [(3, 10)]
    text = render_report(report, Style(False))
    assert "3 |   S -> e X\n" in text and "\r" not in text


def test_a_comment_ends_at_a_lone_cr() -> None:
    data = b"primitive e { action a cost 0.1 } # a comment\rcommand go { S -> e }\r"
    report = grammarc.check_bytes(data, "x.hgd")
    assert report.ok, [d.message for d in report.diagnostics]
    assert grammarc.check_text(data.decode()).ok


def test_mixed_line_ends() -> None:
    data = b"primitive e { action a cost 0.1 }\r\ncommand go {\r  S -> e\n  T -> e Y\r\n}"
    assert positions(grammarc.check_bytes(data)) == [(4, 10)]


def test_a_byte_order_mark_moves_nothing() -> None:
    data = b"\xef\xbb\xbf" + GOOD.replace("\n", " ").encode()
    report = grammarc.check_bytes(data, "bom.hgd")
    (d,) = report.diagnostics
    line, col = report.source.position(d.span.start)
    assert (line, col) == (1, GOOD.replace("\n", " ").index("X") + 1)
    text = render_report(report, Style(False))
    assert "1 | primitive e {" in text and "\ufeff" not in text


def test_a_nul_byte_far_into_the_file_is_on_its_own_line() -> None:
    data = b"# a comment line, long enough to pass 1 MiB\n" * 40_001 + b"\x00"
    report = grammarc.check_bytes(data, "nul.hgd")
    (d,) = report.diagnostics
    assert d.code == "E000"
    assert d.to_json(report.source)["line"] == 40_002


def test_not_utf8_points_at_the_byte_far_into_the_file() -> None:
    data = b"# a comment line\n" * 70_000 + b"# \xff\n"
    report = grammarc.check_bytes(data, "latin.hgd")
    (d,) = report.diagnostics
    assert d.code == "E000"
    assert (d.to_json(report.source)["line"], d.to_json(report.source)["column"]) == (70_001, 3)


def test_a_lone_surrogate_is_not_unicode_text() -> None:
    text = GOOD.replace("S -> e X", "S -> e") + '# "\ud800"\n'
    report = grammarc.check_text(text)
    assert [d.code for d in report.diagnostics] == ["E000"]
    assert report.diagnostics[0].to_json(report.source)["line"] == 5
    render_report(report, Style(False)).encode("utf-8")  # printable
    with pytest.raises(grammarc.CompileError):
        grammarc.compile_text(text)
