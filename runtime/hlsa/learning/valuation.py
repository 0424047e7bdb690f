"""The whole-task optimum: the task of least J = 1 - prod R + rho * sum C over a language.

A task's reliability is the product of its primitive tasks' reliabilities,
its cost the sum of their costs. Because J mixes a product and a sum, the
best continuation below a nonterminal depends on the reliability of what
comes before it, so a single number per nonterminal does not do. What does:
for every nonterminal X, the set of (R, C) of the tasks X derives that are
best for some prefix, which is the upper-left convex hull of those points
(the tasks maximising sigma*R - rho*C for some sigma >= 0, sigma being the
prefix's reliability). A production `X -> b Y` maps Y's hull through
(R, C) -> (R_b * R, C_b + C), which keeps hull vertices, so the hulls are
computed by dynamic programming over the grammar; cycles are iterated until
nothing changes (a cycle never improves a task: it multiplies R by at most 1
and adds a cost of at least 0, so the optimum is a derivation that visits no
nonterminal twice, and the iteration ends). The whole task of no primitive
at all gets the machine's null reliability and cost.

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> lay = Layout.of(Machine.model_validate(EXAMPLE))
>>> best = best_task(lay, 0, {0: (0.9, 0.1), 1: (0.8, 0.2)})
>>> best.task, round(best.J, 12)
((1,), 0.4)
>>> [t for t, _ in enumerate_tasks(lay, 0, 3)]
[(1,), (0, 1), (0, 0, 1)]
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping

from ..model.layout import Layout
from .contexts import Graph
from .points import TIE, Best, Point, _hull

__all__ = ["Best", "Hulls", "best_task", "enumerate_tasks", "task_value"]

class Hulls:
    """The hull of every node of a command's derivation graph, for per-site values (R, C).

    By default the graph is the command's nonterminals and a site is a primitive task
    (`values[e]`); with conditioned estimates it is the context graph of
    `hlsa.learning.contexts` and a site is a primitive task in a context. The dynamic
    programme and its arithmetic are the same either way."""

    def __init__(self, lay: Layout, command: int,
                 values: Mapping[int, tuple[float, float]], graph: Graph | None = None) -> None:
        self.lay = lay
        self.command = command
        self.rho = lay.rho
        self.graph = graph = Graph.plain(lay, command) if graph is None else graph
        nts = graph.nodes
        self.values = values
        # the shortest derivation of the empty string from each node, if any
        empty: dict[int, tuple[int, ...]] = {}
        for _ in range(len(nts) + 1):
            grew = False
            for x in nts:
                for i, sites, nxt in graph.productions(x):
                    if sites:
                        continue
                    if nxt < 0:
                        cand: tuple[int, ...] | None = (i,)
                    else:
                        cand = None if nxt not in empty else (i, *empty[nxt])
                    if cand is not None and (x not in empty or len(cand) < len(empty[x])):
                        empty[x] = cand
                        grew = True
            if not grew:
                break
        self.empty = empty
        hulls: dict[int, list[Point]] = {x: [] for x in nts}
        for _ in range(len(nts) + 2):
            changed = False
            for x in nts:
                new = _hull(self._candidates(x, hulls))
                if [(p.R, p.C) for p in new] != [(p.R, p.C) for p in hulls[x]]:
                    changed = True
                hulls[x] = new
            if not changed:
                break
        self.hulls = hulls

    def _own(self, sites: tuple[int, ...]) -> tuple[float, float]:
        Rb, Cb = 1.0, 0.0
        for e in sites:
            r, c = self.values[e]
            Rb *= r
            Cb += c
        return Rb, Cb

    def _candidates(self, x: int, hulls: dict[int, list[Point]]) -> list[Point]:
        out = []
        for i, terms, nxt in self.graph.productions(x):
            Rb, Cb = self._own(terms)
            if nxt < 0:
                if terms:
                    out.append(Point(Rb, Cb, (i,)))
                continue
            for p in hulls[nxt]:
                out.append(Point(Rb * p.R, Cb + p.C, (i, *p.derivation)))
            if terms and nxt in self.empty:
                out.append(Point(Rb, Cb, (i, *self.empty[nxt])))
        return out

    def alternatives(self, x: int, R_pre: float, C_pre: float, empty_prefix: bool
                     ) -> list[float]:
        """J of each production of node x (a nonterminal, in the plain graph) valued by the
        best whole task through it, after a prefix of reliability R_pre and cost C_pre
        (`empty_prefix`: no primitive yet); inf for a production that leads to no task.
        The arithmetic is fixed (both engines compute it in this order): sigma = R_pre *
        R_b, then sigma * R_w, and (C_pre + C_b) + C_w, for the production's own terminals
        b and a continuation w."""
        lay, rho = self.lay, self.rho
        null = (1.0 - lay.null_reliability) + rho * lay.null_cost
        out = []
        for _i, terms, nxt in self.graph.productions(x):
            Rb, Cb = self._own(terms)
            sigma, c0 = R_pre * Rb, C_pre + Cb
            empty = empty_prefix and not terms
            best = float("inf")
            if nxt < 0 or nxt in self.empty:
                best = null if empty else (1.0 - sigma) + rho * c0
            if nxt >= 0:
                for pt in self.hulls[nxt]:
                    J = (1.0 - sigma * pt.R) + rho * (c0 + pt.C)
                    if best > J:
                        best = J
            out.append(best)
        return out

    def best(self, x: int | None = None) -> Best | None:
        """The least-J task derived from node x (default: the start); None if x derives
        no task."""
        lay = self.lay
        x = self.graph.start if x is None else x
        cands = [((1.0 - p.R) + self.rho * p.C, p) for p in self.hulls[x]]
        if x in self.empty:
            null = (1.0 - lay.null_reliability) + self.rho * lay.null_cost
            cands.append((null, Point(lay.null_reliability, lay.null_cost, self.empty[x])))
        if not cands:
            return None
        low = min(J for J, _ in cands)
        J, p = next((J, p) for J, p in cands if low + TIE >= J)
        task = tuple(e for i in p.derivation for e in lay.production_terminals[i])
        return Best(J, task, p.derivation)


def best_task(lay: Layout, command: int,
              values: Mapping[int, tuple[float, float]]) -> Best | None:
    """The least-J task of a command for per-primitive (R_e, C_e) (None: no task); a
    context-free command's by the hulls of its derivation trees (`tree_hulls`)."""
    if lay.command_context_free[command]:
        from .tree_hulls import TreeHulls

        return TreeHulls(lay, command, values).best()
    return Hulls(lay, command, values).best()


def task_value(lay: Layout, task: tuple[int, ...],
               values: Mapping[int, tuple[float, float]]) -> float:
    """J = 1 - prod R + rho * sum C of a task (the null values for the empty task)."""
    if not task:
        return (1.0 - lay.null_reliability) + lay.rho * lay.null_cost
    R, C = 1.0, 0.0
    for e in task:
        r, c = values[e]
        R *= r
        C += c
    return (1.0 - R) + lay.rho * C


def enumerate_tasks(lay: Layout, command: int, max_productions: int
                    ) -> Iterator[tuple[tuple[int, ...], tuple[int, ...]]]:
    """Every (task, derivation) of at most `max_productions` productions, shortest first
    (brute force, for checking the optimum on small machines); leftmost derivations of a
    context-free command."""
    if lay.command_context_free[command]:
        yield from _enumerate_leftmost(lay, command, max_productions)
        return
    frontier: list[tuple[int, tuple[int, ...]]] = [(lay.command_start[command], ())]
    for _ in range(max_productions):
        nxt_frontier = []
        for x, deriv in frontier:
            for i in lay.nonterminal_productions[x]:
                d = (*deriv, i)
                nxt = int(lay.production_next[i])
                if nxt < 0:
                    yield tuple(e for j in d for e in lay.production_terminals[j]), d
                else:
                    nxt_frontier.append((nxt, d))
        frontier = nxt_frontier


def _enumerate_leftmost(lay: Layout, command: int, max_productions: int
                        ) -> Iterator[tuple[tuple[int, ...], tuple[int, ...]]]:
    """`enumerate_tasks` for a context-free command: leftmost derivations by length."""
    syms = lay.production_symbols
    # a partial derivation: the task so far, the stack (bottom first), the productions
    frontier: list[tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]]] = [
        ((), (~lay.command_start[command],), ())]
    for _ in range(max_productions):
        nxt_frontier = []
        for task, stack, deriv in frontier:
            x = ~stack[-1]
            below = stack[:-1]
            for i in lay.nonterminal_productions[x]:
                st = list(below) + list(reversed(syms[i]))
                t = list(task)
                while st and st[-1] >= 0:
                    t.append(st.pop())
                d = (*deriv, i)
                if not st:
                    yield tuple(t), d
                else:
                    nxt_frontier.append((tuple(t), tuple(st), d))
        frontier = nxt_frontier
