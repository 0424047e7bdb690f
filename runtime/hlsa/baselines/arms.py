"""The arms of a flat bandit: every task of a finite language, with an action for each
of its primitive tasks.

A flat bandit knows nothing of the grammar: each way to run the command (a
derivation, hence a task, and one action for every primitive task of it) is
one arm, valued by the task's success and its known cost. `Arms.of` lists them
in a fixed order (derivations depth first in production order, then the
actions of each position in declaration order), keeping the first derivation of
a task an ambiguous grammar derives twice. A command with a cycle of
nonterminals has infinitely many derivations and is refused, and so is one
with more arms than `cap`: the error names the count.

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> lay = Layout.of(Machine.model_validate(EXAMPLE))
>>> Arms.count(lay, 0)  # doctest: +ELLIPSIS
Traceback (most recent call last):
hlsa.errors.OptionsError: command go has infinitely many tasks (the cycle S -> S): ...
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..errors import OptionsError
from ..model.layout import Layout
from ..model.machine import Machine
from ..simulation.dependence import Dependence
from ..simulation.truth import GroundTruth

__all__ = ["CRITERIA", "DEFAULT_CAP", "Arms"]

#: The most arms `Arms.of` makes unless told otherwise.
DEFAULT_CAP = 50_000
#: The optimality criteria of the ground truth, in the order of `prefers_optimum`'s columns.
CRITERIA = ("production", "task")


@dataclass(frozen=True, eq=False)
class Arms:
    """The K arms of a command: derivations, tasks, actions and costs."""

    layout: Layout
    command: int
    #: [K] production ids of each arm's derivation
    derivations: tuple[tuple[int, ...], ...]
    #: [K] primitive ids of each arm's task
    tasks: tuple[tuple[int, ...], ...]
    #: [K, L] flat action id at each position of the task (-1 past its end)
    actions: np.ndarray
    #: [K] number of primitive tasks
    length: np.ndarray
    #: [K] rho * the sum of the actions' costs (the null cost for the empty task)
    rho_cost: np.ndarray

    @classmethod
    def of(cls, machine: Machine | Layout, command: str | int | None = None,
           cap: int = DEFAULT_CAP) -> Arms:
        """Every arm of `command` (default: the first); OptionsError for an infinite
        language or more than `cap` arms."""
        lay = Layout.of(machine)
        c = _command(lay, command)
        if isinstance(cap, bool) or not isinstance(cap, int) or cap < 1:
            raise OptionsError(f"cap must be a positive whole number of arms, not {cap!r}")
        n = cls.count(lay, c)
        name = lay.commands[c]
        if n > cap:
            raise OptionsError(f"command {name} has {n} arms (a task with an action for each of "
                               f"its primitive tasks), over the cap of {cap}: a flat bandit "
                               f"keeps statistics per arm; raise cap= if you mean it")
        derivations: list[tuple[int, ...]] = []
        tasks: list[tuple[int, ...]] = []
        rows: list[tuple[int, ...]] = []
        seen: set[tuple[int, ...]] = set()
        for deriv in _derivations(lay, lay.command_start[c]):
            task = tuple(e for i in deriv for e in lay.production_terminals[i])
            for acts in itertools.product(*(lay.primitive_actions[e] for e in task)):
                if acts in seen:        # the same task by another derivation
                    continue
                seen.add(acts)
                derivations.append(deriv)
                tasks.append(task)
                rows.append(acts)
        K = len(rows)
        L = max([len(r) for r in rows] + [1])
        actions = np.full((K, L), -1, dtype=np.int64)
        for k, r in enumerate(rows):
            actions[k, :len(r)] = r
        length = np.array([len(r) for r in rows], dtype=np.int64)
        cost = np.where(actions >= 0, lay.cost[np.maximum(actions, 0)], 0.0).sum(axis=1)
        rho_cost = lay.rho * cost
        rho_cost[length == 0] = lay.rho * lay.null_cost
        for a in (actions, length, rho_cost):
            a.setflags(write=False)
        return cls(lay, c, tuple(derivations), tuple(tasks), actions, length, rho_cost)

    @staticmethod
    def count(machine: Machine | Layout, command: str | int | None = None) -> int:
        """How many arms `Arms.of` would make before dropping a task derived twice (exact);
        OptionsError for an infinite language."""
        lay = Layout.of(machine)
        c = _command(lay, command)
        _check_finite(lay, c)
        memo: dict[int, int] = {}

        def n(x: int) -> int:
            if x not in memo:
                total = 0
                for i in lay.nonterminal_productions[x]:
                    ways = 1
                    for e in lay.production_terminals[i]:
                        ways *= len(lay.primitive_actions[e])
                    nxt = int(lay.production_next[i])
                    total += ways * (1 if nxt < 0 else n(nxt))
                memo[x] = total
            return memo[x]

        return n(lay.command_start[c])

    # -- queries ----------------------------------------------------------------------

    def __len__(self) -> int:
        return len(self.tasks)

    @property
    def learnable(self) -> np.ndarray:
        """[K] True for an arm with an action to execute (the empty task's value is known)."""
        return self.length > 0

    @property
    def fixed(self) -> np.ndarray:
        """[K] the known success probability of an arm without actions (the null
        reliability), NaN for the others."""
        out = np.full(len(self), np.nan)
        out[self.length == 0] = self.layout.null_reliability
        return out

    def name(self, k: int) -> str:
        """`e3:a31 e4:a41 e1:a12 e2:a23` (`eps` for the empty task)."""
        lay = self.layout
        parts = [f"{lay.primitives[e]}:{lay.actions[a]}"
                 for e, a in zip(self.tasks[k], self.actions[k, :self.length[k]].tolist(),
                                 strict=True)]
        return " ".join(parts) if parts else "eps"

    def index(self, actions: tuple[str, ...] | list[str]) -> int:
        """The arm that runs these actions (by name, in task order); OptionsError if none."""
        lay = self.layout
        try:
            ids = tuple(lay.actions.index(a) for a in actions)
        except ValueError:
            raise OptionsError(f"unknown action among {list(actions)}") from None
        for k in range(len(self)):
            if self.length[k] == len(ids) and tuple(self.actions[k, :len(ids)].tolist()) == ids:
                return k
        raise OptionsError(f"no arm runs {' '.join(actions) or 'eps'}")

    def true_J(self, reliability: np.ndarray, dependence: Dependence | None = None
               ) -> np.ndarray:
        """[S, K] true J = 1 - R + rho * sum C of every arm, R the probability that all its
        actions succeed: from [S, A] true success probabilities, and with `dependence` (a
        scenario's `[[when]]` rules) each action's given that all before it succeeded.
        The empty task has the null values."""
        r = np.asarray(reliability, dtype=np.float64)
        S, K = r.shape[0], len(self)
        R = np.ones((S, K))
        lay = self.layout
        for s in range(S):
            status = None if dependence is None else dependence.fresh(K)
            for j in range(self.actions.shape[1]):
                a = self.actions[:, j]
                run = np.flatnonzero(a >= 0)
                if status is None:
                    R[s, run] *= r[s, a[run]]
                    continue
                states = np.full(run.size, s, dtype=np.int64)
                R[s, run] *= dependence.reliability(a[run], states, status,  # type: ignore[union-attr]
                                                    run)
                dependence.record(status, lay.action_primitive[a[run]],  # type: ignore[union-attr]
                                  np.ones(run.size, dtype=bool), run)
        R[:, self.length == 0] = lay.null_reliability
        return (1.0 - R) + self.rho_cost[None, :]

    def optimal(self, truth: GroundTruth) -> np.ndarray:
        """[2, S, K] True for the optimal arms of each state by each criterion (`CRITERIA`),
        as the HLSA's metrics judge a preference: by "production", the arms whose derivation
        takes an optimal production at every conflicting subset along the truth's optimal
        derivation, with an optimal action for every primitive task; by "task", the arms of
        the truth's whole-task optimum, its derivation with its optimal actions (per position,
        with dependent outcomes)."""
        S = self.layout.n_states
        out = np.zeros((2, S, len(self)), dtype=bool)
        for s in range(S):
            best = truth.optimum(s, "production")
            if best is not None:
                for k in range(len(self)):
                    out[0, s, k] = self._along(k, s, best[1], truth, None)
            whole = truth.task_optimum[s] if truth.task_optimum else None
            if whole is not None:
                per_position = whole.actions or None
                for k in range(len(self)):
                    out[1, s, k] = self._along(k, s, whole.derivation, truth, per_position,
                                               exact=True)
        return out

    def _along(self, k: int, s: int, deriv: tuple[int, ...], truth: GroundTruth,
               per_position: tuple[tuple[int, ...], ...] | None, exact: bool = False) -> bool:
        """Arm k takes derivation `deriv` (or, unless `exact`, optimal productions in its
        place) and an optimal action at every position."""
        lay = self.layout
        mine = self.derivations[k]
        if len(mine) != len(deriv):
            return False
        for i, j in zip(mine, deriv, strict=True):
            if i == j:
                continue
            x = int(lay.production_nonterminal[j])
            if exact or int(lay.production_nonterminal[i]) != x or \
                    i not in truth.optimal_productions[s].get(x, (j,)):
                return False
        for pos, (e, a) in enumerate(zip(self.tasks[k], self.actions[k].tolist(),
                                         strict=False)):
            allowed = per_position[pos] if per_position is not None else \
                truth.optimal_actions[s].get(e, (a,))
            if a not in allowed:
                return False
        return True


def _command(lay: Layout, command: str | int | None) -> int:
    if isinstance(command, int) and not isinstance(command, bool):
        if not 0 <= command < len(lay.commands):
            raise OptionsError(f"machine {lay.machine.name} has no command number {command}")
        return command
    if command is not None and not isinstance(command, str):
        raise OptionsError(f"command must be a name, not {command!r}")
    return lay.command_index(command)


def _check_finite(lay: Layout, c: int) -> None:
    """OptionsError naming a cycle of nonterminals reachable from the command's start."""
    colour: dict[int, int] = {}
    stack: list[int] = []

    def visit(x: int) -> list[int] | None:
        colour[x] = 1
        stack.append(x)
        for i in lay.nonterminal_productions[x]:
            y = int(lay.production_next[i])
            if y < 0:
                continue
            if colour.get(y) == 1:
                return [*stack[stack.index(y):], y]
            if colour.get(y) is None and (found := visit(y)) is not None:
                return found
        stack.pop()
        colour[x] = 2
        return None

    cycle = visit(lay.command_start[c])
    if cycle is not None:
        names = " -> ".join(lay.nonterminals[x] for x in cycle)
        grows = any(lay.production_terminals[i] for x, y in itertools.pairwise(cycle)
                    for i in lay.nonterminal_productions[x] if int(lay.production_next[i]) == y)
        what = "tasks" if grows else "derivations"
        raise OptionsError(f"command {lay.commands[c]} has infinitely many {what} (the cycle "
                           f"{names}): a flat bandit needs a finite language")


def _derivations(lay: Layout, x: int) -> list[tuple[int, ...]]:
    """Every derivation from x (the grammar below x is acyclic), depth first."""
    out: list[tuple[int, ...]] = []
    for i in lay.nonterminal_productions[x]:
        nxt = int(lay.production_next[i])
        if nxt < 0:
            out.append((i,))
        else:
            out.extend((i, *rest) for rest in _derivations(lay, nxt))
    return out
