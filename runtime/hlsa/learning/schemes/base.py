"""What a learning scheme is: how the automata choose and move their probabilities.

Every automaton is a group `rows` of a probability list (the actions of a
primitive task, or the productions of a conflicting subset). Every scheme
keeps the same reliability estimates R (steps a of the semantics); a scheme
says how the groups move after an episode (steps b and c), in one of two
families:

- `EstimatorScheme`: towards lambda, the one-hot of the choice of least
  estimated J (exact ties share), once per execution (q) or use (p). The
  engines compute lambda and the weight `W <- f*W + 1`; the scheme gives one
  update (`update`, for the reference learner) and k updates at once (`move`,
  for the numpy engine: in closed form, as the k updates of an episode share
  one lambda).
- `RewardScheme`: from the reward in [0, 1] of each choice made, one choice
  at a time in execution (derivation) order; `action_reward` and
  `reward_bounds` say what the reward is.

A scheme that `samples` chooses by the least J under reliabilities it draws
(`draw`) at the start of each episode, instead of sampling p and q; one that
also `challenges` runs, some of the time, the best task of another draw
(top-two sampling).

Each scheme is a class in its own module of this package, registered in
`SCHEMES` (`@SCHEMES.register`) and imported by the package's `__init__`.

>>> p = [0.5, 0.5]
>>> renormalise(p, range(2)); p
[0.5, 0.5]
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import ClassVar

import numpy as np

from ...model.layout import Layout
from ..params import Number
from ..registry import Registry, Variant

__all__ = ["SCHEMES", "STEP", "EstimatorScheme", "RewardScheme", "Scheme", "action_reward",
           "renormalise", "reward_bounds"]


class Scheme(Variant):
    """A learning scheme, made for one `Options` (`SCHEMES.of(options)`)."""

    #: learns choice by choice in order (a `RewardScheme`), not in closed form
    sequential: ClassVar[bool] = False
    #: chooses by the least J under reliabilities drawn by `draw`, not by sampling p and q
    samples: ClassVar[bool] = False
    #: a sampling scheme that, with probability 1 - `leader`, draws again (up to
    #: `challenges` times) until another task is best, and runs that one (top-two sampling)
    challenges: ClassVar[bool] = False

    def draw(self, rng: np.random.Generator, R: np.ndarray, W: np.ndarray) -> np.ndarray:
        """Reliabilities to choose by in one episode, from the estimates R and their weights
        W (any shape: [A] for one learner, [A, n] for a group of replicas)."""
        raise NotImplementedError(f"scheme {self.name} does not sample")


class EstimatorScheme(Scheme, ABC):
    """Moves a group towards lambda, the one-hot of its choice of least estimated J."""

    @abstractmethod
    def update(self, prob: list[float], rows: range, lam: Sequence[float], w: float) -> None:
        """One update of the group `rows` of `prob` towards `lam`, then renormalise it (the
        reference learner's arithmetic); `w` is the group's weight after `W <- f*W + 1`."""

    @abstractmethod
    def move(self, old: np.ndarray, lam: np.ndarray, step: np.ndarray, k: np.ndarray,
             out: np.ndarray | None = None) -> np.ndarray:
        """k[j] updates at once of the groups `old` ([K, m], one group per column) towards
        one lambda each (`lam`, [K, m]), without renormalising; the paper scheme's step for
        those k updates is `step` (G/W, 0 where k is 0). The result goes into `out` (which
        may be `old`) when given, else into a new array; `old` is not changed otherwise."""


class RewardScheme(Scheme, ABC):
    """Learns from the reward in [0, 1] of each choice made, one choice at a time."""

    sequential = True

    @abstractmethod
    def update(self, prob: list[float], rows: range, chosen: int, beta: float) -> None:
        """One update of the group `rows` of `prob` after choosing `rows[chosen]` with reward
        `beta`, then renormalise it."""

    @abstractmethod
    def move(self, old: np.ndarray, onehot: np.ndarray, beta: np.ndarray) -> np.ndarray:
        """One update of each group of `old` ([K, m]) after the choice `onehot` ([K, m]) with
        reward `beta` ([m]), without renormalising; a new array."""


#: The learning schemes (`Options.scheme`), the paper's first.
SCHEMES: Registry[Scheme] = Registry("learning scheme", "scheme")

#: The step of the schemes that move by a constant step (`lri`, `pursuit`).
STEP = Number("step", 0.1, "the step of a scheme that moves by a constant step",
              low=0.0, high=1.0, low_open=True, metavar="A")


def renormalise(prob: list[float], rows: range) -> None:
    """Divide a group by its sum (added in order)."""
    total = prob[rows.start]
    for r in rows[1:]:
        total += prob[r]
    for r in rows:
        prob[r] /= total


def action_reward(lay: Layout, a: int, outcome: bool) -> float:
    """A `RewardScheme`'s reward for an execution of action a: affine in 1 - J, in [0, 1]:
    `(o - rho*C_a + m)/(1 + m)`, m the largest `rho*C` among its primitive task's actions."""
    acts = lay.primitive_actions[int(lay.action_primitive[a])]
    top = max(lay.rho * lay.cost_list[b] for b in acts)
    return (float(outcome) - lay.rho * lay.cost_list[a] + top) / (1.0 + top)


def reward_bounds(lay: Layout, command: int, whole_task: bool) -> dict[int, float]:
    """Per conflicting nonterminal, the bound B of the realized J in a `RewardScheme`'s
    production reward `1 - J/B`: one plus the largest cost (times rho) its productions'
    terminals can have, or, valuing whole tasks, one plus the largest cost of a production
    times the number of nonterminals a task passes without repeating one."""
    most = {e: max(lay.rho * lay.cost_list[a] for a in lay.primitive_actions[e])
            for e in range(lay.n_primitives)}
    null = (1.0 - lay.null_reliability) + lay.rho * lay.null_cost
    nts = lay.reachable(command)
    per_prod = {i: sum(most[e] for e in lay.production_terminals[i])
                for x in nts for i in lay.nonterminal_productions[x]}
    out: dict[int, float] = {}
    for x in lay.learning_nonterminals(command):
        if whole_task:
            out[x] = max(1.0 + max(per_prod.values()) * len(nts), null)
        else:
            out[x] = max(max(1.0 + per_prod[i] for i in lay.nonterminal_productions[x]), null)
    return out
