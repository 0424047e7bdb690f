"""The strut cell as a Gymnasium environment, for the `gymnasium` backend and for RL users.

`StrutCellPhysicsEnv` (registered as `hlsa/StrutCell-v0` when this module is
imported, so `gymnasium.make("hlsa.cell.gym_env:hlsa/StrutCell-v0")` works from
anywhere) runs the same cell as the `cell` backend:

* actions: `Discrete(10)`, one per algorithm of the cell in the order of
  `ACTIONS` (`a11, a12, a21, a22, a23, a24, a31, a32, a41, a51`);
  `action_mapping()` is the gymnasium backend's `actions` option;
* observations: a `Box` of six float32 numbers: the lights as reported (0 on,
  1 off, 0.5 unknown), whether a path is planned, whether the arm is at the
  estimated strut (ready to grasp), and the estimated strut's offset from its
  nominal place (x, y in metres, yaw in radians);
* an episode is one attempt: it terminates after a grasp (`a21..a24`, `a51`)
  and is truncated after `max_steps` steps;
* reward: minus the cost of every step (its time over 10 s, as the machine's
  costs), plus 1 when a grasp ends an episode in which every step succeeded;
  the expected return is then `1 - J` of the task run, J as the HLSA's
  (`rho = 1`);
* `info`: `is_success` (this step met its specification), `state` (the
  lights), `seconds`, `energy`.

Seeding is Gymnasium's: `reset(seed=...)` seeds `np_random`, and every
episode's cell draws its randomness from it. Needs MuJoCo and Gymnasium
(`pip install 'grammarc[cell,gym]'`).
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

from .backend import require_mujoco
from .cell import ACTIONS, PRIMITIVE, STATES
from .scene import NOMINAL, PREGRASP_HEIGHT
from .schedule import Lights

__all__ = ["ENV_ID", "StrutCellPhysicsEnv", "register"]

#: The id this module registers.
ENV_ID = "hlsa/StrutCell-v0"
_GRASPS = frozenset(a for a, p in PRIMITIVE.items() if p in ("e2", "e5"))


class StrutCellPhysicsEnv(gymnasium.Env[np.ndarray, np.int64]):
    """The simulated strut cell (MuJoCo), one attempt at Grab-Strut per episode."""

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 2}  # noqa: RUF012
    #: The cell's algorithm of each discrete action.
    ACTIONS: ClassVar[tuple[str, ...]] = ACTIONS

    def __init__(self, lights: str = "on", lights_off_at: int | None = None,
                 announce: bool = True, max_steps: int = 10, camera: str = "geometric",
                 perturb: bool = True, render_mode: str | None = None) -> None:
        require_mujoco()
        from .cell import StrutCell

        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', not {render_mode!r}")
        self.schedule = Lights.parse(lights, lights_off_at, announce)
        self.cell = StrutCell(camera=camera, perturb=perturb)
        self.max_steps = max_steps
        self.render_mode = render_mode
        self.action_space = spaces.Discrete(len(ACTIONS))
        low = np.array([0, 0, 0, -1, -1, -np.pi], dtype=np.float32)
        self.observation_space = spaces.Box(low=low, high=-low + np.array([1, 1, 1, 0, 0, 0],
                                                                           dtype=np.float32),
                                            dtype=np.float32)
        self.episode = -1
        self._steps = 0
        self._all_ok = True
        self._reported: str | None = None

    @staticmethod
    def action_mapping() -> dict[str, int]:
        """The `actions` option of the gymnasium backend for this environment."""
        return {a: i for i, a in enumerate(ACTIONS)}

    def _obs(self) -> np.ndarray:
        c = self.cell
        lights = 0.5 if self._reported is None else float(STATES.index(self._reported))
        here = c.physics.tcp()[:3, 3]
        est = c.estimate
        ready = (np.linalg.norm(here[:2] - [est.x, est.y]) <= 0.03
                 and abs(here[2] - est.z - PREGRASP_HEIGHT) <= 0.04)
        yaw = (est.yaw - NOMINAL.yaw + np.pi / 2) % np.pi - np.pi / 2
        return np.array([lights, float(c.plan is not None), float(ready), est.x - NOMINAL.x,
                         est.y - NOMINAL.y, yaw], dtype=np.float32)

    def _info(self) -> dict[str, Any]:
        return {"state": self.cell.lights}

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an attempt: the next episode's lights, the strut placed anew."""
        super().reset(seed=seed)
        self.episode += 1
        self._steps = 0
        self._all_ok = True
        stream = np.random.Generator(np.random.PCG64(int(self.np_random.integers(2**63))))
        self.cell.start(stream, self.schedule.state(self.episode))
        self._reported = self.schedule.reported(self.episode)
        return self._obs(), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Run one algorithm of the cell."""
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        name = ACTIONS[int(action)]
        out = self.cell.execute(name)
        self._steps += 1
        self._all_ok = self._all_ok and out.success
        terminated = name in _GRASPS
        truncated = not terminated and self._steps >= self.max_steps
        reward = -out.cost + (1.0 if terminated and self._all_ok else 0.0)
        info = self._info()
        info.update(is_success=bool(out.success), seconds=out.seconds, energy=out.energy)
        return self._obs(), float(reward), terminated, truncated, info

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """An image of the cell from the overview camera (needs an OpenGL platform)."""
        if self.render_mode is None:
            return None
        from .render import overview

        return overview(self.cell.physics)


def register() -> None:
    """Register `ENV_ID` with Gymnasium (done when this module is imported)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="hlsa.cell.gym_env:StrutCellPhysicsEnv")


register()
