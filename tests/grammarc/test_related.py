"""Related spans: each diagnostic that concerns several places points at all of them."""

from __future__ import annotations

import grammarc
from grammarc.diagnostics import Diagnostic


def one(text: str, code: str) -> tuple[Diagnostic, list[tuple[str, str]]]:
    report = grammarc.check_text(text)
    (d,) = [x for x in report.diagnostics if x.code == code]
    return d, [(text[r.span.start:r.span.end], r.message) for r in d.related]


PRIMS = "primitive e1 { action a1 cost 0.1 } primitive e2 { action a2 cost 0.1 }\n"


def test_duplicate_points_at_the_first_declaration() -> None:
    text = "states on, off\nprimitive off { action a cost 0 }\ncommand go { S -> off }\n"
    d, related = one(text, "E101")
    assert text[d.span.start:d.span.end] == "off"
    assert d.span.start == text.index("off {")
    assert related == [("off", "declared here as a state")]
    assert d.related[0].span.start == text.index("off\n")


def test_improper_subset_lists_every_member_with_its_value() -> None:
    text = PRIMS + "command go { S -> e1 [0.5] | e2 [0.3] | e1 e2 [0.1] }\n"
    _, related = one(text, "E401")
    assert related == [("e1 [0.5]", "p = 0.5"), ("e2 [0.3]", "p = 0.3"),
                       ("e1 e2 [0.1]", "p = 0.1")]


def test_ambiguity_shows_both_derivations_from_where_they_part() -> None:
    text = PRIMS + "command go { S -> e1 A | e1 B  A -> e2  B -> e2 }\n"
    d, related = one(text, "W601")
    assert text[d.span.start:d.span.end] == "e1 A"
    assert related == [("e2", "derivation 1, step 2"),
                       ("e1 B", "derivation 2, step 1: here the derivations part"),
                       ("e2", "derivation 2, step 2")]
    assert [r.span.start for r in d.related] == [text.index("e2  B"), text.index("e1 B"),
                                                 text.index("e2 }")]


def test_cycle_shows_the_alternative_that_closes_it() -> None:
    text = PRIMS + "command go { S -> e1 A  A -> e2 S | e2 }\n"
    d, related = one(text, "W503")
    assert text[d.span.start:d.span.end] == "e1 A"  # the caret: where the loop starts
    assert related == [("e2 S", "closes the cycle back to `S`")]


def test_a_primitive_without_actions_shows_the_use_that_needs_it() -> None:
    text = "primitive e1 { }\nprimitive e2 { action a cost 0 }\ncommand go { S -> e2 e1 }\n"
    d, related = one(text, "E107")
    assert related == [("e1", "used here, so it needs an action")]
    assert d.related[0].span.start == text.index("e1 }")

