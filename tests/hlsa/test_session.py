"""The single-learner loop: fault injection at every point of an episode.

A broken episode must leave the learner (state, belief, random generator) and
the database exactly as after the last completed episode; a retried episode
is the same episode, so a run with retried failures ends bit for bit where a
run without failures ends.
"""

from __future__ import annotations

import zlib
from pathlib import Path
from typing import Any

import hlsa
import numpy as np
import pytest
from hlsa import BackendError, EpisodeFailed, Learner, Store, run_session, seed_streams
from hlsa.backends import hook

from .conftest import act, machine, prod


def two_state_machine() -> hlsa.Machine:
    return machine(
        {"e1": [act("a1", 0.1), act("a2", 0.2)], "e2": [act("a3", 0.1), act("a4", 0.3)],
         "e3": [act("a5", 0.2)]},
        {"go": {"S": [prod("e1", "A"), prod("A")], "A": [prod("e2", "e3"), prod("e3", "e2")]}},
        states=("up", "down"))


class Flaky:
    """A deterministic environment: outcomes are a function of (episode, step, action), so
    a retried episode sees the same world; it fails where it is told to, once per entry
    (or `times` times)."""

    def __init__(self, fail: dict[tuple[str, int, int], int] | None = None, *,
                 reconnect_failures: int = 0, state_every: int = 7) -> None:
        self.fail = dict(fail or {})
        self.reconnect_failures = reconnect_failures
        self.state_every = state_every
        self.episode = -1
        self.step = 0
        self.reconnects = 0
        self.closed = False
        self.calls: list[str] = []

    def _maybe_fail(self, phase: str, k: int = 0) -> None:
        key = (phase, self.episode, k)
        if self.fail.get(key, 0) > 0:
            self.fail[key] -= 1
            raise BackendError(f"robot said no ({phase} {k})")

    def set_episode(self, index: int) -> None:
        self.episode, self.step = index, 0
        self.calls.append(f"set_episode {index}")
        self._maybe_fail("set_episode")

    def observe(self) -> str | None:
        self._maybe_fail("observe")
        if self.episode % self.state_every == 0:
            return "down" if (self.episode // self.state_every) % 2 else "up"
        return None

    def execute(self, primitive: str, action: str) -> bool:
        self._maybe_fail("execute", self.step)
        h = zlib.crc32(f"{self.episode}/{self.step}/{action}".encode())
        self.step += 1
        return h % 10 < (8 if action in ("a2", "a3") else 5)

    def end_episode(self, aborted: bool) -> None:
        self._maybe_fail("end_episode")

    def reconnect(self) -> None:
        self.reconnects += 1
        if self.reconnect_failures:
            self.reconnect_failures -= 1
            raise BackendError("no route to the robot")

    def close(self) -> None:
        self.closed = True


class NoReconnect:
    """An environment without the optional hooks."""

    def __init__(self, inner: Flaky) -> None:
        self.inner = inner

    def observe(self) -> str | None:
        self.inner.episode += 1
        self.inner.step = 0
        return self.inner.observe()

    def execute(self, primitive: str, action: str) -> bool:
        return self.inner.execute(primitive, action)

    def close(self) -> None:
        self.inner.closed = True


def fingerprint(learner: Learner) -> tuple[bytes, Any]:
    return learner.state.to_bytes(), learner.rng.bit_generator.state


def reference(m: hlsa.Machine, episodes: int, seed: int = 5) -> tuple[bytes, Any]:
    learner = Learner(m, seed=seed_streams(seed)[0])
    run_session(learner, Flaky(), episodes)
    return fingerprint(learner)


def db_content(path: Path) -> tuple[Any, ...]:
    with Store.read(path) as store:
        snap = store._snapshot()
        log = [(e.episode, e.believed, e.task, e.actions, e.outcomes) for e in store.log()]
    return snap, log


FAULTS = [
    ("set_episode", 0, "starting it (set_episode)", None),
    ("observe", 0, "observing the state", None),
    ("execute", 0, "executing action", 0),
    ("execute", 1, "executing action", 1),
    ("end_episode", 0, "ending it (end_episode)", None),
]


@pytest.mark.parametrize(("phase", "k", "doing", "step"), FAULTS)
def test_a_broken_episode_learns_nothing(tmp_path: Path, phase: str, k: int, doing: str,
                                         step: int | None) -> None:
    m = two_state_machine()
    db = tmp_path / "run.db"
    store = Store.open(db, m, seed=5, backend="flaky")
    learner = store.learner()
    env = Flaky({(phase, 6, k): 1})
    run_session(learner, env, 6, store=store)
    before, before_db = fingerprint(learner), db_content(db)
    belief = learner.belief
    with pytest.raises(EpisodeFailed) as info:
        run_session(learner, env, 3, store=store)
    err = info.value
    assert isinstance(err, BackendError)
    assert str(err).startswith(f"episode 6: {doing}")
    assert "robot said no" in str(err) and "nothing was learned" in str(err)
    assert err.episode == 6 and err.phase == phase.replace("set_episode", "start").replace(
        "end_episode", "end")
    if step is not None:
        assert err.primitive is not None and err.action is not None
        assert f"action {err.action} of primitive task {err.primitive}" in str(err)
    assert fingerprint(learner) == before and learner.belief == belief
    assert learner.open_episode is None
    assert db_content(db) == before_db and store.episodes == 6
    # the fault fired once: the run goes on and ends where a run without faults ends
    run_session(learner, env, 14, store=store)
    store.close()
    assert fingerprint(learner) == reference(m, 20)


def test_retries_reconnect_and_rerun_the_same_episode(tmp_path: Path) -> None:
    m = two_state_machine()
    faults = {("observe", 3, 0): 1, ("execute", 5, 1): 2, ("end_episode", 9, 0): 1,
              ("set_episode", 12, 0): 1}
    env = Flaky(faults)
    with Store.open(tmp_path / "a.db", m, seed=5, backend="flaky") as store:
        learner = store.learner()
        result = run_session(learner, env, 20, store=store, retries=2)
    assert result.completed == 20 and len(result.failures) == 5 and env.reconnects == 5
    assert result.failures[0].startswith("episode 3: observing the state")
    assert fingerprint(learner) == reference(m, 20)
    with Store.open(tmp_path / "b.db", m, seed=5, backend="flaky") as store:
        run_session(store.learner(), Flaky(), 20, store=store)
    assert db_content(tmp_path / "a.db") == db_content(tmp_path / "b.db")


def test_retries_run_out(tmp_path: Path) -> None:
    m = two_state_machine()
    env = Flaky({("execute", 4, 0): 3})
    learner = Learner(m, seed=seed_streams(5)[0])
    with pytest.raises(EpisodeFailed, match=r"episode 4: executing action .*"
                       r"\(3 attempts in a row\)") as info:
        run_session(learner, env, 10, retries=2)
    assert info.value.attempts == 3 and env.reconnects == 2
    assert learner.episodes == 4
    assert fingerprint(learner) == reference(m, 4)


def test_a_failing_reconnect_counts_as_a_failure() -> None:
    m = two_state_machine()
    env = Flaky({("observe", 2, 0): 1}, reconnect_failures=1)
    learner = Learner(m, seed=seed_streams(5)[0])
    run_session(learner, env, 5, retries=2)
    assert env.reconnects == 2 and fingerprint(learner) == reference(m, 5)
    env = Flaky({("observe", 2, 0): 1}, reconnect_failures=5)
    learner = Learner(m, seed=seed_streams(5)[0])
    with pytest.raises(EpisodeFailed, match="episode 2: reconnecting to the environment: "
                       "no route to the robot"):
        run_session(learner, env, 5, retries=1)
    assert fingerprint(learner) == reference(m, 2)


def test_without_a_reconnect_hook_the_environment_is_closed() -> None:
    m = two_state_machine()
    inner = Flaky({("execute", 3, 0): 1})
    env = NoReconnect(inner)
    assert hook(env, "reconnect") is None
    learner = Learner(m, seed=seed_streams(5)[0])
    with pytest.raises(EpisodeFailed, match="no reconnect\\(\\) hook"):
        run_session(learner, env, 10, retries=3)
    assert inner.closed and learner.episodes == 3


def test_retry_restores_the_environment_snapshot() -> None:
    m = two_state_machine()

    class Counting(Flaky):
        """Keeps its own episode counter: a retry must put it back."""

        def __init__(self, *a: Any, **k: Any) -> None:
            super().__init__(*a, **k)
            self.counter = 0
            self.restored: list[Any] = []

        def execute(self, primitive: str, action: str) -> bool:
            self.counter += 1
            return super().execute(primitive, action)

        def snapshot(self) -> dict[str, int]:
            return {"counter": self.counter}

        def restore(self, data: Any) -> None:
            self.restored.append(data)
            self.counter = data["counter"]

    env = Counting({("execute", 2, 1): 1})
    learner = Learner(m, seed=seed_streams(5)[0])
    run_session(learner, env, 4, retries=1)
    clean = Counting()
    run_session(Learner(m, seed=seed_streams(5)[0]), clean, 4)
    assert env.counter == clean.counter and len(env.restored) == 1


def test_other_exceptions_discard_and_propagate(tmp_path: Path) -> None:
    m = two_state_machine()

    class Buggy(Flaky):
        def execute(self, primitive: str, action: str) -> bool:
            if self.episode == 3 and self.step == 1:
                self.step += 1
                raise ZeroDivisionError("bug in the robot driver")
            return super().execute(primitive, action)

    store = Store.open(tmp_path / "x.db", m, seed=5, backend="flaky")
    learner = store.learner()
    env = Buggy()
    with pytest.raises(ZeroDivisionError):
        run_session(learner, env, 10, store=store)
    assert learner.episodes == 3 and store.episodes == 3
    assert fingerprint(learner) == reference(m, 3)
    store.close()


def test_bad_answers_are_backend_errors() -> None:
    m = two_state_machine()

    class Liar(Flaky):
        def execute(self, primitive: str, action: str) -> Any:
            return "yes"

    with pytest.raises(EpisodeFailed, match="execute\\(\\) answered 'yes', not True or False"):
        run_session(Learner(m), Liar(), 1)

    class Lost(Flaky):
        def observe(self) -> str:
            return "sideways"

    with pytest.raises(EpisodeFailed, match="reported the state 'sideways', which machine test "
                       "does not have \\(its states: up, down\\)"):
        run_session(Learner(m), Lost(), 1)


def test_interrupted_commit_rolls_the_learner_back(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    m = two_state_machine()
    store = Store.open(tmp_path / "c.db", m, seed=5, backend="flaky")
    learner = store.learner()
    env = Flaky()
    run_session(learner, env, 3, store=store)
    before = fingerprint(learner)
    real_commit = Store.commit

    def interrupted(self: Store, *a: Any, **k: Any) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(Store, "commit", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_session(learner, env, 1, store=store)
    assert fingerprint(learner) == before and store.episodes == 3

    def committed_then_interrupted(self: Store, *a: Any, **k: Any) -> None:
        real_commit(self, *a, **k)
        self._episodes -= 1  # as if interrupted before it counted the commit
        raise KeyboardInterrupt

    monkeypatch.setattr(Store, "commit", committed_then_interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_session(learner, env, 1, store=store)
    # the database holds episode 3: the learner keeps it too
    assert learner.episodes == 4 and store.episodes == 4
    monkeypatch.setattr(Store, "commit", real_commit)
    run_session(learner, env, 6, store=store)
    store.close()
    assert fingerprint(learner) == reference(m, 10)


def test_session_refuses_a_learner_behind_its_database(tmp_path: Path) -> None:
    m = two_state_machine()
    with Store.open(tmp_path / "d.db", m, seed=5, backend="flaky") as store:
        run_session(store.learner(), Flaky(), 2, store=store)
        with pytest.raises(hlsa.StoreError, match=r"resume it with store\.learner"):
            run_session(Learner(m), Flaky(), 1, store=store)


def test_progress_and_records() -> None:
    m = two_state_machine()
    seen: list[tuple[int, int]] = []
    records: list[int] = []
    result = run_session(Learner(m), Flaky(), 4, progress=lambda d, t: seen.append((d, t)),
                         on_record=lambda r: records.append(r.index), keep_records=False)
    assert seen == [(1, 4), (2, 4), (3, 4), (4, 4)] and records == [0, 1, 2, 3]
    assert result.records == [] and result.completed == 4
    with pytest.raises(hlsa.OptionsError, match="retries"):
        run_session(Learner(m), Flaky(), 1, retries=-1)


def test_discard_puts_back_belief_and_generator() -> None:
    m = two_state_machine()
    learner = Learner(m, seed=3)
    learner.run_episode(lambda e, a: True, state="down")
    before = fingerprint(learner)
    ep = learner.begin("up")
    first = (ep.task, ep.next())
    ep.discard()
    assert fingerprint(learner) == before and learner.belief == "down"
    assert learner.open_episode is None and ep.closed
    ep = learner.begin("up")
    assert (ep.task, ep.next()) == first
    ep.discard()
    with pytest.raises(hlsa.OptionsError, match="cannot discard it"):
        ep.discard()
    ep = learner.begin()
    while (step := ep.next()) is not None:
        ep.report(step.action != "a1")
    ep.end()
    with pytest.raises(hlsa.OptionsError, match="has ended: cannot discard it"):
        ep.discard()


def test_run_episode_discards_when_execute_raises() -> None:
    m = two_state_machine()
    learner = Learner(m, seed=3)
    before = fingerprint(learner)

    def broken(e: str, a: str) -> bool:
        raise BackendError("gone")

    with pytest.raises(BackendError):
        learner.run_episode(broken)
    assert fingerprint(learner) == before and learner.open_episode is None


def test_seed_streams_are_those_of_simulate() -> None:
    a, b = seed_streams(9)
    learn_seq, env_seq = np.random.SeedSequence(9).spawn(2)
    assert a.random() == np.random.Generator(np.random.PCG64(learn_seq)).random()
    assert b.random() == np.random.Generator(np.random.PCG64(env_seq)).random()
    with pytest.raises(hlsa.OptionsError):
        seed_streams(-1)
