"""The parser: layout, numbers, per-state values, escapes, spans, recovery."""

from __future__ import annotations

from fractions import Fraction

from grammarc import ast
from grammarc.parser import parse_text


def productions(text: str) -> dict[str, list[tuple[list[str], object]]]:
    _src, tree, sink = parse_text(text)
    assert not sink.items, [d.message for d in sink.items]
    cmd = next(i for i in tree.items if isinstance(i, ast.CommandDecl))
    out: dict[str, list[tuple[list[str], object]]] = {}
    for p in cmd.productions:
        for alt in p.alternatives:
            prob = alt.probability
            value = None
            if prob is not None:
                value = prob.single.value if prob.single else {n.text: v.value
                                                                for n, v in prob.per_state}
            out.setdefault(p.premise.text, []).append(([s.text for s in alt.symbols], value))
    return out


def test_whitespace_insensitive_layout() -> None:
    got = productions("command c { X -> a Y | b Y  Y -> a | b | eps }")
    assert got == {"X": [(["a", "Y"], None), (["b", "Y"], None)],
                   "Y": [(["a"], None), (["b"], None), ([], None)]}


def test_productions_across_lines_with_comments() -> None:
    text = """command c {
        S -> e3 A [0.5]   # a comment | with a bar [and brackets]
           | A            # another
             [0.5]
        A -> e4
             e1 B [1.0]
        B ->              # empty first alternative
           | e2 [0]
    }"""
    got = productions(text)
    assert got["S"] == [(["e3", "A"], Fraction(1, 2)), (["A"], Fraction(1, 2))]
    assert got["A"] == [(["e4", "e1", "B"], Fraction(1))]
    assert got["B"] == [([], None), (["e2"], Fraction(0))]


def test_null_string_spellings() -> None:
    got = productions("command c { S -> ε [0.5] | eps [0.25] | [0.25] }")
    assert got["S"] == [([], Fraction(1, 2)), ([], Fraction(1, 4)), ([], Fraction(1, 4))]


def test_exact_numbers() -> None:
    got = productions("command c { S -> a [1/3] | b [.25] | c [1e-1] | d [2.5e-1/1.5] }")
    assert [v for _, v in got["S"]] == [Fraction(1, 3), Fraction(1, 4), Fraction(1, 10),
                                        Fraction(1, 6)]


def test_per_state_values_with_layout() -> None:
    got = productions("command c { S -> a [ on = 0.9 ,\n off=0.1, ] | b [on=0.1,off=0.9] }")
    assert got["S"][0][1] == {"on": Fraction(9, 10), "off": Fraction(1, 10)}
    assert got["S"][1][1] == {"on": Fraction(1, 10), "off": Fraction(9, 10)}


def test_string_escapes() -> None:
    _, tree, sink = parse_text(r'primitive e1 "say \"hi\" \\ bye" { action a cost 0 }')
    assert not sink.items
    prim = tree.items[0]
    assert isinstance(prim, ast.PrimitiveDecl) and prim.description is not None
    assert prim.description.value == 'say "hi" \\ bye'


def test_action_attributes_in_any_order() -> None:
    _, tree, sink = parse_text("primitive e { action a cost 0.5 [0.5] confidence 3 prior 0.9 "
                               "action b cost 0.1 prior [0.2] [0.5] }")
    assert not sink.items
    prim = tree.items[0]
    assert isinstance(prim, ast.PrimitiveDecl)
    a, b = prim.actions
    assert a.confidence is not None and a.confidence.value == 3
    assert isinstance(a.prior, ast.Number) and a.prior.value == Fraction(9, 10)
    assert a.probability is not None and a.probability.single is not None
    assert isinstance(b.prior, ast.Values)


def test_spans_point_at_the_text() -> None:
    text = "primitive e1 { action a cost 0.1 }\ncommand go {\n  S -> e1 A [0.5] | e1 [0.5]\n" \
           "  A -> e1\n}"
    src, tree, _ = parse_text(text)
    cmd = tree.items[1]
    assert isinstance(cmd, ast.CommandDecl)
    s = cmd.productions[0]
    assert src.snippet(s.premise.span) == "S"
    assert [src.snippet(x.span) for x in s.alternatives[0].symbols] == ["e1", "A"]
    assert src.snippet(s.alternatives[0].span) == "e1 A [0.5]"
    assert src.snippet(s.alternatives[1].span) == "e1 [0.5]"
    assert src.position(s.alternatives[1].start) == (3, 21)


def test_recovery_reports_each_item() -> None:
    text = ("primitive a { action x cost } primitive b { action y cost 0.1 }\n"
            "command c { S -> b [0.5 } command d { S -> b }")
    _, tree, sink = parse_text(text)
    assert [d.code for d in sink.items] == ["E001", "E001"]
    names = [i.name.text for i in tree.items if hasattr(i, "name")]
    assert "b" in names and "d" in names


def test_keyword_as_premise_is_a_syntax_error() -> None:
    _, _, sink = parse_text("command c { start -> a }")
    assert [d.code for d in sink.items] == ["E001"]
    assert "expected a name" in sink.items[0].message
