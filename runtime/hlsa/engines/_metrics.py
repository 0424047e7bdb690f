"""Per-episode learning metrics against the truth, kept up to date by what changed.

- *at the optimum* (per state s): every conflicting subset reachable in the
  command and every multi-action primitive it uses has all its most
  probable choices (ties included) among the optimal ones of s;
- *prefers the optimal task* (by criterion, of the state the replica is
  really in, judged on the automata of the state it believes): along the
  optimal task's derivation, every conflicting subset's most probable
  productions are the derivation's (for the production criterion: among the
  optimal ones), and every multi-action primitive of the task has its most
  probable actions among the optimal ones; a derivation that needs two
  different productions of one subset can never be preferred;
- *regret*: the true J of the task and actions a replica ran (in the state
  it was really in) minus the optimal whole-task J of that state.

The most probable choices of every (state, group, replica) are kept as a
bit mask, updated where p or q changed; the fraction at the optimum follows
from a per-replica count of groups off the optimum, and the preference is
read along the optimal derivation only, so the cost per episode follows
the work.
"""

from __future__ import annotations

import numpy as np

from ..learning.state import LearningState
from ..model.layout import Layout
from ..simulation.truth import GroundTruth
from ._group import Group
from ._learn import Kind
from ._tables import Tables

__all__ = ["Metrics", "argmax_mask"]

CRITERIA = ("production", "task")


def argmax_mask(block: np.ndarray, dtype: type) -> np.ndarray:
    """Bit k set where row k of a [K, m] block is a column maximum (ties: all)."""
    eq = block == block.max(axis=0)
    out = np.zeros(block.shape[1], dtype=dtype)
    for k in range(block.shape[0]):
        out |= eq[k].astype(dtype) << dtype(min(k, 8 * np.dtype(dtype).itemsize - 1))
    return out


class Metrics:
    """The metrics of a run against the truth; writes `at_optimum`, `prefers_optimum` and
    `regret` of the trajectories."""

    def __init__(self, lay: Layout, command: int, st: LearningState, tab: Tables,
                 truth: GroundTruth, at_optimum: np.ndarray, prefers: np.ndarray,
                 regret: np.ndarray) -> None:
        self.lay, self.st, self.tab, self.truth = lay, st, tab, truth
        self.out_at, self.out_pref, self.out_regret = at_optimum, prefers, regret
        N, S = st.n_replicas, lay.n_states
        self.N = N
        nts = lay.learning_nonterminals(command)
        prims = lay.learning_primitives(command)
        K = max([tab.n_alt[x] for x in nts] + [tab.n_act[e] for e in prims] + [1])
        self.dtype = (np.uint8 if K <= 8 else np.uint16 if K <= 16 else
                      np.uint32 if K <= 32 else np.uint64)
        # groups: conflicting nonterminals, then multi-action primitives
        self.groups: list[tuple[Kind, int, int, int]] = []     # kind, row id, first row, K
        self.g_of_x = np.full(lay.n_nonterminals, -1, dtype=np.int64)
        self.g_of_e = np.full(lay.n_primitives, -1, dtype=np.int64)
        for x in nts:
            self.g_of_x[x] = len(self.groups)
            self.groups.append(("p", x, int(tab.first_prod[x]), int(tab.n_alt[x])))
        for e in prims:
            self.g_of_e[e] = len(self.groups)
            self.groups.append(("q", e, int(tab.first_act[e]), int(tab.n_act[e])))
        G = len(self.groups)
        # row id (production or action) -> group
        self.g_of_row = {"p": np.full(lay.n_productions, -1, dtype=np.int64),
                         "q": np.full(lay.n_actions, -1, dtype=np.int64)}
        for g, (kind, _, start, k) in enumerate(self.groups):
            self.g_of_row[kind][start:start + k] = g
        # the optimal alternatives of every group, per true state (bit masks)
        self.opt = np.zeros((S, max(G, 1)), dtype=self.dtype)
        for t in range(S):
            for g, (kind, row, start, _) in enumerate(self.groups):
                best = (truth.optimal_productions[t].get(row, ()) if kind == "p"
                        else truth.optimal_actions[t].get(row, ()))
                for i in best:
                    self.opt[t, g] |= self._bit(i - start)
        self.amax = np.zeros((S, max(G, 1), N), dtype=self.dtype)
        self.bad = np.zeros((S, N), dtype=np.int64)
        everyone = np.arange(N, dtype=np.int64)
        for s in range(S):
            grp = Group(s, everyone, N)
            for g, (kind, _, start, k) in enumerate(self.groups):
                block = grp.block(st.p if kind == "p" else st.q, start, k)
                self.amax[s, g] = argmax_mask(block, self.dtype)
            self.bad[s] = ((self.amax[s] & ~self.opt[s, :, None]) != 0).sum(axis=0)
        # the optimal derivations' groups and the choices they need, per state and criterion
        self.paths: list[list[tuple[np.ndarray, np.ndarray] | None]] = []
        for t in range(S):
            per = []
            for crit in CRITERIA:
                per.append(self._path(t, crit))
            self.paths.append(per)
        self.J_star = np.array([np.nan if (b := truth.optimum(t, "task")) is None else b[2]
                                for t in range(S)])
        self.cumulative = np.zeros(N)
        self._regret_sum = 0.0
        self._regret_n = 0

    def _bit(self, k: int) -> np.ndarray:
        bits = 8 * np.dtype(self.dtype).itemsize
        return self.dtype(1) << self.dtype(min(k, bits - 1))

    def _path(self, t: int, criterion: str) -> tuple[np.ndarray, np.ndarray] | None:
        """(groups, required masks) along the optimal derivation of state t, or None when
        it cannot be preferred (no such task, or a subset needing two productions)."""
        lay, tab = self.lay, self.tab
        opt = self.truth.optimum(t, criterion)
        if opt is None:
            return None
        task, derivation, _ = opt
        need: dict[int, int] = {}
        for i in derivation:
            x = int(lay.production_nonterminal[i])
            g = int(self.g_of_x[x])
            if g < 0:
                continue
            want = (int(self.opt[t, g]) if criterion == "production"
                    else int(self._bit(int(i - tab.first_prod[x]))))
            if g in need and need[g] != want:
                return None
            need[g] = want
        best = self.truth.task_optimum[t] if criterion == "task" else None
        per_position = best.actions if best is not None and best.actions else None
        for j, e in enumerate(task):
            g = int(self.g_of_e[e])
            if g < 0:
                continue
            if per_position is None:
                want = int(self.opt[t, g])
            else:
                start = int(self.tab.first_act[e])
                want = 0
                for a in per_position[j]:
                    want |= int(self._bit(a - start))
            if g in need and need[g] != want:
                return None
            need[g] = want
        gs = np.array(sorted(need), dtype=np.int64)
        return gs, np.array([need[g] for g in gs.tolist()], dtype=self.dtype)

    # -- what changed (the engine's listener) -------------------------------------------

    def changed_rows(self, g: Group, kind: Kind, start: int, old: np.ndarray | None,
                     new: np.ndarray) -> None:
        grp = int(self.g_of_row[kind][start])
        if grp < 0:
            return
        s = g.s
        mask = argmax_mask(new, self.dtype)
        was = self.amax[s, grp] if g.full else self.amax[s, grp, g.rid]
        off = self.opt[s, grp]
        delta = ((mask & ~off) != 0).astype(np.int64) - ((was & ~off) != 0)
        if g.full:
            self.amax[s, grp] = mask
            self.bad[s] += delta
        else:
            self.amax[s, grp, g.rid] = mask
            self.bad[s, g.rid] += delta

    def changed_pairs(self, s: int, kind: Kind, rows: np.ndarray, r: np.ndarray,
                      old: np.ndarray, new: np.ndarray) -> None:
        """Whole groups changed for replicas r (rows, old and new of shape [K, m])."""
        grp = self.g_of_row[kind][rows[0]]
        keep = grp >= 0
        if not keep.all():
            grp, r, new = grp[keep], r[keep], new[:, keep]
        mask = argmax_mask(new, self.dtype)
        off = self.opt[s, grp]
        was = self.amax[s, grp, r]
        self.amax[s, grp, r] = mask
        np.add.at(self.bad[s], r, ((mask & ~off) != 0).astype(np.int64) - ((was & ~off) != 0))

    def changed_estimates(self, s: int, e: np.ndarray, r: np.ndarray | None,
                          g: Group | None) -> None:
        """Estimates do not enter these metrics."""

    # -- one row per episode -----------------------------------------------------------

    def record(self, t: int, true: np.ndarray | None, shared: int | None,
               J_run: np.ndarray | None) -> None:
        """Write episode t's row. `true`: [N] true states (or `shared` for all); `J_run`:
        [N] true J of what each replica ran, when the engine measured it."""
        N, S = self.N, self.lay.n_states
        self.out_at[t] = np.count_nonzero(self.bad == 0, axis=1) / N
        belief = self.st.belief
        if shared is None and true is None:
            return
        b0 = int(belief[0])
        one_belief = bool((belief == b0).all())
        if shared is not None and one_belief:
            pairs = [(b0, shared, slice(None))]
        else:
            tr = np.full(N, shared, dtype=np.int64) if shared is not None else true
            assert tr is not None
            key = belief * S + tr
            pairs = [(int(k) // S, int(k) % S, np.flatnonzero(key == k))
                     for k in np.flatnonzero(np.bincount(key, minlength=S * S))]
        for c in range(len(CRITERIA)):
            n_ok = 0
            for b, s_true, who in pairs:
                path = self.paths[s_true][c]
                if path is None:
                    continue
                gs, need = path
                count = N if isinstance(who, slice) else who.size
                if gs.size == 0:
                    n_ok += count
                    continue
                masks = self.amax[b][gs] if isinstance(who, slice) else self.amax[b][gs][:, who]
                n_ok += int(((masks & ~need[:, None]) == 0).all(axis=0).sum())
            self.out_pref[t, c] = n_ok / N
        if J_run is not None:
            tr_all = np.full(N, shared, dtype=np.int64) if shared is not None else true
            regret = J_run - self.J_star[tr_all]
            self.cumulative += regret
            self.out_regret[t] = regret.mean()
