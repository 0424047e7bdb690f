"""`thompson`: choices by the least J under reliabilities sampled from their posteriors.

At the start of an episode each replica draws, for every action, a
reliability from `Beta(1 + R*W, 1 + (1 - R)*W)`: the estimate R with its
weight W counted as that many observations (Thompson 1933; Agrawal & Goyal
2012). The engines then choose the actions and productions of least J under
the sample. With `explore` c > 0, a choice that was taken fewer than
c*sqrt(n) times among the n of its subset (primitive) so far, counted at the
start of the episode, is taken instead (the forced exploration of Garivier &
Kaufmann 2016): early failures can then no longer hide an action for
thousands of episodes. After each update a group is lambda itself (a pursuit step of 1),
so that p and q say which choice the current estimates favour.

>>> from hlsa import Options
>>> p = [0.5, 0.5]
>>> Thompson(Options(scheme="thompson")).update(p, range(2), [0.0, 1.0], 1.0); p
[0.0, 1.0]
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..params import Number
from .base import SCHEMES, EstimatorScheme, renormalise

__all__ = ["EXPLORE", "Thompson", "forced"]

EXPLORE = Number("explore", 0.0, "thompson, top-two: forced exploration, every production of "
                 "a subset (action of a primitive) taken at least explore*sqrt(n) times, n the "
                 "subset's uses (the primitive's executions); 0: none", low=0.0, metavar="C",
                 added=True)


def forced(counts: np.ndarray, explore: float) -> np.ndarray:
    """Forced exploration (Garivier & Kaufmann 2016): for each column of `counts` ([K, n]:
    how often each of K choices was taken), the least-taken choice (the first on a tie)
    where it was taken fewer than `explore * sqrt(total)` times, else -1."""
    least = np.argmin(counts, axis=0)
    total = counts.sum(axis=0).astype(np.float64)
    short = counts.min(axis=0) < explore * np.sqrt(total)
    return np.where(short, least, -1)


@SCHEMES.register
class Thompson(EstimatorScheme):
    """Thompson sampling on the reliabilities; p and q follow the estimates' best choice."""

    name = "thompson"
    help = ("the least J under reliabilities sampled from Beta posteriors; p and q say what "
            "the estimates favour")
    samples = True
    parameters = (EXPLORE,)
    compiled = True

    def describe(self) -> str:
        c = self.options.explore
        return self.name + (f" explore={c:g}" if c else "")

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
