"""The single-learner run loop: one learner against one environment, episode by episode.

`run_session` drives a `Learner` against an `Environment` (any backend) in
the order of docs/runtime.md, using the environment's optional hooks
(`set_episode`, `end_episode`, `snapshot`, `restore`, `reconnect`; see
`hlsa.backends.base`), and with a `Store` commits every completed episode.

An episode is all or nothing. When anything fails during it (the
environment raising `BackendError`, a Ctrl-C, a full disk at the commit),
nothing is learned from it: the learning state, the believed state and the
learner's random generator are put back exactly as they were after the last
completed episode (and the database still holds exactly the completed
episodes), so a retried or resumed episode is the same episode. A
`BackendError` stops the run with an `EpisodeFailed` naming the episode, the
primitive and action being executed and what went wrong; with `retries=N`
the loop instead calls the environment's `reconnect()` (then `restore()`s the
snapshot of the last completed episode, when the environment has both hooks)
and runs the same episode again, up to N failures in a row.

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> from hlsa.simulation.scenario import Scenario
>>> from hlsa.simulation.simulator import Simulator
>>> m = Machine.model_validate(EXAMPLE)
>>> sc = Scenario.parse('[scenario]\\nepisodes = 50\\n[reliability]\\n'
...                     'a1 = 0.2\\na2 = 0.5\\na3 = 0.9\\n', m)
>>> learner_rng, env_rng = seed_streams(7)
>>> result = run_session(Learner(m, seed=learner_rng), Simulator(sc, env_rng), 50)
>>> result.completed, result.learner.episodes
(50, 50)
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..backends.base import Environment, hook
from ..engines.learner import EpisodeRecord, Learner
from ..errors import BackendError, OptionsError, StoreError
from ..learning.state import LearningState
from ..rng import seed_streams

if TYPE_CHECKING:
    from .store import Store

__all__ = ["EpisodeFailed", "SessionResult", "run_session", "seed_streams"]

Progress = Callable[[int, int], None]
OnRecord = Callable[[EpisodeRecord], None]
OnRetry = Callable[["EpisodeFailed"], None]




class EpisodeFailed(BackendError):
    """An episode that its environment broke; nothing was learned from it.

    The message names the episode, what was being done (and the primitive
    and action, when executing one) and what went wrong.
    """

    def __init__(self, message: str, *, episode: int, phase: str, primitive: str | None,
                 action: str | None, attempts: int, reason: str) -> None:
        super().__init__(message)
        self.episode = episode
        self.phase = phase
        self.primitive = primitive
        self.action = action
        self.attempts = attempts
        self.reason = reason


@dataclass
class SessionResult:
    """What `run_session` did."""

    learner: Learner
    #: Records of the episodes completed in this call (empty with keep_records=False).
    records: list[EpisodeRecord] = field(default_factory=list)
    #: Episodes completed in this call.
    completed: int = 0
    #: Messages of the failures that were retried (each followed by a reconnect).
    failures: list[str] = field(default_factory=list)


@dataclass
class _Where:
    phase: str = "start"
    primitive: str | None = None
    action: str | None = None

    def at(self, phase: str, primitive: str | None = None, action: str | None = None) -> None:
        self.phase, self.primitive, self.action = phase, primitive, action


_DOING = {
    "start": "starting it (set_episode)",
    "observe": "observing the state",
    "derive": "deriving the task",
    "end": "ending it (end_episode)",
    "snapshot": "taking the environment's snapshot",
    "reconnect": "reconnecting to the environment",
    "restore": "restoring the environment's snapshot after reconnecting",
}


#: Where a backend's own message says it was (`episode 12, step 3 (e3/a31)`), after its label.
_PLACE = re.compile(r"(?:^|(?<=: ))episode (\d+)(?:, step (\d+) \([^)]*\))?(?:, ending it)?"
                    r"(?:: |$)")


def _message(index: int, where: _Where, reason: str, attempts: int) -> str:
    """`episode 12, step 3: executing action a31 of primitive task e3: <reason>; ...`, with the
    place named once (the backend's own `episode 12, step 3 (e3/a31)` is taken out)."""
    if where.phase == "execute":
        doing = f"executing action {where.action} of primitive task {where.primitive}"
    else:
        doing = _DOING.get(where.phase, where.phase)
    step = ""

    def own_place(m: re.Match[str]) -> str:
        nonlocal step
        if int(m.group(1)) != index:
            return m.group(0)
        if m.group(2) is not None:
            step = f", step {m.group(2)}"
        return ""

    reason = _PLACE.sub(own_place, reason, count=1).rstrip(": ") or "failed"
    tries = f" ({attempts} attempts in a row)" if attempts > 1 else ""
    return f"episode {index}{step}: {doing}: {reason}; nothing was learned from it{tries}"


def run_session(learner: Learner, env: Environment, episodes: int, *,
                store: Store | None = None, retries: int = 0, progress: Progress | None = None,
                on_record: OnRecord | None = None, on_retry: OnRetry | None = None,
                keep_records: bool = True) -> SessionResult:
    """Run `episodes` more episodes of `learner` against `env` (see the module docstring).

    - `store`: commit each completed episode to this database (the learner
      must be at its last episode, e.g. `store.learner()`).
    - `retries`: failures of the environment in a row that are retried.
    - `progress(done, total)` and `on_record(record)`: after each episode;
      `on_retry(error)`: after a failure that will be retried, before reconnecting.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 0:
        raise OptionsError(f"episodes must be a whole number >= 0, not {episodes!r}")
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise OptionsError(f"retries must be a whole number >= 0, not {retries!r}")
    if learner.open_episode is not None:
        raise OptionsError(f"episode {learner.open_episode.index} is open: end() or discard() "
                           f"it first")
    if store is not None and store.episodes != learner.episodes:
        raise StoreError(f"{store.path} holds {store.episodes} episodes but the learner has "
                         f"learned {learner.episodes}: resume it with store.learner()")
    restore = hook(env, "restore")
    # the environment's snapshot is wanted for the database, and for retries (what a
    # retried episode starts from: the environment as after the last completed episode)
    take_snapshot = hook(env, "snapshot") if store is not None or (restore and retries) \
        else None
    last_snapshot = take_snapshot() if (take_snapshot and restore and retries) else None
    result = SessionResult(learner)
    streak = 0
    reconnect_first = False
    while result.completed < episodes:
        index = learner.episodes
        mark_state = learner.state.copy()
        mark_rng = learner.rng.bit_generator.state
        where = _Where()
        done: list[EpisodeRecord] = []
        try:
            if reconnect_first:
                where.at("reconnect")
                hook(env, "reconnect")()
                if last_snapshot is not None and restore is not None:
                    where.at("restore")
                    restore(last_snapshot)
                reconnect_first = False
            snap = _episode(learner, env, index, where, store, take_snapshot, done)
        except BackendError as exc:
            _roll_back(learner, mark_state, mark_rng, store, done)
            streak += 1
            reason = str(exc)
            message = _message(index, where, reason, streak)
            failed = EpisodeFailed(message, episode=index, phase=where.phase,
                                   primitive=where.primitive, action=where.action,
                                   attempts=streak, reason=reason)
            if streak > retries:
                raise failed from exc
            if hook(env, "reconnect") is None:
                env.close()
                raise EpisodeFailed(message + "; it cannot be retried: the environment has no "
                                    "reconnect() hook", episode=index, phase=where.phase,
                                    primitive=where.primitive, action=where.action,
                                    attempts=streak, reason=reason) from exc
            result.failures.append(message)
            if on_retry is not None:
                on_retry(failed)
            reconnect_first = True
            continue
        except BaseException:
            _roll_back(learner, mark_state, mark_rng, store, done)
            raise
        streak = 0
        if restore is not None and retries:
            last_snapshot = snap
        record = done[0]
        result.completed += 1
        if keep_records:
            result.records.append(record)
        if on_record is not None:
            on_record(record)
        if progress is not None:
            progress(result.completed, episodes)
    return result


def _episode(learner: Learner, env: Environment, index: int, where: _Where,
             store: Store | None, take_snapshot: Callable[[], Any] | None,
             done: list[EpisodeRecord]) -> Any:
    """One attempt at episode `index`; appends its record to `done` once it is complete
    (learned, and committed when there is a store). Returns the environment's snapshot."""
    t0 = time.perf_counter()
    set_episode = hook(env, "set_episode")
    if set_episode is not None:
        set_episode(index)
    where.at("observe")
    reported = env.observe()
    lay = learner.layout
    if reported is not None and (not isinstance(reported, str) or reported not in lay.states):
        raise BackendError(f"the environment reported the state {reported!r}, which machine "
                           f"{lay.machine.name} does not have (its states: "
                           f"{', '.join(lay.states)})")
    true = getattr(env, "true_state", None)
    true = true if isinstance(true, str) else None
    where.at("derive")
    ep = learner.begin(reported)
    while (step := ep.next()) is not None:
        where.at("execute", step.primitive, step.action)
        ok = env.execute(step.primitive, step.action)
        if not isinstance(ok, bool | np.bool_):
            raise BackendError(f"execute() answered {ok!r}, not True or False")
        ep.report(bool(ok))
    end_episode = hook(env, "end_episode")
    if end_episode is not None:
        where.at("end")
        end_episode(ep.aborted)
    snap = None
    if take_snapshot is not None:
        where.at("snapshot")
        snap = take_snapshot()
    where.at("learn")
    record = ep.end()
    if store is not None:
        where.at("commit")
        store.commit(learner, record, env_snapshot=snap, reported=reported, true_state=true,
                     wall_time=time.perf_counter() - t0)
    done.append(record)
    return snap


def _roll_back(learner: Learner, state: LearningState, rng_state: Mapping[str, Any],
               store: Store | None, done: list[EpisodeRecord]) -> None:
    """Forget an episode that did not complete: state, belief and generator as before it."""
    if done:
        return
    if store is not None and learner.episodes > int(state.episodes.sum()):
        try:
            if store.refresh() == learner.episodes:
                return  # interrupted right after the commit: the database holds it
        except StoreError:
            pass
    ep = learner.open_episode
    if ep is not None:
        if ep.closed:  # interrupted inside end(), after it closed the episode
            learner._open = None
        else:
            ep.discard()
    for name, a in learner.state.arrays().items():
        a[...] = getattr(state, name)
    learner.rng.bit_generator.state = rng_state
