"""A study's engine (numpy, compiled) and its executors (local, ray; once called engines)."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import hlsa
import pytest
from hlsa import Study, StudyError, StudyRefusedError
from hlsa.engines import compiled
from hlsa.studies import executors
from hlsa.studies.keys import machine_variant
from hlsa.studies.reduction import point_values, reduce_run
from hlsa.studies.worker import Context

METRICS = ["at_optimum", "p(S -> e3 A, lights_on)", "R(a31, lights_on)", "regret"]


def _study(paper: hlsa.Machine, sc: hlsa.Scenario, **kw: Any) -> Study:
    args: dict[str, Any] = {"grid": {"f_p": [0.9, 1.0]}, "seeds": [0, 1], "replicas": 20,
                            "episodes": 30, "metrics": METRICS}
    args.update(kw)
    return Study(paper, sc, **args)


def _alone(st: Study, index: int) -> dict[str, Any]:
    """A point's values from its own simulate call on the study's engine."""
    p = st.points[index]
    setup = st.setups[p.config]
    run = hlsa.simulate(machine_variant(st.machine, setup.changes), st.scenarios[p.scenario],
                        episodes=p.episodes, replicas=p.replicas, seed=p.seed,
                        options=setup.options, engine=st.engine)
    return point_values(st.metrics, [reduce_run(run, st.metrics)])


@pytest.mark.skipif(not compiled.available(), reason="numba is not installed")
def test_a_compiled_sweep_gives_the_points_run_one_by_one(paper: hlsa.Machine,
                                                          lights_off: hlsa.Scenario,
                                                          tmp_path: Path) -> None:
    st = _study(paper, lights_off, engine="compiled")
    assert st.identity()["engine"] == "compiled"
    result = st.run(workers=1, db=tmp_path / "compiled.db")
    assert result.done == 4 and not result.failures
    for rec in result.records:
        assert rec.values == _alone(st, rec.index)
    numpy = _study(paper, lights_off).run(workers=1)
    assert [r.values for r in numpy.records] != [r.values for r in result.records]
    # the database is the compiled study's: the numpy engine's is another study
    with pytest.raises(StudyRefusedError, match="engine"):
        _study(paper, lights_off).run(workers=1, db=tmp_path / "compiled.db")


def test_the_engine_is_checked_with_the_study(paper: hlsa.Machine,
                                              lights_on: hlsa.Scenario,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(StudyError, match=r"unknown engine 'local'.*executor: local, ray"):
        _study(paper, lights_on, engine="local")
    grid = {"estimates": ["action", "context"]}
    _study(paper, lights_on, grid=grid, engine="compiled")      # both estimators run compiled
    with monkeypatch.context() as patch:     # one that does not is refused with its point
        patch.setattr(hlsa.learning.ESTIMATORS["context"], "compiled", False)
        with pytest.raises(StudyError, match=r"^estimates=context: the compiled engine does "
                                             "not cover estimates 'context'"):
            _study(paper, lights_on, grid=grid, engine="compiled")
    monkeypatch.setattr("hlsa.studies.study.available", lambda: False)
    with pytest.raises(StudyError, match=r"pip install 'grammarc\[compiled\]'"):
        _study(paper, lights_on, engine="compiled")
    assert _study(paper, lights_on).identity()["engine"] == "numpy"


def test_the_old_names_of_the_executors_still_work(paper: hlsa.Machine,
                                                   lights_on: hlsa.Scenario) -> None:
    from hlsa.studies import LocalEngine, RayEngine
    from hlsa.studies.local_engine import LocalEngine as OldLocal
    from hlsa.studies.ray_engine import RayEngine as OldRay
    from hlsa.studies.ray_engine import import_ray

    assert LocalEngine is OldLocal is executors.LocalExecutor
    assert RayEngine is OldRay is executors.RayExecutor
    assert import_ray is executors.ray.import_ray
    st = _study(paper, lights_on, grid={}, seeds=[0])
    new = st.run(executors.LocalExecutor(1))
    with pytest.warns(DeprecationWarning, match="executor"):
        old = st.run(engine=LocalEngine(1))
    with pytest.warns(DeprecationWarning, match="executor"):
        swept = hlsa.sweep(paper, lights_on, seeds=[0], replicas=20, episodes=30,
                           metrics=METRICS, engine="local", workers=1)
    assert [r.values for r in new.records] == [r.values for r in old.records] == \
        [r.values for r in swept.records]
    with pytest.raises(StudyError, match="unknown executor 'numpy'"):
        st.run("numpy")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_local_workers_run_numba_on_one_thread(paper: hlsa.Machine,
                                               lights_on: hlsa.Scenario) -> None:
    st = _study(paper, lights_on)
    ex = executors.LocalExecutor(1)
    ctx = Context(st.machine, st.command, tuple(st.scenarios), st.setups, tuple(st.metrics))
    ex.start(ctx, 1)
    try:
        (pid,) = ex.pids()
        for _ in range(100):  # the environment of a process is there once it runs
            environ = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
            if environ != [b""]:
                break
            time.sleep(0.01)
        assert b"NUMBA_NUM_THREADS=1" in environ
    finally:
        ex.close()
