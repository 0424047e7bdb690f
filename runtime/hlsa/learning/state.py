"""What a learner knows: per-replica arrays with the replica axis last.

`LearningState` holds, for N replicas and every environment state s, the
reliability estimates R with their weights, the bottom-stage probabilities q
and top-stage probabilities p with their weights, the counters, and each
replica's believed state. It serialises to bytes bit-exactly (a small
deterministic header plus the raw little-endian arrays), so that a learning
database can store it after every episode.

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> lay = Layout.of(Machine.model_validate(EXAMPLE))
>>> st = LearningState.initial(lay, replicas=3)
>>> st.q.shape, st.W_q[0, :, 0].tolist()
((1, 3, 3), [1.0, 1.0])
>>> LearningState.from_bytes(st.to_bytes(), lay).equals(st)
True
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from ..errors import OptionsError, StoreError
from ..model.layout import Layout

__all__ = ["LearningState"]

_MAGIC = b"HLSA-STATE 1\n"
_FLOAT = ("R", "W_R", "q", "W_q", "p", "W_p", "detector")
_INT = ("executions", "successes", "uses", "episodes", "belief")


@dataclass(eq=False)
class LearningState:
    """Per-replica learning arrays (float64 estimates, int64 counters); replica axis last."""

    R: np.ndarray           # [S, A, N] reliability estimates
    W_R: np.ndarray         # [S, A, N] their weights
    q: np.ndarray           # [S, A, N] action probabilities (per primitive group)
    W_q: np.ndarray         # [S, E, N] weights of q
    p: np.ndarray           # [S, P, N] production probabilities (per nonterminal group)
    W_p: np.ndarray         # [S, X, N] weights of p
    executions: np.ndarray  # [S, A, N] times each action was executed
    successes: np.ndarray   # [S, A, N] and succeeded
    uses: np.ndarray        # [S, P, N] times each production was used in a derivation
    episodes: np.ndarray    # [S, N] episodes learned in each believed state
    belief: np.ndarray      # [N] believed state index
    #: [7, S, A, N] the change detector's statistics per action (with `detect` only):
    #: outcomes seen since its last restart, their mean, the two Page-Hinkley sums and
    #: their extremes, and how often it fired (see `hlsa.learning.detect`)
    detector: np.ndarray | None = None

    @classmethod
    def initial(cls, layout: Layout, replicas: int = 1) -> LearningState:
        """The state before any episode, as SEMANTICS.md's table says."""
        if isinstance(replicas, bool) or not isinstance(replicas, int) or replicas < 1:
            raise OptionsError(f"replicas must be a positive whole number, not {replicas!r}")
        n = replicas
        S, A, E = layout.n_states, layout.n_actions, layout.n_primitives
        P, X = layout.n_productions, layout.n_nonterminals

        def rep(a: np.ndarray) -> np.ndarray:
            a = np.asarray(a, dtype=np.float64)
            # a broadcast copy: several times faster than np.repeat along the last axis
            return np.broadcast_to(a[..., None], (*a.shape, n)).copy()

        return cls(
            R=rep(layout.prior),
            W_R=rep(np.broadcast_to(layout.confidence, (S, A))),
            q=rep(layout.q0),
            W_q=np.ones((S, E, n)),
            p=rep(layout.p0),
            W_p=np.ones((S, X, n)),
            executions=np.zeros((S, A, n), dtype=np.int64),
            successes=np.zeros((S, A, n), dtype=np.int64),
            uses=np.zeros((S, P, n), dtype=np.int64),
            episodes=np.zeros((S, n), dtype=np.int64),
            belief=np.zeros(n, dtype=np.int64),
        )

    @property
    def n_replicas(self) -> int:
        return int(self.belief.shape[0])

    def arrays(self) -> dict[str, np.ndarray]:
        """Every array by field name (the detector's only when there is one)."""
        return {f.name: a for f in fields(self) if (a := getattr(self, f.name)) is not None}

    def with_detector(self) -> LearningState:
        """The state with a change detector's statistics (fresh ones if it had none)."""
        if self.detector is not None:
            return self
        S, A, N = self.R.shape
        return LearningState(**self.arrays(), detector=np.zeros((7, S, A, N)))

    def copy(self) -> LearningState:
        return LearningState(**{k: v.copy() for k, v in self.arrays().items()})

    def replica(self, i: int) -> LearningState:
        """A 1-replica copy of replica `i` (e.g. to continue it with a `Learner`)."""
        n = self.n_replicas
        if not -n <= i < n:
            raise OptionsError(f"replica {i} out of range: the state has {n} replicas")
        i %= n
        return LearningState(**{k: v[..., i:i + 1].copy() for k, v in self.arrays().items()})

    @classmethod
    def stack(cls, states: Sequence[LearningState]) -> LearningState:
        """Concatenate replicas of several states (of one machine)."""
        if not states:
            raise OptionsError("stack needs at least one state")
        names = states[0].arrays().keys()
        if any(s.arrays().keys() != names for s in states):
            raise OptionsError("stack: some states have a change detector and some do not")
        return cls(**{k: np.concatenate([getattr(s, k) for s in states], axis=-1)
                      for k in names})

    def equals(self, other: LearningState) -> bool:
        """Bit-for-bit equality of every array."""
        a, b = self.arrays(), other.arrays()
        return a.keys() == b.keys() and all(a[k].shape == b[k].shape and a[k].dtype == b[k].dtype
                   and a[k].tobytes() == b[k].tobytes() for k in a)

    def check(self, layout: Layout) -> None:
        """StoreError unless the arrays fit `layout` (shapes, dtypes, valid beliefs)."""
        S, A, E = layout.n_states, layout.n_actions, layout.n_primitives
        P, X = layout.n_productions, layout.n_nonterminals
        n = self.belief.shape[0] if self.belief.ndim == 1 else -1
        want = {"R": (S, A, n), "W_R": (S, A, n), "q": (S, A, n), "W_q": (S, E, n),
                "p": (S, P, n), "W_p": (S, X, n), "executions": (S, A, n),
                "successes": (S, A, n), "uses": (S, P, n), "episodes": (S, n), "belief": (n,)}
        if self.detector is not None:
            want["detector"] = (7, S, A, n)
        for k, shape in want.items():
            a = getattr(self, k)
            dtype = np.float64 if k in _FLOAT else np.int64
            if a.shape != shape or a.dtype != dtype:
                raise StoreError(f"learning state does not fit machine {layout.machine.name}: "
                                 f"{k} is {a.dtype}{list(a.shape)}, expected "
                                 f"{np.dtype(dtype)}{list(shape)}")
        if n > 0 and (self.belief.min() < 0 or self.belief.max() >= S):
            raise StoreError("learning state has a believed state index out of range")

    # -- bytes ------------------------------------------------------------------

    def to_bytes(self) -> bytes:
        """Deterministic bytes: a JSON header line, then the raw little-endian arrays."""
        header = []
        chunks = []
        for k, a in self.arrays().items():
            le = np.ascontiguousarray(a, dtype=a.dtype.newbyteorder("<"))
            header.append({"name": k, "dtype": le.dtype.str, "shape": list(a.shape)})
            chunks.append(le.tobytes())
        head = json.dumps(header, separators=(",", ":")).encode("ascii") + b"\n"
        return b"".join([_MAGIC, head, *chunks])

    @classmethod
    def from_bytes(cls, data: bytes, layout: Layout | None = None) -> LearningState:
        """Inverse of `to_bytes`; with `layout`, also checks that the state fits it."""
        if not data.startswith(_MAGIC):
            raise StoreError("not a serialised learning state (bad magic bytes)")
        end = data.find(b"\n", len(_MAGIC))
        try:
            header = json.loads(data[len(_MAGIC):end])
            pos = end + 1
            arrays: dict[str, np.ndarray] = {}
            for item in header:
                dt = np.dtype(item["dtype"])
                shape = tuple(int(x) for x in item["shape"])
                size = dt.itemsize * int(np.prod(shape, dtype=np.int64))
                if pos + size > len(data):
                    raise ValueError("truncated")
                a = np.frombuffer(data, dtype=dt, count=size // dt.itemsize, offset=pos)
                arrays[item["name"]] = a.reshape(shape).astype(dt.newbyteorder("="))
                pos += size
            if pos != len(data):
                raise ValueError("trailing bytes")
            state = cls(**arrays)
        except (ValueError, KeyError, TypeError) as exc:
            raise StoreError(f"corrupt serialised learning state: {exc}") from None
        if layout is not None:
            state.check(layout)
        return state
