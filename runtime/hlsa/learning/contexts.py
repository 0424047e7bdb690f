"""Where in an episode an action runs: the contexts of the conditioned reliability estimates.

With `Options(estimates="context")` an action's reliability is estimated per
*context*: what the episode did before the action ran. Here a context is

- the *site*: the derivation state the action's primitive task was derived
  in (the nonterminal, and the last `depth` choices of conflicting subsets
  before it: production ids, oldest first), the production that holds the
  primitive task and its position in it; and
- whether every action executed before it in the episode succeeded (*clean*)
  or some failed.

The derivation states form a finite graph (`Graph`): a node is a nonterminal
with the last `depth` conflicting choices made before it; taking production
i at node (X, key) emits i's terminals at the sites (node, i, 0), (node, i,
1), ..., and goes on at node (Y, key') with Y the production's next
nonterminal and key' the last `depth` choices once i is added (when X is
conflicting; otherwise key' = key). The grammar bounds the graph: at most
(nonterminals) x (conflicting productions)^depth nodes, those reachable from
the start; depth 0 distinguishes the occurrences of a primitive task in the
grammar only. The whole-task valuation runs its dynamic programme over this
graph instead of the nonterminals (`hlsa.learning.valuation.Hulls`), which
keeps it exact for the conditioned estimates, whatever the grammar.

Every (site, action) pair has two *slots*, clean and after a failure, in the
arrays `LearningState.R_ctx`, `W_ctx` ([S, M, N]); `Contexts` numbers them
for every command of a machine: slot `first[site] + (a - a0)` is the clean
one, that plus `half` the one after a failure.

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> lay = Layout.of(Machine.model_validate(EXAMPLE))
>>> ctx = Contexts.of(lay, depth=1)
>>> g = ctx.graphs[0]
>>> [ctx.describe_node(n) for n in range(len(g.nodes))]
['S', 'S after S -> e1 S']
>>> [ctx.describe_site(s) for s in g.productions(1)[0][1]]
['e1 in S -> e1 S (position 0) after S -> e1 S']
>>> ctx.half, ctx.n_slots         # e1 has one action, e2 two; four sites
(6, 12)
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from dataclasses import dataclass

from ..errors import OptionsError
from ..model.layout import Layout

__all__ = ["MAX_SLOTS", "Contexts", "Edge", "Graph"]

#: Most slots (site x action x clean/failed) a machine's contexts may have.
MAX_SLOTS = 2_000_000

#: One production of a node: its id, the sites of its terminals (in order) and the next node
#: (-1: none).
Edge = tuple[int, tuple[int, ...], int]


class Graph:
    """The derivation states of one command as a graph: `nodes` (node ids, in the order the
    dynamic programme visits them), the `start` node, each node's nonterminal (`x_of`) and
    productions (`productions(node)`: a list of `Edge`). Sites are what a production's
    terminals are valued by: primitive ids in the plain graph, site ids in a context
    graph."""

    def __init__(self, nodes: Sequence[int], start: int, x_of: dict[int, int],
                 edges: dict[int, list[Edge]]) -> None:
        self.nodes = tuple(nodes)
        self.start = start
        self._x = x_of
        self._edges = edges

    @classmethod
    def plain(cls, lay: Layout, command: int) -> Graph:
        """The nonterminals themselves: node = nonterminal id, site = primitive id (made once
        per layout and command)."""
        cache = _PLAIN.setdefault(lay, {})
        found = cache.get(command)
        if found is None:
            nts = lay.reachable(command)
            edges = {x: [(i, lay.production_terminals[i], int(lay.production_next[i]))
                         for i in lay.nonterminal_productions[x]] for x in nts}
            found = cache[command] = cls(nts, lay.command_start[command], {x: x for x in nts},
                                         edges)
        return found

    def x_of(self, node: int) -> int:
        """The nonterminal of a node."""
        return self._x[node]

    def productions(self, node: int) -> list[Edge]:
        """The node's productions (in the nonterminal's order) with their sites and next
        node."""
        return self._edges[node]

    def successors(self, node: int) -> list[int]:
        """The nodes one production leads to, each once, in order."""
        return sorted({nxt for _, _, nxt in self._edges[node] if nxt >= 0})


@dataclass(frozen=True)
class _Site:
    node: int
    production: int
    position: int
    primitive: int


class Contexts:
    """The context graphs of every command of a machine at one depth, and their slots."""

    def __init__(self, lay: Layout, depth: int) -> None:
        self.lay = lay
        self.depth = depth
        #: per node (over all commands): nonterminal and the choices before it
        self.node_x: list[int] = []
        self.node_key: list[tuple[int, ...]] = []
        self._sites: list[_Site] = []
        self.graphs: list[Graph] = []
        #: per command, its sites (numbered consecutively)
        self.site_range: list[range] = []
        #: per site, its first (clean) slot; per slot, its action and its site
        self.first: list[int] = []
        self.slot_action: list[int] = []
        self.slot_site: list[int] = []
        for c in range(len(lay.commands)):
            first = len(self._sites)
            self.graphs.append(self._graph(c))
            self.site_range.append(range(first, len(self._sites)))
        self.half = len(self.slot_action)
        self.n_slots = 2 * self.half
        self.slot_action += self.slot_action
        self.slot_site += self.slot_site
        self.site_primitive = [s.primitive for s in self._sites]
        self._by_action: dict[int, list[int]] = {}

    @classmethod
    def of(cls, lay: Layout, depth: int) -> Contexts:
        """The contexts of a machine at `depth` (computed once per layout and depth)."""
        cache = _CACHE.setdefault(lay, {})
        found = cache.get(depth)
        if found is None:
            found = cache[depth] = cls(lay, depth)
        return found

    def _graph(self, command: int) -> Graph:
        lay, depth = self.lay, self.depth
        index: dict[tuple[int, tuple[int, ...]], int] = {}
        order: list[int] = []
        edges: dict[int, list[Edge]] = {}
        x_of: dict[int, int] = {}

        def node(x: int, key: tuple[int, ...]) -> int:
            found = index.get((x, key))
            if found is None:
                found = index[(x, key)] = len(self.node_x)
                self.node_x.append(x)
                self.node_key.append(key)
                x_of[found] = x
                order.append(found)
            return found

        start = node(lay.command_start[command], ())
        k = 0
        while k < len(order):
            n = order[k]
            k += 1
            x, key = self.node_x[n], self.node_key[n]
            conflicting = len(lay.nonterminal_productions[x]) > 1
            out: list[Edge] = []
            for i in lay.nonterminal_productions[x]:
                sites = []
                for j, e in enumerate(lay.production_terminals[i]):
                    sites.append(len(self._sites))
                    self._sites.append(_Site(n, i, j, e))
                    self.first.append(len(self.slot_action))
                    for a in lay.primitive_actions[e]:
                        self.slot_action.append(a)
                        self.slot_site.append(sites[-1])
                if 2 * len(self.slot_action) > MAX_SLOTS:
                    raise OptionsError(
                        f"command {lay.commands[command]} has more than {MAX_SLOTS:,} "
                        f"context slots at context_depth {depth}: take a smaller "
                        f"context_depth")
                nxt = int(lay.production_next[i])
                after = (*key, i)[-depth:] if conflicting and depth > 0 else key
                out.append((i, tuple(sites), node(nxt, after) if nxt >= 0 else -1))
            edges[n] = out
        return Graph(order, start, x_of, edges)

    # -- sizes and names --------------------------------------------------------------

    @property
    def n_sites(self) -> int:
        return len(self._sites)

    def slot(self, site: int, action: int, clean: bool = True) -> int:
        """The slot of an action at a site, clean or after a failure."""
        e = self._sites[site].primitive
        s = self.first[site] + (action - self.lay.primitive_actions[e].start)
        return s if clean else s + self.half

    def slots_of_action(self, a: int) -> list[int]:
        """Every slot of action a, clean and after a failure, in order."""
        found = self._by_action.get(a)
        if found is None:
            found = self._by_action[a] = [m for m, b in enumerate(self.slot_action) if b == a]
        return found

    def site_of(self, site: int) -> tuple[int, int, int, int]:
        """(node, production, position, primitive) of a site."""
        s = self._sites[site]
        return s.node, s.production, s.position, s.primitive

    def sites_of(self, command: int, derivation: Sequence[int]) -> list[int]:
        """The site of every primitive task of the task a derivation derives, in order."""
        g = self.graphs[command]
        n = g.start
        out: list[int] = []
        for i in derivation:
            for j, sites, nxt in g.productions(n):
                if j == i:
                    out.extend(sites)
                    n = nxt
                    break
            else:
                raise OptionsError(f"production {self.lay.production_text[i]} does not "
                                   f"follow {self.describe_node(n)}")
        return out

    def describe_node(self, n: int) -> str:
        """`B after S -> e3 A`: a node's nonterminal and the choices before it."""
        lay = self.lay
        key = self.node_key[n]
        name = lay.nonterminals[self.node_x[n]]
        if not key:
            return name
        return f"{name} after " + "; ".join(lay.production_text[i] for i in key)

    def describe_site(self, site: int) -> str:
        """`e2 in B -> e2 (position 0) after S -> e3 A`."""
        lay = self.lay
        s = self._sites[site]
        key = self.node_key[s.node]
        text = (f"{lay.primitives[s.primitive]} in {lay.production_text[s.production]} "
                f"(position {s.position})")
        return text + ("" if not key else " after " + "; ".join(lay.production_text[i]
                                                               for i in key))

    def describe_slot(self, slot: int) -> str:
        """A slot's site and whether it is the clean one."""
        clean = slot < self.half
        text = self.describe_site(self.slot_site[slot])
        return text + ("" if clean else ", after a failure")


_CACHE: weakref.WeakKeyDictionary[Layout, dict[int, Contexts]] = weakref.WeakKeyDictionary()
_PLAIN: weakref.WeakKeyDictionary[Layout, dict[int, Graph]] = weakref.WeakKeyDictionary()
