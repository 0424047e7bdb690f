"""The backend contract: what an environment must do for a learner (one or a batch).

An `Environment` is one world a single learner acts in: a robot, a simulator,
another program. The runtime calls `observe()` once at the start of every
episode, then `execute(primitive, action)` for each primitive task of the task
it derived, then learns. Optional hooks, used when an environment has them:

- `set_episode(index)`: before `observe()`, the index of the episode about to
  start (0-based, counting completed episodes, so that it continues across
  resumed runs);
- `end_episode(aborted)`: after the episode's last execution, before learning;
- `snapshot()` / `restore(data)`: JSON-able state of the environment itself
  (e.g. a simulator's random generator), saved with every completed episode
  of a durable run so that a resumed run continues exactly;
- `reconnect()`: start a fresh session after a failure (`--retries`).

A `BatchEnvironment` answers a whole batch of replicas at once, for the
vectorised engine (`hlsa.simulate(machine, env, episodes=...)`). States and
actions are indices in the machine's order (`hlsa.Layout`: states as
declared, actions flat, grouped by primitive). Optionally it exposes
`reliability` (`[states, actions]` true success probabilities: then the run
knows its optimum) and `true_state` (`[replicas]` state indices).

Errors of an environment (a timeout, a malformed reply, a peer that went
away) are `hlsa.BackendError`; a learner never learns from an episode that
raised one.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["BatchEnvironment", "Environment", "hook"]


@runtime_checkable
class Environment(Protocol):
    """One environment: what a single learner's loop talks to."""

    def observe(self) -> str | None:
        """Start the next episode; the state the environment reports, or None."""
        ...

    def execute(self, primitive: str, action: str) -> bool:
        """Execute `action` for primitive task `primitive`; True on success."""
        ...

    def close(self) -> None:
        """Release whatever the environment holds (idempotent)."""
        ...


@runtime_checkable
class BatchEnvironment(Protocol):
    """N environments answered at once, for the vectorised engine."""

    @property
    def replicas(self) -> int:
        """How many environments (replicas) the batch holds."""
        ...

    def observe(self) -> np.ndarray:
        """Start the next episode everywhere; [replicas] reported state index, or -1."""
        ...

    def execute(self, actions: np.ndarray, replicas: np.ndarray | None = None) -> np.ndarray:
        """Execute flat action ids, one per listed replica (`replicas`: their indices; None:
        every replica, in order); a bool array of the same shape, True on success."""
        ...

    def close(self) -> None:
        """Release whatever the batch holds (`simulate` leaves this to its caller)."""
        ...


def hook(env: Any, name: str) -> Any:
    """The optional hook `name` of an environment, or None when it has none."""
    fn = getattr(env, name, None)
    return fn if callable(fn) else None
