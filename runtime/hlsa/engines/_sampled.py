"""A sampling scheme's choices for a group of replicas: one sample per replica and episode.

At the start of an episode every replica of the group draws, for every
action of its believed state, a reliability theta from the scheme's `draw`
(Thompson's: the Beta posterior Beta(1 + R*W, 1 + (1 - R)*W) of its estimate
R with weight W). Its choices in that episode are then the least sampled J:
of a primitive task's actions, J = 1 - theta + rho*C; of a subset's
productions, the J of their own terminals (with each primitive task's best
sampled action) or, valuing whole tasks, the best whole task through them
under the sample, after the prefix derived so far. With conditioned
estimates, every clean context slot is sampled too, given its action's theta
(the estimator's `draw`), and a primitive task is valued, and its action
chosen, by the sample of the site where it runs. The reference learner
decides the same way.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..learning.schemes import Scheme
from ..learning.schemes.thompson import forced
from ..model.layout import Layout
from ._blocks import by_value
from ._hulls import GroupHulls
from ._tables import Tables
from ._tree_hulls import GroupStack, GroupTreeHulls

if TYPE_CHECKING:
    from ..learning.estimators import Estimator
    from ._conditioned import Conditioned

__all__ = ["Sample", "Targets", "first_min"]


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

    def __init__(self, lay: Layout, tab: Tables, command: int, R: np.ndarray, W: np.ndarray,
                 rng: np.random.Generator | None, scheme: Scheme, by_task: bool,
                 cond: Conditioned | None = None, estimator: Estimator | None = None,
                 node: np.ndarray | None = None, Rc: np.ndarray | None = None,
                 Wc: np.ndarray | None = None, theta: np.ndarray | None = None,
                 theta_c: np.ndarray | None = None, explore: float = 0.0,
                 uses: np.ndarray | None = None, executions: np.ndarray | None = None
                 ) -> None:
        """From the estimates R, W ([A, n], and with conditioned estimates the clean slots'
        Rc, Wc) of n replicas, or from given samples `theta` (and `theta_c`); with forced
        exploration (`explore` > 0), the counts of uses ([P, n]) and executions ([A, n]) at
        the start of the episode."""
        self.lay, self.tab, self.command = lay, tab, command
        self.explore, self.uses, self.executions = explore, uses, executions
        if theta is None:
            assert rng is not None
            theta = scheme.draw(rng, R, W)
        self.theta = theta                                                # [A, n]
        self.J_act = (1.0 - self.theta) + lay.rho * tab.cost[:, None]     # [A, n]
        E, n = lay.n_primitives, R.shape[1]
        cols = np.arange(n)
        self.cond = cond
        #: a context-free command's derivations followed with their stacks' hulls
        self.walk: GroupStack | None = None
        self.hulls: GroupHulls | None = None
        self.theta_c: np.ndarray | None = None
        #: with conditioned estimates, every replica's node (the engine's array)
        self.node = node
        if cond is None:
            # each primitive's best sampled action (the first on a tie), its theta and cost
            self.best = np.empty((E, n), dtype=np.int64)
            for e in range(E):
                a0, K = int(tab.first_act[e]), int(tab.n_act[e])
                self.best[e] = a0 + first_min(self.J_act[a0:a0 + K])
            self.R = np.ones((E + 1, n))                                   # row E: sentinel
            self.C = np.zeros((E + 1, n))
            self.R[:E] = self.theta[self.best, cols]
            self.C[:E] = tab.cost[self.best]
            if by_task and lay.command_context_free[command]:
                self.walk = GroupStack(GroupTreeHulls(lay, tab, command, self.R, self.C),
                                       lay.command_start[command])
            elif by_task:
                self.hulls = GroupHulls(lay, tab, command, self.R, self.C)
        else:
            half = cond.half
            act = cond.slot_action[:half]
            if theta_c is None:
                assert rng is not None and estimator is not None and Rc is not None \
                    and Wc is not None
                theta_c = estimator.draw(rng, self.theta[act], Rc, Wc)     # [half, n]
            self.theta_c = theta_c
            J_c = (1.0 - theta_c) + lay.rho * tab.cost[act][:, None]
            # each site's best sampled action (the first on a tie), its theta and cost
            sites = np.asarray(cond.ctx.site_range[command], dtype=np.int64)
            self.best = np.zeros((cond.n_sites, n), dtype=np.int64)
            self.R = np.ones((cond.n_sites + 1, n))                        # last: sentinel
            self.C = np.zeros((cond.n_sites + 1, n))
            for K, sel in by_value(tab.n_act[cond.site_prim[sites]]) if sites.size else []:
                ss = sites if sel is None else sites[sel]
                slots = cond.first[ss][None, :] + np.arange(K)[:, None]     # [K, m]
                k = first_min(J_c[slots].reshape(K, -1)).reshape(ss.size, n)
                chosen = slots[k, np.arange(ss.size)[:, None]]              # [m, n]
                self.best[ss] = cond.slot_action[chosen]
                self.R[ss] = theta_c[chosen, cols[None, :]]
                self.C[ss] = tab.cost[self.best[ss]]
            self.hulls = (GroupHulls(lay, tab, command, self.R, self.C,
                                     cond.ctx.graphs[command], ("contexts", command))
                          if by_task else None)
        if by_task:
            self.R_pre, self.C_pre = np.ones(n), np.zeros(n)
            self.empty = np.ones(n, dtype=bool)

    def action(self, e: np.ndarray | int, pos: np.ndarray | slice) -> np.ndarray:
        """Index (within its primitive's actions) of the action each replica at pos runs."""
        return self._force_actions(e, pos, self.best[e, pos] - self.tab.first_act[e])

    def action_at(self, sites: np.ndarray, e: np.ndarray | int, pos: np.ndarray) -> np.ndarray:
        """The same with conditioned estimates: the replicas at pos run primitives e at
        these sites."""
        return self._force_actions(e, pos, self.best[sites, pos] - self.tab.first_act[e])

    def _force_actions(self, e: np.ndarray | int, pos: np.ndarray | slice,
                       k: np.ndarray) -> np.ndarray:
        """Forced exploration of the actions chosen (indices k within their primitives)."""
        if not self.explore:
            return k
        assert self.executions is not None
        tab = self.tab
        n = self.theta.shape[1]
        cols = np.arange(n)[pos]
        es = np.broadcast_to(np.asarray(e, dtype=np.int64), cols.shape)
        k = k.copy()
        for K, sel in by_value(tab.n_act[es]) if cols.size else []:
            if K < 2:
                continue
            ee, cc = (es, cols) if sel is None else (es[sel], cols[sel])
            rows = tab.first_act[ee] + np.arange(K)[:, None]
            f = forced(self.executions[rows, cc], self.explore)
            hit = f >= 0
            if sel is None:
                k[hit] = f[hit]
            else:
                k[sel[hit]] = f[hit]
        return k

    def production(self, x: int, pos: np.ndarray) -> np.ndarray:
        """Index of the production of x each replica at pos (group positions) chooses."""
        if self.walk is not None:
            out = first_min(self.walk.alternatives(x, pos))
        elif self.cond is None:
            out = first_min(self._costs(x, x, pos, self.lay.production_terminals))
        else:
            assert self.node is not None
            nodes = self.node[pos]
            out = np.empty(pos.size, dtype=np.int64)
            for nd in np.unique(nodes).tolist():
                sel = np.flatnonzero(nodes == nd)
                out[sel] = first_min(self._costs(x, nd, pos[sel], None))
        if self.explore:
            assert self.uses is not None
            i0, K = int(self.tab.first_prod[x]), int(self.tab.n_alt[x])
            f = forced(self.uses[i0:i0 + K, pos], self.explore)
            out = np.where(f >= 0, f, out)
        return out

    def _costs(self, x: int, node: int, pos: np.ndarray,
               terminals: tuple[tuple[int, ...], ...] | None) -> np.ndarray:
        """[K, m] J of the productions of x at a node (its nonterminal, without contexts)."""
        lay = self.lay
        if self.hulls is not None:
            return self.hulls.alternatives(node, pos, self.R_pre[pos], self.C_pre[pos],
                                           self.empty[pos])
        prods = lay.nonterminal_productions[x]
        null = (1.0 - lay.null_reliability) + lay.rho * lay.null_cost
        J = np.empty((len(prods), pos.size))
        for k, i in enumerate(prods):
            if terminals is not None:
                terms: tuple[int, ...] = terminals[i]
            else:
                assert self.cond is not None
                row = self.cond.site[node, k]
                terms = tuple(row[row >= 0].tolist())
            if not terms:
                J[k] = null
                continue
            Rp, Cp = self.R[terms[0], pos], self.C[terms[0], pos]
            for e in terms[1:]:
                Rp *= self.R[e, pos]
                Cp += self.C[e, pos]
            J[k] = (1.0 - Rp) + lay.rho * Cp
        return J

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
        if self.cond is not None:
            assert self.node is not None
            sites = self.cond.site[self.node[pos], self.tab.alt[i]]           # [m, L]
        for j in range(self.tab.max_terms):
            e = self.tab.terms[i, j] if self.cond is None else sites[:, j]
            has = e >= 0
            if not has.any():
                break
            p = pos[has]
            self.R_pre[p] *= self.R[e[has], p]
            self.C_pre[p] += self.C[e[has], p]
            self.empty[p] = False

    def plan(self, limit: int) -> np.ndarray:
        """[n] a digest of the task each replica's sample makes best: its derivation's
        productions and the action of each of its terminals (a 64-bit polynomial hash, the
        derivation cut at `limit` productions). Leaves this sample's prefixes and nodes as
        the walk ended them: a sample used for this is thrown away."""
        lay, tab, cond = self.lay, self.tab, self.cond
        n = self.theta.shape[1]
        h = np.zeros(n, dtype=np.uint64)
        if self.hulls is not None:
            self.R_pre, self.C_pre = np.ones(n), np.zeros(n)
            self.empty = np.ones(n, dtype=bool)
        pos = np.arange(n, dtype=np.int64)
        x = np.full(n, lay.command_start[self.command], dtype=np.int64)
        if cond is not None:
            self.node = np.full(n, cond.start[self.command], dtype=np.int64)
        for _ in range(limit):
            if not pos.size:
                break
            k = np.zeros(pos.size, dtype=np.int64)
            for xx in np.unique(x).tolist():
                if tab.n_alt[xx] > 1:
                    sel = np.flatnonzero(x == xx)
                    k[sel] = self.production(xx, pos[sel])
            i = tab.first_prod[x] + k
            h[pos] = h[pos] * _MUL + (i + 1).astype(np.uint64)
            self.advance(i, pos)
            for j in range(tab.max_terms):
                e = tab.terms[i, j]
                has = np.flatnonzero(e >= 0)
                if not has.size:
                    break
                eh, ph = e[has], pos[has]
                a = tab.first_act[eh].copy()
                several = tab.n_act[eh] > 1
                if several.any():
                    if cond is not None:
                        assert self.node is not None
                        sites = cond.site[self.node[ph], k[has], j]
                        a[several] += self.action_at(sites[several], eh[several],
                                                     ph[several])
                    else:
                        a[several] += self.action(eh[several], ph[several])
                h[ph] = h[ph] * _MUL + (a + 1).astype(np.uint64)
            if cond is not None:
                assert self.node is not None
                self.node[pos] = cond.next_node[self.node[pos], k]
            nxt = tab.next[i]
            keep = nxt >= 0
            pos, x = pos[keep], nxt[keep]
        return h

    def targets(self, limit: int, SR: np.ndarray, SC: np.ndarray) -> Targets:
        """Where the task this sample makes best runs each primitive task and subset (with
        conditioned estimates): see `Targets`; the prefixes are valued by SR, SC ([sites + 1,
        n], the values step c uses). Leaves this sample's prefixes and nodes as the walk
        ended them."""
        lay, tab, cond = self.lay, self.tab, self.cond
        assert cond is not None
        n = self.theta.shape[1]
        out = Targets(np.full((lay.n_primitives, n), -1, dtype=np.int64),
                      np.full((lay.n_nonterminals, n), -1, dtype=np.int64),
                      np.ones((lay.n_nonterminals, n)), np.zeros((lay.n_nonterminals, n)),
                      np.ones((lay.n_nonterminals, n), dtype=bool))
        acc_R, acc_C, acc_empty = np.ones(n), np.zeros(n), np.ones(n, dtype=bool)
        if self.hulls is not None:
            self.R_pre, self.C_pre = np.ones(n), np.zeros(n)
            self.empty = np.ones(n, dtype=bool)
        pos = np.arange(n, dtype=np.int64)
        x = np.full(n, lay.command_start[self.command], dtype=np.int64)
        self.node = node = np.full(n, cond.start[self.command], dtype=np.int64)
        for _ in range(limit):
            if not pos.size:
                break
            new = out.node[x, pos] < 0
            if new.any():
                xn, pn = x[new], pos[new]
                out.node[xn, pn] = node[pn]
                out.R_pre[xn, pn], out.C_pre[xn, pn] = acc_R[pn], acc_C[pn]
                out.empty[xn, pn] = acc_empty[pn]
            k = np.zeros(pos.size, dtype=np.int64)
            for xx in np.unique(x).tolist():
                if tab.n_alt[xx] > 1:
                    sel = np.flatnonzero(x == xx)
                    k[sel] = self.production(xx, pos[sel])
            i = tab.first_prod[x] + k
            self.advance(i, pos)
            for j in range(tab.max_terms):
                e = tab.terms[i, j]
                has = np.flatnonzero(e >= 0)
                if not has.size:
                    break
                eh, ph = e[has], pos[has]
                sites = cond.site[node[ph], k[has], j]
                first = out.site[eh, ph] < 0
                out.site[eh[first], ph[first]] = sites[first]
                acc_R[ph] *= SR[sites, ph]
                acc_C[ph] += SC[sites, ph]
                acc_empty[ph] = False
            node[pos] = cond.next_node[node[pos], k]
            nxt = tab.next[i]
            keep = nxt >= 0
            pos, x = pos[keep], nxt[keep]
        return out


@dataclass
class Targets:
    """Per primitive task and replica, the first site where the task a sample makes best
    runs it (-1: it does not); per nonterminal and replica, the node where that task first
    derives it (-1: it does not) and the R, C (and emptiness) of the terminals before it,
    valued as step c values them."""

    site: np.ndarray        # [E, n]
    node: np.ndarray        # [X, n]
    R_pre: np.ndarray       # [X, n]
    C_pre: np.ndarray
    empty: np.ndarray


#: The multiplier of `Sample.plan`'s hash (a large odd 64-bit number).
_MUL = np.uint64(0x9E3779B97F4A7C15)
