"""The optimum a simulator knows: best actions, productions and task per state.

With true success probabilities `r[s,a]`: the optimal action of primitive e
in state s minimises `1 - r + rho*C`. Two criteria then say which task is
best, and the ground truth gives both:

- *production* (the paper's): the optimal production of a nonterminal
  minimises J computed with the optimal actions' true R and C, a production
  valued by its own terminals only (the null string by the machine's null
  values); the optimal task is the derivation that always uses an optimal
  production (None if that derivation never ends);
- *task*: the optimal task is the task of least whole-task J, the product of
  its primitive tasks' true reliabilities and the sum of their costs, with the
  optimal actions (see `hlsa.learning.valuation`).

When a scenario's outcomes depend on earlier ones (`[[when]]` rules), the
per-production criterion values every action by its `[reliability]` (what
it is when no rule holds: a production's own terminals cannot see the rest of
the task), and the whole-task criterion by enumeration of the tasks (all of a
finite language; those of at most as many productions as the command has
nonterminals, plus two, otherwise): a task's reliability is then the
probability that all its actions succeed, each action's with the rules that
hold after all those before it succeeded, and each position takes the action
of least J there.

Values within 1e-12 of the minimum tie; where optimal actions tie, the first
declared one gives the production values.

>>> import numpy as np
>>> from hlsa.model.machine import EXAMPLE, Machine
>>> lay = Layout.of(Machine.model_validate(EXAMPLE))
>>> t = GroundTruth.compute(lay, np.array([[0.2, 0.5, 0.8]]))
>>> t.to_dict()["nominal"]
{'productions': {'S': 'S -> e2'}, 'actions': {'e1': 'a1', 'e2': 'a3'}}
>>> t.optimal_task_names(0), round(t.optimal_task_cost(0), 12)
(('e2',), 0.5)

Valued by its own terminals, a reliable `S -> e1 S` beats `S -> e2`, and the
optimal derivation never ends:

>>> print(GroundTruth.compute(lay, np.array([[0.9, 0.5, 0.8]])).optimal_task_names(0))
None
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..learning.options import Options
from ..learning.valuation import Best, best_task, enumerate_tasks
from ..learning.valuations import VALUATIONS
from ..model.derivation import fixed_derivation, yield_of
from ..model.layout import Layout
from .dependence import Dependence

__all__ = ["CRITERIA", "GroundTruth", "Required", "criterion_of"]

TIE = 1e-12

#: The two criteria of optimality, the paper's first.
CRITERIA = ("production", "task")


def criterion_of(options: Options) -> str:
    """The criterion a run is judged by: its valuation's (a valuation of whole tasks: the
    whole-task criterion; otherwise the paper's, per production)."""
    return "task" if VALUATIONS.of(options).whole_task else "production"


@dataclass(frozen=True)
class Required:
    """The choices an optimal task needs: per conflicting subset on its derivation the
    productions that may be most probable, per multi-action primitive of the task the
    actions that may be most probable (everything else is not judged)."""

    productions: dict[int, tuple[int, ...]]
    actions: dict[int, tuple[int, ...]]


@dataclass(frozen=True, eq=False)
class GroundTruth:
    """Optimal choices per state for one command, from true reliabilities."""

    layout: Layout
    command: int
    reliability: np.ndarray                      # [S, A] true r
    action_cost: np.ndarray                      # [S, A] true J of every action
    production_cost: np.ndarray                  # [S, P] true J of every production
    optimal_actions: tuple[dict[int, tuple[int, ...]], ...]       # per state: e -> best actions
    optimal_productions: tuple[dict[int, tuple[int, ...]], ...]   # per state: X -> best prods
    optimal_tasks: tuple[tuple[int, ...] | None, ...]             # per state
    #: per state: the least whole-task J task (None: the command derives none)
    task_optimum: tuple[Best | None, ...] = ()
    #: per state: the production criterion's optimal derivation (None: it never ends)
    optimal_derivations: tuple[tuple[int, ...] | None, ...] = ()

    @classmethod
    def compute(cls, layout: Layout, reliability: np.ndarray, command: int = 0,
                dependence: Dependence | None = None) -> GroundTruth:
        """The optimum for true reliabilities [S, A] (and `dependence`, a scenario's rules of
        dependent outcomes, if it has any)."""
        lay = layout
        r = np.asarray(reliability, dtype=np.float64)
        S = lay.n_states
        J_a = (1.0 - r) + lay.rho * lay.cost[None, :]
        J_p = np.zeros((S, lay.n_productions))
        best_a: list[dict[int, tuple[int, ...]]] = []
        best_p: list[dict[int, tuple[int, ...]]] = []
        tasks: list[tuple[int, ...] | None] = []
        derivations: list[tuple[int, ...] | None] = []
        whole: list[Best | None] = []
        prims = lay.used_primitives(command)
        nts = lay.reachable(command)
        for s in range(S):
            acts = {e: _argmins([float(J_a[s, a]) for a in lay.primitive_actions[e]],
                                lay.primitive_actions[e].start)
                    for e in range(lay.n_primitives)}
            for i in range(lay.n_productions):
                R, C = 1.0, 0.0
                terms = lay.production_terminals[i]
                for e in terms:
                    a = acts[e][0]
                    R *= float(r[s, a])
                    C += float(lay.cost[a])
                if not terms:
                    R, C = lay.null_reliability, lay.null_cost
                J_p[s, i] = (1.0 - R) + lay.rho * C
            prods = {x: _argmins([float(J_p[s, i]) for i in lay.nonterminal_productions[x]],
                                 lay.nonterminal_productions[x].start)
                     for x in nts}
            best_a.append({e: acts[e] for e in prims})
            best_p.append({x: prods[x] for x in nts if len(lay.nonterminal_productions[x]) > 1})
            deriv = _derivation(lay, command, prods)
            derivations.append(deriv)
            tasks.append(None if deriv is None else _task(lay, command, deriv))
            if dependence is None or not dependence.rules:
                values = {e: (float(r[s, acts[e][0]]), float(lay.cost[acts[e][0]]))
                          for e in prims}
                whole.append(best_task(lay, command, values))
            else:
                whole.append(_enumerated(lay, command, s, dependence))
        for a in (r, J_a, J_p):
            a.setflags(write=False)
        return cls(lay, command, r, J_a, J_p, tuple(best_a), tuple(best_p), tuple(tasks),
                   tuple(whole), tuple(derivations))

    def optimum(self, s: int, criterion: str = "production"
                ) -> tuple[tuple[int, ...], tuple[int, ...], float] | None:
        """(task, derivation, true J) of the optimal task in state s by `criterion`
        ("production" or "task"); None when there is none (a derivation that never ends)."""
        if criterion == "task":
            best = self.task_optimum[s]
            return None if best is None else (best.task, best.derivation, best.J)
        deriv = self.optimal_derivations[s]
        task = self.optimal_tasks[s]
        J = self.optimal_task_cost(s)
        return None if deriv is None or task is None or J is None else (task, deriv, J)

    def required(self, s: int, criterion: str = "production") -> Required | None:
        """The choices the optimal task of state s by `criterion` needs (see `Required`):
        at every conflicting subset its derivation passes, the optimal productions (the
        production criterion) or the production it takes (the task criterion); at every
        multi-action primitive of the task, its optimal actions (at that position, with
        dependent outcomes). None when no replica can be at that optimum: there is none,
        or it needs two different choices of one subset or primitive."""
        if criterion not in CRITERIA:
            raise ValueError(f"criterion must be one of {CRITERIA}, not {criterion!r}")
        opt = self.optimum(s, criterion)
        if opt is None:
            return None
        lay = self.layout
        task, derivation, _ = opt
        prods: dict[int, tuple[int, ...]] = {}
        for i in derivation:
            x = int(lay.production_nonterminal[i])
            if len(lay.nonterminal_productions[x]) < 2:
                continue
            want = self.optimal_productions[s][x] if criterion == "production" else (int(i),)
            if prods.setdefault(x, want) != want:
                return None
        best = self.task_optimum[s] if criterion == "task" else None
        per_position = best.actions if best is not None and best.actions else None
        acts: dict[int, tuple[int, ...]] = {}
        for j, e in enumerate(task):
            if len(lay.primitive_actions[e]) < 2:
                continue
            want = (self.optimal_actions[s][e] if per_position is None
                    else tuple(int(a) for a in per_position[j]))
            if acts.setdefault(e, want) != want:
                return None
        return Required(prods, acts)

    def optimal_task_names(self, s: int) -> tuple[str, ...] | None:
        """The optimal task in state `s` as primitive names (None: it never ends)."""
        task = self.optimal_tasks[s]
        return None if task is None else tuple(self.layout.primitives[e] for e in task)

    def optimal_task_cost(self, s: int) -> float | None:
        """True J = 1 - prod r + rho * sum C of the optimal task, with the optimal actions."""
        task = self.optimal_tasks[s]
        if task is None:
            return None
        lay = self.layout
        R, C = 1.0, 0.0
        for e in task:
            a = self.optimal_actions[s][e][0]
            R *= float(self.reliability[s, a])
            C += float(lay.cost[a])
        if not task:
            R, C = lay.null_reliability, lay.null_cost
        return (1.0 - R) + lay.rho * C

    def to_dict(self) -> dict[str, dict[str, dict[str, str]]]:
        """`{STATE: {"productions": {X: "<production>"}, "actions": {e: a}}}` (first optimum)."""
        lay = self.layout
        out: dict[str, Any] = {}
        for s, name in enumerate(lay.states):
            out[name] = {
                "productions": {lay.nonterminals[x]: lay.production_text[ids[0]]
                                for x, ids in self.optimal_productions[s].items()},
                "actions": {lay.primitives[e]: lay.actions[ids[0]]
                            for e, ids in self.optimal_actions[s].items()},
            }
        return out


def _argmins(values: list[float], offset: int) -> tuple[int, ...]:
    low = min(values)
    return tuple(offset + k for k, v in enumerate(values) if v <= low + TIE)


#: Most tasks the whole-task optimum enumerates with dependent outcomes.
ENUMERATION_CAP = 200_000


def _enumerated(lay: Layout, command: int, s: int, dep: Dependence) -> Best | None:
    """The least-J task by enumeration, with dependent outcomes."""
    depth = lay.n_nonterminals + 2
    best: Best | None = None
    for count, (task, derivation) in enumerate(enumerate_tasks(lay, command, depth)):
        if count >= ENUMERATION_CAP:
            break
        J, actions = _dependent_value(lay, task, s, dep)
        if best is None or J < best.J - TIE:
            best = Best(J, task, derivation, actions)
    return best


def _dependent_value(lay: Layout, task: tuple[int, ...], s: int, dep: Dependence
                     ) -> tuple[float, tuple[tuple[int, ...], ...]]:
    """J of a task with dependent outcomes (each position's action of least J, after all
    before it succeeded), and those actions."""
    if not task:
        return (1.0 - lay.null_reliability) + lay.rho * lay.null_cost, ()
    status = dep.fresh(1)
    R, C = 1.0, 0.0
    actions = []
    for e in task:
        acts = lay.primitive_actions[e]
        ids = np.arange(acts.start, acts.stop)
        rs = dep.reliability(ids, np.full(ids.size, s), status, np.zeros(ids.size, dtype=np.int64))
        J = [(1.0 - float(rs[k])) + lay.rho * float(lay.cost[a]) for k, a in enumerate(ids)]
        low = min(J)
        best = tuple(int(a) for k, a in enumerate(ids) if J[k] <= low + TIE)
        k0 = int(best[0] - acts.start)
        R *= float(rs[k0])
        C += float(lay.cost[best[0]])
        actions.append(best)
        dep.record(status, np.array([e]), np.array([True]), np.array([0]))
    return (1.0 - R) + lay.rho * C, tuple(actions)


def _task(lay: Layout, command: int, derivation: tuple[int, ...]) -> tuple[int, ...]:
    """The task of a derivation of the command."""
    if lay.command_context_free[command]:
        return tuple(yield_of(lay, derivation, lay.command_start[command])[0])
    return tuple(e for i in derivation for e in lay.production_terminals[i])


def _derivation(lay: Layout, command: int,
                prods: dict[int, tuple[int, ...]]) -> tuple[int, ...] | None:
    """The derivation that always takes the first optimal production (None: endless; for a
    context-free command, a tree: leftmost, None too when it is larger than
    `FIXED_CAP`)."""
    if lay.command_context_free[command]:
        return fixed_derivation(lay, lay.command_start[command],
                                {x: ids[0] for x, ids in prods.items()})
    x = lay.command_start[command]
    seen: set[int] = set()
    out: list[int] = []
    while x >= 0:
        if x in seen:
            return None
        seen.add(x)
        i = prods[x][0]
        out.append(i)
        x = int(lay.production_next[i])
    return tuple(out)
