"""Many strut cells at once: a `BatchEnvironment` for `hlsa.simulate`, over worker processes.

`CellBatch(machine, replicas=50, jobs=2)` holds one cell per replica, spread
over `jobs` worker processes (`jobs=1`: all in this process). Replica r's
episode k is exactly the single cell's episode k with `replica=r` (the same
random stream, `schedule.episode_rng`), so a batch run and single-cell runs
agree. The vectorised engine asks for one position of the task at a time;
every worker then runs its replicas' actions while the others run theirs.

`simulate_cell(machine, episodes=400, replicas=50, jobs=2, ...)` is
`hlsa.simulate` against such a batch: every scheme and option of
`hlsa.Options`, the same `RunResult`. The cell does not know its true
reliabilities, so the result has no optimum (`at_optimum` is None); measure
against a calibration (`hlsa.cell.calibration`) instead.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import traceback
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from ..errors import BackendError
from ..learning.options import Options
from ..model.layout import Layout
from ..model.machine import Machine
from ..results.run_result import RunResult
from .backend import require_mujoco
from .binding import Binding
from .schedule import Lights, episode_rng

__all__ = ["CellBatch", "simulate_cell"]


class _Cells:
    """The cells of some replicas, in one process."""

    def __init__(self, replicas: Sequence[int], seed: int, camera: str, perturb: bool) -> None:
        from .cell import StrutCell

        self.replicas = list(replicas)
        self.seed = seed
        self.cells = [StrutCell(camera=camera, perturb=perturb) for _ in self.replicas]

    def start(self, episode: int, lights: str) -> None:
        for r, cell in zip(self.replicas, self.cells, strict=True):
            cell.start(episode_rng(self.seed, r, episode), lights)

    def execute(self, work: list[tuple[int, str]]) -> list[bool]:
        return [bool(self.cells[i].execute(algorithm).success) for i, algorithm in work]


def _worker(conn: Any, replicas: list[int], seed: int, camera: str, perturb: bool) -> None:
    """A worker process: answers ("start", episode, lights), ("execute", work), ("close",)."""
    try:
        cells = _Cells(replicas, seed, camera, perturb)
        conn.send(("ok", None))
    except Exception as exc:
        conn.send(("error", f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"))
        return
    while True:
        try:
            msg = conn.recv()
        except EOFError:
            return
        try:
            if msg[0] == "start":
                cells.start(msg[1], msg[2])
                conn.send(("ok", None))
            elif msg[0] == "execute":
                conn.send(("ok", cells.execute(msg[1])))
            else:
                conn.send(("ok", None))
                return
        except Exception as exc:
            conn.send(("error", f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"))


class CellBatch:
    """A `hlsa.backends.BatchEnvironment` of strut cells (see the module docstring)."""

    def __init__(self, machine: Machine | Layout, replicas: int = 50, *, jobs: int | None = None,
                 seed: int = 0, lights: Lights | None = None, camera: str = "geometric",
                 perturb: bool = True, binding: Binding | None = None,
                 start_method: str = "spawn") -> None:
        require_mujoco()
        lay = Layout.of(machine)
        if isinstance(replicas, bool) or not isinstance(replicas, int) or replicas < 1:
            raise BackendError(f"CellBatch: replicas must be a positive whole number, not "
                               f"{replicas!r}")
        n_jobs = min(os.cpu_count() or 1, 2) if jobs is None else jobs
        if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs < 1:
            raise BackendError(f"CellBatch: jobs must be a positive whole number, not {jobs!r}")
        self.layout = lay
        self.binding = Binding.of(lay.machine) if binding is None else binding
        self._algorithm = [self.binding.algorithm[a] for a in lay.actions]
        self._state_index = {s: lay.state_index(m) for s, m in self.binding.state.items()}
        self.lights = Lights() if lights is None else lights
        self._n = replicas
        self.jobs = min(n_jobs, replicas)
        #: which worker and which of its cells each replica is
        self._owner = np.arange(replicas) % self.jobs
        self._local = np.arange(replicas) // self.jobs
        self.episode = -1
        self._closed = False
        self._local_cells: _Cells | None = None
        self._conns: list[Any] = []
        self._procs: list[Any] = []
        groups = [list(range(j, replicas, self.jobs)) for j in range(self.jobs)]
        if self.jobs == 1:
            self._local_cells = _Cells(groups[0], seed, camera, perturb)
        else:
            ctx = mp.get_context(start_method)
            for g in groups:
                parent, child = ctx.Pipe()
                p = ctx.Process(target=_worker, args=(child, g, seed, camera, perturb),
                                daemon=True)
                p.start()
                child.close()
                self._conns.append(parent)
                self._procs.append(p)
            try:
                for c in self._conns:
                    self._reply(c)
            except BackendError:
                self.close()
                raise

    @property
    def replicas(self) -> int:
        return self._n

    @property
    def true_state(self) -> np.ndarray:
        """[replicas] the machine's index of the lights of the current episode."""
        s = self.lights.state(max(self.episode, 0))
        return np.full(self._n, self._state_index[s], dtype=np.int64)

    def _reply(self, conn: Any) -> Any:
        try:
            kind, value = conn.recv()
        except (EOFError, OSError) as exc:
            raise BackendError(f"CellBatch: a worker process went away in episode "
                               f"{self.episode}: {exc}") from None
        if kind != "ok":
            raise BackendError(f"CellBatch: a worker failed in episode {self.episode}: {value}")
        return value

    def observe(self) -> np.ndarray:
        """Start the next episode in every cell; [replicas] reported state index, or -1."""
        if self._closed:
            raise BackendError("CellBatch: observe() after close()")
        self.episode += 1
        lights = self.lights.state(self.episode)
        if self._local_cells is not None:
            self._local_cells.start(self.episode, lights)
        else:
            for c in self._conns:
                c.send(("start", self.episode, lights))
            for c in self._conns:
                self._reply(c)
        said = self.lights.reported(self.episode)
        return np.full(self._n, -1 if said is None else self._state_index[said], dtype=np.int64)

    def execute(self, actions: np.ndarray, replicas: np.ndarray | None = None) -> np.ndarray:
        """Run flat action ids, one per listed replica; True where it succeeded."""
        if self._closed:
            raise BackendError("CellBatch: execute() after close()")
        acts = np.asarray(actions, dtype=np.int64).ravel()
        reps = np.arange(self._n) if replicas is None else np.asarray(replicas,
                                                                      dtype=np.int64).ravel()
        out = np.zeros(acts.size, dtype=bool)
        if self._local_cells is not None:
            work = [(int(self._local[r]), self._algorithm[a]) for a, r in zip(acts, reps,
                                                                               strict=True)]
            out[:] = self._local_cells.execute(work)
            return out
        owner = self._owner[reps]
        busy = []
        for j, c in enumerate(self._conns):
            pos = np.nonzero(owner == j)[0]
            if pos.size:
                c.send(("execute", [(int(self._local[reps[i]]), self._algorithm[acts[i]])
                                    for i in pos]))
                busy.append((pos, c))
        for pos, c in busy:
            out[pos] = self._reply(c)
        return out

    def close(self) -> None:
        """Stop the workers (idempotent)."""
        if self._closed:
            return
        self._closed = True
        for c in self._conns:
            with contextlib.suppress(OSError):
                c.send(("close",))
        for p in self._procs:
            p.join(timeout=5)
            if p.is_alive():
                p.kill()
                p.join()
        for c in self._conns:
            c.close()

    def __enter__(self) -> CellBatch:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def simulate_cell(machine: Machine | Layout, episodes: int, replicas: int = 50, *,
                  jobs: int | None = None, seed: int = 0, options: Options | None = None,
                  lights: Lights | None = None, camera: str = "geometric",
                  perturb: bool = True, record: bool | Iterable[str] = True,
                  snapshots: Sequence[int] = (), command: str | None = None) -> RunResult:
    """`hlsa.simulate` of `replicas` learners against as many strut cells (`CellBatch`)."""
    from ..engines.vectorized import simulate

    with CellBatch(machine, replicas, jobs=jobs, seed=seed, lights=lights, camera=camera,
                   perturb=perturb) as batch:
        return simulate(machine, batch, command=command, episodes=episodes, seed=seed,
                        options=options, record=record, snapshots=snapshots)
