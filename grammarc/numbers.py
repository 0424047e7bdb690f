"""Exact reading of numeric literals: every literal is a rational number.

>>> read_number("0.1") + read_number("0.2") + read_number("0.7") == 1
True
>>> read_number("1/3") * 3
Fraction(1, 1)
>>> read_number("-2.5e-1")
Fraction(-1, 4)
>>> format_exact(Fraction(1, 3)), format_exact(Fraction(1, 4)), format_exact(Fraction(1, 7000))
('1/3', '0.25', '0.000142857')
"""

from __future__ import annotations

import re
from fractions import Fraction

__all__ = ["LIMIT", "NumberRangeError", "format_exact", "read_number"]

_cache: dict[str, Fraction] = {}
#: Literals must lie within [-LIMIT, LIMIT] and be 0 or at least 1/LIMIT in magnitude,
#: so that they stay exact and convert to floats; this also bounds the work of reading.
LIMIT = 10**300
_exponent = re.compile(r"[eE]([-+]?\d+)")


class NumberRangeError(ValueError):
    """A literal too large or too small (see LIMIT)."""


def read_number(text: str) -> Fraction:
    """The exact value of a literal such as `0.5`, `.25`, `1e-3` or `1/3`.

    Raises ZeroDivisionError for a zero denominator and NumberRangeError beyond
    LIMIT (the caller reports them). Literals repeat a lot in large machines, so
    values are cached by text.
    """
    value = _cache.get(text)
    if value is None:
        if len(text) > 400 or any(abs(int(e)) > 400 for e in _exponent.findall(text)):
            raise NumberRangeError(text)
        if "/" in text:
            num, den = text.split("/", 1)
            value = Fraction(num) / Fraction(den)
        else:
            value = Fraction(text)
        if value and not Fraction(1, LIMIT) <= abs(value) <= LIMIT:
            raise NumberRangeError(text)
        if len(_cache) < 100_000:
            _cache[text] = value
    return value


def format_exact(value: Fraction, digits: int = 6) -> str:
    """A short, readable rendering: a decimal when exact and short, else `p/q` or rounded."""
    if value.denominator == 1:
        return str(value.numerator)
    den = value.denominator
    # Exact decimals (denominator 2^a 5^b) print as decimals.
    while den % 2 == 0:
        den //= 2
    while den % 5 == 0:
        den //= 5
    if den == 1:
        text = _decimal(value)
        if len(text) <= 12:
            return text
    if value.denominator <= 1000:
        return f"{value.numerator}/{value.denominator}"
    return f"{float(value):.{digits}g}"


def _decimal(value: Fraction) -> str:
    sign = "-" if value < 0 else ""
    value = abs(value)
    whole, rest = divmod(value.numerator, value.denominator)
    digits = []
    while rest:
        rest *= 10
        d, rest = divmod(rest, value.denominator)
        digits.append(str(d))
    return f"{sign}{whole}" + (("." + "".join(digits)) if digits else "")
