"""Conditioned estimates for many replicas at once: the reference learner's arithmetic on
arrays.

With `Options(estimates="context")` every execution has a *site* (where the
derivation was: `hlsa.learning.contexts`) and is *clean* when every action
before it in the episode succeeded. The engine tracks each replica's node of
the context graph step by step (`next_node`), finds the site of each
execution (`site`), updates the context slot's running mean in execution
order (`learn`, as `Learner` does in step a) and values actions, primitive
tasks and productions where they run by the conditioned estimates
(`reliability`, `site_values`), in the same IEEE operations as the learner,
so that both give the same bits.
"""

from __future__ import annotations

import numpy as np

from ..learning.contexts import Contexts
from ..learning.estimators import Estimator
from ..learning.options import Options
from ..learning.state import LearningState
from ..model.layout import Layout
from ._blocks import by_value, tie_block
from ._group import Group
from ._tables import Tables

__all__ = ["Conditioned"]


class Conditioned:
    """The context tables of a machine and the conditioned estimates of a learning state."""

    def __init__(self, lay: Layout, tab: Tables, opt: Options, st: LearningState,
                 estimator: Estimator, contexts: Contexts, samples: bool = False) -> None:
        self.lay, self.tab, self.opt, self.st = lay, tab, opt, st
        self.est, self.ctx = estimator, contexts
        n_nodes = len(contexts.node_x)
        K, L = tab.max_alt, tab.max_terms
        #: [nodes, alternatives] the node a production leads to; [nodes, alternatives,
        #: positions] the site of each terminal (-1: none)
        self.next_node = np.full((n_nodes, K), -1, dtype=np.int64)
        self.site = np.full((n_nodes, K, L), -1, dtype=np.int64)
        for g in contexts.graphs:
            for node in g.nodes:
                for k, (_i, sites, nxt) in enumerate(g.productions(node)):
                    self.next_node[node, k] = nxt
                    self.site[node, k, :len(sites)] = sites
        self.start = [g.start for g in contexts.graphs]
        self.n_sites = contexts.n_sites
        #: per site, its clean slot and its primitive; per slot, its action
        self.first = np.asarray(contexts.first, dtype=np.int64)
        self.site_prim = np.asarray(contexts.site_primitive, dtype=np.int64)
        self.slot_action = np.asarray(contexts.slot_action, dtype=np.int64)
        self.half, self.M = contexts.half, contexts.n_slots
        self.N = st.n_replicas
        # a scheme that samples chooses the action of least J where it runs (its lambda
        # there), whatever q says: its primitive tasks are valued so
        self.greedy = opt.propagation == "greedy" or samples

    def slots(self, sites: np.ndarray, a: np.ndarray, clean: np.ndarray | None = None
              ) -> np.ndarray:
        """The slots of actions a at sites (clean, or where `clean` is False the slot after
        a failure)."""
        out = self.first[sites] + (a - self.tab.first_act[self.site_prim[sites]])
        if clean is not None:
            out = out + np.where(clean, 0, self.half)
        return out

    def _flat(self, s: int, slots: np.ndarray, r: np.ndarray) -> np.ndarray:
        """Where slots of state s lie for replica columns r in the flat context arrays."""
        return (s * self.M + slots) * self.N + r

    def learn(self, s: int, r: np.ndarray, a: np.ndarray, sites: np.ndarray, o: np.ndarray,
              clean: np.ndarray) -> None:
        """Step a in the contexts of executions (replica columns r, actions a at sites, one
        execution per replica), as the learner: `W <- f_R*W + 1`, `Rc += (o - Rc)/W`."""
        st = self.st
        assert st.R_ctx is not None and st.W_ctx is not None
        flat = self._flat(s, self.slots(sites, a, clean), r)
        Wf, Rf = st.W_ctx.reshape(-1), st.R_ctx.reshape(-1)
        w = Wf[flat]
        if self.opt.f_R != 1.0:
            w *= self.opt.f_R
        w += 1.0
        Wf[flat] = w
        rv = Rf[flat]
        rv += (o - rv) / w
        Rf[flat] = rv

    def reliability(self, s: int, slots: np.ndarray, r: np.ndarray) -> np.ndarray:
        """The conditioned estimates of slots (any shape) for replica columns r (broadcast)."""
        st, N = self.st, self.N
        assert st.R_ctx is not None and st.W_ctx is not None
        R = st.R.reshape(-1)[(s * self.lay.n_actions + self.slot_action[slots]) * N + r]
        flat = self._flat(s, slots, r)
        return self.est.combine(R, st.R_ctx.reshape(-1)[flat], st.W_ctx.reshape(-1)[flat])

    def weight(self, s: int, slots: np.ndarray, r: np.ndarray) -> np.ndarray:
        """The weights of the conditioned estimates of slots for replica columns r."""
        st = self.st
        assert st.W_ctx is not None
        return self.est.weight(st.W_ctx.reshape(-1)[self._flat(s, slots, r)])

    def site_values(self, s: int, sites: np.ndarray, r: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
        """R and C of the sites' primitive tasks there ([m] sites, [m] replica columns): the
        q-weighted means of their actions' conditioned estimates (expected propagation) or
        those of the action of least J there (greedy), summed in action order."""
        tab, N = self.tab, self.N
        e = self.site_prim[sites]
        a0 = tab.first_act[e]
        Re = self.reliability(s, self.first[sites], r)
        Ce = tab.cost[a0]
        qf = self.st.q.reshape(-1)
        for K, sel in by_value(tab.n_act[e]):
            if K < 2:
                continue
            ss, rs = (sites, r) if sel is None else (sites[sel], r[sel])
            rows = (a0 if sel is None else a0[sel]) + np.arange(K)[:, None]     # [K, m]
            R = self.reliability(s, self.first[ss] + np.arange(K)[:, None], rs)
            cost = tab.cost[rows]
            w = (tie_block((1.0 - R) + self.lay.rho * cost) if self.greedy
                 else qf[(s * self.lay.n_actions + rows) * N + rs])
            Rs, Cs = (w * R).sum(axis=0), (w * cost).sum(axis=0)
            if sel is None:
                Re, Ce = Rs, Cs
            else:
                Re[sel], Ce[sel] = Rs, Cs
        return Re, Ce

    def group_values(self, g: Group, command: int) -> tuple[np.ndarray, np.ndarray]:
        """[sites + 1, n] R and C of every site of a command for a group (the last row a
        sentinel of R 1, C 0; the rows of other commands' sites stay so)."""
        R = np.ones((self.n_sites + 1, g.n))
        C = np.zeros((self.n_sites + 1, g.n))
        sites = np.asarray(self.ctx.site_range[command], dtype=np.int64)
        if sites.size:
            ss = np.repeat(sites, g.n)
            rr = np.tile(g.rid, sites.size)
            Rv, Cv = self.site_values(g.s, ss, rr)
            R[sites] = Rv.reshape(sites.size, g.n)
            C[sites] = Cv.reshape(sites.size, g.n)
        return R, C

    def restart(self, s: int, a: np.ndarray, r: np.ndarray) -> None:
        """Forget every context of actions a of replica columns r (the change detector
        fired)."""
        st = self.st
        assert st.R_ctx is not None and st.W_ctx is not None
        for aa in np.unique(a).tolist():
            rs = r[a == aa]
            slots = np.asarray(self.ctx.slots_of_action(aa), dtype=np.int64)
            st.R_ctx[s, slots[:, None], rs[None, :]] = 0.0
            st.W_ctx[s, slots[:, None], rs[None, :]] = 0.0

    def replica_arrays(self) -> list[np.ndarray]:
        """No arrays of its own with a replica axis (the state's are the state's)."""
        return []
