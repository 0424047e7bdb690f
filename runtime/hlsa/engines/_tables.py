"""Padded integer tables of a machine, from which the engine gathers each replica's choice.

The learning arrays keep the replica axis last (`[S, rows, N]`, C order), so
the value of row `g` of state `s` for replica `r` sits at flat index
`(s * rows + g) * N + r`. Where replicas are at different nonterminals and
primitives, the engine computes those indices from these tables and works
on the gathered values only: the cost of a step follows what the replicas
do there, never the size of the machine.

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> t = Tables(Layout.of(Machine.model_validate(EXAMPLE)))
>>> t.terms.tolist(), t.n_alt.tolist(), t.n_act.tolist()
([[0], [1]], [2], [1, 2])
>>> t.slots([0])   # alternatives x positions: which hold a terminal, which choose an action
([[True], [True]], [[False], [True]])
"""

from __future__ import annotations

import numpy as np

from ..model.layout import Layout

__all__ = ["Plan", "Tables", "ragged"]


def ragged(starts: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Concatenated ranges `starts[i] .. starts[i] + counts[i]`, and which i each came from."""
    total = int(counts.sum())
    owner = np.repeat(np.arange(counts.size), counts)
    if total == 0:
        return np.zeros(0, dtype=np.int64), owner
    offsets = np.cumsum(counts) - counts
    return np.arange(total) - np.repeat(offsets - starts, counts), owner


class Tables:
    """Index tables of every production, nonterminal, primitive and action (flat ids)."""

    def __init__(self, lay: Layout) -> None:
        P = lay.n_productions
        self.n_terms = np.array([len(t) for t in lay.production_terminals], dtype=np.int64)
        L = max(1, int(self.n_terms.max(initial=0)))
        #: [P, L] primitive at each position of a production, -1 past its end
        self.terms = np.full((P, L), -1, dtype=np.int64)
        for i, t in enumerate(lay.production_terminals):
            self.terms[i, :len(t)] = t
        self.next = np.asarray(lay.production_next, dtype=np.int64)
        self.prod_nt = np.asarray(lay.production_nonterminal, dtype=np.int64)
        self.first_prod = np.array([r.start for r in lay.nonterminal_productions],
                                   dtype=np.int64)
        self.n_alt = np.array([len(r) for r in lay.nonterminal_productions], dtype=np.int64)
        #: [P] position of a production among its nonterminal's alternatives
        self.alt = np.arange(P, dtype=np.int64) - self.first_prod[self.prod_nt]
        self.first_act = np.array([r.start for r in lay.primitive_actions], dtype=np.int64)
        self.n_act = np.array([len(r) for r in lay.primitive_actions], dtype=np.int64)
        self.act_prim = np.asarray(lay.action_primitive, dtype=np.int64)
        self.cost = np.asarray(lay.cost, dtype=np.float64)
        self.max_alt = int(self.n_alt.max(initial=1))
        self.max_terms = L
        #: [P, L] the same with primitive E (a sentinel row of the estimate cache: R 1, C 0)
        #: past the end
        self.terms_e = np.where(self.terms >= 0, self.terms, lay.n_primitives)
        #: [P, L] True where the primitive at that position has several actions
        pad = np.append(self.n_act, 1)
        self.multi_pos = pad[self.terms] > 1
        self._single: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._plans: dict[int, Plan] = {}
        #: per command, the order in which its hulls are computed (filled by `_hulls`)
        self.hull_orders: dict[int, object] = {}

    def plan(self, present: np.ndarray, single: bool) -> Plan:
        """The draw plan of a step with these nonterminals present (cached for one)."""
        if single:
            x = int(present[0])
            cached = self._plans.get(x)
            if cached is None:
                cached = self._plans[x] = Plan(self, present)
            return cached
        return Plan(self, present)

    def slots(self, present: list[int] | np.ndarray) -> tuple[list[list[bool]], list[list[bool]]]:
        """For the nonterminals present at a step: [alternative][position] holding a terminal,
        and holding a primitive with several actions (as lists, for doctests)."""
        has, multi = self.slot_tables(np.asarray(present, dtype=np.int64))
        return has.tolist(), multi.tolist()

    def slot_tables(self, present: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """[K, L] bool tables over the alternatives (by index) and positions of the present
        nonterminals: some alternative k has a terminal at position j; and one of those
        primitives has several actions. K is the largest arity present."""
        if present.size == 1:
            x = int(present[0])
            cached = self._single.get(x)
            if cached is None:
                rows = slice(self.first_prod[x], self.first_prod[x] + self.n_alt[x])
                has = np.arange(self.max_terms)[None, :] < self.n_terms[rows, None]
                cached = (has, self.multi_pos[rows] & has)
                self._single[x] = cached
            return cached
        prods, _ = ragged(self.first_prod[present], self.n_alt[present])
        K = int(self.n_alt[present].max())
        has_p = np.arange(self.max_terms)[None, :] < self.n_terms[prods, None]
        has = np.zeros((K, self.max_terms), dtype=bool)
        multi = np.zeros((K, self.max_terms), dtype=bool)
        alt = self.alt[prods]
        np.logical_or.at(has, alt, has_p)
        np.logical_or.at(multi, alt, self.multi_pos[prods] & has_p)
        return has, multi


class Plan:
    """Which random rows a step draws: the choice row (if some nonterminal present has
    several productions), then, in order of alternative index and position, a row of the
    learners' stream for each slot whose primitive has several actions (`lrow`), and a row
    of the simulator's stream for each slot holding a terminal (`srow`)."""

    def __init__(self, tab: Tables, present: np.ndarray) -> None:
        has, multi = tab.slot_tables(present)
        self.choose = bool(np.any(tab.n_alt[present] > 1))
        n_multi, self.n_sim = int(multi.sum()), int(has.sum())
        self.lrow = np.full(has.shape, -1, dtype=np.int64)
        self.lrow.ravel()[np.flatnonzero(multi.ravel())] = np.arange(n_multi) + self.choose
        self.srow = np.full(has.shape, -1, dtype=np.int64)
        self.srow.ravel()[np.flatnonzero(has.ravel())] = np.arange(self.n_sim)
        self.n_learn = int(self.choose) + n_multi
