"""Property-based tests: no input makes grammarc raise, and what it says is well-formed."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

from hlsa import Machine
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import grammarc
from grammarc.diagnostics import CODES

ROOT = Path(__file__).resolve().parents[2]
SPEC_TEXTS = [p.read_text("utf-8") for p in sorted((ROOT / "specs").glob("*.hgd"))]
FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

TOKENS = ["primitive", "action", "cost", "prior", "confidence", "command", "start", "states",
          "settings", "machine", "eps", "ε", "->", "|", "{", "}", "[", "]", "=", ",", "0.5",
          "1/3", "-1", "S", "A", "e1", "a1", "x", '"d"', "#c\n", "\n", " ", "[0.5]", "[s=1]"]


def well_formed(report: grammarc.Report) -> None:
    text = report.source.text
    for d in report.diagnostics:
        assert d.code in CODES
        assert 0 <= d.span.start <= d.span.end <= len(text) + 1
        j = d.to_json(report.source)
        assert j["line"] >= 1 and j["column"] >= 1
        assert (j["end_line"], j["end_column"]) >= (j["line"], j["column"])
        assert d.message
    if report.ok:
        assert report.summary is not None


@FAST
@given(st.text(max_size=300))
def test_random_text_never_raises(text: str) -> None:
    well_formed(grammarc.check_text(text))


@FAST
@given(st.binary(max_size=300))
def test_random_bytes_never_raise(data: bytes) -> None:
    well_formed(grammarc.check_bytes(data))


@FAST
@given(st.lists(st.sampled_from(TOKENS), max_size=60))
def test_token_soup_never_raises(tokens: list[str]) -> None:
    well_formed(grammarc.check_text(" ".join(tokens)))


@FAST
@given(st.sampled_from(SPEC_TEXTS), st.data())
def test_mutated_specs_never_raise(text: str, data: st.DataObject) -> None:
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(text)))
        op = data.draw(st.sampled_from(["delete", "insert", "replace", "duplicate"]))
        if op == "delete":
            j = data.draw(st.integers(i, min(len(text), i + 20)))
            text = text[:i] + text[j:]
        elif op == "insert":
            text = text[:i] + data.draw(st.sampled_from(TOKENS)) + text[i:]
        elif op == "replace":
            text = text[:i] + data.draw(st.text(max_size=3)) + text[i + 1:]
        else:
            j = data.draw(st.integers(i, min(len(text), i + 80)))
            text = text[:j] + text[i:j] + text[j:]
    report = grammarc.check_text(text)
    well_formed(report)
    if report.ok:
        m = grammarc.compile_text(text)
        assert Machine.loads(m.to_json()) == m


@st.composite
def machines(draw: st.DrawFn) -> str:
    """Random sound-looking regular grammars with exact probabilities."""
    n_prims = draw(st.integers(1, 4))
    n_nts = draw(st.integers(1, 5))
    states = draw(st.sampled_from([[], ["u"], ["u", "v"]]))
    out = [f"states {', '.join(states)}"] if states else []
    for i in range(n_prims):
        cost = draw(st.sampled_from(["0", "0.1", "1/3"]))
        out.append(f"primitive p{i} {{ action a{i} cost {cost} action b{i} cost 0.2 }}")
    out.append("command c {")
    for x in range(n_nts):
        k = draw(st.integers(1, 3))
        weights = [draw(st.integers(1, 5)) for _ in range(k)]
        total = sum(weights)
        alts = []
        for j in range(k):
            syms = [f"p{draw(st.integers(0, n_prims - 1))}" for _ in range(draw(st.integers(0, 2)))]
            if draw(st.booleans()) and x + 1 < n_nts:
                syms.append(f"N{draw(st.integers(x + 1, n_nts - 1))}")
            alts.append(f"{' '.join(syms) or 'ε'} [{Fraction(weights[j], total)}]")
        out.append(f"  N{x} -> " + " | ".join(alts))
    out.append("}")
    return "\n".join(out)


@FAST
@given(machines())
def test_generated_acyclic_machines_compile_and_round_trip(text: str) -> None:
    report = grammarc.check_text(text)
    well_formed(report)
    assert not [d for d in report.errors if d.code in ("E401", "E502", "E501")], text
    if report.ok:
        m = grammarc.compile_text(text)
        again = Machine.loads(m.to_json())
        assert again == m
        for nt in m.command().nonterminals:
            for s in range(len(m.states)):
                assert abs(sum(p.probability[s] for p in nt.productions) - 1) < 1e-12
