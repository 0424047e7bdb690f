"""What a change detector is: a test on every action's outcomes that restarts what changed.

A detector keeps its statistics in `LearningState.detector` ([7, S, A, N]:
seven numbers per action, believed state and replica; a detector uses the
rows it needs, and row `ALARMS`, the last, counts how often it fired). Both
engines feed it every execution's outcome (or, when it asks for `errors`,
the outcome minus the action's estimate where it ran, taken before the
execution is learned from) after the reliability update; when
it fires for action a in state s, the learner restarts, after that episode's
learning, a's estimate (back to its prior and confidence), the q of a's
primitive task and the p of every conflicting subset valuing it (back to
their initial values), and the detector's statistics of a.

A detector is a class in its own module of this package, registered in
`DETECTORS`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

from ..registry import Registry, Variant

__all__ = ["ALARMS", "DETECTORS", "STATS", "Detector"]

#: rows of statistics per action, and the row that counts the alarms
STATS = 7
ALARMS = STATS - 1


class Detector(Variant, ABC):
    """A change detector, made for one `Options` (`DETECTORS.of(options)`)."""

    #: whether it watches the outcomes at all (`none` does not: no statistics are kept)
    active: ClassVar[bool] = True

    def errors(self) -> bool:
        """Whether the engines feed it prediction errors (the outcome minus the action's
        estimate where it ran, before learning from it) instead of the outcomes."""
        return False

    def scaled(self) -> bool:
        """Whether the engines scale those errors by sqrt(n / (n + 1)), n the weight of the
        estimate that predicted each (`page_hinkley.scale`)."""
        return False

    @abstractmethod
    def update(self, stats: np.ndarray, outcome: np.ndarray) -> np.ndarray:
        """Add one outcome to each column of `stats` ([STATS, m], updated in place); True
        where the detector fires (its statistics then restart and its alarm count grows)."""


#: The change detectors (`Options.detect`), `none` first.
DETECTORS: Registry[Detector] = Registry("change detector", "detect")
