"""E401: every subset of productions, and every primitive's actions, sums to exactly 1.

Sums are exact, in integers: values with one denominator are added first, then
the distinct denominators are combined in a balanced tree without reducing
(no gcd), so a subset of thousands of different denominators costs time near
linear in its digits. Values written once (`Same`) are summed once for every
state; only values written per state are added per state.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from fractions import Fraction

from ..diagnostics import Related
from ..ir import PerState, Same
from ..numbers import format_exact
from ..source import Span
from .context import Context

__all__ = ["check_proper", "exact_sum", "sums_to_one"]

#: Values listed at most in the hint of one E401.
_SHOWN = 20
#: Beyond this many bits, a sum is shown in floating point (reducing it would cost more).
_EXACT_BITS = 4096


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
        _check_group(ctx, f"the action probabilities of primitive task `{prim.name}`",
                     prim.decl.name.span, per_state, [a.name for a in prim.actions], places, "q")
    for cmd in m.commands:
        for nt in cmd.nonterminals:
            if nt.id not in cmd.valid_subsets:
                continue
            prods = [cmd.productions[i] for i in nt.productions]
            if all(p.alt.probability is None for p in prods):
                continue  # uniform
            proper = _check_group(ctx, f"the probabilities of the productions of `{nt.name}`",
                                  nt.decl.span, [p.probability for p in prods],
                                  [cmd.text(p, m.primitives) for p in prods],
                                  [p.alt.span for p in prods], "p")
            if not proper:
                cmd.valid_subsets.discard(nt.id)
                cmd.broken = True


def exact_sum(values: Iterable[Fraction]) -> tuple[int, int]:
    """The sum of `values` as a numerator and a positive denominator, not reduced.

    >>> exact_sum([Fraction(1, 3), Fraction(1, 3), Fraction(1, 6), Fraction(1, 6)])
    (18, 18)
    """
    by_den: dict[int, int] = {}
    for v in values:
        by_den[v.denominator] = by_den.get(v.denominator, 0) + v.numerator
    items = [(num, den) for den, num in by_den.items()]
    while len(items) > 1:
        paired = [(a * d + c * b, b * d) for (a, b), (c, d) in zip(items[::2], items[1::2],
                                                                     strict=False)]
        if len(items) % 2:
            paired.append(items[-1])
        items = paired
    return items[0] if items else (0, 1)


def sums_to_one(values: Iterable[Fraction]) -> bool:
    """Exactly whether the values sum to 1.

    >>> sums_to_one([Fraction(1, 10), Fraction(2, 10), Fraction(7, 10)])
    True
    >>> sums_to_one([Fraction(1, 3)] * 3), sums_to_one([Fraction(1, 2), Fraction(1, 3)])
    (True, False)
    >>> sums_to_one([Fraction(1, 2), Fraction(1, 4), Fraction(1, 4)])
    True
    """
    num, den = exact_sum(values)
    return num == den


def _check_group(ctx: Context, what: str, span: Span, per_state: Sequence[PerState],
                 labels: list[str], places: list[Span], symbol: str) -> bool:
    """Report (one E401 per distinct set of values, naming the states that have it; the
    members of the subset, the first _SHOWN of them, as related places labelled with their
    value) unless the group sums to 1 in every state; True when it does."""
    n = len(ctx.machine.states)
    explicit = [i for i, v in enumerate(per_state) if not isinstance(v, Same)]
    base = exact_sum(v.value for v in per_state if isinstance(v, Same))
    groups: dict[tuple[Fraction, ...], list[int]] = {}
    if explicit:  # values written per state: as long as the states, so this is linear
        for s in range(n):
            groups.setdefault(tuple(per_state[i][s] for i in explicit), []).append(s)
    else:
        groups[()] = [0]  # every state alike (not listed: that would cost states x subsets)
    proper = True
    for key, states in groups.items():
        num, den = _add(base, exact_sum(key))
        if num == den:
            continue
        proper = False
        where = f" in {ctx.state_list(states)}" if explicit and len(states) < n else ""
        s = states[0]
        if num == 0:
            hint = "at least one of them must be positive"
        else:
            shown = ", ".join(f"{lab} [{_ratio(v[s], num, den)}]"
                              for lab, v in zip(labels[:_SHOWN], per_state, strict=False))
            more = len(labels) - _SHOWN
            hint = (f"normalised, they would be: {shown}"
                    + (f" and {more:,} more" if more > 0 else ""))
        members = [Related(place, f"{symbol} = {format_exact(v[s])}")
                   for place, v in zip(places[:_SHOWN], per_state, strict=False)]
        ctx.sink.add("E401", f"not proper: {what} sum to {_show(num, den)}{where}, not 1",
                     span, hint, members)
    return proper


def _add(a: tuple[int, int], b: tuple[int, int]) -> tuple[int, int]:
    if a[1] == b[1]:
        return a[0] + b[0], a[1]
    return a[0] * b[1] + b[0] * a[1], a[1] * b[1]


def _show(num: int, den: int) -> str:
    if den.bit_length() <= _EXACT_BITS:
        return format_exact(Fraction(num, den))
    return f"{num / den:.6g}"


def _ratio(v: Fraction, num: int, den: int) -> str:
    """`v / (num/den)`, exactly when that is cheap."""
    if den.bit_length() <= _EXACT_BITS and num.bit_length() <= _EXACT_BITS:
        return format_exact(v * den / num)
    return f"{float(v) * (den / num):.6g}"
