"""Outcomes that depend on earlier outcomes of the same episode (a scenario's `[[when]]`).

A rule says: while primitive task `after` had `outcome` earlier in the
episode (its last execution succeeded, failed, or it was not executed), the
actions it names succeed with other reliabilities. The simulators and the
engine keep, per replica and episode, the last outcome of every primitive
task some rule refers to, and ask `reliability` for the success probability
of each execution. The rules are tried in file order; the first that holds
gives the value.

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> from hlsa.simulation.scenario import Scenario
>>> m = Machine.model_validate(EXAMPLE)
>>> sc = Scenario.parse('[scenario]\\nepisodes = 3\\n[reliability]\\na1 = 0.9\\na2 = 0.5\\n'
...                     'a3 = 0.5\\n[[when]]\\nafter = "e1"\\nreliability = { a3 = 0.95 }\\n', m)
>>> dep = Dependence(sc)
>>> status = dep.fresh(1)
>>> float(dep.reliability(np.array([2]), np.array([0]), status)[0])   # e1 not run yet
0.5
>>> dep.record(status, np.array([0]), np.array([True]), np.array([0]))  # e1 succeeded
>>> float(dep.reliability(np.array([2]), np.array([0]), status)[0])
0.95
"""

from __future__ import annotations

import numpy as np

from .scenario import Scenario

__all__ = ["Dependence"]


class Dependence:
    """A scenario's `[[when]]` rules, compiled for arrays of executions."""

    def __init__(self, scenario: Scenario) -> None:
        self.sc = scenario
        self.base = scenario.reliability                       # [S, A]
        refs = sorted({r.after for r in scenario.rules})
        self.ref = {e: k for k, e in enumerate(refs)}           # primitive -> status row
        A = self.base.shape[1]
        self.has_rule = np.zeros(A, dtype=bool)
        #: per rule: status row, outcome, [A] bool of its actions, [S, A] its values
        self.rules: list[tuple[int, int, np.ndarray, np.ndarray]] = []
        for rule in scenario.rules:
            acts = np.zeros(A, dtype=bool)
            acts[list(rule.actions)] = True
            values = np.zeros_like(self.base)
            values[:, list(rule.actions)] = rule.reliability
            self.rules.append((self.ref[rule.after], rule.outcome, acts, values))
            self.has_rule |= acts
        self.n_prim = len(dict.fromkeys(scenario.action_primitives))
        self.row_of = np.full(self.n_prim + 1, -1, dtype=np.int64)
        for e, k in self.ref.items():
            self.row_of[e] = k

    def fresh(self, n: int) -> np.ndarray:
        """The status of n replicas at the start of an episode: nothing executed (0)."""
        return np.zeros((len(self.ref), n), dtype=np.int8)

    def reliability(self, a: np.ndarray, true: np.ndarray, status: np.ndarray,
                    pos: np.ndarray | None = None) -> np.ndarray:
        """Success probability of actions a in true states `true`, for the replicas at
        positions pos of `status` (default: 0..len(a)-1)."""
        r = self.base[true, a]
        ruled = self.has_rule[a]
        if not ruled.any():
            return r
        cols = np.arange(a.size) if pos is None else pos
        done = ~ruled
        for row, outcome, acts, values in self.rules:
            hit = ~done & acts[a] & (status[row, cols] == outcome)
            if hit.any():
                r[hit] = values[true[hit], a[hit]]
                done |= hit
        return r

    def record(self, status: np.ndarray, e: np.ndarray, o: np.ndarray,
               pos: np.ndarray) -> None:
        """Primitives e were executed by the replicas at pos with outcomes o."""
        row = self.row_of[e]
        keep = row >= 0
        if keep.any():
            status[row[keep], pos[keep]] = np.where(o[keep], 1, 2)
