"""Which lights an episode has, what the cell says about them, and its random stream.

Shared by the single cell (`backend`), the batch of cells (`batch`) and the
Gymnasium environment (`gym_env`), so that all three see the same episodes
for the same seed. Nothing here needs MuJoCo.

>>> s = Lights.parse("on", lights_off_at=2, announce=False)
>>> [s.state(k) for k in range(4)], [s.reported(k) for k in range(4)]
(['lights_on', 'lights_on', 'lights_off', 'lights_off'], ['lights_on', None, None, None])
>>> Lights.parse("alternate").state(3)
'lights_off'
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["LIGHTS", "Lights", "episode_rng"]

#: The values of the `lights` option.
LIGHTS = ("on", "off", "alternate")
_STATE = {"on": "lights_on", "off": "lights_off"}


@dataclass(frozen=True)
class Lights:
    """The lights of every episode: always `on` or `off`, `alternate` (on in even
    episodes), or on until episode `lights_off_at` and off from then on; `announce`:
    whether the cell reports its state every episode (else only in episode 0, as the
    simulator does for an unobserved switch)."""

    mode: str = "on"
    lights_off_at: int | None = None
    announce: bool = True

    @classmethod
    def parse(cls, mode: str, lights_off_at: int | None = None,
              announce: bool = True) -> Lights:
        """Checked values: ValueError says which is wrong."""
        if mode not in LIGHTS:
            raise ValueError(f"lights must be one of {', '.join(LIGHTS)}, not {mode!r}")
        if lights_off_at is not None:
            if isinstance(lights_off_at, bool) or not isinstance(lights_off_at, int) \
                    or lights_off_at < 0:
                raise ValueError(f"lights_off_at must be an episode index (>= 0), not "
                                 f"{lights_off_at!r}")
            if mode != "on":
                raise ValueError(f"lights_off_at switches the lights off: it needs lights=on, "
                                 f"not lights={mode}")
        return cls(mode, lights_off_at, bool(announce))

    def state(self, episode: int) -> str:
        """The true state in `episode`."""
        if self.mode == "alternate":
            return "lights_on" if episode % 2 == 0 else "lights_off"
        if self.lights_off_at is not None and episode >= self.lights_off_at:
            return "lights_off"
        return _STATE[self.mode]

    def reported(self, episode: int) -> str | None:
        """What the cell reports at the start of `episode`."""
        return self.state(episode) if self.announce or episode == 0 else None


def episode_rng(seed: int, replica: int, episode: int) -> np.random.Generator:
    """The random stream of one episode of one cell (independent of every other)."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, replica,
                                                                       episode])))
