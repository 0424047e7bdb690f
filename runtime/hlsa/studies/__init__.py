"""Studies: many runs over configurations, scenarios and seeds, on local cores or a Ray cluster.

`Study` checks and lays out a study, `Study.run` computes it (durably with a
results database) and returns a `StudyResult`; `sweep` does both. The pieces,
one module each: `keys` (what can vary), `space` (grids and random samples),
`metrics` (what is measured), `points` (points and tasks with their seeds),
`reduction` (metrics reduced on the worker, combined exactly), `worker`,
`schedule` (tasks, retries), `local_engine` and `ray_engine`, `store` (the
SQLite results database), `result` (tables, CSV, JSON), `plot`, `studyfile`
(the study TOML format).
"""

from .local_engine import LocalEngine
from .ray_engine import RayEngine
from .result import Row, StudyResult
from .space import Range
from .store import PointRecord
from .study import TASK_REPLICAS, Study, sweep

__all__ = ["TASK_REPLICAS", "LocalEngine", "PointRecord", "Range", "RayEngine", "Row", "Study",
           "StudyResult", "sweep"]
