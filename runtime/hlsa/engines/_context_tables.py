"""What the compiled engine's kernel reads and keeps for conditioned estimates (`_jit_contexts`).

`ContextTables` turns a machine's `Contexts` into arrays for one command: the
context graph (each node's next node and the site of each terminal, per
production), its productions as a grammar of their own over the nodes (sites
for terminals: what the whole-task hulls build on), the hulls' order over the
nodes, the slots of each site and action; it moves the learning state's
context slots (`R_ctx`, `W_ctx`, `[S, M, N]`) into the kernel's layout,
replica first (`[N, S, 2M]` flat: the running means, then the weights) and
back, and holds the per-chunk scratch. Without conditioned estimates every
array is a placeholder of the same type, so the kernel's signature (and its
compiled code) is the same.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..learning.contexts import Contexts
from ..learning.state import LearningState
from ..model.layout import Layout
from ._hulls import HullOrder, order_arrays

__all__ = ["ContextTables"]

_I = np.int64


class ContextTables:
    """The kernel's context tables of one command, its context slots and their scratch."""

    def __init__(self, lay: Layout, command: int, contexts: Contexts | None,
                 shrinkage: float) -> None:
        self.ctx = contexts
        S, A = lay.n_states, lay.n_actions
        self.S = S
        if contexts is None:
            z = np.zeros(1, dtype=_I)
            self.n_nodes, self.n_sites, self.M, self.half = 0, 0, 0, 0
            grammar = (z, np.full((1, 1), -1, dtype=_I), z, z, z)
            order = (np.zeros(0, dtype=_I), np.zeros(0, dtype=_I), np.zeros(0, dtype=_I),
                     np.zeros(0, dtype=bool), np.zeros(1, dtype=bool))
            self.tables: tuple[Any, ...] = (
                np.zeros((1, 1), dtype=_I), np.full((1, 1, 1), -1, dtype=_I), 0, z, z, 0, 0,
                float(shrinkage), np.zeros(A, dtype=_I), np.zeros(A, dtype=_I), z, z, grammar,
                order)
            return
        g = contexts.graphs[command]
        n_nodes = len(contexts.node_x)
        K = max(1, max((len(p) for p in lay.nonterminal_productions), default=1))
        L = max(1, max((len(t) for t in lay.production_terminals), default=1))
        next_node = np.full((n_nodes, K), -1, dtype=_I)
        site = np.full((n_nodes, K, L), -1, dtype=_I)
        # the graph's productions as a grammar over its nodes (every node of the machine
        # has its rows; the command's are filled)
        first_prod = np.zeros(n_nodes, dtype=_I)
        n_alt = np.zeros(n_nodes, dtype=_I)
        edges = [(n, k, sites, nxt) for n in g.nodes
                 for k, (_i, sites, nxt) in enumerate(g.productions(n))]
        n_terms = np.zeros(max(1, len(edges)), dtype=_I)
        terms = np.full((max(1, len(edges)), L), -1, dtype=_I)
        nxt_of = np.full(max(1, len(edges)), -1, dtype=_I)
        for j, (n, k, sites, nxt) in enumerate(edges):
            if k == 0:
                first_prod[n] = j
            n_alt[n] = k + 1
            next_node[n, k] = nxt
            site[n, k, :len(sites)] = sites
            n_terms[j] = len(sites)
            terms[j, :len(sites)] = sites
            nxt_of[j] = nxt
        order = HullOrder(lay, command, g)
        by_action = [contexts.slots_of_action(a) for a in range(A)]
        count = np.array([len(s) for s in by_action], dtype=_I)
        start = np.concatenate(([0], np.cumsum(count)[:-1])).astype(_I)
        flat = np.array([m for s in by_action for m in s], dtype=_I)
        self.n_nodes, self.n_sites = n_nodes, contexts.n_sites
        self.M, self.half = contexts.n_slots, contexts.half
        self.tables = (next_node, site, int(g.start), np.asarray(contexts.first, dtype=_I),
                       np.asarray(contexts.site_primitive, dtype=_I), int(contexts.half),
                       int(contexts.n_slots), float(shrinkage), start, count, flat,
                       np.asarray(contexts.site_range[command], dtype=_I),
                       (n_terms, terms, nxt_of, first_prod, n_alt),
                       order_arrays(order.components, order.empty, n_nodes))

    # -- the slots ----------------------------------------------------------------

    def take(self, st: LearningState) -> np.ndarray:
        """The state's context slots in the kernel's layout (a placeholder without them)."""
        if self.ctx is None:
            return np.zeros(1)
        assert st.R_ctx is not None and st.W_ctx is not None
        M = self.M
        out = np.empty((st.n_replicas, self.S, 2 * M))
        out[:, :, :M] = np.moveaxis(st.R_ctx, 2, 0)
        out[:, :, M:] = np.moveaxis(st.W_ctx, 2, 0)
        return out.reshape(-1)

    def give(self, flat: np.ndarray, st: LearningState) -> None:
        """Write the kernel's context slots into the state's arrays (new ones)."""
        if self.ctx is None:
            return
        M = self.M
        b = flat.reshape(st.n_replicas, self.S, 2 * M)
        st.R_ctx = np.ascontiguousarray(np.moveaxis(b[:, :, :M], 0, 2))
        st.W_ctx = np.ascontiguousarray(np.moveaxis(b[:, :, M:], 0, 2))

    # -- the scratch ----------------------------------------------------------------

    def scratch(self, chunks: int, cap: int, L: int, X: int, E: int
                ) -> tuple[np.ndarray, ...]:
        """Per chunk: the node of each production of the derivation, the site of each
        execution, the slots read (running means, weights, stamps), the lambdas of step b
        per clean slot with a stamp per site, and the sites' values (one entry more: R 1,
        C 0, what the hulls read for a production's padding) with their stamps; a sampling
        scheme's sample of the sites (stamps, best action, R, C); its targets' values
        (stamps, R, C) and walk (node and production per step; per nonterminal the step it
        is first met, per primitive the site it first runs at, each with stamps)."""
        C = chunks
        M, half, n = max(self.M, 1), max(self.half, 1), self.n_sites
        on = self.ctx is not None
        d = cap if on else 1
        n1 = max(n, 1)

        def values() -> tuple[np.ndarray, np.ndarray]:
            return np.ones((C, n + 1)), np.zeros((C, n + 1))

        return (np.zeros((C, d), dtype=_I), np.zeros((C, cap * L if on else 1), dtype=_I),
                np.zeros((C, M)), np.zeros((C, M)), np.zeros((C, M), dtype=_I),
                np.zeros((C, half)), np.zeros((C, n1), dtype=_I),
                *values(), np.zeros((C, n1), dtype=_I),
                np.zeros((C, n1), dtype=_I), np.zeros((C, n1), dtype=_I), *values(),
                np.zeros((C, n1), dtype=_I), *values(),
                np.zeros((C, d), dtype=_I), np.zeros((C, d), dtype=_I),
                *(np.zeros((C, X if on else 1), dtype=_I) for _ in range(2)),
                *(np.zeros((C, E if on else 1), dtype=_I) for _ in range(2)))
