"""The built-in simulator: a scenario's environment, for one learner or a batch.

`Simulator` is one environment behind the small `Environment` interface
(`observe`, `execute`, `close`) that the ask/tell learner and other backends
share, with the `snapshot`/`restore` hooks that make a durable run resume
exactly. `BatchSimulator` answers a whole batch of replicas at once for the
vectorised engine. Both own their random stream (state transitions and
outcomes), separate from the learner's choices.

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> m = Machine.model_validate(EXAMPLE)
>>> sc = Scenario.parse('[scenario]\\nepisodes = 3\\n[reliability]\\n'
...                     'a1 = 1.0\\na2 = 0.0\\na3 = 1.0\\n', m)
>>> env = Simulator(sc, seed=0)
>>> env.observe(), env.execute("e2", "a2"), env.execute("e2", "a3"), env.observe()
('nominal', False, True, None)
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

import numpy as np

from ..errors import OptionsError, StoreError
from ..rng import generator_state, make_rng, set_generator_state
from .dependence import Dependence
from .scenario import Scenario

__all__ = ["BatchSimulator", "Simulator", "scenario_fingerprint"]

_SNAPSHOT_VERSION = 1


class _Dynamics:
    """True states of N replicas through the episodes, and what the environment reports."""

    def __init__(self, scenario: Scenario, replicas: int, rng: np.random.Generator) -> None:
        self.sc = scenario
        self.rng = rng
        self.episode = -1
        self.state = np.full(replicas, scenario.states.index(scenario.initial_state),
                             dtype=np.int64)
        self.uniform = True  # every replica in the same true state
        self._switch = {s.at: (scenario.states.index(s.to), s.observed)
                        for s in scenario.switches}
        self._cum = None
        if scenario.transitions is not None:
            cum = np.cumsum(scenario.transitions, axis=1)
            self._cum = cum[:, :-1].copy()

    def advance(self) -> np.ndarray:
        """Go to the next episode; reported state per replica (-1: nothing reported)."""
        self.episode += 1
        k, n = self.episode, self.state.shape[0]
        if k == 0:
            reported = self.state.copy()
        else:
            reported = np.full(n, -1, dtype=np.int64)
            if self._cum is not None:
                u = self.rng.random(n)
                new = (u[:, None] >= self._cum[self.state]).sum(axis=1)
                if self.sc.transitions_observed:
                    changed = new != self.state
                    reported[changed] = new[changed]
                self.state = new
                self.uniform = bool((new == new[0]).all())
        if k in self._switch:
            to, observed = self._switch[k]
            self.state[:] = to
            self.uniform = True
            reported[:] = to if observed else -1
        return reported


class Simulator:
    """One simulated environment for a scenario (the `Environment` interface)."""

    def __init__(self, scenario: Scenario, seed: int | np.random.Generator = 0) -> None:
        self.scenario = scenario
        self.rng = make_rng(seed)
        self._dyn = _Dynamics(scenario, 1, self.rng)
        self._actions = {a: (i, scenario.action_primitives[i])
                         for i, a in enumerate(scenario.actions)}
        self._scenario_sha256: str | None = None
        self._prims = list(dict.fromkeys(scenario.action_primitives))
        self._dep = Dependence(scenario) if scenario.dependent else None
        self._status = None if self._dep is None else self._dep.fresh(1)

    @property
    def episode(self) -> int:
        """Index of the current episode (-1 before the first `observe`)."""
        return self._dyn.episode

    @property
    def true_state(self) -> str:
        """The state the environment is really in."""
        return self.scenario.states[int(self._dyn.state[0])]

    def observe(self) -> str | None:
        """Start the next episode: apply state changes; the reported state, or None."""
        s = int(self._dyn.advance()[0])
        if self._dep is not None:
            self._status = self._dep.fresh(1)
        return None if s < 0 else self.scenario.states[s]

    def execute(self, primitive: str, action: str) -> bool:
        """Succeed with the action's true reliability in the current true state."""
        if self._dyn.episode < 0:
            raise OptionsError("call observe() to start an episode before execute()")
        try:
            a, prim = self._actions[action]
        except KeyError:
            raise OptionsError(f"scenario {self.scenario.name} has no action {action!r}") from None
        if prim != primitive:
            raise OptionsError(f"action {action} translates primitive task {prim}, "
                               f"not {primitive}")
        true = int(self._dyn.state[0])
        if self._dep is None:
            return bool(self.rng.random() < self.scenario.reliability[true, a])
        assert self._status is not None
        r = float(self._dep.reliability(np.array([a]), np.array([true]), self._status)[0])
        ok = bool(self.rng.random() < r)
        self._dep.record(self._status, np.array([self._prims.index(prim)]), np.array([ok]),
                         np.array([0]))
        return ok

    def close(self) -> None:
        """Nothing to release."""

    # -- durability (the optional snapshot/restore hooks of hlsa.backends) -------------

    def _fingerprint(self) -> str:
        if self._scenario_sha256 is None:
            self._scenario_sha256 = scenario_fingerprint(self.scenario)
        return self._scenario_sha256

    def snapshot(self) -> dict[str, Any]:
        """JSON-able state: the scenario's fingerprint, the episode, the true state, the
        switches still to come and the random generator, so that a restored simulator
        continues exactly where this one is."""
        dyn = self._dyn
        return {
            "simulator": _SNAPSHOT_VERSION,
            "scenario": self._fingerprint(),
            "episode": dyn.episode,
            "true_state": self.true_state,
            "pending_switches": [{"at": at, "to": self.scenario.states[to], "observed": obs}
                                 for at, (to, obs) in sorted(dyn._switch.items())
                                 if at > dyn.episode],
            "rng": generator_state(self.rng),
        }

    def restore(self, data: Any) -> None:
        """Continue from a `snapshot` (StoreError if it is malformed or of another scenario)."""
        def bad(why: str) -> StoreError:
            return StoreError(f"simulator snapshot: {why}")

        if not isinstance(data, dict) or data.get("simulator") != _SNAPSHOT_VERSION:
            raise bad("not a snapshot of hlsa.Simulator (version "
                      f"{_SNAPSHOT_VERSION})")
        if data.get("scenario") != self._fingerprint():
            raise bad(f"it was taken with another scenario than {self.scenario.name} (its "
                      "reliabilities, initial state, switches or transitions differ)")
        states = self.scenario.states
        episode, true, pending = data.get("episode"), data.get("true_state"), \
            data.get("pending_switches")
        if isinstance(episode, bool) or not isinstance(episode, int) or episode < -1:
            raise bad(f"bad episode {episode!r}")
        if true not in states:
            raise bad(f"unknown true state {true!r}")
        switches: dict[int, tuple[int, bool]] = {}
        if not isinstance(pending, list):
            raise bad("pending_switches must be a list")
        for sw in pending:
            if (not isinstance(sw, dict) or not isinstance(sw.get("at"), int)
                    or sw.get("to") not in states or not isinstance(sw.get("observed"), bool)):
                raise bad(f"bad pending switch {sw!r}")
            switches[sw["at"]] = (states.index(sw["to"]), sw["observed"])
        set_generator_state(self.rng, data.get("rng"))
        dyn = self._dyn
        dyn.episode = episode
        dyn.state[:] = states.index(true)
        dyn.uniform = True
        dyn._switch = switches


def scenario_fingerprint(scenario: Scenario) -> str:
    """sha256 of what a scenario simulates (everything but its name and episode count)."""
    data = scenario.to_dict()
    data["scenario"].pop("episodes", None)
    text = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


class BatchSimulator:
    """N simulated environments answered at once (actions and outcomes as arrays)."""

    def __init__(self, scenario: Scenario, replicas: int,
                 seed: int | np.random.Generator = 0) -> None:
        if isinstance(replicas, bool) or not isinstance(replicas, int) or replicas < 1:
            raise OptionsError(f"replicas must be a positive whole number, not {replicas!r}")
        self.scenario = scenario
        self.replicas = replicas
        self.rng = make_rng(seed)
        self._dyn = _Dynamics(scenario, replicas, self.rng)
        S, A = scenario.reliability.shape
        # column A is a padding 0: action -1 (not executed) never succeeds
        self._r = np.zeros((S, A + 1))
        self._r[:, :A] = scenario.reliability
        self._flat = self._r.ravel()
        #: dependent outcomes: the episode's status of every replica (see `Dependence`)
        self.dependence = Dependence(scenario) if scenario.dependent else None
        self._status = None if self.dependence is None else self.dependence.fresh(replicas)
        self._prim_of = np.array([list(dict.fromkeys(scenario.action_primitives)).index(p)
                                  for p in scenario.action_primitives], dtype=np.int64)

    @property
    def episode(self) -> int:
        """Index of the current episode (-1 before the first `observe`)."""
        return self._dyn.episode

    @property
    def true_state(self) -> np.ndarray:
        """[N] true state index of every replica."""
        return self._dyn.state

    @property
    def shared_state(self) -> int | None:
        """The true state when every replica is in the same one, else None."""
        return int(self._dyn.state[0]) if self._dyn.uniform else None

    def observe(self) -> np.ndarray:
        """Start the next episode; [N] reported state index per replica, -1 for none."""
        if self.dependence is not None:
            self._status = self.dependence.fresh(self.replicas)
        return self._dyn.advance()

    def execute(self, actions: np.ndarray, replicas: np.ndarray | None = None) -> np.ndarray:
        """Outcomes (bool) of flat action ids `actions` (-1: not executed, fails).

        `replicas` says which replicas the entries belong to (default: all, in order).
        """
        n = actions.shape[0]
        u = self.rng.random(n)
        if self.dependence is not None:
            assert self._status is not None
            pos = np.arange(n) if replicas is None else np.asarray(replicas)
            run = actions >= 0
            st = self._dyn.state[pos]
            r = np.zeros(n)
            r[run] = self.dependence.reliability(actions[run], st[run], self._status, pos[run])
            o = u < r
            self.dependence.record(self._status, self._prim_of[actions[run]], o[run], pos[run])
            return o
        shared = self.shared_state
        if shared is not None:
            r = self._r[shared].take(actions)
        else:
            st = self._dyn.state if replicas is None else self._dyn.state[replicas]
            r = self._flat.take(st * self._r.shape[1] + actions)
        return u < r

    def close(self) -> None:
        """Nothing to release."""
