"""The compiled engine behind `simulate(..., engine="compiled")`: the same semantics, in numba.

Where the numpy engine (`_kernel.Engine`) moves all replicas together, step
by step, with a dozen vector operations per step, this engine runs each
replica's whole episode in machine code (`_jit.run_chunks`): an episode
costs what the replica does there, with no per-step overhead, whatever the
machine's size or how far the replicas' derivations diverge. Each replica
follows the reference learner's arithmetic operation for operation (its
trace replayed through `Learner` gives the same bits), with its own random
stream (SplitMix64, seeded from the run's seed): a seed reproduces a run of
this engine, but not the numpy engine's run of the same seed.

It needs numba (the `compiled` extra) and runs regular and context-free
commands (a context-free one derived leftmost with a stack, `_jit_stack`,
whole tasks valued by the hulls of its derivation trees, `_jit_trees`) with every
learning scheme, valuation, reliability estimator and change detector that says so
(`compiled`: all of the package's; conditioned estimates on regular commands, as in
every engine: `_jit_contexts`), forced exploration, the detector
on outcomes or on prediction errors, both precisions
of the learning state, forgetting, Markov changes of state, greedy
propagation, abort on failure, dependent outcomes, traces, snapshots and
every recorded trajectory, against the built-in simulator of a scenario;
another batch environment is refused with a message (`check`, `covers`).
During a run the learning state lives in the engine's blocks (`_state_blocks`):
its arrays are handed back at the end (`finish`), and `snapshot` builds a
state from the blocks.

The kernels compile once per machine (numba's cache, beside the package or
in `NUMBA_CACHE_DIR`), in four variants (`variant`): the plain one (no
sampling, whole-task hulls, compact state, detector, dependent outcomes or
context-free command, whose branches numba prunes), the general one (every
option, a regular command: no stack), the context-free one and the conditioned one
(conditioned estimates, on a regular command).
`python -m hlsa.engines` compiles them ahead of time (`main`).
"""

from __future__ import annotations

import importlib.util
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import DerivationLimitError, OptionsError
from ..learning.coverage import check_context_free, cycle_note
from ..learning.detectors import DETECTORS
from ..learning.estimates import production_cost
from ..learning.estimators import ESTIMATORS
from ..learning.moments import limit_note
from ..learning.options import Options
from ..learning.registry import Registry
from ..learning.schemes import SCHEMES, action_reward, reward_bounds
from ..learning.state import LearningState
from ..learning.tree_hulls import HullOrder as TreeOrder
from ..learning.valuations import VALUATIONS
from ..model.derivation import yield_of
from ..model.layout import Layout
from ..simulation.simulator import BatchSimulator
from ._context_tables import ContextTables
from ._group import Group
from ._hulls import HullOrder, order_arrays
from ._kernel import TraceRow, listener_nbytes
from ._stack import StackTables
from ._state_blocks import Blocks
from ._tables import Tables

if TYPE_CHECKING:
    from ._metrics import Metrics
    from ._record import Recorder

__all__ = ["COMPILE_SECONDS", "REFUSALS", "VARIANTS", "CompiledEngine", "available", "check",
           "covers", "kernels_cached", "main", "variant", "warm"]

_HINT = "pip install 'grammarc[compiled]' (numba)"


def available() -> bool:
    """Whether numba can be imported (the compiled engine can run here)."""
    return importlib.util.find_spec("numba") is not None


#: The kernels' variants, each compiled apart (`variant`): the plain one (the paper's scheme
#: and every estimator or reward scheme with production valuation, full precision, no
#: detector, independent outcomes, a regular command), the general one (every option, a
#: regular command, per-action estimates), the context-free one (every option, a
#: context-free command) and the conditioned one (every option, a regular command,
#: conditioned estimates).
VARIANTS = ("plain", "general", "context-free", "conditioned")

#: About how long numba takes to compile each variant the first time, on an idle 2-core
#: machine, in seconds. Measured with a fresh cache, one after the other (40, 69, 154 and
#: 115 s; conditioned estimates in the general variant made it 137 s, and the context-free
#: one 238 s, so they are a variant of their own; 42, 66 and 143 s before top-two, forced
#: exploration and the detector on prediction errors; the single general kernel these
#: replace took 90 to 128 s): numba prunes the branches a variant does not need before it
#: types the kernel (`_jit`: each is guarded by a flag of the variant whose type is None
#: there), and typing the kernel, with its helpers inlined, is most of the time.
COMPILE_SECONDS = {"plain": 40, "general": 70, "context-free": 160, "conditioned": 120}

#: The position of the variant's flags in the kernel's signature (the options' tuple, whose
#: last three are `conditioned`, `context_free` and `general`).
_OPTS_ARG = 5


def variant(opt: Options, dependent: bool = False, context_free: bool = False) -> str:
    """The kernels' variant (`VARIANTS`) a run with these options needs (with dependent
    outcomes, a context-free command, or not): the plain one unless it samples, values
    whole tasks, keeps a compact state, detects changes or has dependent outcomes (the
    general one), derives with a stack (the context-free one) or conditions its estimates
    on contexts (the conditioned one). A variant compiled
    without the features it does not need: the plain kernel is half the size of the
    general one, and takes about a third less time per episode."""
    if context_free:
        return "context-free"
    if ESTIMATORS.of(opt).conditioned:
        return "conditioned"
    if (SCHEMES.of(opt).samples or VALUATIONS.of(opt).whole_task
            or opt.precision == "compact" or DETECTORS.of(opt).active or dependent):
        return "general"
    return "plain"


def kernels_cached(which: str | None = None) -> bool | None:
    """Whether numba's on-disk cache holds the kernels for this version of the engine: one
    variant (`VARIANTS`), or any when None (the first run of a variant compiles it, about
    `COMPILE_SECONDS`; later ones load it in about a second); None when it cannot tell (no
    numba, or a numba whose cache it cannot read)."""
    if not available():
        return None
    try:
        from . import _jit

        index = _jit.run_chunks._cache._cache_file._load_index()
        if which is None:
            return bool(index)
        return any(_variant_of(key[0][_OPTS_ARG].types) == which for key in index)
    except Exception:  # a numba whose private cache API differs: say nothing
        return None


def _variant_of(flags: tuple[Any, ...]) -> str:
    """The variant of a kernel's signature, from the types of the options' tuple."""
    from numba import types

    if flags[-2] != types.none:
        return "context-free"
    if flags[-3] != types.none:
        return "conditioned"
    return "plain" if flags[-1] == types.none else "general"


def covers(opt: Options, layout: Layout | None = None, command: int | None = None
           ) -> str | None:
    """Why the compiled engine cannot run with these options, or None when it can: the one
    place that says so (`REFUSALS`; what each scheme, valuation, estimator and change
    detector covers is said by its `compiled`). It runs every command, regular or
    context-free: `layout` and `command` are taken for the callers that name them."""
    del layout, command
    unsupported = [why for refuse in REFUSALS if (why := refuse(opt)) is not None]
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


def _detector(opt: Options) -> str | None:
    return None if DETECTORS[opt.detect].compiled else f"the change detector {opt.detect!r}"


#: What the compiled engine refuses: each entry gives why for the options, or None. An
#: option the kernel does not run gets its entry here (and nowhere else).
REFUSALS: tuple[Callable[[Options], str | None], ...] = (
    lambda opt: _uncovered(SCHEMES, opt),
    lambda opt: _uncovered(VALUATIONS, opt),
    lambda opt: _uncovered(ESTIMATORS, opt),
    _detector,
)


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
#: points a nonterminal's hull holds at first in the scratch (it doubles when one needs more)
HULL_POINTS = 8


def _copy(a: Any, dtype: type) -> np.ndarray:
    """A writable C-ordered copy: the kernel's signature knows a read-only array from a
    writable one, and a second signature would be compiled again (about a minute)."""
    return np.array(a, dtype=dtype, order="C")


def _threads() -> int:
    """How many threads the engine runs on: numba's (`NUMBA_NUM_THREADS`, or
    `numba.set_num_threads`)."""
    import numba

    return max(1, int(numba.get_num_threads()))


_pool_lock = threading.Lock()
_pool: ThreadPoolExecutor | None = None


def _helpers(n: int) -> ThreadPoolExecutor:
    """A process-wide pool of at least n helper threads (the caller is one more)."""
    global _pool
    with _pool_lock:
        if _pool is None or _pool._max_workers < n:
            if _pool is not None:
                _pool.shutdown(wait=False)
            _pool = ThreadPoolExecutor(n, thread_name_prefix="hlsa-compiled")
        return _pool


class _Scratch:
    """Per chunk (the leading axis of every array): the derivation and executions of the
    replica being run, its groups' values while it learns, stamps, Thompson's sample, the
    change detector's statistics, dependent outcomes' status, the hulls; and the sums of
    changes and counts the listeners need."""

    def __init__(self, lay: Layout, tab: Tables, cap: int, hull_points: int,
                 n_sums: tuple[int, int, int], n_J: int, chunks: int, n_ref: int,
                 detect: bool, trees: bool, contexts: ContextTables) -> None:
        C, E, X, A, P = (chunks, lay.n_primitives, lay.n_nonterminals, lay.n_actions,
                         lay.n_productions)
        self.C, self.L = C, tab.max_terms
        #: most symbols a production pushes (a context-free derivation's stack)
        self.L_syms = max(1, max((len(t) for t in lay.production_symbols), default=1))
        self.K = K = max(tab.max_alt, int(tab.n_act.max(initial=1)), 1)
        f, i = np.float64, np.int64
        self.n_out = np.zeros((C, 2), dtype=i)
        self.stamps = tuple(np.zeros((C, n), dtype=i) for n in (E, X, E, E + X, E, A))
        self.values = tuple(np.zeros((C, n), dtype=f) for n in (A, A, A, E, P, X, A, P, A, P,
                                                                E + 1, E + 1))
        # theta, each primitive's best action, R and C
        self.sample = (np.zeros((C, A)), np.zeros((C, E), dtype=i), np.zeros((C, E + 1)),
                       np.zeros((C, E + 1)))
        # the primitives' values and Thompson's sample of them (R, C) have one entry more,
        # R 1 and C 0, which the hulls read for a production's padding (`_jit_hulls._own`)
        for R_, C_ in (self.values[10:], self.sample[2:]):
            R_[:, E] = 1.0
            C_[:, E] = 0.0
        self.seen = np.zeros((C, K))
        self.dS = np.zeros((C, A if detect else 1, 7))
        self.dep = (np.zeros((C, n_ref), dtype=np.int8), np.zeros((C, n_ref), dtype=np.int8))
        self.extra = np.zeros((C, X), dtype=i)
        self.tmp = (np.zeros((C, max(A, P))), np.zeros((C, max(A, P))))
        self.ident = np.arange(max(A, P), dtype=i)
        S = lay.n_states
        self.sums = (*(np.zeros((C, S, max(n, 1))) for n in n_sums for _ in range(2)),
                     np.zeros((C, max(n_J, 1)), dtype=i), np.zeros((C, S), dtype=i),
                     np.zeros((C, 2), dtype=i))
        #: the hulls' rows: per nonterminal, or per node of a context graph
        self.X = max(X, contexts.n_nodes)
        self._XE = (X, E)
        self.contexts = contexts
        #: whether the episodes value a context-free command's whole tasks (the trees'
        #: hulls beside its stack: `_jit_trees`)
        self.trees = trees
        self.points, self.cap = hull_points, cap
        self.grow(cap)
        self.grow_hulls(hull_points)

    def grow(self, cap: int) -> None:
        """Room for derivations of `cap` productions."""
        C = self.C
        self.cap = cap
        self.d_i = np.zeros((C, cap), dtype=np.int64)
        self.x_e = np.zeros((C, cap * self.L), dtype=np.int64)
        self.x_a = np.zeros((C, cap * self.L), dtype=np.int64)
        self.x_o = np.zeros((C, cap * self.L), dtype=bool)
        self.fired = np.zeros((C, cap * self.L), dtype=np.int64)
        # a context-free derivation's stack (symbols and the productions that pushed them),
        # each execution's production, and each production's own outcomes, cost and count
        self.stk = np.zeros((C, cap * self.L_syms + 1), dtype=np.int64)
        self.stk_own = np.zeros((C, cap * self.L_syms + 1), dtype=np.int64)
        self.x_k = np.zeros((C, cap * self.L), dtype=np.int64)
        self.cf = (np.zeros((C, cap), dtype=bool), np.zeros((C, cap)),
                   np.zeros((C, cap), dtype=np.int64))
        #: conditioned estimates' (`ContextTables.scratch`)
        self.ctx = self.contexts.scratch(C, cap, self.L, *self._XE)
        self._grow_trees()

    def grow_hulls(self, points: int) -> None:
        """Room for hulls of `points` points per nonterminal."""
        C, X = self.C, self.X
        self.points = points
        m = 2 * self.K * (points + 1)
        self._hulls = (np.zeros((C, X, points)), np.zeros((C, X, points)),
                       np.zeros((C, X), dtype=np.int64), np.zeros((C, m)), np.zeros((C, m)))
        self._grow_trees()

    def _grow_trees(self) -> None:
        """The trees' hulls of a context-free derivation: one per entry of its stack, and
        the candidates of one hull (a product of two, or a nonterminal's alternatives)."""
        C, H = self.C, self.points
        D = self.cap * self.L_syms + 1 if self.trees else 1
        if not self.trees:
            H = 1
        m = 2 * max(H * H, 2 * H) + 2
        g = 2 * self.K * H + 2
        self.tree = (np.zeros((C, D, H)), np.zeros((C, D, H)), np.zeros((C, D), dtype=np.int64),
                     np.zeros((C, D), dtype=bool), np.zeros((C, m)), np.zeros((C, m)),
                     np.zeros((C, g)), np.zeros((C, g)))

    @property
    def hulls(self) -> tuple[np.ndarray, ...]:
        """The kernel's hulls: the regular ones (or a context-free command's nonterminals'),
        then the trees' beside its stack."""
        return self._hulls + self.tree

    def args(self) -> tuple[np.ndarray, ...]:
        return (self.d_i, self.x_e, self.x_a, self.x_o, self.n_out, *self.stamps,
                *self.values, *self.sample, self.seen, self.dS, self.fired, *self.dep,
                self.extra, *self.tmp, self.ident, self.stk, self.stk_own, self.x_k, *self.cf)

    def nbytes(self) -> int:
        return sum(a.nbytes for a in self.args() + self.hulls + self.sums + self.ctx)


class _Estimates:
    """The estimated J of productions, from a state: what the recorder starts from (the
    engine keeps them up to date itself)."""

    def __init__(self, lay: Layout, opt: Options, st: LearningState) -> None:
        self.lay, self.st, self.propagation = lay, st, opt.propagation
        self.null_J = (1.0 - lay.null_reliability) + lay.rho * lay.null_cost

    def production_costs(self, s: int, i: np.ndarray, r: np.ndarray) -> np.ndarray:
        """J of productions i for replicas r (broadcast against i) in state s, each valued
        by its own terminals (float64 arithmetic, whatever the state's precision)."""
        i, r = np.broadcast_arrays(np.asarray(i), np.asarray(r))
        out = np.empty(i.shape)
        R = self.st.R[s].astype(np.float64)
        q = self.st.q[s].astype(np.float64)
        for j in np.unique(i).tolist():
            sel = i == j
            cols = r[sel]
            out[sel] = production_cost(self.lay, R[:, cols], q[:, cols], j, self.propagation)
        return out

    def production_cost_row(self, g: Group, i: int) -> np.ndarray:
        """J of production i for the replicas of a group."""
        return self.production_costs(g.s, np.full(g.n, i), np.arange(g.start, g.stop))


class CompiledEngine:
    """Runs episodes for all replicas of a `LearningState` against the built-in simulator,
    one replica at a time in machine code, chunks of replicas over the threads."""

    def __init__(self, lay: Layout, command: int, opt: Options, st: LearningState,
                 seq: np.random.SeedSequence, env: BatchSimulator) -> None:
        check(opt, env, lay, command)
        check_context_free(opt, lay)
        if st.compact != (opt.precision == "compact"):
            raise OptionsError(f"the learning state's precision is {st.precision}, the "
                               f"options' {opt.precision}")
        self.jit = _kernels()
        self.lay, self.c, self.opt, self.st, self.env = lay, command, opt, st, env
        self.tab = Tables(lay)
        #: every production's symbols as a context-free command's stack pushes them
        self.stack = StackTables(lay)
        #: what the recorder starts from
        self.learn = _Estimates(lay, opt, st)
        self.N = N = st.n_replicas
        self.trace: dict[int, TraceRow] = {}
        self.measure: np.ndarray | None = None
        self.rs, self.gam = self.jit.seed_streams(seq, N)
        self.rel = _copy(env.scenario.reliability, np.float64)
        self.true = np.zeros(N, dtype=np.int64)
        #: with the truth known: its reliabilities ([S, A]) and the true J of what each
        #: replica ran in the last episode (set up at the first episode)
        self._measure: np.ndarray | None = None
        self.run_J = np.zeros(1)
        #: conditioned estimates: the context graph's tables, and the state's slots in the
        #: kernel's layout from the first episode (`_jit_contexts`)
        contexts = ESTIMATORS.of(opt).contexts(lay)
        if contexts is not None and (st.R_ctx is None or st.R_ctx.shape[1] != contexts.n_slots):
            raise OptionsError("conditioned estimates need a learning state with their "
                               "arrays (LearningState.with_contexts(slots))")
        self.contexts = ContextTables(lay, command, contexts,
                                      float(getattr(opt, "shrinkage", 0.0)))
        self._ctx = np.zeros(1)
        #: chunks of replicas (each with its own scratch; with conditioned estimates, each
        #: chunk's scratch of slots within 256 MB)
        self.C = min(CHUNKS, max(1, N // PER_CHUNK))
        if contexts is not None:
            self.C = max(1, min(self.C, 2**28 // (24 * self.contexts.M)))
        self.status = np.zeros((self.C, 2), dtype=np.int64)
        #: chunk c holds replicas bounds[c]..bounds[c + 1] - 1, whatever a call runs (a
        #: replica's changes are added to its chunk's sums in replica order, traced or not)
        self.bounds = (np.arange(self.C + 1, dtype=np.int64) * N) // self.C
        self.t = 0
        #: stamps of the next kernel call: every call runs a replica at most once, and its
        #: tags (tag0 + replica) are fresh (a replica run again after the scratch grew
        #: starts from clean stamps)
        self._tag0 = N
        self.layout_blocks = Blocks(lay)
        #: the blocks (float and integer views of one buffer, each precision's), taken from
        #: the state at the first episode
        self._blocks: tuple[np.ndarray, ...] | None = None
        self._shapes: dict[str, tuple[tuple[int, ...], np.dtype]] = {}
        self._det = np.zeros(1)
        self._static(lay, command, opt, env)
        self._listen(None, None)

    # -- the kernel's tables ---------------------------------------------------------------

    def _static(self, lay: Layout, command: int, opt: Options, env: BatchSimulator) -> None:
        """The tuples of tables and options the kernel reads (they do not change)."""
        tab, b = self.tab, self.layout_blocks
        S, A, E, X = lay.n_states, lay.n_actions, lay.n_primitives, lay.n_nonterminals
        null_J = (1.0 - lay.null_reliability) + lay.rho * lay.null_cost
        self._G = (tab.n_terms, tab.terms, tab.next, tab.prod_nt, tab.first_prod, tab.n_alt,
                   tab.first_act, tab.n_act, tab.act_prim, tab.cost,
                   int(lay.command_start[command]), float(lay.rho), float(null_J), S, b.slots,
                   self.stack.n_syms, self.stack.pushed)
        self._T = (b.q, b.R, b.W_R, b.executions, b.successes, b.W_q, b.p, b.uses, b.W_p)
        by_task = VALUATIONS.of(opt).whole_task
        detect = DETECTORS.of(opt).active
        which = variant(opt, env.dependence is not None, bool(lay.command_context_free[command]))
        self.detect = detect
        #: a context-free command valued by whole tasks: the trees' hulls (`_jit_trees`)
        self.trees = bool(lay.command_context_free[command] and by_task and opt.scheme != "lri")
        self._O = (float(opt.f_R), float(opt.f_q), float(opt.f_p), opt.on_failure == "abort",
                   opt.propagation == "greedy", int(opt.max_derivation),
                   int(self.jit.SCHEME_CODES[opt.scheme]), float(getattr(opt, "step", 0.1)),
                   int(getattr(opt, "resolution", 0)), bool(by_task),
                   opt.precision == "compact", bool(detect),
                   float(getattr(opt, "ph_delta", 0.0)), float(getattr(opt, "ph_threshold", 1.0)),
                   # the detector on prediction errors, and those scaled by the weight
                   bool(detect and DETECTORS.of(opt).errors()),
                   bool(detect and DETECTORS.of(opt).scaled()),
                   # forced exploration of a sampling scheme
                   float(opt.explore) if SCHEMES.of(opt).samples else 0.0,
                   # top-two: whether it draws challengers, the leader's probability, how many
                   bool(SCHEMES.of(opt).challenges), float(getattr(opt, "leader", 0.5)),
                   int(getattr(opt, "challenges", 0)),
                   # the variant's flags, `conditioned`, `context_free` and `general` (`_jit`)
                   True if which == "conditioned" else None,
                   True if which == "context-free" else None,
                   True if which != "plain" else None)
        rew = np.array([[action_reward(lay, a, False), action_reward(lay, a, True)]
                        for a in range(A)], dtype=np.float64).reshape(A, 2)
        bound = np.ones(X)
        for x, v in reward_bounds(lay, command, by_task).items():
            bound[x] = v
        nts = lay.learning_nonterminals(command)
        valuing: list[list[int]] = [[] for _ in range(E)]   # per primitive, in nts' order
        for x in nts:
            for e in sorted({e for i in lay.nonterminal_productions[x]
                             for e in lay.production_terminals[i]}):
                valuing[e].append(x)
        val_count = np.array([len(v) for v in valuing], dtype=np.int64)
        val_start = np.concatenate(([0], np.cumsum(val_count)[:-1])).astype(np.int64)
        flat = np.array([x for v in valuing for x in v], dtype=np.int64)
        order = HullOrder(lay, command)
        used = np.array(lay.used_primitives(command), dtype=np.int64)
        self._D = (rew, bound, val_start, val_count, flat,
                   _copy(lay.prior, np.float64),
                   _copy(np.broadcast_to(lay.confidence, (S, A)), np.float64),
                   _copy(lay.q0, np.float64),
                   _copy(lay.p0, np.float64),
                   order_arrays(order.components, order.empty, X), used,
                   self._tree_order(lay, command))
        dep = env.dependence
        if dep is None:
            self._dep = (False, np.zeros(A, dtype=bool), np.zeros(0, dtype=np.int64),
                         np.zeros(0, dtype=np.int8), np.zeros((0, A), dtype=bool),
                         np.zeros((0, S, A)), np.full(E + 1, -1, dtype=np.int64))
            self.n_ref = 0
        else:
            self._dep = (True, dep.has_rule.copy(),
                         np.array([r[0] for r in dep.rules], dtype=np.int64),
                         np.array([r[1] for r in dep.rules], dtype=np.int8),
                         np.array([r[2] for r in dep.rules], dtype=bool).reshape(-1, A),
                         np.array([r[3] for r in dep.rules], dtype=np.float64).reshape(-1, S, A),
                         _copy(dep.row_of[:E + 1], np.int64))
            self.n_ref = len(dep.ref)

    def _tree_order(self, lay: Layout, command: int) -> tuple[np.ndarray, ...]:
        """How a context-free command's trees' hulls are computed (`tree_hulls.HullOrder`):
        its components in order, their sizes, which are cyclic, and which nonterminals
        derive the empty task (empty arrays unless it values whole tasks)."""
        X = lay.n_nonterminals
        i8 = np.int64
        if not self.trees:
            return (np.zeros(0, dtype=i8), np.zeros(0, dtype=i8), np.zeros(0, dtype=i8),
                    np.zeros(0, dtype=bool), np.zeros(X, dtype=bool))
        order = TreeOrder(lay, command)
        return order_arrays(order.components, order.empty, X)

    # -- the listeners' arrays ---------------------------------------------------------

    def attach(self, recorder: Recorder | None, metrics: Metrics | None) -> None:
        """Keep the recorder's sums and the metrics' masks up to date in the kernel."""
        self._listen(recorder, metrics)

    def _listen(self, rec: Recorder | None, met: Metrics | None) -> None:
        z_i, z_u = np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.uint64)
        self.recorder, self.metrics = rec, met
        S = self.lay.n_states
        if met is not None:
            G = met.amax.shape[1]
            bits = 8 * met.amax.dtype.itemsize
            #: the masks and off-optimum counts, replica first (the kernel's own copies)
            self.amax = np.ascontiguousarray(met.amax.transpose(2, 0, 1), dtype=np.uint64)
            self.bad = np.ascontiguousarray(met.bad.T)
            #: replicas at the optimum of each state, now
            self.at_count = np.count_nonzero(met.bad == 0, axis=1).astype(np.int64)
            T = len(met.paths[0])
            L = max([p[0].size for per in met.paths for p in per if p is not None] + [1])
            path_len = np.full((S, T), -1, dtype=np.int64)
            path_g = np.zeros((S, T, L), dtype=np.int64)
            path_need = np.zeros((S, T, L), dtype=np.uint64)
            for t, per in enumerate(met.paths):
                for c, path in enumerate(per):
                    if path is not None:
                        gs, need = path
                        path_len[t, c] = gs.size
                        path_g[t, c, :gs.size] = gs
                        path_need[t, c, :gs.size] = need
            met_args = (True, self.amax.reshape(-1), G, self.bad.reshape(-1),
                        met.opt.astype(np.uint64), met.g_of_x, met.g_of_e, bits - 1, path_len,
                        path_g, path_need)
        else:
            met_args = (False, z_u, 1, z_i, np.zeros((1, 1), dtype=np.uint64), z_i, z_i, 63,
                        np.full((S, 2), -1, dtype=np.int64), np.zeros((S, 2, 1), dtype=np.int64),
                        np.zeros((S, 2, 1), dtype=np.uint64))
        cap = min(self.opt.max_derivation, SCRATCH)
        if rec is not None:
            self.Jv = np.ascontiguousarray(rec.J.transpose(2, 0, 1))
            rec_args = (rec.do_p, rec.do_q, rec.do_J, rec.p_col, rec.q_col, rec.J_col,
                        rec.hold_start.astype(np.int64), rec.hold_count, rec.hold,
                        self.Jv.reshape(-1), rec.J.shape[1])
            sizes = (rec.p_sums.d.shape[1], rec.q_sums.d.shape[1], rec.J_sums.d.shape[1])
            n_J = rec.J_rows.size
        else:
            rec_args = (False, False, False, z_i, z_i, z_i, z_i, z_i, z_i, np.zeros(1), 1)
            sizes, n_J = (1, 1, 1), 1
        self._L = (*met_args, *rec_args)
        self.scratch = _Scratch(self.lay, self.tab, cap, HULL_POINTS, sizes, n_J, self.C,
                                self.n_ref, self.detect, self.trees, self.contexts)

    def working_nbytes(self) -> int:
        """Bytes of the arrays the engine keeps beside the learning state (streams, scratch,
        the listeners' arrays), for all replicas; the blocks hold the learning state itself
        during the run."""
        own = [self.rs, self.gam, self.true, self.run_J, self.status]
        listeners = [x for x in (self.recorder, self.metrics) if x is not None]
        return sum(a.nbytes for a in own) + self.scratch.nbytes() + listener_nbytes(listeners)

    # -- the blocks ----------------------------------------------------------------------

    def _take(self) -> None:
        """Move the learning state into the blocks: the state's arrays are released (the
        engine gives them back in `finish`)."""
        st = self.st
        f, i = self.layout_blocks.take(st, st.compact)
        empty_f8, empty_f4 = np.zeros(0), np.zeros(0, dtype=np.float32)
        empty_i8, empty_i4 = np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int32)
        self._blocks = ((empty_f8, f, empty_i8, i) if st.compact else (f, empty_f4, i, empty_i4))
        self._flat = (f, i)
        if self.detect:
            assert st.detector is not None
            self._det = np.ascontiguousarray(np.moveaxis(st.detector, (0, 3), (3, 0))).reshape(-1)
        self._ctx = self.contexts.take(st)
        for name in ("R", "W_R", "q", "W_q", "p", "W_p", "executions", "successes", "uses",
                     "episodes", "detector", "R_ctx", "W_ctx"):
            a = getattr(st, name)
            if a is not None:
                self._shapes[name] = (a.shape, a.dtype)
                setattr(st, name, np.empty((0,) * a.ndim, dtype=a.dtype))

    def _detector(self) -> np.ndarray | None:
        """The detector's statistics, [7, S, A, N] (a new array)."""
        if not self.detect:
            return None
        S, A = self.lay.n_states, self.lay.n_actions
        return np.moveaxis(self._det.reshape(self.N, S, A, 7), (3, 0), (0, 3)).copy()

    # -- the engine's interface for `simulate` -------------------------------------------

    def episode(self, t: int) -> list[int]:
        """Run episode t for every replica; the believed states that learned."""
        self.t = t
        st, env = self.st, self.env
        if self._blocks is None:
            self._take()
        reported = np.asarray(env.observe())
        np.copyto(st.belief, reported, where=reported >= 0)
        shared = env.shared_state
        if shared is not None:
            self.true.fill(shared)
        else:
            np.copyto(self.true, env.true_state)
        if self.measure is not None and self._measure is None:
            self.run_J = np.zeros(self.N)
            self._measure = _copy(self.measure, np.float64)
        sums = self.scratch.sums
        sums[-1].fill(0)                       # the preference counts are per episode
        lo = 0
        for r in sorted(self.trace):
            self._run(lo, r)
            self._run(r, r + 1)
            self._trace_row(self.trace[r], int(np.searchsorted(self.bounds, r, "right")) - 1)
            lo = r + 1
        self._run(lo, self.N)
        touched = np.flatnonzero(np.bincount(st.belief, minlength=self.lay.n_states)).tolist()
        if self.metrics is not None:
            self.at_count += sums[-2].sum(axis=0)
            sums[-2].fill(0)
        if self.recorder is not None:
            self.recorder.dirty.update(touched)
            self._add_sums()
        return touched

    def _run(self, lo: int, hi: int) -> None:
        """Replicas lo..hi-1, in chunks over the threads (growing the scratch as needed)."""
        if lo >= hi:
            return
        jit, b = self.jit, self.bounds
        ids = np.flatnonzero((b[:-1] < hi) & (b[1:] > lo))
        ends = np.minimum(b[ids + 1], hi)
        status = self.status
        status[ids, 0] = -1
        status[ids, 1] = np.maximum(b[ids], lo)
        sim = (self.st.belief, self.true, self.rel,
               self.rel if self.measure is None else self._measure, self.run_J,
               self.measure is not None, *self._dep)
        assert self._blocks is not None
        while True:
            sc = self.scratch
            args = (status, self._G, self._T, self._O, self._D, self._blocks, self._det, sim,
                    (self.rs, self.gam), sc.args(), sc.hulls, self._L, sc.sums,
                    (self.contexts.tables, self._ctx, sc.ctx), self._tag0)
            self._tag0 += self.N
            self._spread(ids, ends, args)
            codes = status[ids, 0]
            if (codes == jit.LIMIT).any():
                r = int(status[ids[np.flatnonzero(codes == jit.LIMIT)[0]], 1])
                raise DerivationLimitError(
                    f"command {self.lay.commands[self.c]}: in episode {self.t}, replica {r}'s "
                    f"derivation used more than {self.opt.max_derivation} productions "
                    f"(max_derivation); the run stops and nothing is learned from that "
                    f"episode{self._limit_note(r)}")
            if (codes == jit.OVERFLOW).any():
                r = int(status[ids[np.flatnonzero(codes == jit.OVERFLOW)[0]], 1])
                raise OptionsError(
                    f"in episode {self.t}, a counter of replica {r} went past 2**31 - 1, the "
                    f"largest a compact learning state holds; run with precision 'full'")
            if (codes == jit.DONE).all():
                return
            if (codes == jit.GROW).any():
                sc.grow(2 * sc.cap)
            if (codes == jit.HULLS).any():
                sc.grow_hulls(2 * sc.points)

    def _limit_note(self, r: int) -> str:
        """Why a sampling scheme may go round a cycle (`cycle_note`), or for a context-free
        command where replica r's learned probabilities in its believed state took its
        derivations (as the other engines say)."""
        note = cycle_note(self.opt, self.lay, self.c)
        if note is not None:
            return note
        if not self.lay.command_context_free[self.c]:
            return ""
        s = int(self.st.belief[r])
        return limit_note(self.lay, self.c, s, self.snapshot().p[s, :, r])

    def _spread(self, ids: np.ndarray, ends: np.ndarray, args: tuple[Any, ...]) -> None:
        """Run chunks ids over the threads: thread k takes a contiguous share of them (the
        kernel releases the GIL)."""
        run = self.jit.run_chunks
        k = min(_threads(), ids.size)
        if k <= 1:
            run(ids, ends, *args)
            return
        cut = (np.arange(k + 1) * ids.size) // k
        pool = _helpers(k - 1)
        futures = [pool.submit(run, ids[cut[j]:cut[j + 1]], ends[cut[j]:cut[j + 1]], *args)
                   for j in range(1, k)]
        run(ids[:cut[1]], ends[:cut[1]], *args)
        for f in futures:
            f.result()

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
        if self.lay.command_context_free[self.c]:
            row.task = yield_of(self.lay, row.derivation, self.lay.command_start[self.c])[0]
        else:
            row.task = [e for i in row.derivation for e in self.lay.production_terminals[i]]
        row.executions = list(zip(sc.x_a[c, :nx].tolist(), sc.x_o[c, :nx].tolist(),
                                  strict=True))

    def record_metrics(self, t: int, metrics: Metrics) -> None:
        """Write episode t's row of the metrics (at the optimum, preference, regret)."""
        N = self.N
        at = self.at_count / N
        at[metrics.never] = 0.0
        metrics.out_at[t] = at
        metrics.out_pref[t] = self.scratch.sums[-1].sum(axis=0) / N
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
        if self._blocks is None:
            return self.st.copy()
        f, i = self._flat
        out = self.layout_blocks.state(f, i, self.st.belief.copy(), self._detector())
        self.contexts.give(self._ctx, out)
        return out

    def finish(self) -> None:
        """Give the learning state its arrays back, with what the run learned."""
        if self._blocks is None:
            return
        st = self.st
        for name, (shape, dtype) in self._shapes.items():
            setattr(st, name, np.empty(shape, dtype=dtype))
        f, i = self._flat
        self.layout_blocks.give(f, i, st)
        if self.detect:
            st.detector = self._detector()
        self.contexts.give(self._ctx, st)
        self._blocks = None


def warm(which: str = "plain") -> float:
    """Compile a variant of the kernels now (`VARIANTS`; or load it from numba's cache):
    seconds it took (two episodes of two replicas of the package's example machine, or one
    of its context-free one, run by the engine itself)."""
    import time

    from ..model.machine import EXAMPLE, EXAMPLE_CF, Machine
    from ..simulation.scenario import Scenario

    if which not in VARIANTS:
        raise OptionsError(f"no variant {which!r} of the compiled kernels: one of "
                           f"{', '.join(VARIANTS)}")
    t0 = time.perf_counter()
    m = Machine.model_validate(EXAMPLE_CF if which == "context-free" else EXAMPLE)
    lay = Layout.of(m)
    sc = Scenario.parse("[scenario]\nepisodes = 2\n[reliability]\na1 = 0.2\na2 = 0.5\n"
                        "a3 = 0.9\n", m)
    compact = which == "general"
    opt = (Options(precision="compact") if compact else
           Options(estimates="context") if which == "conditioned" else Options())
    st = LearningState.initial(lay, 2, compact=compact)
    contexts = ESTIMATORS.of(opt).contexts(lay)
    if contexts is not None:
        st = st.with_contexts(contexts.n_slots)
    engine = CompiledEngine(lay, 0, opt, st, np.random.SeedSequence(0),
                            BatchSimulator(sc, 2, 0))
    # one episode of the context-free example: what it learns from its first makes its
    # grammar supercritical (its long production looks the better)
    for t in range(1 if which == "context-free" else 2):
        engine.episode(t)
    engine.finish()
    return time.perf_counter() - t0


def main(say: Callable[[str], None] = print) -> None:
    """Compile every variant now, or load it from numba's cache (`python -m hlsa.engines`:
    at install or image build), saying what it does and how long each took."""
    for which in VARIANTS:
        doing = "loading" if kernels_cached(which) else "compiling"
        say(f"hlsa: {doing} the compiled engine's {which} kernels ...")
        say(f"hlsa: ready in {warm(which):.1f} s")


if __name__ == "__main__":  # pragma: no cover - `python -m hlsa.engines.compiled`
    main()
