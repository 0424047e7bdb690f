"""What a learner knows and how it values choices: options, learning state, estimates."""

from .options import Options
from .state import LearningState

__all__ = ["LearningState", "Options"]
