"""A study: many runs of one machine over configurations, scenarios and seeds, and its results.

`Study(...)` checks everything before anything runs (every key and value,
every combination, every metric against every point's episodes) and lays
out its points; `Study.run(...)` computes them on an executor (local worker
processes, Ray tasks), writing each finished point to the results database
when one is given, and returns a `StudyResult`. `sweep(...)` does both.
Every point runs on one engine (`engine`: "numpy", or "compiled", numba's,
one thread per worker), which is part of the study: its numbers differ.

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> from hlsa.simulation.scenario import Scenario
>>> m = Machine.model_validate(EXAMPLE)
>>> sc = Scenario.parse('[scenario]\\nepisodes = 50\\n[reliability]\\n'
...                     'a1 = 0.2\\na2 = 0.5\\na3 = 0.9\\n', m, "tiny.toml")
>>> study = Study(m, sc, grid={"f_q": [0.9, 1.0]}, seeds=[0, 1], replicas=20)
>>> len(study.points), [c["f_q"] for c in study.configurations]
(4, [0.9, 1.0])
"""

from __future__ import annotations

import hashlib
import json
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from .._version import __version__
from ..engines.batch import ENGINES
from ..engines.compiled import available, covers
from ..errors import MachineError, OptionsError, StudyError
from ..learning.options import Options
from ..model.layout import Layout
from ..model.machine import Machine
from ..simulation.scenario import Scenario
from ..simulation.simulator import scenario_fingerprint
from .executors import EXECUTORS, Executor, make_executor
from .keys import Setup, apply, machine_variant
from .metrics import DEFAULT, Metric, parse_metric, parse_metrics
from .points import Point
from .result import StudyResult
from .schedule import Execution, execute
from .space import Range, Space, config_id
from .store import PointRecord, StudyStore
from .worker import Context

__all__ = ["ENGINES", "TASK_REPLICAS", "Range", "Study", "default_metrics", "make_engine",
           "stopped_note", "sweep"]

#: Replicas of one task by default: a point of up to this many runs as one `simulate` call.
TASK_REPLICAS = 1000

Grid = Mapping[str, Any]


def _whole(name: str, value: Any, low: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        what = "positive" if low == 1 else "non-negative"
        raise StudyError(f"{name} must be a {what} whole number, not {value!r}")
    return value


class Study:
    """A checked study: its configurations, points and metrics (see the module docstring).

    - `scenarios`: one or more `Scenario`s (or paths of scenario files);
    - `grid`: key -> values (a list, one value, or a `Range` with `samples`),
      or a list of such grids, whose configurations are joined;
    - `samples`, `sample_seed`: draw that many random configurations instead;
    - `seeds`: every configuration runs on every scenario with every seed;
    - `replicas`, `episodes` (default: each scenario's), `command`;
    - `metrics`: metric expressions (`hlsa.studies.metrics`); default: the
      fraction at the optimum (and where used), the cumulative regret, the
      episodes until 90% are at the optimum, and the final probabilities of
      every conflicting subset and learning primitive;
    - `task_replicas`: most replicas one task runs;
    - `engine`: what runs each point, "numpy" or "compiled" (numba, the `compiled`
      extra, on every worker; the configurations must be ones it covers).
    """

    def __init__(self, machine: Machine, scenarios: Scenario | str | Path
                 | Sequence[Scenario | str | Path], *,
                 grid: Grid | Sequence[Grid] | None = None, samples: int | None = None,
                 sample_seed: int = 0, seeds: Sequence[int] = (0,), replicas: int = 50,
                 episodes: int | None = None, metrics: Sequence[str] | None = None,
                 command: str | None = None, task_replicas: int = TASK_REPLICAS,
                 engine: str = "numpy") -> None:
        if isinstance(machine, Layout):
            machine = machine.machine
        if not isinstance(machine, Machine):
            raise StudyError(f"a study needs an hlsa.Machine, not {type(machine).__name__}")
        self.machine = machine
        self.layout = lay = Layout.of(machine)
        try:
            self.command_index = lay.command_index(command)
        except OptionsError as exc:
            raise StudyError(str(exc)) from None
        self.command = lay.commands[self.command_index]
        self.scenarios = _scenarios(scenarios, machine)
        self.replicas = _whole("replicas", replicas)
        self.episodes = None if episodes is None else _whole("episodes", episodes)
        self.task_replicas = _whole("task_replicas", task_replicas)
        if engine not in ENGINES:
            raise StudyError(f"unknown engine {engine!r} (the engines: {', '.join(ENGINES)}; "
                             f"where the points run is the executor: "
                             f"{', '.join(EXECUTORS)})")
        self.engine = engine
        if isinstance(seeds, int) and not isinstance(seeds, bool):
            seeds = [seeds]
        self.seeds = [_whole("a seed", s, 0) for s in seeds]
        if not self.seeds:
            raise StudyError("give at least one seed")
        if len(set(self.seeds)) != len(self.seeds):
            raise StudyError(f"a seed is given twice: {self.seeds}")
        grids = [] if grid is None else [grid] if isinstance(grid, Mapping) else list(grid)
        for g in grids:
            if not isinstance(g, Mapping):
                raise StudyError(f"a grid maps keys to values, not {type(g).__name__}")
        self.space = Space.build([list(g.items()) for g in grids], lay, samples, sample_seed)
        self.keys = self.space.keys
        self.configurations = self.space.configurations()
        self.setups = self._setups()
        self.points = self._points()
        self.explicit_metrics = metrics is not None
        if isinstance(metrics, str):
            metrics = [metrics]
        texts = list(metrics) if metrics is not None else list(default_metrics())
        if not texts:
            raise StudyError("give at least one metric")
        self.metrics: list[Metric] = parse_metrics(texts, lay, self.command_index)
        self._check_metrics()
        self._check_engine()
        #: The keys whose values differ between configurations (and "scenario" when there
        #: are several), as tables and plots show them.
        self.swept = [k for k in self.keys
                      if len({json.dumps(c.get(k)) for c in self.configurations}) > 1]
        if len(self.scenarios) > 1:
            self.swept.append("scenario")

    # -- checks ----------------------------------------------------------------------

    def _setups(self) -> dict[str, Setup]:
        out: dict[str, Setup] = {}
        variants: dict[tuple[Any, ...], None] = {}
        for config in self.configurations:
            setup = apply(config, self.keys)
            if setup.changes not in variants:
                try:
                    machine_variant(self.machine, setup.changes)
                except MachineError as exc:
                    shown = ", ".join(f"{k}={v!r}" for k, v in config.items()
                                      if self.keys[k].kind == "machine")
                    raise StudyError(f"{shown}: {exc}") from None
                variants[setup.changes] = None
            out[config_id(config)] = setup
        return out

    def _points(self) -> list[Point]:
        points: list[Point] = []
        for config in self.configurations:
            text = config_id(config)
            setup = self.setups[text]
            for j, sc in enumerate(self.scenarios):
                episodes = setup.episodes or self.episodes or sc.episodes
                replicas = setup.replicas or self.replicas
                for seed in self.seeds:
                    points.append(Point(len(points), text, j, seed, replicas, episodes))
        return points

    def _check_metrics(self) -> None:
        shortest = min(p.episodes for p in self.points)
        for m in self.metrics:
            if m.at is not None and m.at > shortest:
                raise StudyError(f"metric {m.column} is after episode {m.at}, but some points "
                                 f"run only {shortest} episodes")

    def _check_engine(self) -> None:
        if self.engine != "compiled":
            return
        for text, setup in self.setups.items():
            why = covers(setup.options, self.layout, self.command_index)
            if why is not None:
                shown = ", ".join(f"{k}={v}" for k, v in json.loads(text).items())
                raise StudyError(f"{shown}: {why}" if shown else why)
        if not available():
            raise StudyError("the compiled engine needs numba: pip install "
                             "'grammarc[compiled]'")

    # -- columns -----------------------------------------------------------------------

    def column(self, text: str) -> Metric:
        """The metric column named by `text` (its column name, or a metric expression that
        stands for one of the study's columns); StudyError otherwise."""
        by_column = {m.column: m for m in self.metrics}
        if text in by_column:
            return by_column[text]
        try:
            cols = [m.column for m in parse_metric(text, self.layout, self.command_index)]
        except StudyError:
            cols = []
        found = [c for c in cols if c in by_column]
        if len(found) == 1 and len(cols) == 1:
            return by_column[found[0]]
        if len(cols) > 1:
            raise StudyError(f"{text!r} stands for several columns ({', '.join(cols)}): "
                             f"name one")
        raise StudyError(f"{text!r} is not a metric of this study (its metrics: "
                         f"{', '.join(by_column)})")

    @property
    def sort_metric(self) -> Metric:
        """What the results are ranked by unless told: the first metric asked for, or, with
        the default metrics, the regret (lower is better), which sums up the whole run."""
        if not self.explicit_metrics:
            for m in self.metrics:
                if m.name == "regret":
                    return m
        return self.metrics[0]

    @property
    def shown(self) -> list[str]:
        """The columns a table shows unless told: every metric asked for, or, with the
        default metrics, the fractions at the optimum (and where used) and the regret."""
        main = [m.column for m in self.metrics if m.name in ("at_optimum", "where_used",
                                                             "regret")]
        if self.explicit_metrics or not main:
            return [m.column for m in self.metrics]
        return main

    # -- identity --------------------------------------------------------------------

    def definition(self) -> dict[str, Any]:
        """What the study is, as plain data (names of scenarios included)."""
        return {
            "machine": {"name": self.machine.name, "sha256": self.machine.sha256()},
            "command": self.command,
            "scenarios": [{"name": sc.name, "sha256": scenario_fingerprint(sc),
                           "episodes": sc.episodes} for sc in self.scenarios],
            "space": self.space.to_data(),
            "seeds": list(self.seeds),
            "replicas": self.replicas,
            "episodes": self.episodes,
            "task_replicas": self.task_replicas,
            "metrics": [m.column for m in self.metrics],
            "engine": self.engine,
            "option_defaults": Options().to_dict(),
            "hlsa": __version__,
        }

    def identity(self) -> dict[str, Any]:
        """What determines the study's numbers (its definition without the scenario names)."""
        data = self.definition()
        data["scenarios"] = [{k: v for k, v in s.items() if k != "name"}
                             for s in data["scenarios"]]
        return data

    @property
    def fingerprint(self) -> str:
        """sha256 of the identity."""
        text = json.dumps(self.identity(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    # -- running -----------------------------------------------------------------------

    def run(self, executor: str | Executor = "local", *, workers: int | None = None,
            address: str | None = None, db: str | Path | None = None,
            progress: Callable[[int, int], None] | None = None,
            on_record: Callable[[PointRecord], None] | None = None,
            on_note: Callable[[str], None] | None = None,
            engine: str | Executor | None = None) -> StudyResult:
        """Compute the points (those not yet in `db`) and return the results.

        - `executor`: "local" (worker processes, `workers` of them, default every
          core), "ray" (Ray tasks; `address` joins a cluster), or an executor object;
          `engine` is its old name (what runs each point is the study's `engine`);
        - `db`: the results database (created, or resumed when it holds this study;
          StudyRefusedError, the file unchanged, when it holds another or is not one;
          StudyDamagedError when any of it is damaged);
        - `progress(done, total)`: after each point of this session;
        - `on_record(record)`: each finished (or failed) point;
        - `on_note(text)`: what the run says as it starts (how many points the database
          holds already).
        """
        if engine is not None:
            warnings.warn("Study.run(engine=...) is the old name of executor=...",
                          DeprecationWarning, stacklevel=2)
            executor = engine
        eng = make_executor(executor, workers, address)
        finished = False
        store = StudyStore.open(db, self.identity(), self.definition(), points=self.points,
                                metrics=self.metrics) if db else None
        try:
            existing = store.records(self.points, self.metrics) if store is not None else []
            records = {r.key: r for r in existing}
            done = {r.key for r in existing if r.done}
            todo = [p for p in self.points if p.key not in done]
            configs = {p.config for p in todo}
            ctx = Context(self.machine, self.command, tuple(self.scenarios),
                          {k: v for k, v in self.setups.items() if k in configs},
                          tuple(self.metrics), self.engine)
            count = 0
            held = len(self.points) - len(todo)
            if on_note is not None and db and held and todo:
                on_note(f"{db} holds {held} of the {len(self.points)} points: computing "
                        f"the other {len(todo)}")
            if progress is not None and todo:
                progress(0, len(todo))

            def record(rec: PointRecord) -> None:
                nonlocal count
                if store is not None:
                    store.put(rec)
                records[rec.key] = rec
                count += 1
                if progress is not None:
                    progress(count, len(todo))
                if on_record is not None:
                    on_record(rec)

            stats = execute(eng, ctx, todo, self.task_replicas, record) if todo else Execution()
            finished = True
        finally:
            if store is not None:
                if finished:
                    store.close()
                else:  # failed or stopped: a database made for nothing is not left behind
                    store.abandon()
        ordered = [records[p.key] for p in self.points if p.key in records]
        return StudyResult(self, ordered, stats, resumed=len(done & {p.key for p in self.points}))


def default_metrics() -> tuple[str, ...]:
    """The metrics of a study that names none."""
    return DEFAULT


def make_engine(engine: str | Executor, workers: int | None = None,
                address: str | None = None) -> Executor:
    """The old name of `hlsa.studies.executors.make_executor`."""
    return make_executor(engine, workers, address)


def stopped_note(db: str | Path | None, again: str = "run it again",
                 keep: str = "pass db=FILE") -> str:
    """What a study stopped before its end (Ctrl-C, SIGTERM) leaves: the points it finished
    in `db`, or nothing (`again`, `keep`: how the caller runs it again, keeps points)."""
    if db is None:
        return f"{keep} to keep finished points"
    p = Path(db)
    if p.is_file() and p.stat().st_size > 0:
        return f"{db} keeps the points finished so far; {again} to compute the others"
    return f"no point was finished, so {db} was not kept"


def _scenarios(value: Any, machine: Machine) -> list[Scenario]:
    items = [value] if isinstance(value, Scenario | str | Path) else list(value or [])
    if not items:
        raise StudyError("give at least one scenario")
    out: list[Scenario] = []
    lay = Layout.of(machine)
    for item in items:
        sc = Scenario.load(item, machine) if isinstance(item, str | Path) else item
        if not isinstance(sc, Scenario):
            raise StudyError(f"a scenario must be an hlsa.Scenario or a path, not "
                             f"{type(sc).__name__}")
        if not sc.fits(lay):
            raise StudyError(f"scenario {sc.name} was validated for another machine than "
                             f"{machine.name}")
        out.append(sc)
    names = [sc.name for sc in out]
    if len(set(names)) != len(names):
        raise StudyError(f"a scenario is given twice: {', '.join(names)}")
    return out


def sweep(machine: Machine, scenarios: Scenario | str | Path | Sequence[Scenario | str | Path],
          *, grid: Grid | Sequence[Grid] | None = None, samples: int | None = None,
          sample_seed: int = 0, seeds: Sequence[int] = (0,), replicas: int = 50,
          episodes: int | None = None, metrics: Sequence[str] | None = None,
          command: str | None = None, task_replicas: int = TASK_REPLICAS,
          engine: str | Executor = "numpy", executor: str | Executor = "local",
          workers: int | None = None, address: str | None = None,
          db: str | Path | None = None,
          progress: Callable[[int, int], None] | None = None) -> StudyResult:
    """Define a `Study` and run it (the arguments of both; see them). `engine="local"`,
    `"ray"` or an executor object is the old spelling of `executor`."""
    if not (isinstance(engine, str) and engine in ENGINES):
        warnings.warn("sweep(engine=...) names the engine (numpy, compiled); where the points "
                      "run is executor=...", DeprecationWarning, stacklevel=2)
        executor, engine = engine, "numpy"
    return Study(machine, scenarios, grid=grid, samples=samples, sample_seed=sample_seed,
                 seeds=seeds, replicas=replicas, episodes=episodes, metrics=metrics,
                 command=command, task_replicas=task_replicas, engine=str(engine)).run(
        executor, workers=workers, address=address, db=db, progress=progress)
