"""`thompson`: choices by the least J under reliabilities sampled from their posteriors.

At the start of an episode each replica draws, for every action, a
reliability from `Beta(1 + R*W, 1 + (1 - R)*W)`: the estimate R with its
weight W counted as that many observations (Thompson 1933; Agrawal & Goyal
2012). The engines then choose the actions and productions of least J under
the sample. After each update a group is lambda itself (a pursuit step of 1),
so that p and q say which choice the current estimates favour.

>>> from hlsa import Options
>>> p = [0.5, 0.5]
>>> Thompson(Options(scheme="thompson")).update(p, range(2), [0.0, 1.0], 1.0); p
[0.0, 1.0]
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .base import SCHEMES, EstimatorScheme, renormalise

__all__ = ["Thompson"]


@SCHEMES.register
class Thompson(EstimatorScheme):
    """Thompson sampling on the reliabilities; p and q follow the estimates' best choice."""

    name = "thompson"
    help = ("the least J under reliabilities sampled from Beta posteriors; p and q say what "
            "the estimates favour")
    samples = True
    compiled = True

    def draw(self, rng: np.random.Generator, R: np.ndarray, W: np.ndarray) -> np.ndarray:
        return rng.beta(1.0 + R * W, 1.0 + (1.0 - R) * W)

    def update(self, prob: list[float], rows: range, lam: Sequence[float], w: float) -> None:
        for lk, r in zip(lam, rows, strict=True):
            prob[r] += 1.0 * (lk - prob[r])     # a pursuit step of 1, as the learner always did
        renormalise(prob, rows)

    def move(self, old: np.ndarray, lam: np.ndarray, step: np.ndarray, k: np.ndarray,
             out: np.ndarray | None = None) -> np.ndarray:
        new = np.where(k > 0, lam, old)
        if out is None:
            return new
        out[...] = new
        return out
