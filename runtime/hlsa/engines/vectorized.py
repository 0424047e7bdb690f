"""Many replicas at once: the same semantics as `Learner`, vectorised with numpy.

Every array has the replica axis last and every update is a dense ufunc over
replicas (loops run over the few productions and actions, never over
replicas). Within an episode p and q do not change and R is not read, so
each replica's task is derived production by production while its primitive
actions are executed and their reliability updates applied in execution
order; after the task, the k identical q (and p) updates of an episode share
one lambda and are applied in closed form (with M = W*p: M <- f*M + lambda,
W <- f*W + 1, k times). Each such update moves a group's sum away from 1 by a
few ulps at most, so the groups updated since the last time are divided by
their sums every 64 episodes in a state and at the end of the run: every sum
stays within 1e-13 of 1 and nothing goes negative (the reference learner
renormalises after every update instead; both are exact up to rounding).
The engine (`_kernel.Engine`) and the reference learner are checked against
each other bit for bit on R, its weights and the counters (tests replay
every replica's trace through `Learner`), and statistically on the rest.

When every replica believes the same state, the engine works on dense views
of that state's slice; otherwise (Markov transitions) it gathers the
replicas of each believed state, runs the same kernel on them and scatters
the result back.

Instead of a scenario, `simulate` takes any `hlsa.backends.BatchEnvironment`
(e.g. a user's vectorised simulator): the engine then asks it for the
outcomes (flat action ids in, bools out), position by position. Such an
environment may expose the truth: `reliability` ([S, A] true success
probabilities) gives the ground truth and the fraction at the optimum (else
they are None: unknown), `true_state` ([N] state indices) fills the
trajectories' `true` occupancy and the trace's "true" (else NaN and null).
The caller owns the environment: `simulate` does not close it.

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> from hlsa.simulation.scenario import Scenario
>>> m = Machine.model_validate(EXAMPLE)
>>> sc = Scenario.parse('[scenario]\\nepisodes = 200\\n[reliability]\\n'
...                     'a1 = 0.2\\na2 = 0.5\\na3 = 0.9\\n', m)
>>> run = simulate(m, sc, replicas=100, seed=1)
>>> run.optimal()["nominal"]
{'productions': {'S': 'S -> e2'}, 'actions': {'e1': 'a1', 'e2': 'a3'}}
>>> run.at_optimum["nominal"] > 0.8
True
>>> run.trajectories.p_mean.shape     # episodes, states, the command's productions
(200, 1, 2)
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import IO

import numpy as np

from ..backends.base import BatchEnvironment
from ..errors import OptionsError, ScenarioError
from ..learning.detectors import DETECTORS
from ..learning.estimators import ESTIMATORS
from ..learning.options import Options
from ..learning.state import LearningState
from ..model.layout import Layout
from ..model.machine import Machine
from ..results.run_result import RECORDABLE, RunResult, Trajectories
from ..simulation.scenario import Scenario
from ..simulation.simulator import BatchSimulator
from ..simulation.truth import GroundTruth, criterion_of
from ._kernel import TraceRow
from ._metrics import Metrics
from ._record import Recorder
from .batch import BatchEngine, engine_kind

__all__ = ["simulate"]

Progress = Callable[[int, int], None]


def simulate(machine: Machine | Layout, scenario: Scenario | BatchEnvironment,
             command: str | None = None,
             episodes: int | None = None, replicas: int | None = None, seed: int = 0,
             options: Options | None = None, record: bool | Iterable[str] = True,
             trace: str | Path | IO[str] | None = None, trace_replicas: Sequence[int] = (0,),
             progress: Progress | None = None,
             state: LearningState | None = None,
             snapshots: Sequence[int] = (), engine: str = "numpy") -> RunResult:
    """Run `replicas` independent learners of `command` against `scenario`.

    - `scenario`: an `hlsa.Scenario` (its built-in simulator), or a
      `BatchEnvironment` answering all replicas at once (see the module docstring).
    - `replicas`: default 50 for a scenario, the batch environment's own count.
    - `episodes`: default the scenario's (required with a batch environment);
      `seed`: the run's only randomness (learners' choices and the simulator
      get independent streams from it; a batch environment has its own).
    - `record`: keep per-episode trajectories: True for all, False for none, or the
      kinds wanted among "p", "q" (means and spreads of the probabilities), "J" (of
      the productions' estimated J; the dearest on large machines) and "metrics" (at
      the optimum, preference for the optimal task, regret: where the truth is known).
    - `trace`: write one JSON line per episode and traced replica (file path
      or text stream) for the replicas in `trace_replicas`.
    - `progress(done, total)`: called now and then, and after the last episode.
    - `state`: continue from a learning state with `replicas` replicas.
    - `snapshots`: episode counts k after which to keep a copy of the learning state
      (`RunResult.snapshots[k]`, the state a run of k episodes would end with).
    - `engine`: one of `hlsa.engines.batch.ENGINES`: "numpy" (the default) or "compiled"
      (numba, the `compiled` extra: the same semantics one replica at a time in machine
      code, two to three times faster on large machines, with its own random streams; see
      docs/runtime.md for what it covers).
    """
    lay = Layout.of(machine)
    opt = Options() if options is None else options
    if not isinstance(opt, Options):
        raise OptionsError(f"options must be hlsa.Options, not {type(options).__name__}")
    batch: BatchEnvironment | None = None
    sc: Scenario | None = scenario if isinstance(scenario, Scenario) else None
    if sc is None:
        batch = _batch_environment(scenario, replicas, episodes)
        replicas = batch.replicas
        if isinstance(batch, BatchSimulator) and not batch.scenario.fits(lay):
            raise ScenarioError(f"the BatchSimulator's scenario {batch.scenario.name} was "
                                f"validated for another machine than {lay.machine.name}")
    elif not sc.fits(lay):
        raise ScenarioError(f"scenario {sc.name} was validated for another machine "
                            f"(states or actions differ from machine {lay.machine.name})")
    if replicas is None:
        replicas = 50
    c = lay.command_index(command)
    T = sc.episodes if episodes is None and sc is not None else episodes
    if isinstance(T, bool) or not isinstance(T, int) or T < 1:
        raise OptionsError(f"episodes must be a positive whole number, not {episodes!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise OptionsError(f"seed must be a non-negative whole number, not {seed!r}")
    kind = engine_kind(engine)
    if (why := kind.refuses(opt, lay, c)) is not None:
        raise OptionsError(why)
    if state is None:
        state = LearningState.initial(lay, replicas, compact=opt.precision == "compact")
    else:
        state.check(lay)
        if state.n_replicas != replicas:
            raise OptionsError(f"the state has {state.n_replicas} replicas, not {replicas}")
        if state.precision != opt.precision:
            raise OptionsError(f"the state's precision is {state.precision}, the options' "
                               f"{opt.precision}")
        state = state.copy()
    if DETECTORS.of(opt).active:
        state = state.with_detector()
    contexts = ESTIMATORS.of(opt).contexts(lay)
    if contexts is not None:
        state = state.with_contexts(contexts.n_slots)
    kinds = _kinds(record)
    keep = _snapshots(snapshots, T)
    traced = sorted(set(int(r) for r in trace_replicas)) if trace is not None else []
    for r in traced:
        if not 0 <= r < replicas:
            raise OptionsError(f"trace replica {r} out of range (0..{replicas - 1})")
    learn_seq, env_seq = np.random.SeedSequence(seed).spawn(2)
    truth_r: np.ndarray | None = None
    env: BatchSimulator | BatchEnvironment
    if batch is None:
        assert sc is not None
        env = BatchSimulator(sc, replicas, np.random.Generator(np.random.PCG64(env_seq)))
        truth_r = sc.reliability
    else:
        env = batch
        truth_r = _true_reliability(batch, lay)
    runner: BatchEngine = kind.make(lay, c, opt, state, learn_seq, env)
    dependence = env.dependence if isinstance(env, BatchSimulator) else None
    truth = None if truth_r is None else GroundTruth.compute(lay, truth_r, c, dependence)
    traj = Trajectories.empty(lay, c, T, kinds) if kinds else None
    stats = Recorder(lay, c, state, traj, runner.learn) if traj is not None else None
    metrics = None
    if traj is not None and "metrics" in kinds and truth is not None:
        assert traj.at_optimum is not None and traj.prefers_optimum is not None \
            and traj.regret is not None
        metrics = Metrics(lay, c, state, runner.tab, truth, traj.at_optimum,
                          traj.prefers_optimum, traj.regret, criterion=criterion_of(opt))
        if getattr(env, "true_state", None) is not None or \
                getattr(env, "shared_state", None) is not None:
            runner.measure = truth.reliability
    runner.attach(stats, metrics)
    sink = _open_trace(trace) if trace is not None else None
    stride = max(1, T // 1000)
    kept: dict[int, LearningState] = {}
    try:
        for t in range(T):
            runner.trace = {r: TraceRow() for r in traced}
            touched = runner.episode(t)
            if stats is not None:
                stats.record(t, touched, env)
            if metrics is not None:
                runner.record_metrics(t, metrics)
            if t + 1 in keep:
                kept[t + 1] = runner.snapshot()
            if sink is not None:
                _write_trace(sink[0], lay, t, runner.trace, runner.beliefs(),
                             getattr(env, "true_state", None))
            if progress is not None and ((t + 1) % stride == 0 or t + 1 == T):
                progress(t + 1, T)
    finally:
        if sink is not None and sink[1]:
            sink[0].close()
        if batch is None:
            env.close()
    runner.finish()
    regret = None if metrics is None or runner.measure is None else metrics.cumulative
    final_true = getattr(env, "true_state", None)
    final_true = None if final_true is None else np.asarray(final_true, dtype=np.int64).copy()
    if batch is None:
        return RunResult(layout=lay, command=c, scenario=sc, episodes=T,
                         replicas=replicas, seed=seed, options=opt, state=state, truth=truth,
                         trajectories=traj, final_true=final_true, cumulative_regret=regret,
                         snapshots=kept, engine=engine)
    return RunResult(layout=lay, command=c, scenario=None, episodes=T, replicas=replicas,
                     seed=seed, options=opt, state=state, truth=truth, trajectories=traj,
                     environment=f"batch environment {type(batch).__name__}",
                     final_true=final_true, cumulative_regret=regret, snapshots=kept,
                     engine=engine)


def _kinds(record: bool | Iterable[str]) -> tuple[str, ...]:
    """The kinds of trajectories to record, checked."""
    if record is True:
        return RECORDABLE
    if record is False or record is None:
        return ()
    if isinstance(record, str):
        record = [record]
    try:
        kinds = tuple(dict.fromkeys(record))
    except TypeError:
        raise OptionsError(f"record must be True, False or some of {', '.join(RECORDABLE)}, "
                           f"not {record!r}") from None
    for k in kinds:
        if k not in RECORDABLE:
            raise OptionsError(f"record: unknown kind {k!r} (known: {', '.join(RECORDABLE)})")
    return kinds


def _snapshots(snapshots: Sequence[int], T: int) -> set[int]:
    out = set()
    for k in snapshots:
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or not 1 <= k <= T:
            raise OptionsError(f"snapshots: {k!r} is not an episode count of the run (1..{T})")
        out.add(int(k))
    return out


def _batch_environment(env: object, replicas: int | None,
                       episodes: int | None) -> BatchEnvironment:
    """`env` checked to be a usable BatchEnvironment for the given arguments."""
    missing = [m for m in ("observe", "execute", "close") if not callable(getattr(env, m, None))]
    if missing or not hasattr(env, "replicas"):
        raise ScenarioError(f"scenario must be an hlsa.Scenario or a BatchEnvironment "
                            f"(replicas, observe, execute, close), not {type(env).__name__}")
    n = env.replicas  # type: ignore[attr-defined]
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise OptionsError(f"{type(env).__name__}.replicas must be a positive whole number, "
                           f"not {n!r}")
    if replicas is not None and replicas != n:
        raise OptionsError(f"replicas={replicas} but the batch environment "
                           f"{type(env).__name__} holds {n}")
    if episodes is None:
        raise OptionsError("episodes is required with a batch environment (a scenario gives "
                           "its own)")
    return env  # type: ignore[return-value]


def _true_reliability(env: BatchEnvironment, lay: Layout) -> np.ndarray | None:
    """The [S, A] true success probabilities a batch environment exposes, if any."""
    if isinstance(env, BatchSimulator):
        return env.scenario.reliability
    r = getattr(env, "reliability", None)
    if r is None:
        return None
    arr = np.asarray(r, dtype=np.float64)
    if arr.shape != (lay.n_states, lay.n_actions) or not np.isfinite(arr).all() \
            or (arr < 0).any() or (arr > 1).any():
        raise OptionsError(f"{type(env).__name__}.reliability must be the [states, actions] = "
                           f"[{lay.n_states}, {lay.n_actions}] true success probabilities in "
                           f"[0, 1], not an array of shape {arr.shape}")
    return arr


def _open_trace(trace: str | Path | IO[str]) -> tuple[IO[str], bool]:
    if isinstance(trace, str | Path):
        try:
            return open(trace, "w", encoding="utf-8"), True
        except OSError as exc:
            raise OptionsError(f"{trace}: cannot write the trace: {exc.strerror}") from None
    return trace, False


def _write_trace(out: IO[str], lay: Layout, t: int, rows: dict[int, TraceRow],
                 belief: np.ndarray, true: np.ndarray | None) -> None:
    for r, row in rows.items():
        out.write(json.dumps({
            "episode": t, "replica": r,
            "believed": lay.states[int(belief[r])],
            "true": None if true is None else lay.states[int(true[r])],
            "task": [lay.primitives[e] for e in row.task],
            "derivation": [lay.production_text[i] for i in row.derivation],
            "actions": [lay.actions[a] for a, _ in row.executions],
            "outcomes": [o for _, o in row.executions],
        }) + "\n")
