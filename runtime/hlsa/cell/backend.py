"""The `cell` backend: the simulated strut cell as the environment of a machine.

`grammarc run specs/grab_strut.hgd --backend cell --episodes 400
[--backend-arg lights=off] [--backend-arg lights_off_at=150 --backend-arg announce=false]`.
Needs MuJoCo (`pip install 'grammarc[cell]'`); without it the backend says so.

One HLSA episode is one attempt at the task: `observe()` starts it (the strut
placed anew, the arm at home; see `hlsa.cell.cell`) and reports the lights,
each `execute` runs one algorithm of the cell. The episode's randomness comes
from the seed, the cell's index (`replica`) and the episode's index, so a
run is the same for the same seed, and a resumed run continues exactly
(`snapshot` is the episode counter).

Options (default first): `seed` (0); `lights`: `on`, `off` or `alternate`
(on in even episodes); `lights_off_at`: with `lights=on`, off from this
episode on (none); `announce`: report the lights every episode (true;
`false`: only in episode 0); `camera`: `geometric` (the camera model) or
`rendered` (MuJoCo images, needs OpenGL); `perturb`: draw the true cell's
masses and friction anew every episode (true); `replica`: the cell's index,
another stream of episodes (0); `algorithms`, `states`: the machine's names
for the cell's (see `hlsa.cell.binding`).
"""

from __future__ import annotations

from typing import Any

from ..backends._common import EpisodeCounter, MachineNames
from ..backends._options import as_bool, as_int, as_str
from ..errors import BackendError
from ..model.machine import Machine
from .binding import Binding
from .schedule import Lights, episode_rng

__all__ = ["CellEnvironment", "make", "require_mujoco"]

_LABEL = "cell backend"


def require_mujoco() -> None:
    """BackendError with the install hint unless MuJoCo can be imported."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        raise BackendError("the cell backend needs MuJoCo: pip install 'grammarc[cell]'") \
            from None


class CellEnvironment:
    """An `hlsa.backends.Environment` over one simulated strut cell."""

    def __init__(self, machine: Machine, *, seed: int = 0, lights: Lights | None = None,
                 camera: str = "geometric", perturb: bool = True, replica: int = 0,
                 binding: Binding | None = None) -> None:
        require_mujoco()
        from .cell import StrutCell

        self.names = MachineNames(machine)
        self.binding = Binding.of(machine) if binding is None else binding
        self.seed = seed
        self.lights = Lights() if lights is None else lights
        self.replica = replica
        self._make = lambda: StrutCell(camera=camera, perturb=perturb)
        self.cell = self._make()
        self._count = EpisodeCounter()
        self._next = 0
        self._started = False
        self._closed = False
        #: The last executed action's `Outcome` (time, energy, details), and its cost (its
        #: time over `hlsa.cell.cell.COST_UNIT`), which calibration reads.
        self.last: Any = None
        self.last_cost: float | None = None

    @property
    def true_state(self) -> str:
        """The machine's name of the lights in the current (or next) episode."""
        return self.binding.state[self.lights.state(max(self._count.episode, 0))]

    def _check_open(self, what: str) -> None:
        if self._closed:
            raise BackendError(f"{_LABEL}: {what} after close()")

    def set_episode(self, index: int) -> None:
        """The index of the next episode (its random stream and lights)."""
        self._count.set(index)
        self._next = int(index)

    def observe(self) -> str | None:
        """Start the next episode; the lights, if the cell reports them."""
        self._check_open("observe()")
        k = self._count.start()
        self._next = k + 1
        try:
            self.cell.start(episode_rng(self.seed, self.replica, k), self.lights.state(k))
        except Exception as exc:   # a broken physics model is the environment's failure
            raise BackendError(f"{_LABEL}: episode {k}: the cell could not start: "
                               f"{type(exc).__name__}: {exc}") from exc
        self._started = True
        said = self.lights.reported(k)
        return None if said is None else self.binding.state[said]

    def execute(self, primitive: str, action: str) -> bool:
        """Run the cell's algorithm for `action`; True when it met its specification."""
        self._check_open("execute()")
        self.names.check_step(_LABEL, primitive, action)
        if not self._started:
            raise BackendError(f"{_LABEL}: execute({primitive!r}, {action!r}) before "
                               f"observe(): an episode starts with observe()")
        where = self._count.where(primitive, action)
        try:
            out = self.cell.execute(self.binding.algorithm[action])
        except Exception as exc:
            raise BackendError(f"{_LABEL}: {where}: the simulation failed: "
                               f"{type(exc).__name__}: {exc}") from exc
        self._count.step += 1
        self.last = out
        self.last_cost = out.cost
        return bool(out.success)

    def end_episode(self, aborted: bool) -> None:
        """Nothing to do: the next `observe` resets the cell."""

    def snapshot(self) -> dict[str, Any]:
        """The episode counter (every episode's randomness follows from it and the seed)."""
        return {"next_episode": self._next}

    def restore(self, data: dict[str, Any]) -> None:
        """Continue from a snapshot."""
        try:
            k = int(data["next_episode"])
        except (KeyError, TypeError, ValueError):
            raise BackendError(f"{_LABEL}: restore({data!r}): not a snapshot of the cell "
                               f"(it has next_episode)") from None
        if k < 0:
            raise BackendError(f"{_LABEL}: restore({data!r}): next_episode must be >= 0")
        self._count = EpisodeCounter()
        self._count.set(k)
        self._next = k
        self._started = False

    def reconnect(self) -> None:
        """A fresh cell (the physics rebuilt); the next episode starts as announced."""
        self._check_open("reconnect()")
        self.cell = self._make()
        self._started = False

    def close(self) -> None:
        """Release the cell (idempotent)."""
        self._closed = True


def make(machine: Machine, seed: int | str = 0, lights: str = "on",
         lights_off_at: int | str | None = None, announce: bool | str = True,
         camera: str = "geometric", perturb: bool | str = True, replica: int | str = 0,
         algorithms: Any = None, states: Any = None) -> CellEnvironment:
    """The `cell` backend's factory (options as strings from the command line)."""
    require_mujoco()
    mode = as_str("cell", "lights", lights)
    off = None if lights_off_at in (None, "", "none") else as_int("cell", "lights_off_at",
                                                                  lights_off_at, minimum=0)
    try:
        sched = Lights.parse(mode, off, as_bool("cell", "announce", announce))
        binding = Binding.of(machine, algorithms, states)
    except ValueError as exc:
        raise BackendError(f"cell backend: {exc}") from None
    cam = as_str("cell", "camera", camera)
    if cam not in ("geometric", "rendered"):
        raise BackendError(f"cell backend: option camera={cam!r} is not geometric or rendered")
    return CellEnvironment(machine, seed=as_int("cell", "seed", seed, minimum=0), lights=sched,
                           camera=cam, perturb=as_bool("cell", "perturb", perturb),
                           replica=as_int("cell", "replica", replica, minimum=0),
                           binding=binding)
