"""The learning schemes (`Options.scheme`): one module each, listed in `SCHEMES`.

A scheme is a class in its own module of this package (see `base` for what
it defines), registered with `@SCHEMES.register`; the import below loads the
built-in ones in the order `grammarc run --scheme` and the messages list
them, the default first. Adding one is adding its module and its name here.
"""

# isort: off
from . import paper, lri, pursuit, thompson, top_two  # noqa: F401  (each registers itself)
# isort: on
from .base import (
    SCHEMES,
    STEP,
    EstimatorScheme,
    RewardScheme,
    Scheme,
    action_reward,
    renormalise,
    reward_bounds,
)
from .paper import nikolic_fu

__all__ = ["SCHEMES", "STEP", "EstimatorScheme", "RewardScheme", "Scheme", "action_reward",
           "nikolic_fu", "renormalise", "reward_bounds"]
