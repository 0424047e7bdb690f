"""`action`, the default (the paper's): one reliability estimate per action and state.

`W_R <- f_R*W_R + 1`, `R <- R + (o - R)/W_R` for every execution of the
action in the believed state, whatever the episode did before it.
"""

from __future__ import annotations

from .base import ESTIMATORS, Estimator

__all__ = ["PerAction"]


@ESTIMATORS.register
class PerAction(Estimator):
    """The paper's estimates (the compiled engine runs them too)."""

    name = "action"
    help = "one reliability estimate per action (the paper's)"
    compiled = True
