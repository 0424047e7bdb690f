"""Points split into tasks of bounded size, with seeds that depend only on the point."""

from __future__ import annotations

import numpy as np
from hlsa.studies.points import Point, task_seeds


def test_a_point_that_fits_is_one_task_with_its_own_seed() -> None:
    [task] = Point(3, "{}", 0, 12345, replicas=1000, episodes=5).tasks(1000)
    assert (task.replicas, task.seed, task.part, task.parts) == (1000, 12345, 0, 1)


def test_a_larger_point_splits_evenly_with_spawned_seeds() -> None:
    tasks = Point(0, "{}", 0, 9, replicas=2001, episodes=5).tasks(1000)
    assert [t.replicas for t in tasks] == [667, 667, 667]
    children = np.random.SeedSequence(9).spawn(3)
    expected = [int.from_bytes(c.generate_state(4, dtype=np.uint32).astype("<u4").tobytes(),
                               "little") for c in children]
    assert [t.seed for t in tasks] == expected == task_seeds(9, 3)
    assert len(set(expected)) == 3 and all(s >= 0 for s in expected)
    assert task_seeds(9, 3) != task_seeds(10, 3)


def test_a_point_key_is_its_configuration_scenario_and_seed() -> None:
    a = Point(0, '{"f_R":0.9}', 0, 1, 10, 5)
    assert a.key == Point(7, '{"f_R":0.9}', 0, 1, 99, 50).key
    assert len({a.key, Point(0, '{"f_R":0.9}', 1, 1, 10, 5).key,
                Point(0, '{"f_R":0.9}', 0, 2, 10, 5).key, Point(0, "{}", 0, 1, 10, 5).key}) == 4
