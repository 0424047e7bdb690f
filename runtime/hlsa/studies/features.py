"""What this runtime's engine records, so that a study uses what is there and says what is not.

Some metrics need more than the final state and the mean trajectories of p,
J and q: per-replica learning states after given episodes
(`simulate(snapshots=...)`, `RunResult.snapshots`), per-episode fractions at
the optimum, of replicas preferring the optimal task, and mean regret
(`Trajectories.at_optimum`, `.prefers_optimum`, `.regret`), and each
replica's cumulative regret (`RunResult.cumulative_regret`).
"""

from __future__ import annotations

import dataclasses
import functools
import inspect

from ..engines.vectorized import simulate
from ..results.run_result import RunResult, Trajectories

__all__ = ["has_cumulative_regret", "has_snapshots", "has_trajectory"]


@functools.cache
def has_snapshots() -> bool:
    """`simulate` keeps per-replica learning states after chosen episodes."""
    return "snapshots" in inspect.signature(simulate).parameters


@functools.cache
def has_trajectory(name: str) -> bool:
    """`Trajectories` records the per-episode series `name` (e.g. "at_optimum")."""
    return name in {f.name for f in dataclasses.fields(Trajectories)}


@functools.cache
def has_cumulative_regret() -> bool:
    """`RunResult` carries each replica's cumulative regret."""
    return "cumulative_regret" in {f.name for f in dataclasses.fields(RunResult)} or \
        isinstance(getattr(RunResult, "cumulative_regret", None), property)
