"""A real Gymnasium environment for the paper's strut cell, to try the `gymnasium` backend.

`StrutCellEnv` is a `gymnasium.Env`: one discrete action per primitive action
of specs/grab_strut.hgd (`StrutCellEnv.ACTIONS`, in that order), each of
which succeeds with its own probability; stereo vision (a31, a32) gets much
worse when the lights are off. An episode (from `reset`) is one attempt at
the task: it terminates when a grasp action (a21..a24, a51) has been
executed, and is truncated after `max_steps` steps. Following the
Gymnasium-Robotics convention, `info["is_success"]` tells whether the last
action succeeded (the reward is 1.0 then, else 0.0); `info["state"]` is the
lights' state (`lights_on` or `lights_off`), and so is the observation
(0 or 1). Randomness comes from `self.np_random`, seeded by `reset(seed=...)`.

Needs the `gym` extra (pip install 'grammarc[gym]').

>>> env = StrutCellEnv(lights_off_at=1)
>>> obs, info = env.reset(seed=0)
>>> int(obs), info["state"]
(0, 'lights_on')
>>> obs, reward, terminated, truncated, info = env.step(StrutCellEnv.ACTIONS.index("a51"))
>>> terminated, info["is_success"] == (reward == 1.0)
(True, True)
>>> env.reset()[1]["state"]
'lights_off'
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

__all__ = ["RELIABILITY", "StrutCellEnv"]

#: Success probability of each action: one number, or (lights on, lights off).
RELIABILITY: dict[str, float | tuple[float, float]] = {
    "a11": 0.99, "a12": 0.95,                            # move manipulator
    "a21": 0.90, "a22": 0.80, "a23": 0.95, "a24": 0.85,  # grasp object with compliance
    "a31": (0.97, 0.40), "a32": (0.90, 0.55),            # locate object (stereo vision)
    "a41": 0.99,                                          # plan trajectory
    "a51": 0.75,                                          # grasp object hard
}
_GRASPS = frozenset({"a21", "a22", "a23", "a24", "a51"})
_STATES = ("lights_on", "lights_off")


class StrutCellEnv(gymnasium.Env[np.int64, np.int64]):
    """The strut cell: Discrete(10) actions, per-action success, lights on or off."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 - as gymnasium.Env has it
    #: The primitive action of each discrete action, by index.
    ACTIONS: ClassVar[tuple[str, ...]] = tuple(RELIABILITY)

    def __init__(self, lights_off_at: int | None = None, max_steps: int = 10,
                 reliability: dict[str, float | tuple[float, float]] | None = None,
                 render_mode: str | None = None) -> None:
        if render_mode is not None:
            raise ValueError(f"StrutCellEnv renders nothing (render_mode {render_mode!r})")
        table = dict(RELIABILITY if reliability is None else reliability)
        if sorted(table) != sorted(self.ACTIONS):
            raise ValueError(f"reliability must give every action of {self.ACTIONS} once")
        # [2, A]: success probability with the lights on (row 0) and off (row 1)
        self._r = np.array([[v if isinstance(v, float | int) else v[k]
                             for v in (table[a] for a in self.ACTIONS)] for k in (0, 1)],
                           dtype=np.float64)
        self.lights_off_at = lights_off_at
        self.max_steps = max_steps
        self.action_space = spaces.Discrete(len(self.ACTIONS))
        self.observation_space = spaces.Discrete(2)
        self.render_mode = render_mode
        self.episode = -1
        self._steps = 0

    @staticmethod
    def action_mapping() -> dict[str, int]:
        """The `actions` option of the gymnasium backend for this environment."""
        return {a: i for i, a in enumerate(StrutCellEnv.ACTIONS)}

    @property
    def lights(self) -> int:
        """0 while the lights are on, 1 once they are off."""
        off = self.lights_off_at is not None and self.episode >= self.lights_off_at
        return int(off)

    def _info(self) -> dict[str, Any]:
        return {"state": _STATES[self.lights], "lights": self.lights == 0}

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.int64, dict[str, Any]]:
        """Start an attempt: the next episode, with the lights of that episode."""
        super().reset(seed=seed)
        self.episode += 1
        self._steps = 0
        return np.int64(self.lights), self._info()

    def step(self, action: Any) -> tuple[np.int64, float, bool, bool, dict[str, Any]]:
        """Execute one primitive action: success with its probability under these lights."""
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        a = int(action)
        success = bool(self.np_random.random() < self._r[self.lights, a])
        self._steps += 1
        terminated = self.ACTIONS[a] in _GRASPS
        truncated = not terminated and self._steps >= self.max_steps
        info = self._info()
        info["is_success"] = success
        return np.int64(self.lights), 1.0 if success else 0.0, terminated, truncated, info
