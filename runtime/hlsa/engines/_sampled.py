"""A sampling scheme's choices for a group of replicas: one sample per replica and episode.

At the start of an episode every replica of the group draws, for every
action of its believed state, a reliability theta from the scheme's `draw`
(Thompson's: the Beta posterior Beta(1 + R*W, 1 + (1 - R)*W) of its estimate
R with weight W). Its choices in that episode are then the least sampled J:
of a primitive task's actions, J = 1 - theta + rho*C; of a subset's
productions, the J of their own terminals (with each primitive task's best
sampled action) or, valuing whole tasks, the best whole task through them
under the sample, after the prefix derived so far. The reference learner
decides the same way.
"""

from __future__ import annotations

import numpy as np

from ..learning.schemes import Scheme
from ..learning.state import LearningState
from ..model.layout import Layout
from ._group import Group
from ._hulls import GroupHulls
from ._tables import Tables
from ._tree_hulls import GroupStack, GroupTreeHulls

__all__ = ["Sample", "first_min"]


def first_min(J: np.ndarray) -> np.ndarray:
    """Row index of each column's least value in a [K, n] block, the first on a tie.

    Same as ``np.argmin(J, axis=0)``, by K - 1 whole-row comparisons instead of
    a strided walk down every column (several times faster for small K).
    """
    idx = np.zeros(J.shape[1], dtype=np.int64)
    if J.shape[0] == 1:
        return idx
    low = J[0].copy()
    for k in range(1, J.shape[0]):
        better = J[k] < low
        np.putmask(idx, better, k)
        np.minimum(low, J[k], out=low)
    return idx


class Sample:
    """A group's sampled reliabilities and the choices they make."""

    def __init__(self, lay: Layout, tab: Tables, command: int, st: LearningState, g: Group,
                 rng: np.random.Generator, scheme: Scheme, by_task: bool) -> None:
        self.lay, self.tab, self.g = lay, tab, g
        R = g.block(st.R, 0, lay.n_actions)
        W = g.block(st.W_R, 0, lay.n_actions)
        self.theta = scheme.draw(rng, R, W)                               # [A, n]
        self.J_act = (1.0 - self.theta) + lay.rho * tab.cost[:, None]     # [A, n]
        E, n = lay.n_primitives, g.n
        # each primitive's best sampled action (the first on a tie), its theta and cost
        self.best = np.empty((E, n), dtype=np.int64)
        for e in range(E):
            a0, K = int(tab.first_act[e]), int(tab.n_act[e])
            self.best[e] = a0 + first_min(self.J_act[a0:a0 + K])
        cols = np.arange(n)
        self.R = np.ones((E + 1, n))                                       # row E: sentinel
        self.C = np.zeros((E + 1, n))
        self.R[:E] = self.theta[self.best, cols]
        self.C[:E] = tab.cost[self.best]
        self.hulls: GroupHulls | None = None
        #: a context-free command's derivations followed with their stacks' hulls
        self.walk: GroupStack | None = None
        if by_task and lay.command_context_free[command]:
            self.walk = GroupStack(GroupTreeHulls(lay, tab, command, self.R, self.C),
                                   lay.command_start[command])
        elif by_task:
            self.hulls = GroupHulls(lay, tab, command, self.R, self.C)
        if by_task:
            self.R_pre, self.C_pre = np.ones(n), np.zeros(n)
            self.empty = np.ones(n, dtype=bool)

    def action(self, e: np.ndarray | int, pos: np.ndarray | slice) -> np.ndarray:
        """Index (within its primitive's actions) of the action each replica at pos runs."""
        return self.best[e, pos] - self.tab.first_act[e]

    def production(self, x: int, pos: np.ndarray) -> np.ndarray:
        """Index of the production of x each replica at pos (group positions) chooses."""
        lay = self.lay
        prods = lay.nonterminal_productions[x]
        if self.walk is not None:
            J = self.walk.alternatives(x, pos)
        elif self.hulls is not None:
            J = self.hulls.alternatives(x, pos, self.R_pre[pos], self.C_pre[pos],
                                        self.empty[pos])
        else:
            null = (1.0 - lay.null_reliability) + lay.rho * lay.null_cost
            J = np.empty((len(prods), pos.size))
            for k, i in enumerate(prods):
                terms = lay.production_terminals[i]
                if not terms:
                    J[k] = null
                    continue
                Rp, Cp = self.R[terms[0], pos], self.C[terms[0], pos]
                for e in terms[1:]:
                    Rp *= self.R[e, pos]
                    Cp += self.C[e, pos]
                J[k] = (1.0 - Rp) + lay.rho * Cp
        return first_min(J)

    def at(self, pos: np.ndarray) -> None:
        """The replicas at pos (a context-free command's) pop their next nonterminal."""
        if self.walk is not None:
            self.walk.next(pos)

    def advance(self, i: np.ndarray, pos: np.ndarray) -> None:
        """The replicas at pos took productions i: extend their prefixes (task valuation)."""
        if self.walk is not None:
            self.walk.expand(pos, i)
            return
        if self.hulls is None:
            return
        for j in range(self.tab.max_terms):
            e = self.tab.terms[i, j]
            has = e >= 0
            if not has.any():
                break
            p = pos[has]
            self.R_pre[p] *= self.R[e[has], p]
            self.C_pre[p] += self.C[e[has], p]
            self.empty[p] = False
