"""Write a compiled machine back as HGD text, optionally with what a learner learned.

`export_hgd(machine, state)` gives the machine with, per state, the learned
production and action probabilities and, as each action's `prior` and
`confidence`, its learned reliability estimate R and that estimate's weight
W_R. HGD numbers are exact rationals and every subset (and every
primitive's actions) must sum to exactly 1, so probabilities are written on
a grid of 10^-9 with largest-remainder rounding: each group sums to exactly
1, every value lies in [0, 1], and a positive probability stays positive (at
least 10^-9), so the exported grammar terminates wherever the learned one
did. Priors, confidences, costs and settings are written with the shortest
decimal or fraction that reads back as exactly the same float.

>>> from grammarc import check_text, compile_file
>>> m = compile_file("specs/grab_strut.hgd")
>>> text = export_hgd(m)
>>> print(text.splitlines()[-6])
    S -> e3 A [0.500000000]
>>> check_text(text).ok
True
>>> round_group([1/3, 1/3, 1/3]), round_group([1 - 1e-12, 1e-12])
([333333334, 333333333, 333333333], [999999999, 1])
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from hlsa import LearningState, Machine

__all__ = ["DIGITS", "export_hgd", "format_units", "round_group"]

#: Decimal digits of every exported probability.
DIGITS = 9
#: Smallest magnitude an HGD literal may have (besides 0).
_TINY = 1e-300


def round_group(values: Sequence[float], digits: int = DIGITS) -> list[int]:
    """Integer units of 10^-digits, summing to exactly 10^digits, nearest to `values`
    normalised (largest remainder; ties to the first); positive values get at least 1."""
    scale = 10 ** digits
    exact = [Fraction(v) if v > 0 else Fraction(0) for v in values]
    total = sum(exact, Fraction(0))
    if total == 0:
        raise ValueError("a group of probabilities that are all 0 cannot be normalised")
    scaled = [v * scale / total for v in exact]
    units = [math.floor(v) for v in scaled]
    order = sorted(range(len(units)), key=lambda i: (-(scaled[i] - units[i]), i))
    for i in order[:scale - sum(units)]:
        units[i] += 1
    for i, v in enumerate(exact):
        if v > 0 and units[i] == 0:  # a positive probability must not become 0
            j = max(range(len(units)), key=lambda k: (units[k], -k))
            units[j] -= 1
            units[i] = 1
    return units


def format_units(units: int, digits: int = DIGITS) -> str:
    """`units` of 10^-digits as a decimal with exactly `digits` decimals."""
    whole, frac = divmod(units, 10 ** digits)
    return f"{whole}.{frac:0{digits}d}"


def _number(x: float) -> str:
    """The shortest decimal or fraction that reads back as exactly `x` (0 for what HGD
    cannot write: < 1e-300): `28/29` rather than `0.9655172413793104`.

    >>> _number(2 / 3), _number(0.1), _number(0.9900000000000001), _number(12.0)
    ('2/3', '0.1', '0.9900000000000001', '12')
    """
    if x == 0 or abs(x) < _TINY:
        return "0"
    x = float(x)
    if x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    text = repr(x)
    ratio = _simplest_fraction(abs(x))
    if ratio is not None and len(ratio) + (x < 0) < len(text):
        return ("-" if x < 0 else "") + ratio
    return text


def _simplest_fraction(x: float) -> str | None:
    """`p/q` with the least q whose nearest float is `x` (> 0), if there is a short one."""
    lo = (Fraction(x) + Fraction(math.nextafter(x, 0.0))) / 2
    hi = (Fraction(x) + Fraction(math.nextafter(x, math.inf))) / 2
    f = _simplest_between(lo, hi)
    if f.denominator == 1 or float(f) != x or f.denominator > 10**12:
        return None
    return f"{f.numerator}/{f.denominator}"


def _simplest_between(lo: Fraction, hi: Fraction) -> Fraction:
    """The fraction of least denominator in [lo, hi], 0 < lo < hi (continued fractions)."""
    whole = math.floor(lo)
    if whole == lo or whole + 1 <= hi:
        return Fraction(whole if whole == lo else whole + 1)
    return whole + 1 / _simplest_between(1 / (hi - whole), 1 / (lo - whole))


def _cost(cost: float, rho: float) -> str:
    """The cost's text, lowered to the largest decimal with rho*C <= 1 if rounding broke it."""
    text = _number(cost)
    r = Fraction(_number(rho))
    if r * Fraction(text) <= 1:
        return text
    bound = Fraction(1) / r
    return format_units(math.floor(bound * 10 ** 17), 17).rstrip("0").rstrip(".")


def _string(text: str) -> str:
    one_line = " ".join(text.split())
    return '"' + one_line.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _per_state(texts: list[str], states: Sequence[str]) -> str:
    """`[v]` when every state has the same value, else `[s1=v1, s2=v2]`."""
    if len(set(texts)) == 1:
        return f"[{texts[0]}]"
    return "[" + ", ".join(f"{s}={t}" for s, t in zip(states, texts, strict=True)) + "]"


def _scalar_or_per_state(texts: list[str], states: Sequence[str]) -> str:
    return texts[0] if len(set(texts)) == 1 else _per_state(texts, states)


def export_hgd(machine: Machine, state: LearningState | None = None, *,
               comments: Sequence[str] = ()) -> str:
    """HGD text of `machine`, with the values of `state` (replica 0) when given.

    `comments` are written first, each as a `#` line.
    """
    from hlsa import Layout

    lay = Layout.of(machine)
    states = list(machine.states)
    S = len(states)
    if state is not None:
        state.check(lay)
        R, W, q, p = (state.R[..., 0], state.W_R[..., 0], state.q[..., 0], state.p[..., 0])
    else:
        R, W, q, p = lay.prior, lay.confidence, lay.q0, lay.p0
    out = [f"# {c}".rstrip() for c in comments]
    if out:
        out.append("")
    st = machine.settings
    out += [f"machine {machine.name}", "",
            "settings {", f"    rho = {_number(st.rho)}",
            f"    null_reliability = {_number(st.null_reliability)}",
            f"    null_cost = {_number(st.null_cost)}", "}", "",
            f"states {', '.join(states)}"]
    for e, prim in enumerate(machine.primitives):
        acts = lay.primitive_actions[e]
        desc = f" {_string(prim.description)}" if prim.description else ""
        out += ["", f"primitive {prim.name}{desc} {{"]
        probs = [round_group([float(q[s, a]) for a in acts]) for s in range(S)]
        for k, (a, act) in enumerate(zip(acts, prim.actions, strict=True)):
            line = f"    action {act.name} cost {_cost(act.cost, st.rho)}"
            line += " prior " + _scalar_or_per_state([_number(float(R[s, a]))
                                                      for s in range(S)], states)
            line += " confidence " + _scalar_or_per_state([_number(float(W[s, a]))
                                                           for s in range(S)], states)
            if len(acts) > 1:
                line += " " + _per_state([format_units(probs[s][k]) for s in range(S)], states)
            out.append(line)
        out.append("}")
    for c, cmd in enumerate(machine.commands):
        desc = f" {_string(cmd.description)}" if cmd.description else ""
        kind = " context_free" if cmd.context_free else ""
        out += ["", f"command {cmd.name}{desc}{kind} {{", f"    start {cmd.start}"]
        for x in lay.command_nonterminals[c]:
            prods = lay.nonterminal_productions[x]
            probs = [round_group([float(p[s, i]) for i in prods]) for s in range(S)]
            lead = f"    {lay.nonterminals[x]} -> "
            for k, i in enumerate(prods):
                symbols = [lay.primitives[v] if v >= 0 else lay.nonterminals[~v]
                           for v in lay.production_symbols[i]]
                rhs = " ".join(symbols) or "eps"
                values = _per_state([format_units(probs[s][k]) for s in range(S)], states)
                prefix = lead if k == 0 else " " * (len(lead) - 2) + "| "
                out.append(f"{prefix}{rhs} {values}")
        out.append("}")
    return "\n".join(out) + "\n"
