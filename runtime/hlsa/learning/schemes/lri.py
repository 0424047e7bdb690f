"""`lri`: linear reward-inaction, rewarded by the outcomes of the choices made.

The S-model form (Narendra & Thathachar 1989): after choice i with reward
beta in [0, 1], `p_i <- p_i + a*beta*(1 - p_i)`, `p_j <- p_j - a*beta*p_j`;
no change when beta = 0. The rewards are `action_reward` and
`1 - J/B` of `reward_bounds` (see `hlsa.learning.schemes.base`).

>>> p = [0.5, 0.5]
>>> lri(p, range(2), 0, beta=1.0, step=0.1); [round(x, 6) for x in p]
[0.55, 0.45]
"""

from __future__ import annotations

import numpy as np

from .base import SCHEMES, STEP, RewardScheme, renormalise

__all__ = ["LRI", "lri"]


def lri(prob: list[float], rows: range, chosen: int, beta: float, step: float) -> None:
    """One linear reward-inaction update after choosing row `chosen` (an index in rows)."""
    if beta <= 0.0:
        return
    g = step * beta
    for k, r in enumerate(rows):
        if k == chosen:
            prob[r] += g * (1.0 - prob[r])
        else:
            prob[r] -= g * prob[r]
    renormalise(prob, rows)


@SCHEMES.register
class LRI(RewardScheme):
    """Linear reward-inaction, step `step`."""

    name = "lri"
    help = "linear reward-inaction, rewarded by the outcomes of the choices made"
    parameters = (STEP,)
    compiled = True

    def update(self, prob: list[float], rows: range, chosen: int, beta: float) -> None:
        lri(prob, rows, chosen, beta, self.options.step)

    def move(self, old: np.ndarray, onehot: np.ndarray, beta: np.ndarray) -> np.ndarray:
        return old + (self.options.step * beta) * (onehot - old)
