"""What a learner knows and how it values choices: options, learning state, estimates; the
learning schemes, valuations, reliability estimators and change detectors, one module each
in their registries."""

from .detectors import DETECTORS
from .estimators import ESTIMATORS
from .options import Options
from .schemes import SCHEMES
from .state import LearningState
from .valuations import VALUATIONS

__all__ = ["DETECTORS", "ESTIMATORS", "SCHEMES", "VALUATIONS", "LearningState", "Options"]
