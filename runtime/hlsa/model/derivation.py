"""Leftmost derivations with a stack: how a command's productions make a task.

A stack of symbols starts with the start symbol. A primitive task on top is
appended to the task; a nonterminal on top is replaced by the symbols of the
production chosen for it, in order (the first on top). The productions
chosen, in the order they were, are the derivation; the primitive tasks
appended, the task (the derivation's yield). For a regular command, whose
productions end with their only nonterminal, this is the chain every engine
always derived: each production's terminals, then its next nonterminal.

Symbols are those of `Layout.production_symbols`: a primitive id `e` as `e`,
a nonterminal id `x` as `~x` (negative).

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> lay = Layout.of(Machine.model_validate(EXAMPLE))
>>> stack = Stack(lay, lay.command_start[0])
>>> while (x := stack.next()) >= 0:
...     stack.expand(lay.nonterminal_productions[x][1 if stack.derivation else 0])
>>> stack.derivation, stack.task
([0, 1], [0, 1])
>>> yield_of(lay, [0, 0, 1], lay.command_start[0])
([0, 0, 1], [0, 1, 2])
>>> fixed_derivation(lay, lay.command_start[0], {0: 0}) is None   # S -> e1 S for ever
True
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Iterable, Mapping, Sequence

from .layout import Layout

__all__ = ["FIXED_CAP", "Stack", "fixed_derivation", "least_costs", "most_probable",
           "yield_of"]

#: The most productions `fixed_derivation` derives (a tree of fixed choices can be finite and
#: still too large to list: `X1 -> X2 X2`, `X2 -> X3 X3`, ...).
FIXED_CAP = 100_000


class Stack:
    """A leftmost derivation in progress: `next` gives the nonterminal to rewrite (after
    appending the primitive tasks above it to the task), `expand` rewrites it."""

    __slots__ = ("derivation", "symbols", "syms", "task")

    def __init__(self, lay: Layout, start: int) -> None:
        self.syms = lay.production_symbols
        #: the stack, bottom first
        self.symbols: list[int] = [~start]
        self.task: list[int] = []
        self.derivation: list[int] = []

    def next(self) -> int:
        """Append the primitive tasks on top of the stack to the task, then pop and return
        the nonterminal on top; -1 when the stack is empty (the derivation is complete)."""
        stack, task = self.symbols, self.task
        while stack:
            s = stack.pop()
            if s < 0:
                return ~s
            task.append(s)
        return -1

    def expand(self, production: int) -> None:
        """Rewrite the nonterminal `next` returned by `production`'s symbols."""
        self.derivation.append(production)
        self.symbols.extend(reversed(self.syms[production]))


def yield_of(lay: Layout, derivation: list[int] | tuple[int, ...], start: int
             ) -> tuple[list[int], list[int]]:
    """The task of a complete leftmost derivation from `start`, and for each of its
    primitive tasks the position in the derivation of the production it belongs to.
    ValueError when the derivation is not one (a production of another nonterminal, too
    few or too many productions)."""
    stack: list[tuple[int, int]] = [(~start, -1)]
    task: list[int] = []
    owner: list[int] = []
    k = 0
    syms, of = lay.production_symbols, lay.production_nonterminal_list
    n = len(derivation)
    while stack:
        s, by = stack.pop()
        if s >= 0:
            task.append(s)
            owner.append(by)
            continue
        if k >= n:
            raise ValueError(f"the derivation ends before nonterminal {lay.nonterminals[~s]} "
                             f"is rewritten")
        i = derivation[k]
        if of[i] != ~s:
            raise ValueError(f"production {lay.production_text[i]} at position {k} does not "
                             f"rewrite {lay.nonterminals[~s]}")
        stack.extend((t, k) for t in reversed(syms[i]))
        k += 1
    if k != n:
        raise ValueError(f"the derivation is complete after {k} of its {n} productions")
    return task, owner


def fixed_derivation(lay: Layout, start: int, choice: Mapping[int, int],
                     cap: int = FIXED_CAP) -> tuple[int, ...] | None:
    """The leftmost derivation from `start` that rewrites every nonterminal x by
    `choice[x]`; None when it never ends (x is below itself) or would use more than `cap`
    productions."""
    size: dict[int, int] = {}
    state: dict[int, int] = {}            # 1: being sized (on the path), 2: sized
    work = [(start, 0)]
    while work:                           # the tree's size, depth first without recursion
        x, k = work.pop()
        kids = lay.production_nonterminals[choice[x]]
        if k == 0:
            if state.get(x) == 1:
                return None
            if state.get(x) == 2:
                continue
            state[x] = 1
        if k < len(kids):
            work.append((x, k + 1))
            y = kids[k]
            if state.get(y) == 1:
                return None
            if state.get(y) != 2:
                work.append((y, 0))
            continue
        size[x] = min(cap + 1, 1 + sum(size[y] for y in kids))
        state[x] = 2
    if size[start] > cap:
        return None
    stack = Stack(lay, start)
    while (x := stack.next()) >= 0:
        stack.expand(choice[x])
    return tuple(stack.derivation)


def most_probable(lay: Layout, command: int, p: Sequence[float]
                  ) -> tuple[tuple[int, ...] | None, float]:
    """The most probable leftmost derivation of a command under production probabilities
    p (indexed by production id), and its probability; (None, 0.0) when no derivation
    has a positive probability (or the best is larger than `FIXED_CAP`). Knuth's
    generalisation of Dijkstra's algorithm: a production's cost -log p plus its
    nonterminals' least costs, nonterminals settled cheapest first."""
    cost, choice = least_costs(lay, lay.reachable(command), p)
    start = lay.command_start[command]
    if start not in cost:
        return None, 0.0
    derivation = fixed_derivation(lay, start, choice)  # settled before its uses: acyclic
    return derivation, (0.0 if derivation is None else math.exp(-cost[start]))


def least_costs(lay: Layout, nonterminals: Iterable[int], p: Sequence[float]
                ) -> tuple[dict[int, float], dict[int, int]]:
    """Per nonterminal (of `nonterminals`) that derives something with a positive
    probability, the least cost -log p of a derivation from it and the production that
    starts one: Knuth's generalisation of Dijkstra's algorithm (a production costs its own
    -log p plus its nonterminals' least costs; nonterminals settled cheapest first)."""
    cost: dict[int, float] = {}
    choice: dict[int, int] = {}
    waiting: dict[int, list[int]] = {}
    need: dict[int, int] = {}
    partial: dict[int, float] = {}
    heap: list[tuple[float, int]] = []
    for x in nonterminals:
        for i in lay.nonterminal_productions[x]:
            if not p[i] > 0:
                continue
            kids = lay.production_nonterminals[i]
            need[i] = len(kids)
            partial[i] = -math.log(p[i])
            for y in kids:
                waiting.setdefault(y, []).append(i)
            if not kids:
                heapq.heappush(heap, (partial[i], i))
    while heap:
        d, i = heapq.heappop(heap)
        x = lay.production_nonterminal_list[i]
        if x in cost:
            continue
        cost[x], choice[x] = d, i
        for j in waiting.get(x, ()):
            partial[j] += d
            need[j] -= 1
            if need[j] == 0:
                heapq.heappush(heap, (partial[j], j))
    return cost, choice
