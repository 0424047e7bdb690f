"""The language server's knowledge of a document, without a server."""

from __future__ import annotations

from pathlib import Path

import pytest

from grammarc.lsp.analysis import Analysis, RenameError
from grammarc.lsp.positions import LineIndex

ROOT = Path(__file__).resolve().parents[2]
SPECS = sorted((ROOT / "specs").glob("*.hgd"))
TWO = ("states on, off\n"
       "settings { rho = 0.5 }\n"
       "primitive e1 { action a1 cost 0.2 prior [on=0.9, off=0.4] }\n"
       "primitive e2 { action a2 cost 0.4 }\n"
       "command go { start S  S -> e1 A [on=1, off=0] | e2 A [on=0, off=1]  A -> e1 }\n"
       "command back { S -> e2 }\n")


def at(a: Analysis, needle: str, delta: int = 0) -> int:
    return a.text.index(needle) + delta


@pytest.mark.parametrize("spec", SPECS, ids=[p.stem for p in SPECS])
def test_every_name_of_the_specs_is_indexed_and_hovers(spec: Path) -> None:
    a = Analysis.of(spec.read_text("utf-8"))
    assert a.report.ok
    for sym in a.symbols.values():
        assert sym.kind != "unknown"
        for start, end in sym.refs:
            assert a.text[start:end] == sym.name
            assert a.symbol_at(start) is sym
            shown = a.hover(start)
            assert shown is not None and f"`{sym.name}`" in shown[0]


def test_nonterminals_are_scoped_by_command() -> None:
    a = Analysis.of(TWO)
    s_go = a.symbol_at(at(a, "S  S ->"))
    s_back = a.symbol_at(at(a, "S -> e2 }"))
    assert s_go is not None and s_back is not None and s_go is not s_back
    assert len(s_go.refs) == 2 and s_go.decl == (at(a, "S -> e1"), at(a, "S -> e1") + 1)
    assert a.rename(at(a, "A ->"), "B") == sorted(s for s in a.symbol_at(at(a, "A ->")).refs)


def test_rename_refuses_what_changes_meaning() -> None:
    a = Analysis.of(TWO)
    for offset, new, message in [
        (at(a, "A ->"), "e2", "already a primitive"),
        (at(a, "A ->"), "S", "already a nonterminal of command `go`"),
        (at(a, "e1 {"), "on", "already a state"),
        (at(a, "e1 {"), "S", "already a nonterminal"),
        (at(a, "on,"), "a1", "already a action"),
        (at(a, "on,"), "command", "not a valid name"),
        (at(a, "on,"), "9x", "not a valid name"),
        (at(a, "go {"), "run", "a command"),
        (at(a, "rho"), "x", "only primitive tasks"),
    ]:
        with pytest.raises(RenameError, match=message):
            a.rename(offset, new)
    edits = a.rename(at(a, "on,"), "day")
    assert [a.text[s:e] for s, e in edits] == ["on"] * 4  # declared, a prior, two productions


def test_hover_values_per_state() -> None:
    a = Analysis.of(TWO)
    text, _ = a.hover(at(a, "a1 cost"))  # type: ignore[misc]
    assert "| on | 1 | 0.9 | 0 | 0.2 |" in text and "| off | 1 | 0.4 | 0 | 0.7 |" in text
    text, _ = a.hover(at(a, "[on=0, off=1]", 3))  # type: ignore[misc]
    assert "**state** `on`, 1 of 2 (the initial state)" in text
    text, _ = a.hover(at(a, "[on=1, off=0]"))  # type: ignore[misc]
    assert "**production** `S -> e1 A`" in text and "| off | 0 | 0.2 | 0.7 |" in text
    assert "rho` = 0.5 (default 1)" in a.hover(at(a, "rho"))[0]  # type: ignore[index]


def test_a_document_with_syntax_errors_still_has_names() -> None:
    a = Analysis.of("primitive e1 { action a1 cost 0.2 }\ncommand go { S -> e1 S | e1 \n")
    assert not a.report.ok and a.machine is None
    assert a.symbol_at(at(a, "e1 {")) is not None
    assert a.hover(at(a, "e1 {")) == ("**primitive** `e1`", (10, 12))
    assert [o.name for o in a.outline()] == ["e1"]


def test_unknown_symbols_are_found_but_not_defined() -> None:
    a = Analysis.of("primitive e1 { action a1 cost 0.2 }\ncommand go { S -> e9 | e9 e1 }\n")
    sym = a.symbol_at(at(a, "e9"))
    assert sym is not None and sym.kind == "unknown" and sym.decl is None and len(sym.refs) == 2
    assert "unknown symbol" in a.hover(at(a, "e9"))[0]  # type: ignore[index]


def test_completion_contexts() -> None:
    a = Analysis.of(TWO)
    labels = lambda off: [c.label for c in a.completions(off)]  # noqa: E731
    assert labels(at(a, "rho")) == ["rho", "null_reliability", "null_cost"]
    assert labels(at(a, "cost 0.2")) == ["action", "cost", "prior", "confidence"]
    assert labels(at(a, "on=0.9")) == ["on", "off"]
    assert labels(at(a, "S  S", 1)) == ["A", "S"]  # after `start`
    assert set(labels(at(a, "A [on=1"))) == {"A", "S", "e1", "e2", "start", "eps"}
    assert labels(at(a, "S -> e2 }")) == ["S", "e1", "e2", "start", "eps"]
    assert "command" in labels(0) and labels(at(a, "on,")) == []
    grab = Analysis.of((ROOT / "specs" / "grab_strut.hgd").read_text("utf-8"))
    after = grab.text.index("a32 cost")  # `action |a32` in primitive e3: a fresh action name
    assert [(c.label, c.kind) for c in grab.completions(after)] == [("a33", "action")]
    fresh = Analysis.of("primitive grip { action a cost 0.1 action }")
    assert [c.label for c in fresh.completions(len(fresh.text) - 1)] == ["a_grip"]


def test_utf16_positions_round_trip() -> None:
    text = "# 𝔸 ε\nprimitive e1 { action a1 cost 0.2 }\n"
    idx = LineIndex(text)
    for offset in range(len(text) + 1):
        line, col = idx.position(offset)
        assert idx.offset(line, col) == offset
    assert idx.position(text.index("ε")) == (0, 5)


def test_lsp_without_the_extra_says_how_to_install(monkeypatch: pytest.MonkeyPatch,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    import sys

    from grammarc.cli import main

    for name in [n for n in sys.modules if n.startswith(("pygls.", "grammarc.lsp.server"))]:
        monkeypatch.delitem(sys.modules, name)  # as if never imported
    monkeypatch.setitem(sys.modules, "pygls", None)  # and `import pygls` fails
    assert main(["lsp"]) == 2
    err = capsys.readouterr().err
    assert "needs the lsp extra" in err and "pip install 'grammarc[lsp]'" in err
