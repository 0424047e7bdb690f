"""Whole-task valuation of a context-free command: the hulls of derivation trees.

As for a regular command (`hlsa.learning.valuation`), the tasks below a
symbol that are best for some prefix are the upper-left convex hull of their
(R, C) points (plus whether the symbol can derive the empty task, which only
the machine's null values value). A task of a string of symbols `s1 s2 ... sk`
is a task of s1 followed by one of `s2 ... sk`: its reliability is the product,
its cost the sum. The best such pair for a prefix of reliability sigma takes
a hull point of each (for a fixed second task, the first maximises
`sigma*R2*R1 - rho*C1`: a hull point of s1; and the other way round), so the
hull of a string is the hull of the products of its symbols' hull points,
*combined* from the right: `hull(s1 (s2 (... sk)))`. A production's hull is
that of its symbols, a nonterminal's the hull of its productions', computed
component by component of the grammar's graph (those a component leads to
first), a cyclic component iterated until nothing changes. That ends: a tree
in which a nonterminal is below itself is never better than the tree with the
lower subtree put in place of the upper one (it drops primitive tasks, so R
can only grow and C only shrink, in floating point too), so the optimum of
every prefix is a tree of bounded height.

At a use of nonterminal X in a leftmost derivation, the whole task is the
prefix derived so far, then a task of the production chosen for X, then a
task of the symbols still on the stack below it (the *rest*). A production
`X -> alpha` is valued by the best whole task through it:
`J = min over hull(alpha rest) of 1 - R_pre*R + rho*(C_pre + C)` (the null
values when the whole task would be empty). `TreeStack` follows a leftmost
derivation with the hull of the rest of the stack at every depth.

The arithmetic is fixed (the numpy engine computes the same, in the same
order): a combined point is `(R1*R2, C1 + C2)`, first symbol first, and J is
`(1 - R_pre*R) + rho*(C_pre + C)`.

>>> from hlsa.model.machine import EXAMPLE_CF, Machine
>>> lay = Layout.of(Machine.from_data(EXAMPLE_CF))      # S -> e1 S S | e2
>>> h = TreeHulls(lay, 0, {0: (0.9, 0.1), 1: (0.8, 0.2)})
>>> [(round(p.R, 6), round(p.C, 6)) for p in h.hulls[0].points]
[(0.8, 0.2)]
>>> best = h.best()
>>> best.task, best.derivation, round(best.J, 12)
((1,), (1,), 0.4)
>>> stack = TreeStack(h, 0)                              # the whole task through S -> e1 S S
>>> stack.next(), [round(J, 12) for J in stack.alternatives(0)]
(0, [0.924, 0.4])
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from ..model.derivation import yield_of
from ..model.graph import components
from ..model.layout import Layout
from .points import TIE, Best, Point, _hull

__all__ = ["EMPTY", "Hull", "HullOrder", "TreeHulls", "TreeStack", "combine"]


@dataclass(frozen=True)
class Hull:
    """The tasks of a string of symbols that are best for some prefix: the hull of their
    (R, C) points, by C; and the shortest derivation of the empty task (None: it has none).
    Points carry their derivations (leftmost, production ids) when the hulls track them."""

    points: tuple[Point, ...]
    empty: tuple[int, ...] | None


#: The hull of the empty string (the rest of an empty stack).
EMPTY = Hull((), ())


def combine(first: Hull, then: Hull) -> Hull:
    """The hull of the tasks of a string followed by another. When one of them can be
    empty, the other's tasks alone dominate every pair (a product of reliabilities is at
    most each, a sum of costs at least each, in floating point too), so only they are
    kept: the products are made only when neither can be empty."""
    if then is EMPTY:
        return first
    if first.empty is None and then.empty is None:
        return Hull(tuple(_hull([Point(p.R * q.R, p.C + q.C, p.derivation + q.derivation)
                                 for p in first.points for q in then.points])), None)
    if first.empty is None:
        assert then.empty is not None
        return Hull(tuple(Point(p.R, p.C, p.derivation + then.empty) for p in first.points),
                    None)
    if then.empty is None:
        return Hull(tuple(Point(q.R, q.C, first.empty + q.derivation) for q in then.points),
                    None)
    pts = [Point(p.R, p.C, p.derivation + then.empty) for p in first.points]
    pts += [Point(q.R, q.C, first.empty + q.derivation) for q in then.points]
    return Hull(tuple(_hull(pts)), first.empty + then.empty)


class HullOrder:
    """How a context-free command's hulls are computed: its reachable nonterminals as
    strongly connected components (every nonterminal of an alternative is a successor),
    those they lead to first, each marked cyclic or not; and the shortest derivation of the
    empty task from each nonterminal that has one."""

    def __init__(self, lay: Layout, command: int) -> None:
        nts = lay.reachable(command)
        kids = lay.production_nonterminals
        succ = {x: sorted({y for i in lay.nonterminal_productions[x] for y in kids[i]})
                for x in nts}
        self.components: list[tuple[list[int], bool]] = [
            (comp, len(comp) > 1 or comp[0] in succ[comp[0]]) for comp in components(succ)]
        empty: dict[int, tuple[int, ...]] = {}
        for _ in range(len(nts) + 1):
            grew = False
            for x in nts:
                for i in lay.nonterminal_productions[x]:
                    if lay.production_terminals[i] or any(y not in empty for y in kids[i]):
                        continue
                    cand = (i, *(j for y in kids[i] for j in empty[y]))
                    if x not in empty or len(cand) < len(empty[x]):
                        empty[x] = cand
                        grew = True
            if not grew:
                break
        self.empty = empty


class TreeHulls:
    """The hull of every reachable nonterminal of a context-free command, for per-primitive
    values (R_e, C_e); `track` keeps each point's derivation (for `best`)."""

    def __init__(self, lay: Layout, command: int, values: Mapping[int, tuple[float, float]],
                 track: bool = True, order: HullOrder | None = None) -> None:
        self.lay, self.command, self.rho = lay, command, lay.rho
        self.values = values
        self.track = track
        order = HullOrder(lay, command) if order is None else order
        self.empty = order.empty
        self.null = (1.0 - lay.null_reliability) + lay.rho * lay.null_cost
        self._terminal = {e: Hull((Point(r, c, ()),), None) for e, (r, c) in values.items()}
        self.hulls: dict[int, Hull] = {}
        for comp, cyclic in order.components:
            for x in comp:
                self.hulls[x] = Hull((), self.empty.get(x))
            for _ in range(len(comp) + 2 if cyclic else 1):
                changed = False
                for x in comp:
                    new = self._nonterminal(x)
                    if [(p.R, p.C) for p in new.points] != \
                            [(p.R, p.C) for p in self.hulls[x].points]:
                        changed = True
                    self.hulls[x] = new
                if not changed:
                    break

    def symbol(self, s: int) -> Hull:
        """The hull of one symbol (a primitive id, or `~x` for nonterminal x)."""
        return self._terminal[s] if s >= 0 else self.hulls[~s]

    def fold(self, production: int, rest: Hull) -> list[Hull]:
        """The hull of every suffix of the production's symbols followed by `rest`, the
        longest first: `[hull(s1 ... sk rest), hull(s2 ... sk rest), ..., hull(sk rest)]`
        (empty for a production without symbols)."""
        out: list[Hull] = []
        h = rest
        for s in reversed(self.lay.production_symbols[production]):
            h = combine(self.symbol(s), h)
            out.append(h)
        out.reverse()
        return out

    def _nonterminal(self, x: int) -> Hull:
        pts: list[Point] = []
        for i in self.lay.nonterminal_productions[x]:
            folds = self.fold(i, EMPTY)
            if folds:
                pts += [Point(p.R, p.C, (i, *p.derivation)) if self.track else p
                        for p in folds[0].points]
        return Hull(tuple(_hull(pts)), self.empty.get(x))

    def alternatives(self, x: int, R_pre: float, C_pre: float, empty_prefix: bool,
                     rest: Hull = EMPTY) -> list[float]:
        """J of each production of x valued by the best whole task through it: after a prefix
        of reliability R_pre and cost C_pre (`empty_prefix`: no primitive yet), with `rest`
        the hull of the symbols below x on the stack; inf for one that leads to no task."""
        return [self.value(f[0] if f else rest, R_pre, C_pre, empty_prefix)
                for f in (self.fold(i, rest) for i in self.lay.nonterminal_productions[x])]

    def value(self, h: Hull, R_pre: float, C_pre: float, empty_prefix: bool) -> float:
        """The least whole-task J of a prefix followed by a task of `h`."""
        rho = self.rho
        best = float("inf")
        if h.empty is not None:
            best = self.null if empty_prefix else (1.0 - R_pre) + rho * C_pre
        for p in h.points:
            J = (1.0 - R_pre * p.R) + rho * (C_pre + p.C)
            if best > J:
                best = J
        return best

    def best(self, x: int | None = None) -> Best | None:
        """The least-J task derived from x (default: the start symbol); None if x derives
        no task. Needs `track`."""
        lay = self.lay
        x = lay.command_start[self.command] if x is None else x
        h = self.hulls[x]
        cands = [((1.0 - p.R) + self.rho * p.C, p.derivation) for p in h.points]
        if h.empty is not None:
            cands.append((self.null, h.empty))
        if not cands:
            return None
        low = min(J for J, _ in cands)
        J, derivation = next((J, d) for J, d in cands if low + TIE >= J)
        task, _ = yield_of(lay, derivation, x)
        return Best(J, tuple(task), derivation)


class TreeStack:
    """A leftmost derivation followed with the whole-task values of its choices: the prefix
    derived so far (R, C, empty) and, at every depth of the stack, the hull of the symbols
    from there to the bottom."""

    def __init__(self, hulls: TreeHulls, start: int) -> None:
        self.hulls = hulls
        #: (symbol, hull of it and everything below it), bottom first
        self.entries: list[tuple[int, Hull]] = [(~start, hulls.symbol(~start))]
        self.R, self.C, self.empty = 1.0, 0.0, True
        self.rest = EMPTY

    def next(self) -> int:
        """Pop the primitive tasks on top into the prefix, then the nonterminal on top
        (returned; the rest is what lies below it); -1 when the stack is empty."""
        entries, values = self.entries, self.hulls.values
        while entries:
            s, _ = entries.pop()
            if s < 0:
                self.rest = entries[-1][1] if entries else EMPTY
                return ~s
            r, c = values[s]
            self.R *= r
            self.C += c
            self.empty = False
        return -1

    def alternatives(self, x: int) -> list[float]:
        """J of each production of x (just returned by `next`), as `TreeHulls.alternatives`."""
        return self.hulls.alternatives(x, self.R, self.C, self.empty, self.rest)

    def expand(self, production: int) -> None:
        """Rewrite the nonterminal `next` returned by `production`."""
        folds = self.hulls.fold(production, self.rest)
        syms = self.hulls.lay.production_symbols[production]
        self.entries.extend((syms[j], folds[j]) for j in range(len(syms) - 1, -1, -1))

