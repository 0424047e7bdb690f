"""The Ray engine, for real: a local `ray.init(num_cpus=2)` once for the module.

The same study gives the same numbers, bit for bit, on the Ray and the local
engines; a Ray worker that dies is retried like a local one.
"""

from __future__ import annotations

import os
import shutil
import signal
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import hlsa
import pytest
from hlsa import Study
from hlsa.studies import RayEngine

ray = pytest.importorskip("ray", reason="the ray extra is not installed")

#: One Ray at a time on the machine (each takes two CPUs): with the cluster's tests.
pytestmark = pytest.mark.xdist_group("ray")


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    # Ray's session folder goes in a temporary directory removed at the end (short: Ray's
    # sockets live under it, and a socket's path is limited to about 100 bytes)
    temp = tempfile.mkdtemp(prefix="ray-")
    # address="local": a new instance, whatever clusters this machine runs or has run
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False,
             _temp_dir=temp)
    try:
        yield ray
    finally:
        ray.shutdown()
        shutil.rmtree(temp, ignore_errors=True)


def study(paper: hlsa.Machine, lights_on: hlsa.Scenario, **kw: Any) -> Study:
    args: dict[str, Any] = {"grid": {"forgetting": [0.95, 1.0], "prior.e3": [0.5, 0.9]},
                            "seeds": [0, 7], "replicas": 30, "episodes": 40, "task_replicas": 20,
                            "metrics": ["at_optimum", "p", "R(a31, lights_on)",
                                        "reach(p(S -> e3 A, lights_on), 0.8)",
                                        "most_probable(S -> e3 A, lights_on)"]}
    args.update(kw)
    return Study(paper, lights_on, **args)


def values(result: hlsa.StudyResult) -> list[Any]:
    return [(r.key, r.status, r.values) for r in result.records]


def test_ray_and_local_engines_give_the_same_numbers(cluster: Any, paper: hlsa.Machine,
                                                     lights_on: hlsa.Scenario,
                                                     tmp_path: Path) -> None:
    st = study(paper, lights_on)
    on_ray = st.run("ray", db=tmp_path / "ray.db")
    assert on_ray.done == 8 and all(r.tasks == 2 for r in on_ray.records)
    assert cluster.is_initialized()        # the engine leaves a Ray it did not start
    local = st.run("local", workers=2)
    assert values(on_ray) == values(local)
    again = st.run("ray", db=tmp_path / "ray.db")
    assert again.execution.points == 0 and values(again) == values(local)


def test_a_ray_worker_that_dies_is_retried(cluster: Any, paper: hlsa.Machine,
                                           lights_on: hlsa.Scenario, tmp_path: Path) -> None:
    """The first attempt of one task kills its own worker process (SIGKILL)."""
    st = study(paper, lights_on, grid={"forgetting": [0.95, 1.0]}, seeds=[3])
    marker = tmp_path / "killed-once"

    class Dying(RayEngine):
        def submit(self, task: Any) -> None:
            if task.point.index == 1 and task.part == 0 and not marker.exists():
                marker.touch()
                ref = _die.remote()
                self._pending[ref] = task
                return
            super().submit(task)

    result = st.run(Dying())
    assert result.execution.retries == 1 and result.done == 2
    assert [r.attempts for r in result.records] == [1, 2]
    assert values(result) == values(st.run("local", workers=2))


@ray.remote(max_retries=0)
def _die() -> None:
    os.kill(os.getpid(), signal.SIGKILL)
