"""`pursuit`: towards the choice of least estimated J by a constant step, or discretised.

The pursuit algorithm of Thathachar & Sastry (1985): `p <- p + a*(lambda - p)`;
k updates towards one lambda go `1 - (1 - a)**k` of the way. Discretised
(Oommen & Lanctot 1990) with resolution N > 0: every choice that is not best
loses min(p, 1/(K*N)), the best ones share what was freed; k updates lose
min(p, k/(K*N)).

>>> p = [0.5, 0.5]
>>> pursuit(p, range(2), [0.0, 1.0], step=0.5, resolution=0); [round(x, 6) for x in p]
[0.25, 0.75]
>>> pursuit(p, range(2), [0.0, 1.0], step=0.5, resolution=4); [round(x, 6) for x in p]
[0.125, 0.875]
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..params import Whole
from .base import SCHEMES, STEP, EstimatorScheme, renormalise

__all__ = ["RESOLUTION", "Pursuit", "pursuit"]

#: `pursuit`'s discretisation.
RESOLUTION = Whole("resolution", 0, "discretised pursuit: steps of 1/(K*N) (0: continuous)",
                   minimum=0, what="a whole number >= 0 (0: continuous pursuit)", metavar="N")


def pursuit(prob: list[float], rows: range, lam: Sequence[float], step: float,
            resolution: int) -> None:
    """One pursuit update towards lambda: continuous (resolution 0) or discretised."""
    if resolution == 0:
        for lk, r in zip(lam, rows, strict=True):
            prob[r] += step * (lk - prob[r])
    else:
        delta = 1.0 / (len(rows) * resolution)
        freed = 0.0
        for lk, r in zip(lam, rows, strict=True):
            if lk == 0.0:
                cut = min(prob[r], delta)
                prob[r] -= cut
                freed += cut
        for lk, r in zip(lam, rows, strict=True):
            if lk > 0.0:
                prob[r] += freed * lk
    renormalise(prob, rows)


@SCHEMES.register
class Pursuit(EstimatorScheme):
    """Pursuit of the estimates' best choice, continuous or discretised."""

    name = "pursuit"
    help = ("towards the choice of least estimated J by a constant step, or, with resolution "
            "N > 0, by steps of 1/(K*N)")
    parameters = (STEP, RESOLUTION)
    compiled = True

    def update(self, prob: list[float], rows: range, lam: Sequence[float], w: float) -> None:
        pursuit(prob, rows, lam, self.options.step, self.options.resolution)

    def move(self, old: np.ndarray, lam: np.ndarray, step: np.ndarray, k: np.ndarray,
             out: np.ndarray | None = None) -> np.ndarray:
        opt = self.options
        if opt.resolution == 0:                  # 1 - (1 - a)**k of the way
            s = 1.0 - np.power(1.0 - opt.step, k.astype(np.float64))
            new = old + (lam - old) * s
        else:
            delta = k.astype(np.float64) / (old.shape[0] * opt.resolution)
            cut = np.where(lam == 0.0, np.minimum(old, delta), 0.0)
            new = (old - cut) + cut.sum(axis=0) * lam
        if out is None:
            return new
        out[...] = new
        return out

    def describe(self) -> str:
        res = self.options.resolution
        return f"{self.name} step={self.options.step:g}" + (f" resolution={res}" if res else "")
