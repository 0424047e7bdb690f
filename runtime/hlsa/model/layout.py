"""Integer-indexed arrays compiled from a machine, shared by every engine.

Actions are numbered flat, grouped contiguously by primitive in declaration
order; nonterminals of all commands are numbered flat, grouped by command,
and productions flat, grouped by nonterminal. Names are kept for reporting.

A context-free command (version 2) is held too: `command_context_free` says
which commands are, and `production_symbols` gives every production's whole
right-hand side in order (the engines derive such a command leftmost, with a
stack: `hlsa.model.derivation`).

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> lay = Layout.of(Machine.model_validate(EXAMPLE))
>>> lay.actions, lay.primitive_actions
(('a1', 'a2', 'a3'), (range(0, 1), range(1, 3)))
>>> [lay.production_text[i] for i in range(lay.n_productions)]
['S -> e1 S', 'S -> e2']
>>> lay.conflicting.tolist(), lay.multi_action.tolist()
([True], [False, True])
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import OptionsError
from .machine import Machine

__all__ = ["Layout"]


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Layout:
    """A machine as flat arrays: `[S, A]` priors, `[S, P]` probabilities and index tables."""

    machine: Machine
    states: tuple[str, ...]
    # -- bottom stage -----------------------------------------------------
    actions: tuple[str, ...]
    primitives: tuple[str, ...]
    action_primitive: np.ndarray          # [A] primitive of each action
    primitive_actions: tuple[range, ...]  # [E] its actions' flat ids
    cost: np.ndarray                      # [A]
    prior: np.ndarray                     # [S, A] initial R
    confidence: np.ndarray                # [S, A] initial W_R
    q0: np.ndarray                        # [S, A] initial q
    # -- top stage --------------------------------------------------------
    nonterminals: tuple[str, ...]         # [X] names (may repeat across commands)
    nonterminal_command: np.ndarray       # [X]
    nonterminal_productions: tuple[range, ...]  # [X] its productions' flat ids
    production_nonterminal: np.ndarray    # [P]
    production_terminals: tuple[tuple[int, ...], ...]  # [P] primitive ids, in order
    production_next: np.ndarray           # [P] nonterminal id, -1 for none (always -1 in a
                                          #     context-free command)
    production_text: tuple[str, ...]      # [P] `S -> e3 A`, `T -> pick T place`
    p0: np.ndarray                        # [S, P] initial p
    commands: tuple[str, ...]
    command_start: tuple[int, ...]        # [C] start nonterminal id
    command_nonterminals: tuple[range, ...]  # [C] its nonterminals' ids
    #: [P] the whole right-hand side in order: primitive id e as e, nonterminal id x as ~x
    #: (= -1 - x, negative). A regular production is its terminals then ~next.
    production_symbols: tuple[tuple[int, ...], ...]
    #: [C] whether the command is context-free (leftmost derivation with a stack).
    command_context_free: tuple[bool, ...]
    # -- settings ---------------------------------------------------------
    rho: float
    null_reliability: float
    null_cost: float

    @classmethod
    def of(cls, machine: Machine | Layout) -> Layout:
        """Number everything in `machine` (a Layout is returned as it is)."""
        return machine if isinstance(machine, Layout) else cls._number(machine)

    @classmethod
    def _number(cls, machine: Machine) -> Layout:
        if not isinstance(machine, Machine):
            raise OptionsError(f"expected an hlsa.Machine (e.g. hlsa.Machine.load(path)), "
                               f"not {type(machine).__name__}")
        actions: list[str] = []
        action_primitive: list[int] = []
        ranges: list[range] = []
        cost: list[float] = []
        prior: list[list[float]] = []
        confidence: list[list[float]] = []
        q0: list[list[float]] = []
        prim_id: dict[str, int] = {}
        for e, prim in enumerate(machine.primitives):
            prim_id[prim.name] = e
            start = len(actions)
            for a in prim.actions:
                actions.append(a.name)
                action_primitive.append(e)
                cost.append(a.cost)
                prior.append(list(a.prior))
                confidence.append(list(a.confidence))
                q0.append(list(a.probability))
            ranges.append(range(start, len(actions)))

        nts: list[str] = []
        nt_cmd: list[int] = []
        nt_prods: list[range] = []
        prod_nt: list[int] = []
        prod_terms: list[tuple[int, ...]] = []
        prod_next: list[int] = []
        prod_text: list[str] = []
        prod_symbols: list[tuple[int, ...]] = []
        p0: list[list[float]] = []
        cmd_start: list[int] = []
        cmd_nts: list[range] = []
        for c, cmd in enumerate(machine.commands):
            first = len(nts)
            ids = {nt.name: first + i for i, nt in enumerate(cmd.nonterminals)}
            for nt in cmd.nonterminals:
                x = len(nts)
                nts.append(nt.name)
                nt_cmd.append(c)
                pstart = len(prod_nt)
                for prod in nt.productions:
                    prod_nt.append(x)
                    terms = tuple(prim_id[t] for t in prod.terminals)
                    prod_terms.append(terms)
                    prod_next.append(-1 if prod.next is None else ids[prod.next])
                    prod_text.append(prod.text(nt.name))
                    if prod.symbols is not None:
                        prod_symbols.append(tuple(prim_id[s] if s in prim_id else ~ids[s]
                                                  for s in prod.symbols))
                    else:
                        prod_symbols.append(terms + ((~prod_next[-1],) if prod.next else ()))
                    p0.append(list(prod.probability))
                nt_prods.append(range(pstart, len(prod_nt)))
            cmd_start.append(ids[cmd.start])
            cmd_nts.append(range(first, len(nts)))
        s = machine.settings
        return cls(
            machine=machine,
            states=tuple(machine.states),
            actions=tuple(actions),
            primitives=tuple(p.name for p in machine.primitives),
            action_primitive=_frozen(np.array(action_primitive, dtype=np.int64)),
            primitive_actions=tuple(ranges),
            cost=_frozen(np.array(cost, dtype=np.float64)),
            prior=_frozen(np.array(prior, dtype=np.float64).T.copy()),
            confidence=_frozen(np.array(confidence, dtype=np.float64).T.copy()),
            q0=_frozen(np.array(q0, dtype=np.float64).T.copy()),
            nonterminals=tuple(nts),
            nonterminal_command=_frozen(np.array(nt_cmd, dtype=np.int64)),
            nonterminal_productions=tuple(nt_prods),
            production_nonterminal=_frozen(np.array(prod_nt, dtype=np.int64)),
            production_terminals=tuple(prod_terms),
            production_next=_frozen(np.array(prod_next, dtype=np.int64)),
            production_text=tuple(prod_text),
            p0=_frozen(np.array(p0, dtype=np.float64).T.copy()),
            commands=tuple(c.name for c in machine.commands),
            command_start=tuple(cmd_start),
            command_nonterminals=tuple(cmd_nts),
            production_symbols=tuple(prod_symbols),
            command_context_free=tuple(c.context_free for c in machine.commands),
            rho=float(s.rho),
            null_reliability=float(s.null_reliability),
            null_cost=float(s.null_cost),
        )

    # -- sizes ----------------------------------------------------------------

    @property
    def n_states(self) -> int:
        return len(self.states)

    @property
    def n_actions(self) -> int:
        return len(self.actions)

    @property
    def n_primitives(self) -> int:
        return len(self.primitives)

    @property
    def n_nonterminals(self) -> int:
        return len(self.nonterminals)

    @property
    def n_productions(self) -> int:
        return len(self.production_text)

    # -- derived tables ------------------------------------------------------

    @property
    def production_next_list(self) -> list[int]:
        """`production_next` as a Python list (fast scalar access for the ask/tell path)."""
        return self._lists()[0]

    @property
    def production_nonterminal_list(self) -> list[int]:
        """`production_nonterminal` as a Python list."""
        return self._lists()[1]

    @property
    def cost_list(self) -> list[float]:
        """`cost` as a Python list."""
        return self._lists()[2]

    def _lists(self) -> tuple[list[int], list[int], list[float]]:
        cached = self.__dict__.get("_cached_lists")
        if cached is None:
            cached = (self.production_next.tolist(), self.production_nonterminal.tolist(),
                      self.cost.tolist())
            object.__setattr__(self, "_cached_lists", cached)
        return cached

    @property
    def production_nonterminals(self) -> tuple[tuple[int, ...], ...]:
        """[P] the nonterminal ids of each production's right-hand side, in order (a regular
        production: `(next,)` or `()`)."""
        cached = self.__dict__.get("_cached_children")
        if cached is None:
            cached = tuple(tuple(~s for s in syms if s < 0) for syms in self.production_symbols)
            object.__setattr__(self, "_cached_children", cached)
        return cached

    @property
    def conflicting(self) -> np.ndarray:
        """[X] True for a nonterminal with more than one production (it learns)."""
        return np.array([len(r) > 1 for r in self.nonterminal_productions])

    @property
    def multi_action(self) -> np.ndarray:
        """[E] True for a primitive task with more than one action (it learns)."""
        return np.array([len(r) > 1 for r in self.primitive_actions])

    def command_index(self, name: str | None) -> int:
        """Position of command `name` (None: the first); OptionsError if unknown."""
        if name is None:
            return 0
        try:
            return self.commands.index(name)
        except ValueError:
            raise OptionsError(f"machine {self.machine.name} has no command {name!r} "
                               f"(it has: {', '.join(self.commands)})") from None

    def state_index(self, name: str) -> int:
        """Position of state `name`; OptionsError if unknown."""
        try:
            return self.states.index(name)
        except ValueError:
            raise OptionsError(f"machine {self.machine.name} has no state {name!r} "
                               f"(it has: {', '.join(self.states)})") from None

    def reachable(self, command: int) -> tuple[int, ...]:
        """Nonterminal ids reachable from the command's start symbol, in id order."""
        seen = {self.command_start[command]}
        todo = [self.command_start[command]]
        while todo:
            x = todo.pop()
            for p in self.nonterminal_productions[x]:
                for s in self.production_symbols[p]:
                    if s < 0 and ~s not in seen:
                        seen.add(~s)
                        todo.append(~s)
        return tuple(sorted(seen))

    def command_productions(self, command: int) -> range:
        """Flat ids of every production of the command (contiguous)."""
        nts = self.command_nonterminals[command]
        return range(self.nonterminal_productions[nts.start].start,
                     self.nonterminal_productions[nts.stop - 1].stop)

    def learning_nonterminals(self, command: int) -> tuple[int, ...]:
        """Conflicting nonterminals reachable from the command's start."""
        return tuple(x for x in self.reachable(command)
                     if len(self.nonterminal_productions[x]) > 1)

    def used_primitives(self, command: int) -> tuple[int, ...]:
        """Primitive ids occurring in productions reachable from the command's start."""
        used = {e for x in self.reachable(command) for p in self.nonterminal_productions[x]
                for e in self.production_terminals[p]}
        return tuple(sorted(used))

    def learning_primitives(self, command: int) -> tuple[int, ...]:
        """Used primitives with more than one action."""
        return tuple(e for e in self.used_primitives(command)
                     if len(self.primitive_actions[e]) > 1)

    def same_machine(self, other: Layout) -> bool:
        """True when both number the same states, actions and productions."""
        return (self.states == other.states and self.actions == other.actions
                and self.production_text == other.production_text
                and self.commands == other.commands)
