"""What a reliability estimator is: what an action's estimated reliability depends on.

The paper's estimate is one running mean per action and believed state
(`LearningState.R`, with its weight `W_R`). An estimator that is
`conditioned` keeps, beside it, an estimate per *context* of the action (see
`hlsa.learning.contexts`), and both engines then value an action where it
runs by its conditioned estimate (`combine`), choose by it, and, for a
sampling scheme, sample it (`draw`).

An estimator is a class in its own module of this package, registered in
`ESTIMATORS`.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ...model.layout import Layout
from ..contexts import Contexts
from ..registry import Registry, Variant

__all__ = ["ESTIMATORS", "Estimator"]


class Estimator(Variant):
    """A reliability estimator, made for one `Options` (`ESTIMATORS.of(options)`)."""

    #: keeps an estimate per context of each action (else: one per action)
    conditioned: ClassVar[bool] = False

    def contexts(self, lay: Layout) -> Contexts | None:
        """The contexts of a machine's actions (None: the estimates are per action)."""
        return None

    def combine(self, R: Any, Rc: Any, Wc: Any) -> Any:
        """The estimate in a context from the action's estimate R and the context's running
        mean Rc with its weight Wc (floats, or arrays of one shape)."""
        raise NotImplementedError(f"estimator {self.name} has no contexts")

    def weight(self, Wc: Any) -> Any:
        """The weight, in observations, of the estimate `combine` makes from a context's
        weight Wc."""
        raise NotImplementedError(f"estimator {self.name} has no contexts")

    def draw(self, rng: np.random.Generator, theta: np.ndarray, Rc: np.ndarray,
             Wc: np.ndarray) -> np.ndarray:
        """A sampling scheme's reliabilities in the contexts, given the reliabilities theta
        sampled for their actions (arrays of one shape)."""
        raise NotImplementedError(f"estimator {self.name} has no contexts")


#: The reliability estimators (`Options.estimates`), the paper's first.
ESTIMATORS: Registry[Estimator] = Registry("reliability estimator", "estimates")
