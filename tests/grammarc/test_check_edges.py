"""Checks at the edges: what compile refuses, many states, tiny leaks, big subsets."""

from __future__ import annotations

from fractions import Fraction

import pytest

import grammarc
from grammarc.checks.termination import termination_probabilities

PRIM = "primitive e { action a cost 0.1 } primitive f { action b cost 0.1 }\n"


def codes(text: str) -> list[str]:
    return [d.code for d in grammarc.check_text(text).diagnostics]


def test_a_command_declared_twice_is_e101_not_a_crash() -> None:
    text = "primitive e { action a cost 1 }  command go { S -> e }  command go { S -> e T  T -> e }"
    report = grammarc.check_text(text)
    assert [d.code for d in report.errors] == ["E101"]


@pytest.mark.parametrize("text", [
    "primitive e { action a cost 1 }  command nominal { S -> e }",
    "primitive e { action nominal cost 1 }  command go { S -> e }",
    "primitive nominal { action a cost 1 }  command go { S -> nominal }",
])
def test_the_implicit_state_is_a_name_like_the_others(text: str) -> None:
    report = grammarc.check_text(text)
    assert [d.code for d in report.errors] == ["E101"]
    assert "the one state `nominal`" in report.errors[0].message
    with pytest.raises(grammarc.CompileError):
        grammarc.compile_text(text)


def test_declared_states_free_the_name_nominal() -> None:
    text = "states on, off  primitive e { action nominal cost 1 }  command go { S -> e }"
    assert grammarc.check_text(text).ok
    grammarc.compile_text(text)


def leaky_cycle(n: int, leak: str) -> str:
    """X0 -> ... -> X0 around a cycle of n; X0 leaks `leak`: a quarter ends, the rest is
    trapped; every 7th node also goes back to X0."""
    lk = Fraction(leak)
    lines = [PRIM, "command go {"]
    for i in range(n):
        nxt = f"X{(i + 1) % n}"
        if i == 0:
            lines.append(f"  X0 -> e {nxt} [{1 - lk}] | e [{lk / 4}] | e T [{3 * lk / 4}]")
        elif i % 7 == 3:
            lines.append(f"  X{i} -> e {nxt} [1/2] | e X0 [1/2]")
        else:
            lines.append(f"  X{i} -> e {nxt}")
    lines += ["  T -> e T", "}"]
    return "\n".join(lines)


@pytest.mark.parametrize("n", [1, 2, 61, 500])
@pytest.mark.parametrize("leak", ["1/2", "1e-6", "1e-12"])
def test_termination_probability_of_a_slowly_leaking_cycle(n: int, leak: str) -> None:
    report = grammarc.check_text(leaky_cycle(n, leak))
    e502 = [d for d in report.errors if d.code == "E502"]
    assert len(e502) == 1 and "terminates with probability 0.25, not 1" in e502[0].message
    assert report.machine is not None
    t = termination_probabilities(report.machine.commands[0], 0)
    assert t[0] == pytest.approx(0.25, rel=1e-9)


def test_many_states_with_values_written_once_are_analysed_once() -> None:
    n = 3000
    states = ", ".join(f"s{i}" for i in range(n))
    text = (f"states {states}\n" + PRIM + "command go {\n  S -> e T [1/2] | f [1/2]\n"
            "  T -> e T\n}\n")
    report = grammarc.check_text(text)
    e501 = [d for d in report.errors if d.code == "E501"]
    e502 = [d for d in report.errors if d.code == "E502"]
    assert len(e501) == 1 and " in state" not in e501[0].message  # every state: unnamed
    assert len(e502) == 1 and "in states `s0`, `s1`, `s2`, `s3`, `s4` and 2,995 more" \
        in e502[0].message
    assert "probability 0.5" in e502[0].message


def test_state_classes_split_where_values_differ() -> None:
    text = ("states a, b, c, d\n" + PRIM + "command go {\n"
            "  S -> e T [a=0.5, b=0, c=0.5, d=0] | f [a=0.5, b=1, c=0.5, d=1]\n"
            "  T -> e T\n}\n")
    report = grammarc.check_text(text)
    (e502,) = [d for d in report.errors if d.code == "E502"]
    assert "in states `a`, `c`:" in e502.message
    (e501,) = [d for d in report.errors if d.code == "E501"]
    assert "in states `a`, `c`:" in e501.message


def test_e104_names_a_few_missing_states_and_counts_the_rest() -> None:
    n = 2000
    states = ", ".join(f"s{i}" for i in range(n))
    text = f"states {states}\n" + PRIM + "command go { S -> e [s7=1] }\n"
    (d,) = grammarc.check_text(text).errors
    assert d.code == "E104"
    assert d.message.endswith("misses states `s0`, `s1`, `s2`, `s3`, `s4` and 1,994 more")
    assert d.hint == ("a per-state value names every state exactly once: "
                      "[s0=..., s1=..., s2=..., s3=..., s4=..., ...] (2,000 states)")
    assert len(d.message) + len(d.hint) < 300


def test_e104_unknown_state_hint_is_bounded() -> None:
    n = 2000
    states = ", ".join(f"s{i}" for i in range(n))
    text = f"states {states}\n" + PRIM + "command go { S -> e [zz=1] }\n"
    unknown = next(d for d in grammarc.check_text(text).errors if "unknown state" in d.message)
    assert unknown.hint is not None and len(unknown.hint) < 200


def test_a_subset_of_many_distinct_denominators_is_exact() -> None:
    n = 3000
    values = [Fraction(1, k * (k + 1)) for k in range(1, n)] + [Fraction(1, n)]
    assert sum(values) == 1
    alts = " | ".join(f"e [{v}]" for v in values[:-1]) + f" | f [{values[-1]}]"
    assert codes(PRIM + f"command go {{ S -> {alts} }}") == ["W601"]
    alts = alts.replace(f"[{values[-1]}]", f"[1/{n + 1}]")
    report = grammarc.check_text(PRIM + f"command go {{ S -> {alts} }}")
    (d,) = report.errors
    assert d.code == "E401" and d.hint is not None and d.hint.endswith("and 2,980 more")


def test_identical_alternatives_are_ambiguous_at_once() -> None:
    text = PRIM + "command go { S -> e | " + " | ".join(["ε"] * 5000) + " }"
    report = grammarc.check_text(text, ambiguity_budget=1000)
    (w,) = [d for d in report.diagnostics if d.code in ("W601", "N601")]
    assert w.code == "W601" and w.hint == "the production `S -> ε` is written twice"


def test_the_ambiguity_budget_counts_every_state_made() -> None:
    n = 3000
    text = (PRIM + "command go { S -> " + " | ".join(f"e X{i}" for i in range(n)) + "\n"
            + "\n".join(f"X{i} -> f" for i in range(n)) + " }")
    report = grammarc.check_text(text, ambiguity_budget=100)
    assert [d.code for d in report.diagnostics if d.code in ("W601", "N601")] == ["N601"]


def test_many_syntax_errors_each_on_its_line() -> None:
    text = PRIM + "command c { S -> e ] }\n" * 3000
    report = grammarc.check_text(text)
    assert len(report.errors) == 3000
    assert [d.to_json(report.source)["line"] for d in report.errors[-2:]] == [3000, 3001]
