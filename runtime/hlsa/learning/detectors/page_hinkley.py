"""`page-hinkley`: a two-sided Page-Hinkley test on every action's outcome stream.

For the outcomes x_1, x_2, ... of one action in one believed state since the
detector's last restart, with m_t their running mean, the detector keeps

    U_t = sum (x_i - m_i - delta),  L_t = sum (m_i - x_i - delta)

and fires when U_t - min U > lambda (the action got better) or
L_t - min L > lambda (it got worse), delta (`ph_delta`) being the change it
tolerates and lambda (`ph_threshold`) the evidence it needs (Page 1954;
Hinkley 1971). With `ph_on = "error"` the x are the prediction errors
`o - R` (R: the action's estimate where it ran, before learning from o) and
the sums are taken around 0 instead of m (Page's CUSUM with a known mean, on
the innovations of the model): with conditioned estimates the errors stay
centred when what runs before an action changes, which the outcomes
themselves do not, so a change of policy is no alarm; and a real change
counts in full, not against a mean that drifts with it. With `ph_scale =
"estimate"` each error is multiplied by sqrt(n / (n + 1)), n the weight of
the estimate that predicted it (the action's W; with conditioned estimates
the context's Wc plus `shrinkage`): an outcome's error against a mean
estimated from n observations has variance p(1-p)(1 + 1/n), not the p(1-p)
of a known mean, and the factor takes the part that comes from estimating
the mean out, so that the errors of contexts with few data, which are many
when contexts are deep, do not count more than they tell. Its statistics, per
action: count, mean, U, min U, L, min L, and how often it fired. `update`
works on any arrays of those values (one column per execution), so both
engines share it.

>>> import numpy as np
>>> st = np.zeros((7, 1))           # one action of one replica
>>> fired = [bool(update(st, np.array([i < 30]), 0.05, 5.0)[0]) for i in range(40)]
>>> fired.index(True)               # 30 successes, then failures: it fires at the 6th
35
"""

from __future__ import annotations

import numpy as np

from ..params import Choice, Number
from .base import ALARMS, DETECTORS, Detector

__all__ = ["ALARMS", "PH_DELTA", "PH_ON", "PH_SCALE", "PH_THRESHOLD", "PageHinkley", "scale",
           "update"]

N_, MEAN, UP, UP_MIN, DN, DN_MIN = range(ALARMS)

PH_DELTA = Number("ph_delta", 0.1, "the change the detector tolerates", low=0.0, metavar="D")
PH_THRESHOLD = Number("ph_threshold", 8.0, "how much evidence makes the detector fire",
                      low=0.0, low_open=True, metavar="L")
PH_ON = Choice("ph_on", "outcome", "what the detector watches: each action's outcomes "
               "(outcome) or their prediction errors, the outcome minus the action's estimate "
               "where it ran (error: with conditioned estimates, a change of what runs before "
               "an action is no alarm)", among=("outcome", "error"), added=True)
PH_SCALE = Choice("ph_scale", "none", "with ph_on error: the errors as they are (none) or "
                  "each times sqrt(n/(n+1)), n the weight of the estimate that predicted it "
                  "(estimate: an error against a mean estimated from few data counts no more "
                  "than one against a known mean)", among=("none", "estimate"), added=True)


def scale(errors: np.ndarray | float, weight: np.ndarray | float) -> np.ndarray:
    """Prediction errors made by estimates of these weights (arrays of one shape, or
    numbers), scaled to the variance of an error against a known mean:
    errors * sqrt(n / (n + 1)).

    >>> scale(np.array([0.5, 0.5]), np.array([0.0, 3.0])).tolist()
    [0.0, 0.4330127018922193]
    """
    n = np.asarray(weight, dtype=np.float64)
    return errors * np.sqrt(n / (n + 1.0))


def update(stats: np.ndarray, outcome: np.ndarray, delta: float,
           threshold: float, centred: bool = False) -> np.ndarray:
    """Add one outcome to each column of `stats` ([7, m], updated in place); True where
    the detector fires (its statistics then restart, and its alarm count grows). With
    `centred`, the values are prediction errors whose mean is 0 when nothing changed, and
    the sums are taken around 0 instead of their running mean."""
    x = outcome.astype(np.float64)
    n = stats[N_] + 1.0
    mean = stats[MEAN] * 0.0 if centred else stats[MEAN] + (x - stats[MEAN]) / n
    up = stats[UP] + ((x - mean) - delta)
    dn = stats[DN] + ((mean - x) - delta)
    up_min = np.minimum(stats[UP_MIN], up)
    dn_min = np.minimum(stats[DN_MIN], dn)
    fired = ((up - up_min) > threshold) | ((dn - dn_min) > threshold)
    stats[N_], stats[MEAN], stats[UP], stats[DN] = n, mean, up, dn
    stats[UP_MIN], stats[DN_MIN] = up_min, dn_min
    if fired.any():
        stats[:ALARMS, fired] = 0.0
        stats[ALARMS, fired] += 1.0
    return fired


@DETECTORS.register
class PageHinkley(Detector):
    """Page-Hinkley, tolerating `ph_delta`, firing beyond `ph_threshold`."""

    name = "page-hinkley"
    help = ("a two-sided Page-Hinkley test on every action's outcomes that restarts what a "
            "change invalidates")
    parameters = (PH_DELTA, PH_THRESHOLD, PH_ON, PH_SCALE)
    compiled = True

    def errors(self) -> bool:
        return bool(self.options.ph_on == "error")

    def scaled(self) -> bool:
        return self.errors() and self.options.ph_scale == "estimate"

    def update(self, stats: np.ndarray, outcome: np.ndarray) -> np.ndarray:
        return update(stats, outcome, self.options.ph_delta, self.options.ph_threshold,
                      self.errors())
