"""Points of a study and the tasks of bounded size that compute them.

A *point* is one configuration run on one scenario with one seed: `replicas`
independent learners for `episodes` episodes. A point of at most
`task_replicas` replicas is one task, one `simulate` call with the point's
seed exactly as given: the same numbers as `hlsa.simulate` (or `grammarc
run`) with that seed. A larger point is split into k = ceil(replicas /
task_replicas) tasks of nearly equal size (the first ones one replica more),
task i seeded with the 128-bit integer made of
`numpy.random.SeedSequence(seed).spawn(k)[i].generate_state(4)`: independent
streams that depend only on the point, never on where or when a task runs.

>>> p = Point(0, "{}", 0, 7, replicas=2500, episodes=10)
>>> [(t.replicas, t.seed == 7) for t in p.tasks(1000)]
[(834, False), (833, False), (833, False)]
>>> [t.seed for t in Point(0, "{}", 0, 7, 50, 10).tasks(1000)]
[7]
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

__all__ = ["Point", "Task", "task_seeds"]


@dataclass(frozen=True)
class Point:
    """One configuration (its canonical text `config`) on one scenario with one seed."""

    index: int
    config: str
    scenario: int
    seed: int
    replicas: int
    episodes: int

    @property
    def key(self) -> str:
        """Identity of the point within its study (stable across reruns)."""
        text = f"{self.config}|{self.scenario}|{self.seed}"
        return hashlib.sha256(text.encode("utf-8")).hexdigest()[:24]

    def tasks(self, task_replicas: int) -> list[Task]:
        """The point's tasks (one when its replicas fit in one)."""
        k = -(-self.replicas // task_replicas)
        if k == 1:
            return [Task(self, 0, 1, self.replicas, self.seed)]
        base, extra = divmod(self.replicas, k)
        seeds = task_seeds(self.seed, k)
        return [Task(self, i, k, base + (1 if i < extra else 0), seeds[i]) for i in range(k)]


@dataclass(frozen=True)
class Task:
    """Part `part` of `parts` of a point: `replicas` of its learners, with their own seed."""

    point: Point
    part: int
    parts: int
    replicas: int
    seed: int

    @property
    def id(self) -> tuple[int, int]:
        return (self.point.index, self.part)


def task_seeds(seed: int, k: int) -> list[int]:
    """The seeds of k tasks of one point, from `SeedSequence(seed).spawn(k)`."""
    out = []
    for child in np.random.SeedSequence(seed).spawn(k):
        words = child.generate_state(4, dtype=np.uint32)
        out.append(int.from_bytes(words.astype("<u4").tobytes(), "little"))
    return out
