"""E401: every subset of productions, and every primitive's actions, sums to exactly 1."""

from __future__ import annotations

from fractions import Fraction
from math import lcm

from ..diagnostics import Related
from ..numbers import format_exact
from ..source import Span
from .context import Context

__all__ = ["check_proper"]


def check_proper(ctx: Context) -> None:
    """Report subsets whose probabilities do not sum to 1, in rational arithmetic, per state."""
    m = ctx.machine
    for prim in m.primitives:
        if not prim.probabilities_valid or len(prim.actions) == 0:
            continue
        if all(a.probability is None for a in prim.actions):
            continue  # uniform
        per_state = [a.probability for a in prim.actions if a.probability is not None]
        places = [a.decl.probability.span if a.decl.probability is not None else a.decl.name.span
                  for a in prim.actions]
        _report(ctx, f"the action probabilities of primitive task `{prim.name}`",
                prim.decl.name.span, _improper_states(per_state, len(m.states)), per_state,
                [a.name for a in prim.actions], places, "q")
    for cmd in m.commands:
        for nt in cmd.nonterminals:
            if nt.id not in cmd.valid_subsets:
                continue
            prods = [cmd.productions[i] for i in nt.productions]
            if all(p.alt.probability is None for p in prods):
                continue  # uniform
            per_state = [p.probability for p in prods]
            bad = _improper_states(per_state, len(m.states))
            if bad:
                _report(ctx, f"the probabilities of the productions of `{nt.name}`", nt.decl.span,
                        bad, per_state, [cmd.text(p, m.primitives) for p in prods],
                        [p.alt.span for p in prods], "p")
                cmd.valid_subsets.discard(nt.id)
                cmd.broken = True


def _improper_states(per_state: list[tuple[Fraction, ...]], n: int) -> list[int]:
    bad = []
    for s in range(n):
        if not sums_to_one([v[s] for v in per_state]):
            bad.append(s)
    return bad


def sums_to_one(values: list[Fraction]) -> bool:
    """Exactly whether the values sum to 1 (integer arithmetic over a common denominator).

    >>> sums_to_one([Fraction(1, 10), Fraction(2, 10), Fraction(7, 10)])
    True
    >>> sums_to_one([Fraction(1, 3)] * 3), sums_to_one([Fraction(1, 2), Fraction(1, 3)])
    (True, False)
    >>> sums_to_one([Fraction(1, 2), Fraction(1, 4), Fraction(1, 4)])
    True
    """
    common = lcm(*[v.denominator for v in values])
    return sum(v.numerator * (common // v.denominator) for v in values) == common


def _report(ctx: Context, what: str, span: Span, bad: list[int],
            per_state: list[tuple[Fraction, ...]], labels: list[str], places: list[Span],
            symbol: str) -> None:
    """One E401 per distinct set of values, naming the states that have it; every member
    of the subset is a related place, labelled with its value."""
    groups: dict[tuple[Fraction, ...], list[int]] = {}
    for s in bad:
        groups.setdefault(tuple(v[s] for v in per_state), []).append(s)
    n = len(ctx.machine.states)
    for values, states in groups.items():
        total = sum(values, Fraction(0))
        where = f" in {ctx.state_list(states)}" if len(states) < n else ""
        if total == 0:
            hint = "at least one of them must be positive"
        else:
            shown = ", ".join(f"{lab} [{format_exact(v / total)}]"
                              for lab, v in zip(labels, values, strict=True))
            hint = f"normalised, they would be: {shown}"
        members = [Related(place, f"{symbol} = {format_exact(v)}")
                   for place, v in zip(places, values, strict=True)]
        ctx.sink.add("E401", f"not proper: {what} sum to {format_exact(total)}{where}, not 1",
                     span, hint, members)
