"""The analyses: exact properness, termination probabilities, cycles, ambiguity, counts."""

from __future__ import annotations

import pytest

from grammarc import check_text
from grammarc.checks.termination import termination_probabilities

PRIMS = "primitive a { action xa cost 0.1 } primitive b { action xb cost 0.1 } "


def codes(text: str) -> list[str]:
    return [d.code for d in check_text(PRIMS + text).diagnostics]


def test_exactly_proper_decimals_and_fractions() -> None:
    assert codes("command c { S -> a [0.1] | b [0.2] | a a [0.7] }") == []
    assert codes("command c { S -> a [1/3] | b [1/3] | a a [1/3] }") == []
    assert codes("command c { S -> a [0.3333333333] | b [0.3333333333] | a a [0.3333333334] }") \
        == []
    assert codes("command c { S -> a [0.3333333333] | b [0.3333333333] | a a [0.3333333333] }") \
        == ["E401"]


def test_uniform_when_omitted() -> None:
    report = check_text(PRIMS + "command c { S -> a | b | a b }")
    assert report.ok and report.machine is not None
    probs = [p.probability for p in report.machine.commands[0].productions]
    assert all(v == (pytest.approx(1 / 3),) for v in probs)


def test_termination_probability_of_a_trap() -> None:
    report = check_text(PRIMS + "command c { S -> a S [0.5] | b [0.25] | a T [0.25]  T -> b T }")
    assert [d.code for d in report.errors] == ["E502", "E501"]
    e502 = report.errors[0]
    assert "probability 0.5," in e502.message and "`T`" in (e502.hint or "")
    assert report.machine is not None
    t = termination_probabilities(report.machine.commands[0], 0)
    assert t == pytest.approx([0.5, 0.0])


def test_termination_in_a_larger_component() -> None:
    # S <-> U loop, each with an exit to a trap; t solves a 2x2 system.
    text = ("command c { S -> a U [0.5] | b [0.3] | a T [0.2]  U -> a S [0.6] | b [0.2] | "
            "b T [0.2]  T -> a T }")
    report = check_text(PRIMS + text)
    assert report.machine is not None
    t = termination_probabilities(report.machine.commands[0], 0)
    # t_S = 0.3 + 0.5 t_U, t_U = 0.2 + 0.6 t_S  =>  t_S = 0.4 / 0.7
    assert t[0] == pytest.approx(0.4 / 0.7)
    assert t[1] == pytest.approx(0.2 + 0.6 * 0.4 / 0.7)


def test_consistent_cycle_is_only_a_warning() -> None:
    assert codes("command c { S -> a S [0.99] | b [0.01] }") == ["W503"]


def test_per_state_inconsistency() -> None:
    report = check_text("states d, n " + PRIMS + "command c { S -> a S [d=0.5, n=1] | b [d=0.5, "
                        "n=0] }")
    e502 = [d for d in report.errors if d.code == "E502"]
    assert len(e502) == 1 and "state `n`" in e502[0].message


def test_ambiguity_shortest_witness() -> None:
    report = check_text(PRIMS + "command c { S -> a S | a T | b  T -> a T | b }")
    w = [d for d in report.diagnostics if d.code == "W601"]
    assert len(w) == 1
    assert "the task `a b`" in w[0].message
    assert report.summary is not None
    assert report.summary["commands"][0]["ambiguity"] == "ambiguous"


def test_unambiguous_with_shared_prefixes() -> None:
    # Both alternatives start with `a`, but the tasks differ: not ambiguous.
    report = check_text(PRIMS + "command c { S -> a a B | a B  B -> b }")
    assert report.summary is not None
    assert report.summary["commands"][0]["ambiguity"] == "unambiguous"
    assert report.summary["commands"][0]["tasks"] == 2


def test_ambiguity_through_multi_terminal_and_unit_productions() -> None:
    report = check_text(PRIMS + "command c { S -> a b | A  A -> B  B -> a C  C -> b }")
    w = [d for d in report.diagnostics if d.code == "W601"]
    assert len(w) == 1 and "`a b`" in w[0].message
    assert "S -> a b" in (w[0].hint or "") and "S -> A, A -> B, B -> a C, C -> b" in (w[0].hint
                                                                                      or "")


def test_ambiguity_budget_gives_a_note() -> None:
    report = check_text(PRIMS + "command c { S -> a S | a T | b  T -> a T | b }",
                        ambiguity_budget=3)
    assert [d.code for d in report.diagnostics if d.code.startswith(("N", "W6"))] == ["N601"]
    assert report.ok


def test_task_count_and_infinite() -> None:
    report = check_text(PRIMS + "command c { S -> a A | b A  A -> a B | b B | B  B -> a | b }"
                        " command d { S -> a S | b }")
    assert report.summary is not None
    counts = {c["name"]: c["tasks"] for c in report.summary["commands"]}
    assert counts == {"c": 12, "d": "infinite"}


def test_cycle_only_through_zero_probability_is_still_reported() -> None:
    # The loop has probability 0 now, but learning can raise it.
    assert "W503" in codes("command c { S -> a S [0] | b [1] }")


def test_large_grammar_checks_and_is_consistent() -> None:
    n = 2000
    lines = [f"N{i} -> a N{i + 1} [0.5] | b [0.5]" for i in range(n)] + [f"N{n} -> a"]
    report = check_text(PRIMS + "command c {\n" + "\n".join(lines) + "\n}")
    assert report.ok and report.summary is not None
    assert report.summary["commands"][0]["productions"] == 2 * n + 1
    assert report.summary["commands"][0]["tasks"] == n + 1
