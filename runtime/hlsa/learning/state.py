"""What a learner knows: per-replica arrays with the replica axis last.

`LearningState` holds, for N replicas and every environment state s, the
reliability estimates R with their weights, the bottom-stage probabilities q
and top-stage probabilities p with their weights, the counters, and each
replica's believed state. It serialises to bytes bit-exactly (a small
deterministic header plus the raw little-endian arrays), so that a learning
database can store it after every episode.

It comes in two precisions (`Options.precision`): `full`, float64 estimates,
probabilities and weights and int64 counters (the default, the paper's), and
`compact`, float32 and int32: half the memory. A learner computes each
episode in float64 from the stored values and stores the results (rounded to
float32 in a compact state) when the episode is learned. The believed states
are int64 and the change detector's statistics float64 in both.

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> lay = Layout.of(Machine.model_validate(EXAMPLE))
>>> st = LearningState.initial(lay, replicas=3)
>>> st.q.shape, st.W_q[0, :, 0].tolist()
((1, 3, 3), [1.0, 1.0])
>>> LearningState.from_bytes(st.to_bytes(), lay).equals(st)
True
>>> small = LearningState.initial(lay, replicas=3, compact=True)
>>> small.compact, small.q.dtype, small.uses.dtype
(True, dtype('float32'), dtype('int32'))
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from ..errors import OptionsError, StoreError
from ..model.layout import Layout

__all__ = ["LearningState"]

_MAGIC = b"HLSA-STATE 1\n"
_FLOAT = ("R", "W_R", "q", "W_q", "p", "W_p", "detector", "R_ctx", "W_ctx")
#: The arrays a state has only with some options, in the order they are serialised.
_OPTIONAL = ("detector", "R_ctx", "W_ctx")
_INT = ("executions", "successes", "uses", "episodes", "belief")
#: the arrays whose dtype follows the precision (the others: float64, int64 always)
_SIZED_FLOAT = ("R", "W_R", "q", "W_q", "p", "W_p")
_SIZED_INT = _INT[:-1]
#: (float dtype, integer dtype) of each precision, by whether it is compact
_DTYPES = {False: (np.float64, np.int64), True: (np.float32, np.int32)}


def _dtype_of(name: str, compact: bool) -> type:
    """The dtype of array `name` in a state of that precision."""
    floats, ints = _DTYPES[compact]
    if name in _SIZED_FLOAT:
        return floats
    if name in _SIZED_INT:
        return ints
    return np.float64 if name in _FLOAT else np.int64


@dataclass(eq=False)
class LearningState:
    """Per-replica learning arrays (float64 estimates and int64 counters, or float32 and int32
    when compact); replica axis last."""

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
    #: [S, M, N] conditioned estimates (with `estimates = "context"` only): per context slot
    #: (`hlsa.learning.contexts`) the running mean of its outcomes and its weight
    R_ctx: np.ndarray | None = None
    W_ctx: np.ndarray | None = None

    @classmethod
    def initial(cls, layout: Layout, replicas: int = 1, compact: bool = False
                ) -> LearningState:
        """The state before any episode (docs/runtime.md): the priors and their confidence,
        the initial probabilities, weights of 1, counters at 0, the first state believed
        (`compact`: float32 and int32 arrays, the values rounded to float32)."""
        if isinstance(replicas, bool) or not isinstance(replicas, int) or replicas < 1:
            raise OptionsError(f"replicas must be a positive whole number, not {replicas!r}")
        n = replicas
        S, A, E = layout.n_states, layout.n_actions, layout.n_primitives
        P, X = layout.n_productions, layout.n_nonterminals
        floats, ints = _DTYPES[bool(compact)]

        def rep(a: np.ndarray) -> np.ndarray:
            a = np.asarray(a, dtype=np.float64).astype(floats)
            # a broadcast copy: several times faster than np.repeat along the last axis
            return np.broadcast_to(a[..., None], (*a.shape, n)).copy()

        return cls(
            R=rep(layout.prior),
            W_R=rep(np.broadcast_to(layout.confidence, (S, A))),
            q=rep(layout.q0),
            W_q=np.ones((S, E, n), dtype=floats),
            p=rep(layout.p0),
            W_p=np.ones((S, X, n), dtype=floats),
            executions=np.zeros((S, A, n), dtype=ints),
            successes=np.zeros((S, A, n), dtype=ints),
            uses=np.zeros((S, P, n), dtype=ints),
            episodes=np.zeros((S, n), dtype=ints),
            belief=np.zeros(n, dtype=np.int64),
        )

    @property
    def n_replicas(self) -> int:
        return int(self.belief.shape[0])

    @property
    def compact(self) -> bool:
        """Whether the state is kept in float32 and int32 (else float64 and int64)."""
        return bool(self.R.dtype == np.float32)

    @property
    def precision(self) -> str:
        """`compact` or `full`, as `Options.precision` names it."""
        return "compact" if self.compact else "full"

    def arrays(self) -> dict[str, np.ndarray]:
        """Every array by field name (the optional ones only when there are)."""
        return {f.name: a for f in fields(self) if (a := getattr(self, f.name)) is not None}

    def with_detector(self) -> LearningState:
        """The state with a change detector's statistics (fresh ones if it had none)."""
        if self.detector is not None:
            return self
        S, A, N = self.R.shape
        return LearningState(**self.arrays(), detector=np.zeros((7, S, A, N)))

    def with_contexts(self, slots: int) -> LearningState:
        """The state with conditioned estimates of `slots` context slots (fresh ones, no
        data, if it had none; OptionsError if it has them for another number of slots)."""
        if self.R_ctx is not None and self.W_ctx is not None:
            if self.R_ctx.shape[1] != slots:
                raise OptionsError(f"the learning state has conditioned estimates of "
                                   f"{self.R_ctx.shape[1]} context slots, these options "
                                   f"have {slots} (another context_depth?)")
            return self
        S, _, N = self.R.shape
        return LearningState(**{k: v for k, v in self.arrays().items()
                                if k not in ("R_ctx", "W_ctx")},
                             R_ctx=np.zeros((S, slots, N)), W_ctx=np.zeros((S, slots, N)))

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
            raise OptionsError("stack: some states have a change detector or conditioned "
                               "estimates and some do not")
        if any(s.compact != states[0].compact for s in states):
            raise OptionsError("stack: some states are compact and some are not")
        return cls(**{k: np.concatenate([getattr(s, k) for s in states], axis=-1)
                      for k in names})

    def equals(self, other: LearningState) -> bool:
        """Bit-for-bit equality of every array."""
        a, b = self.arrays(), other.arrays()
        return a.keys() == b.keys() and all(a[k].shape == b[k].shape and a[k].dtype == b[k].dtype
                   and a[k].tobytes() == b[k].tobytes() for k in a)

    def check(self, layout: Layout) -> None:
        """StoreError unless the arrays fit `layout` (shapes, dtypes of one precision, valid
        beliefs)."""
        S, A, E = layout.n_states, layout.n_actions, layout.n_primitives
        P, X = layout.n_productions, layout.n_nonterminals
        n = self.belief.shape[0] if self.belief.ndim == 1 else -1
        want = {"R": (S, A, n), "W_R": (S, A, n), "q": (S, A, n), "W_q": (S, E, n),
                "p": (S, P, n), "W_p": (S, X, n), "executions": (S, A, n),
                "successes": (S, A, n), "uses": (S, P, n), "episodes": (S, n), "belief": (n,)}
        if self.detector is not None:
            want["detector"] = (7, S, A, n)
        if (self.R_ctx is None) != (self.W_ctx is None):
            raise StoreError("learning state has only one of R_ctx and W_ctx")
        if self.R_ctx is not None:
            slots = self.R_ctx.shape[1] if self.R_ctx.ndim == 3 else -1
            want["R_ctx"] = want["W_ctx"] = (S, slots, n)
        for k, shape in want.items():
            a = getattr(self, k)
            dtype = _dtype_of(k, self.R.dtype == np.float32)
            if a.shape != shape or a.dtype != dtype:
                raise StoreError(f"learning state does not fit machine {layout.machine.name}: "
                                 f"{k} is {a.dtype}{list(a.shape)}, expected "
                                 f"{np.dtype(dtype)}{list(shape)}")
        if n > 0 and (self.belief.min() < 0 or self.belief.max() >= S):
            raise StoreError("learning state has a believed state index out of range")

    def problems(self, layout: Layout, limit: int = 20) -> list[str]:
        """What makes these values unusable for `layout` (at most `limit`, each with its
        place): values that are not finite, estimates outside [0, 1], weights that are not
        positive (W_R: negative), probability groups that are not distributions, negative
        counters, more successes than executions, beliefs out of range. Shapes and dtypes
        are `check`ed first. An empty list: the state can be learned from and exported.
        """
        self.check(layout)
        out: list[str] = []
        names = _Names(layout)

        def bad(field: str, mask: np.ndarray, what: str, values: np.ndarray | None = None,
                axes: str | None = None) -> None:
            if len(out) >= limit or not mask.any():
                return
            count = int(mask.sum())
            where = tuple(int(i) for i in np.argwhere(mask)[0])
            value = (getattr(self, field) if values is None else values)[where].item()
            more = f" (and {count - 1:,} more)" if count > 1 else ""
            out.append(f"{field}[{names.place(axes or _AXES[field], where)}] = {value!r}: "
                       f"{what}{more}")

        for k in _FLOAT:
            if getattr(self, k) is not None:  # the detector's statistics are optional
                bad(k, ~np.isfinite(getattr(self, k)), "not a finite number")
        with np.errstate(invalid="ignore"):
            bad("R", (self.R < 0) | (self.R > 1), "a reliability estimate outside [0, 1]")
            bad("W_R", self.W_R < 0, "a negative weight")
            bad("W_q", ~(self.W_q > 0), "a weight that is not positive")
            bad("W_p", ~(self.W_p > 0), "a weight that is not positive")
            if self.R_ctx is not None and self.W_ctx is not None:
                bad("R_ctx", (self.R_ctx < 0) | (self.R_ctx > 1),
                    "a reliability estimate outside [0, 1]")
                bad("W_ctx", self.W_ctx < 0, "a negative weight")
            for k, groups, axes in (("q", layout.primitive_actions, "sEr"),
                                    ("p", layout.nonterminal_productions, "sXr")):
                a = getattr(self, k)
                bad(k, (a < 0) | (a > 1), "a probability outside [0, 1]")
                if groups and a.shape[1]:
                    starts = np.array([g.start for g in groups], dtype=np.int64)
                    sums = np.add.reduceat(a, starts, axis=1)
                    what = "action" if k == "q" else "production"
                    bad(k, ~(np.abs(sums - 1.0) <= _SUM_TOLERANCE[self.compact]),
                        f"the {what} probabilities of the group sum to this, not 1", sums, axes)
        for k in ("executions", "successes", "uses", "episodes"):
            bad(k, getattr(self, k) < 0, "a negative count")
        bad("successes", self.successes > self.executions, "more successes than executions")
        n_states = layout.n_states
        bad("belief", (self.belief < 0) | (self.belief >= n_states),
            f"a believed state index outside 0..{n_states - 1}")
        return out

    def validate(self, layout: Layout) -> None:
        """StoreError listing `problems` unless there are none."""
        found = self.problems(layout)
        if found:
            raise StoreError("learning state with unusable values: " + "; ".join(found))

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
        """Inverse of `to_bytes`; with `layout`, also checks that the state fits it.

        The bytes are untrusted: the header must list exactly the fields of a state, in
        order, each little-endian with the dtype of the state's precision (float64 and
        int64, or float32 and int32 for a compact state, as its R says) and a shape of
        the right rank, whose sizes add up to exactly the bytes that follow, all checked
        before anything is allocated (so a damaged header that claims 2^62 elements costs
        nothing).
        """
        if not isinstance(data, bytes | bytearray | memoryview):
            raise StoreError(f"a serialised learning state is bytes, not {type(data).__name__}")
        data = bytes(data)
        if not data.startswith(_MAGIC):
            raise StoreError("not a serialised learning state (bad magic bytes)")
        end = data.find(b"\n", len(_MAGIC), len(_MAGIC) + _HEADER_LIMIT)
        if end < 0:
            raise StoreError("corrupt serialised learning state: no header line")
        try:
            header = json.loads(data[len(_MAGIC):end])
        except (ValueError, RecursionError) as exc:
            raise StoreError(f"corrupt serialised learning state: header: {exc}") from None
        specs = _header_specs(header)
        pos = end + 1
        need = sum(dt.itemsize * math.prod(shape) for _, dt, shape in specs)
        if need != len(data) - pos:
            raise StoreError(f"corrupt serialised learning state: the header describes {need:,} "
                             f"bytes of arrays, but {len(data) - pos:,} follow")
        arrays: dict[str, np.ndarray] = {}
        for name, dt, shape in specs:
            count = math.prod(shape)
            a = np.frombuffer(data, dtype=dt, count=count, offset=pos)
            arrays[name] = a.reshape(shape).astype(dt.newbyteorder("="))
            pos += dt.itemsize * count
        state = cls(**arrays)
        if layout is not None:
            state.check(layout)
        return state


#: Longest header line `from_bytes` reads (a real one is a few hundred bytes).
_HEADER_LIMIT = 1 << 16
_AXES = {"R": "sar", "W_R": "sar", "q": "sar", "W_q": "sEr", "p": "sPr", "W_p": "sXr",
         "detector": "ksar", "R_ctx": "smr", "W_ctx": "smr",
         "executions": "sar", "successes": "sar", "uses": "sPr", "episodes": "sr", "belief": "r"}
_RANK = {"R": 3, "W_R": 3, "q": 3, "W_q": 3, "p": 3, "W_p": 3, "detector": 4, "R_ctx": 3,
         "W_ctx": 3, "executions": 3, "successes": 3, "uses": 3, "episodes": 2, "belief": 1}
#: Largest size of one axis `from_bytes` accepts (far above any machine or replica count).
_MAX_AXIS = 1 << 31
#: A group of probabilities sums to 1 within this (by whether the state is compact: float32
#: values are rounded to about 6e-8 each).
_SUM_TOLERANCE = {False: 1e-9, True: 1e-5}


def _header_specs(header: object) -> list[tuple[str, np.dtype, tuple[int, ...]]]:
    """(name, dtype, shape) of every array, in order, from an untrusted header."""
    def bad(why: str) -> StoreError:
        return StoreError(f"corrupt serialised learning state: header: {why}")

    names = [f.name for f in fields(LearningState) if f.name not in _OPTIONAL]
    if not isinstance(header, list) or not len(names) <= len(header) <= len(names) + \
            len(_OPTIONAL):
        raise bad(f"expected a list of the {len(names)} arrays {', '.join(names)} (and "
                  f"those of {', '.join(_OPTIONAL)} the options need)")
    # the optional arrays, last, in their order: the change detector's statistics, the
    # conditioned estimates
    extra = [item.get("name") if isinstance(item, dict) else None
             for item in header[len(names):]]
    present = [k for k in _OPTIONAL if k in extra]
    if present != extra:
        raise bad(f"after {names[-1]}, expected some of {', '.join(_OPTIONAL)} in that order")
    names += present
    specs = []
    n = None
    compact = isinstance(header[0], dict) and header[0].get("dtype") == "<f4"
    for name, item in zip(names, header, strict=True):
        if not isinstance(item, dict) or item.get("name") != name:
            raise bad(f"expected array {name} next")
        want = np.dtype(_dtype_of(name, compact)).newbyteorder("<").str
        if item.get("dtype") != want:
            raise bad(f"{name}: dtype {str(item.get('dtype'))[:20]!r}, expected {want!r}")
        shape = item.get("shape")
        if (not isinstance(shape, list) or len(shape) != _RANK[name]
                or not all(type(x) is int and 0 <= x <= _MAX_AXIS for x in shape)):
            raise bad(f"{name}: shape {str(shape)[:40]} is not {_RANK[name]} sizes in "
                      f"0..{_MAX_AXIS}")
        if n is None:
            n = shape[-1]
        elif shape[-1] != n:
            raise bad(f"{name}: {shape[-1]} replicas, the other arrays {n}")
        specs.append((name, np.dtype(want), tuple(shape)))
    return specs


class _Names:
    """Names of array positions, for messages: `state lights_on, action a31, replica 0`."""

    def __init__(self, layout: Layout) -> None:
        self.lay = layout

    def place(self, axes: str, where: tuple[int, ...]) -> str:
        lay = self.lay
        pools = {"s": ("state", lay.states), "a": ("action", lay.actions),
                 "E": ("primitive", lay.primitives), "P": ("production", lay.production_text),
                 "X": ("nonterminal", lay.nonterminals), "r": ("replica", None),
                 "k": ("statistic", None), "m": ("context slot", None)}
        parts = []
        for axis, i in zip(axes, where, strict=False):
            word, pool = pools[axis]
            parts.append(f"{word} {pool[i] if pool is not None and i < len(pool) else i}")
        return ", ".join(parts)
