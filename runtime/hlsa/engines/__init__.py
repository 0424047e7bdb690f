"""The engines of one semantics: the ask/tell `Learner` (the reference, one learner) and
`simulate` (many replicas at once, on the numpy engine or, with numba, the compiled one)."""

from .learner import Episode, EpisodeRecord, Execution, Learner, Step
from .vectorized import simulate

__all__ = ["Episode", "EpisodeRecord", "Execution", "Learner", "Step", "simulate"]
