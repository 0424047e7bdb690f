"""Metrics reduced where a run ends: small partial results, combined exactly.

A task (one `simulate` call) reduces its `RunResult` to one partial per
metric column, on the worker, so that only these travel:

- `Moments` (replicas n, mean, sum of squared deviations m2) for a mean over
  replicas (a fraction, a probability, a regret), or m2 None when only the
  mean is known (e.g. from the mean trajectories);
- `Curve` (replicas n, the mean over replicas after episodes 0..T) for a
  metric of the mean trajectory (`reach`), reduced to its value only once
  the point's tasks are combined.

The partials of a point's tasks are combined in task order, with weights n
and pooled variances (Chan et al.'s update), whatever order the tasks
finished in; a point of one task keeps its partials as they are, bit for bit.

>>> a, b = Moments.of(np.array([1.0, 2.0])), Moments.of(np.array([3.0, 4.0, 5.0]))
>>> c = Moments.combine([a, b])
>>> c.n, c.mean, c.m2 == Moments.of(np.array([1.0, 2.0, 3.0, 4.0, 5.0])).m2
(5, 3.0, True)
>>> Curve.combine([Curve(1, (0.0, 0.5, 1.0)), Curve(3, (0.0, 1.0, 1.0))]).first(0.8)
1
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import StudyError
from ..learning.state import LearningState
from ..results.run_result import RunResult
from .metrics import Metric

__all__ = ["Curve", "Moments", "Partial", "plan", "point_values", "reduce_run"]


@dataclass(frozen=True)
class Moments:
    """n replicas, their mean and sum of squared deviations (None: spread unknown)."""

    n: int
    mean: float
    m2: float | None

    @classmethod
    def of(cls, x: np.ndarray) -> Moments:
        x = np.asarray(x, dtype=np.float64)
        if x.size == 0:
            return cls(0, math.nan, 0.0)
        mean = float(x.mean())
        return cls(int(x.size), mean, float(np.square(x - mean).sum()))

    @classmethod
    def fraction(cls, n: int, f: float) -> Moments:
        """A fraction f of n replicas (the m2 of n indicators)."""
        return cls(n, float(f), float(n * f * (1.0 - f))) if n else cls(0, math.nan, 0.0)

    @classmethod
    def combine(cls, parts: Sequence[Moments]) -> Moments:
        if len(parts) == 1:
            return parts[0]
        n, mean, m2 = 0, 0.0, 0.0
        known = True
        for p in parts:
            if p.n == 0:
                continue
            if n == 0:
                n, mean, m2 = p.n, p.mean, p.m2 or 0.0
                known = p.m2 is not None
                continue
            total = n + p.n
            delta = p.mean - mean
            mean = (n * mean + p.n * p.mean) / total
            if p.m2 is None:
                known = False
            else:
                m2 = m2 + p.m2 + delta * delta * n * p.n / total
            n = total
        if n == 0:
            return cls(0, math.nan, 0.0)
        return cls(n, mean, m2 if known else None)

    @property
    def sd(self) -> float | None:
        """Population standard deviation over the replicas (None when unknown)."""
        if self.m2 is None or self.n == 0:
            return None
        return math.sqrt(max(self.m2, 0.0) / self.n)


@dataclass(frozen=True)
class Curve:
    """The mean over n replicas after episodes 0, 1, ..., T (NaN where unknown)."""

    n: int
    values: tuple[float, ...]

    @classmethod
    def combine(cls, parts: Sequence[Curve]) -> Curve:
        if len(parts) == 1:
            return parts[0]
        n = sum(p.n for p in parts)
        acc = np.zeros(len(parts[0].values))
        for p in parts:
            acc += p.n * np.asarray(p.values)
        return cls(n, tuple(float(v) for v in acc / n))

    def first(self, threshold: float) -> int | None:
        """The first episode at which the mean is at least `threshold` (None: never)."""
        hits = np.flatnonzero(np.asarray(self.values) >= threshold)
        return int(hits[0]) if hits.size else None


Partial = Moments | Curve


def combine(parts: Sequence[Partial]) -> Partial:
    """One partial of a point from those of its tasks (in task order)."""
    if isinstance(parts[0], Curve):
        return Curve.combine([p for p in parts if isinstance(p, Curve)])
    return Moments.combine([p for p in parts if isinstance(p, Moments)])


def point_values(metrics: Sequence[Metric],
                 tasks: Sequence[Sequence[Partial]]) -> dict[str, dict[str, Any]]:
    """Per column, the point's value and spread over replicas (`{"value", "sd"}`)."""
    out: dict[str, dict[str, Any]] = {}
    for k, m in enumerate(metrics):
        part = combine([t[k] for t in tasks])
        if isinstance(part, Curve):
            assert m.threshold is not None
            out[m.column] = {"value": part.first(m.threshold), "sd": None}
        else:
            value = None if part.n == 0 or math.isnan(part.mean) else part.mean
            out[m.column] = {"value": value, "sd": None if value is None else part.sd}
    return out


# -- from a run -------------------------------------------------------------------------

def plan(metrics: Sequence[Metric], episodes: int) -> tuple[tuple[str, ...], tuple[int, ...]]:
    """For runs of `episodes` episodes: the kinds of trajectories the metrics need
    (`simulate(record=...)`) and the episodes (before the last) after which they need the
    per-replica learning states (`simulate(snapshots=...)`)."""
    kinds: set[str] = set()
    states: set[int] = set()
    for m in metrics:
        early = m.at is not None and m.at < episodes
        if m.name == "reach":
            assert m.inner is not None
            kinds.add(m.inner.name if m.inner.name in ("p", "q") else "metrics")
        elif m.name in ("p", "q") and early:
            kinds.add(m.name)
        elif m.name in ("at_optimum", "R", "most_probable") and early:
            states.add(m.at or episodes)
        elif m.name in ("regret", "prefers_optimum"):
            kinds.add("metrics")
    return tuple(sorted(kinds)), tuple(sorted(states))


def reduce_run(result: RunResult, metrics: Sequence[Metric]) -> list[Partial]:
    """One partial per metric column of a run that recorded what `plan` says."""
    view = _View(result)
    return [view.partial(m) for m in metrics]


class _View:
    def __init__(self, result: RunResult) -> None:
        self.r = result
        self.lay = result.layout
        self.n = result.replicas
        self.T = result.episodes
        self.traj = result.trajectories
        self._at: dict[int, RunResult] = {}

    def need(self, what: str) -> np.ndarray:
        """A recorded trajectory (StudyError if the run did not record it)."""
        value = getattr(self.traj, what, None) if self.traj is not None else None
        if value is None:
            raise StudyError(f"the run did not record the per-episode {what} a metric needs")
        return np.asarray(value)

    def final_or(self, at: int | None) -> bool:
        return at is None or at == self.T

    def at(self, k: int | None) -> RunResult:
        """The result as it stood after episode k (its learning state then)."""
        if self.final_or(k):
            return self.r
        assert k is not None
        if k not in self._at:
            if k not in self.r.snapshots:
                raise StudyError(f"the run kept no learning state after episode {k}")
            state: LearningState = self.r.snapshots[k]
            self._at[k] = dataclasses.replace(self.r, state=state)
        return self._at[k]

    def partial(self, m: Metric) -> Partial:
        if m.name == "reach":
            assert m.inner is not None
            return Curve(self.n, tuple(float(v) for v in self.curve(m.inner)))
        k = m.at
        traj_row = None if self.final_or(k) else (k or self.T) - 1
        s = m.state
        if m.name == "at_optimum":
            assert s is not None
            if self.r.truth is None:
                return Moments(self.n, math.nan, None)
            ok = self.at(k).optimal_in(s, s)
            return Moments.fraction(self.n, int(ok.sum()) / self.n)
        if m.name == "where_used":
            assert s is not None
            used = self.r.where_used()
            if used is None or self.lay.states[s] not in used:
                return Moments(0, math.nan, 0.0)
            entry = used[self.lay.states[s]]
            believers = int((self.r.state.belief == s).sum())
            return Moments.fraction(believers, entry["at_optimum"])
        if m.name in ("p", "q"):
            assert s is not None and m.target is not None
            if traj_row is not None:
                if m.name == "p":
                    j = m.target - self.r.productions.start
                    mean = self.need("p_mean")[traj_row, s, j]
                    sd = self.need("p_std")[traj_row, s, j]
                else:
                    mean = self.need("q_mean")[traj_row, s, m.target]
                    sd = self.need("q_std")[traj_row, s, m.target]
                return Moments(self.n, float(mean), float(self.n * sd * sd))
            arr = self.at(k).state.p if m.name == "p" else self.at(k).state.q
            return Moments.of(arr[s, m.target])
        if m.name == "R":
            assert s is not None and m.target is not None
            return Moments.of(self.at(k).state.R[s, m.target])
        if m.name == "most_probable":
            assert s is not None and m.target is not None
            return Moments.fraction(self.n, _most_probable(self.at(k), s, m.target))
        if m.name == "regret":
            if self.r.truth is None:
                return Moments(self.n, math.nan, None)
            if self.final_or(k):
                if self.r.cumulative_regret is None:
                    raise StudyError("the run did not record the regret (record 'metrics')")
                return Moments.of(np.asarray(self.r.cumulative_regret))
            return Moments(self.n, float(self.need("regret")[:k].sum()), None)
        if m.name == "prefers_optimum":
            assert m.target is not None
            prefers = self.need("prefers_optimum")
            return Moments.fraction(self.n, float(prefers[(k or self.T) - 1, m.target]))
        raise StudyError(f"unknown metric {m.name}")  # pragma: no cover - parse_metric checks

    def curve(self, m: Metric) -> np.ndarray:
        """The mean over replicas of `m` after episodes 0..T."""
        lay, s = self.lay, m.state
        if self.traj is None:
            raise StudyError("reach needs the run's trajectories")
        if m.name == "p":
            assert s is not None and m.target is not None
            j = m.target - self.r.productions.start
            return np.concatenate([[lay.p0[s, m.target]], self.need("p_mean")[:, s, j]])
        if m.name == "q":
            assert s is not None and m.target is not None
            return np.concatenate([[lay.q0[s, m.target]], self.need("q_mean")[:, s, m.target]])
        if m.name == "at_optimum":
            assert s is not None
            series = self.need("at_optimum")[:, s]
            start = dataclasses.replace(self.r, replicas=1,
                                        state=LearningState.initial(lay, 1))
            first = float(start.optimal_in(s, s)[0]) if self.r.truth is not None else math.nan
            return np.concatenate([[first], series])
        assert m.name == "prefers_optimum" and m.target is not None
        return np.concatenate([[math.nan], self.need("prefers_optimum")[:, m.target]])


def _most_probable(result: RunResult, s: int, i: int) -> float:
    """Fraction of replicas whose p of production i is above every other of its subset."""
    lay, p = result.layout, result.state.p
    rows = lay.nonterminal_productions[int(lay.production_nonterminal[i])]
    best = np.ones(result.replicas, dtype=bool)
    for r in rows:
        if r != i:
            best &= p[s, i] > p[s, r]
    return int(best.sum()) / result.replicas
