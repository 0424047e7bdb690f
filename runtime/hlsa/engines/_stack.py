"""The numpy engine's derivation of a context-free command: leftmost, with a stack per replica.

Every replica of a group has its own stack of symbols (`[depth, n]`, the
replica axis last, with the derivation step that pushed each symbol). At each
step every active replica pops the nonterminal on top of its stack, chooses a
production for it (sampled from its own p, gathered as on the engine's
gathered steps) and pushes that production's symbols; then, position by
position, each replica whose top is a primitive task pops and executes it
(an action sampled from its own q, the outcome from the environment), until
its top is a nonterminal. A replica whose stack is empty has derived and run
its task. Replicas diverge at once (their stacks differ), so every step works
on gathered (replica, choice) pairs: a step costs what its replicas do there.

Random numbers: at each step, one uniform per active replica for the choice
(when some nonterminal present has several productions); then at each
position of the terminals popped, one per replica executing there for the
action (when some primitive there has several) and one from the simulator's
stream for the outcome.

An execution is logged with the step of the production it belongs to (not the
step at which it ran), so that a reward scheme's realized J of a production's
own terminals gathers them wherever they lie in the task.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..model.layout import Layout
from ._episode import Episode

__all__ = ["StackDerivation", "StackTables"]

#: Rows of a group's stack at first (it doubles when a derivation needs more, keeping only
#: the columns of the replicas still deriving when they are half or fewer: a few deep
#: derivations do not cost a deep stack for every replica).
DEPTH = 16


class StackTables:
    """Every production's symbols as pushed (the last first, so that the first is on top)."""

    def __init__(self, lay: Layout) -> None:
        syms = lay.production_symbols
        self.n_syms = np.array([len(t) for t in syms], dtype=np.int64)
        L = max(1, int(self.n_syms.max(initial=0)))
        #: [P, L] the symbol pushed j-th (symbols reversed), 0 past the end
        self.pushed = np.zeros((lay.n_productions, L), dtype=np.int64)
        for i, t in enumerate(syms):
            self.pushed[i, :len(t)] = t[::-1]


class StackDerivation:
    """Derives and runs a context-free command's task for the replicas of a group."""

    def __init__(self, engine: Any) -> None:
        # `engine` is the numpy engine (`_kernel.Engine`), which drives this module: typed
        # loosely, so that the two make no import circle, not even for a type checker
        self.eng = engine
        self.tab = StackTables(engine.lay)

    def run(self, ep: Episode) -> None:
        """Derive and execute the task of every replica of the episode's group."""
        eng = self.eng
        g = ep.group
        n = g.n
        eng._traced_now = eng._traced(g)
        if not eng.sampling:                     # a scheme that samples (Thompson)
            ep.sample = eng._sample(ep)
        stack = np.empty((DEPTH, n), dtype=np.int64)
        owner = np.empty((DEPTH, n), dtype=np.int64)   # the step that pushed each symbol
        top = np.ones(n, dtype=np.int64)                # symbols on each stack
        stack[0] = ~eng.start
        owner[0] = -1
        col = np.arange(n, dtype=np.int64)              # each replica's column in the stack
        act = np.arange(n, dtype=np.int64)
        alive = np.ones(n, dtype=bool) if eng.abort else None
        steps = 0
        while act.size:
            if steps >= eng.limit:
                eng._limit_error(int(g.gid[act[0]]), g.s, int(g.rid[act[0]]))
            eng._step_index = steps
            k = steps
            steps += 1
            top[act] -= 1
            x = ~stack[top[act], col[act]]
            i = self._choose(ep, act, x)
            ns = self.tab.n_syms[i]
            need = int((top[act] + ns).max(initial=0))
            if need > stack.shape[0]:
                if 2 * act.size <= stack.shape[1]:   # only the replicas still deriving
                    stack, owner = stack[:, col[act]], owner[:, col[act]]
                    col[act] = np.arange(act.size)
                rows, width = max(need, 2 * stack.shape[0]), stack.shape[1]
                stack = np.concatenate([stack, np.empty((rows - stack.shape[0], width),
                                                        dtype=np.int64)])
                owner = np.concatenate([owner, np.empty((rows - owner.shape[0], width),
                                                        dtype=np.int64)])
            for j in range(int(ns.max(initial=0))):
                sel = np.flatnonzero(ns > j)
                at = act[sel]
                stack[top[at] + j, col[at]] = self.tab.pushed[i[sel], j]
                owner[top[at] + j, col[at]] = k
            top[act] += ns
            self._run_terminals(ep, act, stack, owner, top, col, alive)
            act = act[top[act] > 0]
        ep.steps = steps
        eng._count(ep)

    def _choose(self, ep: Episode, act: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The production each active replica (positions act) uses for its nonterminal x;
        its uses counted and logged (the engine's choice, after the sample's walk pops x)."""
        eng = self.eng
        if ep.sample is not None:
            ep.sample.at(act)
        i, _k = eng._choose(ep, act, x)
        m = act.size
        for pos, gg in eng._traced_now:
            if (hit := np.searchsorted(act, gg)) < m and act[hit] == gg:
                eng.trace[pos].derivation.append(int(i[hit]))
        return i

    def _run_terminals(self, ep: Episode, act: np.ndarray, stack: np.ndarray,
                       owner: np.ndarray, top: np.ndarray, col: np.ndarray,
                       alive: np.ndarray | None) -> None:
        """Pop and execute the primitive tasks on top of the active replicas' stacks, position
        by position, until each has a nonterminal on top or an empty stack. With abort, a
        replica that failed pops its primitive tasks without executing them."""
        eng = self.eng
        g = ep.group
        while True:
            t = top[act]
            has = t > 0
            cand = act[has]
            if not cand.size:
                return
            sym = stack[t[has] - 1, col[cand]]
            run = sym >= 0
            if not run.any():
                return
            pos, e = cand[run], sym[run]
            step = owner[top[pos] - 1, col[pos]]
            top[pos] -= 1
            for p_, gg in eng._traced_now:
                if (hit := np.searchsorted(pos, gg)) < pos.size and pos[hit] == gg:
                    eng.trace[p_].task.append(int(e[hit]))
            dead_pos = dead_e = None
            if alive is not None:
                ok = alive[pos]
                if not ok.all():
                    if ep.run_R is not None:
                        dead_pos, dead_e = pos[~ok], e[~ok]
                    pos, e, step = pos[ok], e[ok], step[ok]
            if pos.size:
                eng._execute(ep, pos, g.rid[pos], g.gid[pos], e, step, alive, dead_pos,
                             dead_e)
            elif dead_pos is not None and dead_pos.size:
                for ee in np.unique(dead_e).tolist():
                    eng._measure_expected(ep, int(ee), dead_pos[dead_e == ee])
