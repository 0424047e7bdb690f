"""The compiled engine behind `simulate(..., engine="compiled")`: the same semantics, in numba.

Where the numpy engine (`_kernel.Engine`) moves all replicas together, step
by step, with a dozen vector operations per step, this engine runs each
replica's whole episode in machine code (`_jit.run_replicas`): an episode
costs what the replica does there, with no per-step overhead, whatever the
machine's size or how far the replicas' derivations diverge. Each replica
follows the reference learner's arithmetic operation for operation (its
trace replayed through `Learner` gives the same bits), with its own random
stream (SplitMix64, seeded from the run's seed): a seed reproduces a run of
this engine, but not the numpy engine's run of the same seed.

It needs numba (the `compiled` extra) and covers regular commands, with the
paper's scheme and production valuation, against the built-in simulator with
independent outcomes, with or without forgetting, Markov changes of state, greedy
propagation, abort on failure, traces, snapshots and every recorded
trajectory; anything else is refused with a message saying what to drop
(`check`, `covers`).
"""

from __future__ import annotations

import importlib.util
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import DerivationLimitError, OptionsError
from ..learning.detectors import DETECTORS
from ..learning.options import Options
from ..learning.registry import Registry
from ..learning.schemes import SCHEMES
from ..learning.state import LearningState
from ..learning.valuations import VALUATIONS
from ..model.layout import Layout
from ..simulation.simulator import BatchSimulator
from ._kernel import TraceRow, listener_nbytes
from ._learn import Learning, _Pairs
from ._tables import Tables

if TYPE_CHECKING:
    from ._metrics import Metrics
    from ._record import Recorder

__all__ = ["COMPILE_SECONDS", "CONTEXT_FREE", "CompiledEngine", "available", "check", "covers",
           "kernels_cached"]

_HINT = "pip install 'grammarc[compiled]' (numba)"


def available() -> bool:
    """Whether numba can be imported (the compiled engine can run here)."""
    return importlib.util.find_spec("numba") is not None


#: About how long numba takes to compile the kernels the first time, on a 2-core machine.
COMPILE_SECONDS = 35


def kernels_cached() -> bool | None:
    """Whether numba's on-disk cache holds the kernels for this version of the engine (the
    first run compiles them, about `COMPILE_SECONDS`; later ones load them in about a
    second); None when it cannot tell (no numba, or a numba whose cache it cannot read)."""
    if not available():
        return None
    try:
        from . import _jit

        return all(bool(f._cache._cache_file._load_index())
                   for f in (_jit.run_chunks, _jit.prefers_counts))
    except Exception:  # a numba whose private cache API differs: say nothing
        return None


#: Why the compiled engine refuses a context-free command (it derives regular ones only).
CONTEXT_FREE = ("the compiled engine does not run context-free commands yet; run with engine "
                "'numpy'")


def covers(opt: Options, layout: Layout | None = None, command: int | None = None
           ) -> str | None:
    """Why the compiled engine cannot run with these options (and, given the machine's
    `layout`, its `command`: default every command), or None when it can (what it covers
    is said by each scheme, valuation and change detector: `compiled`; it derives regular
    commands only)."""
    if layout is not None:
        cmds = range(len(layout.commands)) if command is None else [command]
        cf = [layout.commands[c] for c in cmds if layout.command_context_free[c]]
        if cf:
            return f"command {cf[0]} is context-free: {CONTEXT_FREE}"
    unsupported = [why for family in (SCHEMES, VALUATIONS) if (why := _uncovered(family, opt))]
    if not DETECTORS[opt.detect].compiled:
        unsupported.append("the change detector")
    if not unsupported:
        return None
    return ("the compiled engine does not cover " + "; ".join(unsupported) +
            "; run with engine 'numpy'")


def _uncovered(family: Registry[Any], opt: Options) -> str | None:
    name = getattr(opt, family.field)
    if family[name].compiled:
        return None
    runs = " or ".join(repr(n) for n, member in family.items() if member.compiled)
    return f"{family.field} {name!r} (it runs {runs})"


def check(opt: Options, env: object, layout: Layout | None = None,
          command: int | None = None) -> None:
    """OptionsError unless the compiled engine covers this run (options, environment and,
    when given, the command)."""
    why = covers(opt, layout, command)
    if why is not None:
        raise OptionsError(why)
    if not isinstance(env, BatchSimulator):
        raise OptionsError(f"the compiled engine runs the built-in simulator of a scenario, "
                           f"not the batch environment {type(env).__name__}; run with "
                           f"engine 'numpy'")
    if env.dependence is not None:
        raise OptionsError("the compiled engine does not cover dependent outcomes ([[when]] "
                           "rules of the scenario); run with engine 'numpy'")


def _kernels() -> Any:
    try:
        from . import _jit
    except ImportError as exc:
        raise OptionsError(f"the compiled engine needs numba, which is not installed "
                           f"({exc}); {_HINT}") from None
    return _jit


#: replicas run in at most this many chunks (of at least PER_CHUNK replicas), spread over the
#: threads; the number depends on the replicas only, so a seed gives the same run whatever
#: the number of threads
CHUNKS = 64
PER_CHUNK = 32
#: productions a derivation's scratch holds at first (it doubles when one needs more)
SCRATCH = 64


class _Scratch:
    """Per chunk: the derivation and executions of the replica being run, stamps, lambdas
    and old values of the groups it learns, and the recorder's sums of changes."""

    def __init__(self, lay: Layout, tab: Tables, cap: int, n_sums: tuple[int, int, int],
                 n_J: int, chunks: int) -> None:
        C, E, X = chunks, lay.n_primitives, lay.n_nonterminals
        self.C = C
        K = max(tab.max_alt, int(tab.n_act.max(initial=1)), 1)
        self.L = tab.max_terms
        self.n_out = np.zeros((C, 2), dtype=np.int64)
        self.stamp_e = np.full((C, E), -1, dtype=np.int64)
        self.stamp_x = np.full((C, X), -1, dtype=np.int64)
        self.lam_e, self.old_e = np.zeros((C, E, K)), np.zeros((C, E, K))
        self.lam_x, self.old_x = np.zeros((C, X, K)), np.zeros((C, X, K))
        self.seen = np.zeros((C, K))
        S = lay.n_states
        self.sums = (*(np.zeros((C, S, max(n, 1))) for n in n_sums for _ in range(2)),
                     np.full((C, max(n_J, 1)), -1, dtype=np.int64))
        self.grow(cap)

    def grow(self, cap: int) -> None:
        """Room for derivations of `cap` productions."""
        C = self.C
        self.cap = cap
        self.d_i = np.zeros((C, cap), dtype=np.int64)
        self.x_e = np.zeros((C, cap * self.L), dtype=np.int64)
        self.x_a = np.zeros((C, cap * self.L), dtype=np.int64)
        self.x_o = np.zeros((C, cap * self.L), dtype=bool)

    def args(self) -> tuple[np.ndarray, ...]:
        return (self.d_i, self.x_e, self.x_a, self.x_o, self.n_out, self.stamp_e,
                self.stamp_x, self.lam_e, self.lam_x, self.old_e, self.old_x, self.seen)

    def nbytes(self) -> int:
        return sum(a.nbytes for a in self.args() + self.sums)


class CompiledEngine:
    """Runs episodes for all replicas of a `LearningState` against the built-in simulator,
    one replica at a time in machine code, chunks of replicas over the threads."""

    def __init__(self, lay: Layout, command: int, opt: Options, st: LearningState,
                 seq: np.random.SeedSequence, env: BatchSimulator) -> None:
        check(opt, env, lay, command)
        self.jit = _kernels()
        self.lay, self.c, self.opt, self.st, self.env = lay, command, opt, st, env
        self.tab = tab = Tables(lay)
        #: the estimate cache (R and C of every primitive, [S, E + 1, N]: the kernel keeps
        #: it up to date) and what the listeners start from
        self.learn = learn = Learning(lay, opt, st, tab, None, command)
        # the numpy engine's pending flags and pair counters are not needed here
        learn.pending_q = learn.pending_p = np.zeros((0, 0, 0), dtype=bool)
        learn.pairs_e = learn.pairs_x = _Pairs(0, 1)
        self.N = N = st.n_replicas
        self.trace: dict[int, TraceRow] = {}
        self.measure: np.ndarray | None = None
        self.rs, self.gam = self.jit.seed_streams(seq, N)
        self.rel = np.ascontiguousarray(env.scenario.reliability, dtype=np.float64)
        self.true = np.zeros(N, dtype=np.int64)
        #: with the truth known: its reliabilities ([S, A]) and the true J of what each
        #: replica ran in the last episode (set up at the first episode)
        self._measure: np.ndarray | None = None
        self.run_J = np.zeros(1)
        #: chunks of replicas (each with its own scratch)
        self.C = min(CHUNKS, max(1, N // PER_CHUNK))
        self.status = np.zeros((self.C, 2), dtype=np.int64)
        #: chunk c holds replicas bounds[c]..bounds[c + 1] - 1, whatever a call runs (a
        #: replica's changes are added to its chunk's sums in replica order, traced or not)
        self.bounds = (np.arange(self.C + 1, dtype=np.int64) * N) // self.C
        self.t = 0
        self._tables = (tab.n_terms, tab.terms, tab.next, tab.prod_nt, tab.first_prod,
                        tab.n_alt, tab.first_act, tab.n_act, tab.cost,
                        int(lay.command_start[command]), float(lay.rho),
                        float(self.learn.null_J))
        flat = (a.reshape(-1) for a in (st.R, st.W_R, st.q, st.W_q, st.p, st.W_p,
                                         st.executions, st.successes, st.uses, st.episodes))
        self._state = (*flat, st.belief, learn.R3.reshape(-1), learn.C3.reshape(-1), N,
                       lay.n_actions, lay.n_primitives, learn.E1, lay.n_productions,
                       lay.n_nonterminals)
        self._options = (float(opt.f_R), float(opt.f_q), float(opt.f_p),
                         opt.on_failure == "abort", opt.propagation == "greedy",
                         int(opt.max_derivation))
        self._listen(None, None)

    # -- the listeners' arrays ---------------------------------------------------------

    def attach(self, recorder: Recorder | None, metrics: Metrics | None) -> None:
        """Keep the recorder's sums and the metrics' masks up to date in the kernel."""
        self._listen(recorder, metrics)

    def _listen(self, rec: Recorder | None, met: Metrics | None) -> None:
        z_i = np.zeros(1, dtype=np.int64)
        self.recorder, self.metrics = rec, met
        if met is not None:
            bits = 8 * met.amax.dtype.itemsize
            self._met = (True, met.amax.reshape(-1), met.amax.shape[1], met.bad.reshape(-1),
                         met.opt, met.g_of_x, met.g_of_e, bits - 1)
            S, T = self.lay.n_states, len(met.paths[0])
            L = max([p[0].size for per in met.paths for p in per if p is not None] + [1])
            self.path_len = np.full((S, T), -1, dtype=np.int64)
            self.path_g = np.zeros((S, T, L), dtype=np.int64)
            self.path_need = np.zeros((S, T, L), dtype=met.amax.dtype)
            for t, per in enumerate(met.paths):
                for c, path in enumerate(per):
                    if path is not None:
                        gs, need = path
                        self.path_len[t, c] = gs.size
                        self.path_g[t, c, :gs.size] = gs
                        self.path_need[t, c, :gs.size] = need
            self.pref = np.zeros(T, dtype=np.int64)
        else:
            self._met = (False, np.zeros(1, dtype=np.uint8), 1, z_i,
                         np.zeros((1, 1), dtype=np.uint8), z_i, z_i, 7)
        cap = min(self.opt.max_derivation, SCRATCH)
        if rec is not None:
            self._rec = (rec.do_p, rec.do_q, rec.do_J, rec.p_col, rec.q_col, rec.J_col,
                         rec.hold_start.astype(np.int64), rec.hold_count, rec.hold,
                         rec.Jflat, rec.J.shape[1])
            sizes = (rec.p_sums.d.shape[1], rec.q_sums.d.shape[1], rec.J_sums.d.shape[1])
            self.scratch = _Scratch(self.lay, self.tab, cap, sizes, rec.J_rows.size, self.C)
        else:
            self._rec = (False, False, False, z_i, z_i, z_i, z_i, z_i, z_i, np.zeros(1), 1)
            self.scratch = _Scratch(self.lay, self.tab, cap, (1, 1, 1), 1, self.C)

    def working_nbytes(self) -> int:
        """Bytes of the arrays the engine keeps beside the learning state (streams, scratch,
        the estimate cache; the start-up cache of the listeners and their arrays), for all
        replicas."""
        own = [self.rs, self.gam, self.true, self.run_J, self.status]
        listeners = [x for x in (self.recorder, self.metrics) if x is not None]
        return (sum(a.nbytes for a in own) + self.scratch.nbytes() +
                self.learn.working_nbytes() + listener_nbytes(listeners))

    # -- the engine's interface for `simulate` -------------------------------------------

    def episode(self, t: int) -> list[int]:
        """Run episode t for every replica; the believed states that learned."""
        self.t = t
        st, env = self.st, self.env
        reported = np.asarray(env.observe())
        np.copyto(st.belief, reported, where=reported >= 0)
        shared = env.shared_state
        if shared is not None:
            self.true.fill(shared)
        else:
            np.copyto(self.true, env.true_state)
        if self.measure is not None and self._measure is None:
            self.run_J = np.zeros(self.N)
            self._measure = np.ascontiguousarray(self.measure, dtype=np.float64)
        lo = 0
        for r in sorted(self.trace):
            self._run(lo, r)
            self._run(r, r + 1)
            self._trace_row(self.trace[r], int(np.searchsorted(self.bounds, r, "right")) - 1)
            lo = r + 1
        self._run(lo, self.N)
        touched = np.flatnonzero(np.bincount(st.belief, minlength=self.lay.n_states)).tolist()
        if self.recorder is not None:
            self.recorder.dirty.update(touched)
            self._add_sums()
        return touched

    def _run(self, lo: int, hi: int) -> None:
        """Replicas lo..hi-1, in chunks over the threads (growing the scratch as needed)."""
        if lo >= hi:
            return
        b = self.bounds
        ids = np.flatnonzero((b[:-1] < hi) & (b[1:] > lo))
        ends = np.minimum(b[ids + 1], hi)
        status = self.status
        status[ids, 0] = -1
        status[ids, 1] = np.maximum(b[ids], lo)
        sim = (self.rel, self.true, self.rel if self.measure is None else self._measure,
               self.run_J)
        while True:
            self.jit.run_chunks(ids, ends, status, self._tables, self._state, self._options, sim,
                                (self.rs, self.gam), self.scratch.args(),
                                self.measure is not None, self._met, self._rec,
                                self.scratch.sums, (self.t + 1) * self.N)
            codes = status[ids, 0]
            if (codes == self.jit.LIMIT).any():
                r = int(status[ids[np.flatnonzero(codes == self.jit.LIMIT)[0]], 1])
                raise DerivationLimitError(
                    f"command {self.lay.commands[self.c]}: in episode {self.t}, replica {r}'s "
                    f"derivation used more than {self.opt.max_derivation} productions "
                    f"(max_derivation); the run stops and nothing is learned from that "
                    f"episode")
            if (codes == self.jit.DONE).all():
                return
            self.scratch.grow(2 * self.scratch.cap)

    def _add_sums(self) -> None:
        """The chunks' sums of changes into the recorder's (in chunk order)."""
        rec = self.recorder
        assert rec is not None
        for sums, (d, d2) in ((rec.p_sums, self.scratch.sums[0:2]),
                              (rec.q_sums, self.scratch.sums[2:4]),
                              (rec.J_sums, self.scratch.sums[4:6])):
            if sums.d.size:
                sums.d += d.sum(axis=0)[:, :sums.d.shape[1]]
                sums.d2 += d2.sum(axis=0)[:, :sums.d.shape[1]]
            d.fill(0.0)
            d2.fill(0.0)

    def _trace_row(self, row: TraceRow, c: int) -> None:
        """What the replica just run did (it ran alone, in chunk c)."""
        sc = self.scratch
        nd, nx = int(sc.n_out[c, 0]), int(sc.n_out[c, 1])
        row.derivation = sc.d_i[c, :nd].tolist()
        row.task = [e for i in row.derivation for e in self.lay.production_terminals[i]]
        row.executions = list(zip(sc.x_a[c, :nx].tolist(), sc.x_o[c, :nx].tolist(),
                                  strict=True))

    def record_metrics(self, t: int, metrics: Metrics) -> None:
        """Write episode t's row of the metrics (at the optimum, preference, regret)."""
        N = self.N
        metrics.out_at[t] = metrics.at_fraction()
        self.jit.prefers_counts(metrics.amax, self.st.belief, self.true, self.path_len,
                                self.path_g, self.path_need, self.pref)
        metrics.out_pref[t] = self.pref / N
        if self.measure is not None:
            regret = self.run_J - metrics.J_star[self.true]
            metrics.cumulative += regret
            metrics.out_regret[t] = regret.mean()

    def beliefs(self) -> np.ndarray:
        """[N] every replica's believed state."""
        return self.st.belief

    def snapshot(self) -> LearningState:
        """What the state would be if the run ended now (it is complete after every
        episode: the kernel renormalises every update, as the reference does)."""
        return self.st.copy()

    def finish(self) -> None:
        """Nothing is pending: the kernel renormalises every update, as the reference."""
