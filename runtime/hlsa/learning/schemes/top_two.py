"""`top-two`: Thompson sampling that runs a challenger of the sampled best task half the time.

Top-two Thompson sampling (Russo 2016, "Simple Bayesian algorithms for best
arm identification"): each episode a replica samples its reliabilities as
`thompson` does, and the task they make best (its derivation and the action
of each primitive task) is the *leader*. With probability `leader` (beta,
0.5 in Russo's experiments) it runs the leader; otherwise it samples again,
up to `challenges` times, until another task is best, the *challenger*, and
runs that (the leader if none was found). Plain Thompson sampling spends
almost all episodes on the task it believes best and very few on a close
runner-up that its first samples made look worse, so a replica can stay
wrong for thousands of episodes; the challengers keep measuring the tasks
that may still be best. p and q follow the estimates' best choice, as with
`thompson`.

>>> from hlsa import Options
>>> TopTwo(Options(scheme="top-two")).describe()
'top-two leader=0.5 challenges=10'
"""

from __future__ import annotations

from ..params import Number, Whole
from .base import SCHEMES
from .thompson import EXPLORE, Thompson

__all__ = ["CHALLENGES", "LEADER", "TopTwo"]

LEADER = Number("leader", 0.5, "top-two: the probability of running the sampled best task "
                "(the leader) rather than a challenger", low=0.0, high=1.0, low_open=True,
                metavar="B", added=True)
CHALLENGES = Whole("challenges", 10, "top-two: most samples drawn again to find a challenger",
                   minimum=1, what="a whole number >= 1", metavar="N",
                   added=True)


@SCHEMES.register
class TopTwo(Thompson):
    """Top-two Thompson sampling: the leader with probability `leader`, else a challenger."""

    name = "top-two"
    help = ("top-two Thompson sampling: the sampled best task, or with probability 1 - leader "
            "the best task of another sample")
    parameters = (EXPLORE, LEADER, CHALLENGES)
    compiled = True

    def describe(self) -> str:
        o = self.options
        return (super().describe() + f" leader={o.leader:g} challenges={o.challenges}")
    challenges = True
