"""The two engines of one semantics: the ask/tell `Learner` (the reference, one learner)
and the vectorised `simulate` (many replicas at once)."""

from .learner import Episode, EpisodeRecord, Execution, Learner, Step
from .vectorized import simulate

__all__ = ["Episode", "EpisodeRecord", "Execution", "Learner", "Step", "simulate"]
