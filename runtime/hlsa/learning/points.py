"""The points whole-task valuation works with: a continuation's reliability, cost and
derivation, the best task, and the hull of candidate points (shared by the regular
valuation, `valuation`, and the context-free one, `tree_hulls`)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["TIE", "Best", "Point"]

#: Values within this of the least J tie.
TIE = 1e-12


@dataclass(frozen=True)
class Point:
    """A candidate continuation: its reliability, cost and derivation (production ids)."""

    R: float
    C: float
    derivation: tuple[int, ...]


@dataclass(frozen=True)
class Best:
    """The optimal task of a command: J, the task (primitive ids) and its derivation; and,
    when the optimal actions depend on the position (dependent outcomes), the optimal
    actions at each position of the task."""

    J: float
    task: tuple[int, ...]
    derivation: tuple[int, ...]
    actions: tuple[tuple[int, ...], ...] = ()


def _hull(points: list[Point]) -> list[Point]:
    """The points that maximise sigma*R - rho*C for some sigma >= 0 (rho > 0), by C."""
    pts = sorted(points, key=lambda p: (p.C, -p.R, len(p.derivation), p.derivation))
    front: list[Point] = []
    for p in pts:                           # Pareto: more cost must buy more reliability
        if not front or p.R > front[-1].R:
            front.append(p)
    chain: list[Point] = []
    for p in front:                         # upper concave chain over C
        while len(chain) >= 2:
            a, b = chain[-2], chain[-1]
            # b is useless when it lies on or below the segment from a to p
            if (b.R - a.R) * (p.C - a.C) <= (p.R - a.R) * (b.C - a.C):
                chain.pop()
            else:
                break
        chain.append(p)
    return chain
