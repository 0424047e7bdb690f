"""The learning state as the compiled engine keeps it during a run: one block per replica and
believed state, each automaton's numbers side by side.

A `LearningState` keeps one array per kind of number, replica last (`[S, rows,
N]`): good for the numpy engine, which works on whole rows, but an episode of
one replica then reads and writes a hundred cache lines scattered over the
arrays. The compiled engine runs one replica at a time, so it keeps the
replica's numbers of each believed state together, in one block of `slots`
numbers, and within it each automaton in one group:

- primitive task e with K actions: `W_q`, then `q`, `R`, `W_R`, executions and
  successes of its K actions (1 + 5K slots);
- nonterminal X with K productions: `W_p`, then `p` and the uses of its K
  productions (1 + 2K slots);
- and first the count of episodes learned in that state.

Block (r, s) starts at slot `(r * S + s) * slots`. Every slot has the same size
(8 bytes for the `full` precision, 4 for `compact`), so that one buffer holds
the block's floats and integers (a float view and an integer view of the same
memory). `Blocks` gives the slot offsets (the kernel's tables) and moves a
state in and out (`take`, `give`, with the compiled loops of `_jit_blocks`).

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> from hlsa.model.layout import Layout
>>> lay = Layout.of(Machine.model_validate(EXAMPLE))
>>> b = Blocks(lay)
>>> b.slots, b.q.tolist(), b.p.tolist()      # e1: 1 action, e2: 2; S: 2 productions
(23, [2, 8, 9], [19, 20])
>>> st = LearningState.initial(lay, 3)
>>> f, i = b.take(st, compact=False)
>>> b.state(f, i, st.belief.copy(), None).equals(st)
True
"""

from __future__ import annotations

import numpy as np

from ..learning.state import LearningState
from ..model.layout import Layout

__all__ = ["Blocks"]

_FLOATS = ("R", "W_R", "q", "W_q", "p", "W_p")


class Blocks:
    """Slot offsets of a machine's blocks, and the moves between a state and its blocks."""

    def __init__(self, lay: Layout) -> None:
        self.lay = lay
        A, E, P, X = lay.n_actions, lay.n_primitives, lay.n_productions, lay.n_nonterminals
        self.S = lay.n_states
        #: per action: its q, R, W_R, executions and successes; per primitive: W_q
        self.q, self.R, self.W_R = (np.zeros(A, dtype=np.int64) for _ in range(3))
        self.executions, self.successes = np.zeros(A, np.int64), np.zeros(A, np.int64)
        self.W_q = np.zeros(E, dtype=np.int64)
        #: per production: its p and uses; per nonterminal: W_p
        self.p, self.uses = np.zeros(P, dtype=np.int64), np.zeros(P, dtype=np.int64)
        self.W_p = np.zeros(X, dtype=np.int64)
        at = 1                                   # slot 0: the episodes of the block
        for e, acts in enumerate(lay.primitive_actions):
            K = len(acts)
            self.W_q[e] = at
            for k, a in enumerate(acts):
                self.q[a] = at + 1 + k
                self.R[a] = at + 1 + K + k
                self.W_R[a] = at + 1 + 2 * K + k
                self.executions[a] = at + 1 + 3 * K + k
                self.successes[a] = at + 1 + 4 * K + k
            at += 1 + 5 * K
        for x, prods in enumerate(lay.nonterminal_productions):
            K = len(prods)
            self.W_p[x] = at
            for k, i in enumerate(prods):
                self.p[i] = at + 1 + k
                self.uses[i] = at + 1 + K + k
            at += 1 + 2 * K
        #: slots per block
        self.slots = at

    def _floats(self) -> tuple[tuple[str, np.ndarray], ...]:
        return tuple(zip(_FLOATS, (self.R, self.W_R, self.q, self.W_q, self.p, self.W_p),
                         strict=True))

    def _ints(self) -> tuple[tuple[str, np.ndarray], ...]:
        return (("executions", self.executions), ("successes", self.successes),
                ("uses", self.uses))

    def take(self, st: LearningState, compact: bool) -> tuple[np.ndarray, np.ndarray]:
        """The blocks of a state: a float view and an integer view of one buffer, flat
        (`[N * S * slots]`; float32 and int32 if `compact`)."""
        N, S = st.n_replicas, self.S
        fdt, idt = (np.float32, np.int32) if compact else (np.float64, np.int64)
        from ._jit_blocks import scatter

        f = np.zeros((N, S, self.slots), dtype=fdt)
        i = f.view(idt)
        for name, at in self._floats():
            scatter(f, np.asarray(getattr(st, name), dtype=fdt), at)
        for name, at in self._ints():
            scatter(i, np.asarray(getattr(st, name), dtype=idt), at)
        i[:, :, 0] = st.episodes.T
        return f.reshape(-1), i.reshape(-1)

    def give(self, f: np.ndarray, i: np.ndarray, st: LearningState) -> None:
        """Write the blocks' values into the arrays of `st` (of the same replicas)."""
        N, S = st.n_replicas, self.S
        from ._jit_blocks import gather

        fb, ib = f.reshape(N, S, self.slots), i.reshape(N, S, self.slots)
        for name, at in self._floats() + self._ints():
            a, b = getattr(st, name), fb if name in _FLOATS else ib
            if a.flags.writeable and a.dtype == b.dtype:
                gather(a, b, at)
            else:                                # not one it can write into: numpy's copy
                a[...] = np.moveaxis(b[:, :, at], 0, -1)
        st.episodes[...] = ib[:, :, 0].T

    def state(self, f: np.ndarray, i: np.ndarray, belief: np.ndarray,
              detector: np.ndarray | None) -> LearningState:
        """A new state from blocks (its own arrays), with these beliefs and detector
        statistics (`[7, S, A, N]`, copied)."""
        compact = f.dtype == np.float32
        st = LearningState.initial(self.lay, belief.size, compact=compact)
        self.give(f, i, st)
        st.belief[...] = belief
        if detector is not None:
            st = st.with_detector()
            assert st.detector is not None
            st.detector[...] = detector
        return st
