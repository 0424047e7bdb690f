"""`context`: an action's reliability estimated per context, shrunk towards its own estimate.

A context of an execution is where the episode was when it ran: the site
(the derivation state, the production and the position, up to the last
`context_depth` choices of conflicting subsets; `hlsa.learning.contexts`)
and whether every action before it in the episode succeeded. Each context
keeps a running mean Rc of the outcomes executed there, with its weight Wc
(`W <- f_R*W + 1`, as the action's own estimate). Its estimate is the
posterior mean of a Beta-binomial model whose prior is centred on the
action's pooled estimate R with the strength of k = `shrinkage`
pseudo-observations:

    R[a | context] = (Wc * Rc + k * R) / (Wc + k)

(empirical Bayes, Efron & Morris 1975; the hierarchical Beta-binomial of
Gelman et al., Bayesian Data Analysis, ch. 5; MacKay & Peto 1995 use the
same shrinkage of a context's estimate towards its parent's). A context
with no data has the action's estimate; one with many has its own. A
sampling scheme samples the hierarchy top down (the hierarchical Thompson
sampling of Hong et al. 2022): the action's reliability theta from its own
posterior, then the context's from Beta(k*theta + Wc*Rc, k*(1 - theta) +
Wc*(1 - Rc)).

>>> from hlsa import Options
>>> est = ContextEstimates(Options(estimates="context", shrinkage=4.0))
>>> est.combine(0.5, 1.0, 0.0), est.combine(0.5, 1.0, 4.0)
(0.5, 0.75)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...model.layout import Layout
from ..contexts import Contexts
from ..params import Number, Whole
from .base import ESTIMATORS, Estimator

__all__ = ["CONTEXT_DEPTH", "SHRINKAGE", "ContextEstimates"]

CONTEXT_DEPTH = Whole("context_depth", 1, "conditioned estimates: how many of the last choices "
                      "of conflicting subsets a context remembers",
                      minimum=0, what="a whole number >= 0", metavar="D",
                      added=True)
SHRINKAGE = Number("shrinkage", 0.25, "conditioned estimates: the weight, in pseudo-"
                   "observations, of the action's own estimate in each context's", low=0.0,
                   low_open=True, metavar="K", added=True)

#: Sampled reliabilities are kept this far inside (0, 1), so that every Beta parameter of a
#: context without data is positive.
_EDGE = 1e-9


@ESTIMATORS.register
class ContextEstimates(Estimator):
    """Per-context estimates, shrunk towards the action's own by `shrinkage`."""

    name = "context"
    help = ("an action's reliability per context (what the episode did before it), shrunk "
            "towards the action's own estimate")
    parameters = (CONTEXT_DEPTH, SHRINKAGE)
    conditioned = True
    compiled = True

    def contexts(self, lay: Layout) -> Contexts:
        return Contexts.of(lay, self.options.context_depth)

    def combine(self, R: Any, Rc: Any, Wc: Any) -> Any:
        k = self.options.shrinkage
        return (Wc * Rc + k * R) / (Wc + k)

    def weight(self, Wc: Any) -> Any:
        """Wc + k: the context's own data and the action's pseudo-observations."""
        return Wc + self.options.shrinkage

    def draw(self, rng: np.random.Generator, theta: np.ndarray, Rc: np.ndarray,
             Wc: np.ndarray) -> np.ndarray:
        k = self.options.shrinkage
        t = np.clip(theta, _EDGE, 1.0 - _EDGE)
        return rng.beta(k * t + Wc * Rc, k * (1.0 - t) + Wc * (1.0 - Rc))
