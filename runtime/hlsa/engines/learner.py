"""The ask/tell API: one learner, driven by code that owns its loop (a robot).

`begin` an episode (optionally with the state the environment reports), ask
`next` for each primitive action to execute, `report` its success, and `end`
the episode to learn, exactly in the order docs/runtime.md gives (or `discard` it to
learn nothing, when the environment failed). This is the reference
implementation of the semantics: it applies every update one at a time and
renormalises each updated group (divides it by its sum) right away. `save`
and `load` keep a learner in a file; `hlsa.Store` keeps one in a database,
episode by episode.

With `on_failure = "abort"` the task stops at the first failure: the actions
not executed give no signal (no R or q update), but the derivation was
complete before the task ran, so every use of a conflicting nonterminal in it
still updates p.

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> learner = Learner(Machine.model_validate(EXAMPLE), seed=3)
>>> ep = learner.begin()
>>> ep.task
('e1', 'e1', 'e2')
>>> while (step := ep.next()) is not None:
...     ep.report(step.action != "a3")
>>> record = ep.end()
>>> [(x.action, x.success) for x in record.executions]
[('a1', True), ('a1', True), ('a3', False)]
>>> learner.action_probabilities()["e2"]
{'a2': 0.75, 'a3': 0.25}
>>> learner.production_probabilities()["S"]
{'S -> e1 S': 0.8125, 'S -> e2': 0.1875}
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from ..errors import DerivationLimitError, OptionsError, StoreRefusedError
from ..learning.estimates import action_cost, production_cost, tie_lambda
from ..learning.options import Options
from ..learning.state import LearningState
from ..model.layout import Layout
from ..model.machine import Machine
from ..rng import make_rng

if TYPE_CHECKING:
    from ..backends.base import Environment

__all__ = ["Episode", "EpisodeRecord", "Execution", "Learner", "Step"]




class Step(NamedTuple):
    """The next primitive task of the task and the action chosen to translate it."""

    primitive: str
    action: str


class Execution(NamedTuple):
    """One executed action and its outcome."""

    primitive: str
    action: str
    success: bool


@dataclass(slots=True)
class EpisodeRecord:
    """What happened in one episode and the estimates after learning from it."""

    index: int
    command: str
    state: str
    task: tuple[str, ...]
    derivation: tuple[str, ...]
    executions: tuple[Execution, ...]
    aborted: bool
    #: J of every action of the task's primitive tasks, after learning.
    action_costs: dict[str, float] = field(default_factory=dict)
    #: J of the productions of every conflicting subset used, after learning.
    production_costs: dict[str, dict[str, float]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready data."""
        return {
            "index": self.index, "command": self.command, "state": self.state,
            "task": list(self.task), "derivation": list(self.derivation),
            "executions": [{"primitive": x.primitive, "action": x.action, "success": x.success}
                           for x in self.executions],
            "aborted": self.aborted, "action_costs": dict(self.action_costs),
            "production_costs": {k: dict(v) for k, v in self.production_costs.items()},
        }


def _sample(weights: list[float], rows: range, u: float) -> int:
    """Row r of `rows` with u < w[r0]+...+w[r], the last taking the rest (as the vectorised
    engine does)."""
    c = 0.0
    last = rows.stop - 1
    for r in rows:
        if r == last:
            break
        c += weights[r]
        if u < c:
            return r
    return last


class Learner:
    """One HLSA learner for a machine's command, with its own state and random stream."""

    def __init__(self, machine: Machine | Layout, command: str | None = None,
                 options: Options | None = None, seed: int | np.random.Generator = 0,
                 state: LearningState | None = None) -> None:
        self.layout = Layout.of(machine)
        self.options = Options() if options is None else options
        if not isinstance(self.options, Options):
            raise OptionsError(f"options must be hlsa.Options, not {type(options).__name__}")
        self.command = self.layout.command_index(command)
        self.rng = make_rng(seed)
        if state is None:
            state = LearningState.initial(self.layout, 1)
        else:  # never learn from values that are not a learning state's
            state.check(self.layout)
            if state.n_replicas != 1:
                raise OptionsError(f"a Learner holds one replica; the state has "
                                   f"{state.n_replicas} (take one with state.replica(i))")
            found = state.problems(self.layout)
            if found:
                raise OptionsError("the learning state cannot be learned from: "
                                   + "; ".join(found))
        self.state = state
        self._open: Episode | None = None
        self._used = self.layout.used_primitives(self.command)

    # -- driving ------------------------------------------------------------------

    @property
    def belief(self) -> str:
        """The state the learner believes the environment is in."""
        return self.layout.states[int(self.state.belief[0])]

    @property
    def episodes(self) -> int:
        """Episodes learned so far (in all states)."""
        return int(self.state.episodes[:, 0].sum())

    def begin(self, state: str | None = None, *, command: str | None = None) -> Episode:
        """Open an episode: fix the believed state and derive the task.

        `state` is what the environment reports (None: keep the previous
        belief). `command` overrides the learner's command for this episode.
        """
        if self._open is not None:
            raise OptionsError(f"episode {self._open.index} is still open: end() it before "
                               f"beginning another")
        lay = self.layout
        belief = int(self.state.belief[0])
        s = belief if state is None else lay.state_index(state)
        c = self.command if command is None else lay.command_index(command)
        rng_state = self.rng.bit_generator.state  # for discard(): a retried episode is the same
        p = self.state.p[s, :, 0].tolist()
        limit = self.options.max_derivation
        derivation: list[int] = []
        x = lay.command_start[c]
        while x >= 0:
            if len(derivation) >= limit:
                raise DerivationLimitError(
                    f"command {lay.commands[c]}: the derivation of the task used more than "
                    f"{limit} productions (max_derivation); nothing was learned from it")
            prods = lay.nonterminal_productions[x]
            i = prods.start if len(prods) == 1 else _sample(p, prods, self.rng.random())
            derivation.append(i)
            x = lay.production_next_list[i]
        self.state.belief[0] = s
        ep = Episode(self, c, s, derivation)
        ep._before = (belief, rng_state)
        self._open = ep
        return ep

    def run_episode(self, execute: Callable[[str, str], bool],
                    state: str | None = None) -> EpisodeRecord:
        """One whole episode, with `execute(primitive, action) -> success`.

        If `execute` raises, the episode is discarded (nothing is learned from
        it) and the exception propagates.
        """
        ep = self.begin(state)
        try:
            while (step := ep.next()) is not None:
                ep.report(execute(step.primitive, step.action))
        except BaseException:
            ep.discard()
            raise
        return ep.end()

    def run(self, env: Environment, episodes: int) -> list[EpisodeRecord]:
        """`episodes` episodes against an environment (`observe`, then `execute` each action)."""
        return [self.run_episode(env.execute, env.observe()) for _ in range(episodes)]

    @property
    def open_episode(self) -> Episode | None:
        """The episode begun and not yet ended or discarded, if any."""
        return self._open

    # -- durability -----------------------------------------------------------------

    def save(self, path: str | Path) -> None:
        """Write the learner (state, random generator, machine hash, command, options) to
        one snapshot file, atomically: a crash leaves the old file or the new one.

        See `hlsa.engines.saved`; `Learner.load` reads it back.
        """
        from .saved import save_learner

        save_learner(self, path)

    @classmethod
    def load(cls, path: str | Path, machine: Machine | Layout, *, command: str | None = None,
             options: Options | None = None) -> Learner:
        """A learner from a `save`d file, validated against `machine` (its sha256) and,
        when given, `command` and `options` (StoreError says what differs)."""
        from .saved import read_learner

        layout, cmd, opts, state, rng, episodes = read_learner(path, machine, command=command,
                                                               options=options)
        learner = cls(layout, cmd, opts, seed=rng, state=state)
        if learner.episodes != episodes:
            raise StoreRefusedError(f"{path}: corrupt saved learner (episode count differs)")
        return learner

    # -- what it knows --------------------------------------------------------------

    def _s(self, state: str | None) -> int:
        return int(self.state.belief[0]) if state is None else self.layout.state_index(state)

    def production_probabilities(self, state: str | None = None) -> dict[str, dict[str, float]]:
        """p of every subset reachable in the command, per nonterminal (default: believed state)."""
        s, lay = self._s(state), self.layout
        return {lay.nonterminals[x]: {lay.production_text[i]: float(self.state.p[s, i, 0])
                                      for i in lay.nonterminal_productions[x]}
                for x in lay.reachable(self.command)}

    def action_probabilities(self, state: str | None = None) -> dict[str, dict[str, float]]:
        """q of every primitive the command uses."""
        s, lay = self._s(state), self.layout
        return {lay.primitives[e]: {lay.actions[a]: float(self.state.q[s, a, 0])
                                    for a in lay.primitive_actions[e]}
                for e in lay.used_primitives(self.command)}

    def reliabilities(self, state: str | None = None) -> dict[str, float]:
        """R of every action of the primitives the command uses."""
        s, lay = self._s(state), self.layout
        return {lay.actions[a]: float(self.state.R[s, a, 0])
                for e in lay.used_primitives(self.command) for a in lay.primitive_actions[e]}

    def action_costs(self, state: str | None = None) -> dict[str, float]:
        """J of every action of the primitives the command uses."""
        R = self.state.R[self._s(state), :, 0].tolist()
        return _action_costs(self.layout, R, self._used)

    def production_costs(self, state: str | None = None) -> dict[str, dict[str, float]]:
        """J of every production reachable in the command, per nonterminal."""
        s = self._s(state)
        R, q = self.state.R[s, :, 0].tolist(), self.state.q[s, :, 0].tolist()
        return _production_costs(self.layout, R, q, self.options,
                                 self.layout.reachable(self.command))


def _action_costs(lay: Layout, R: list[float], prims: Iterable[int]) -> dict[str, float]:
    return {lay.actions[a]: action_cost(lay, R, a)
            for e in prims for a in lay.primitive_actions[e]}


def _production_costs(lay: Layout, R: list[float], q: list[float], options: Options,
                      nts: Iterable[int]) -> dict[str, dict[str, float]]:
    cache: dict[int, tuple[float, float]] = {}
    return {lay.nonterminals[x]: {
        lay.production_text[i]: production_cost(lay, R, q, i, options.propagation, cache)
        for i in lay.nonterminal_productions[x]} for x in nts}


class Episode:
    """An open episode: ask `next`, `report` each outcome, then `end` to learn."""

    def __init__(self, learner: Learner, command: int, s: int, derivation: list[int]) -> None:
        lay = learner.layout
        self._learner = learner
        self._command = command
        self._s = s
        self._derivation = derivation
        self._task = [e for i in derivation for e in lay.production_terminals[i]]
        self._pos = 0
        self._pending: int | None = None
        self._executions: list[tuple[int, int, bool]] = []
        self._aborted = False
        self._closed = False
        self._q: list[float] | None = None
        #: belief and random generator state before `begin`, put back by `discard`
        self._before: tuple[int, Mapping[str, Any]] | None = None
        self.index = learner.episodes

    @property
    def state(self) -> str:
        """The believed state, fixed for the episode."""
        return self._learner.layout.states[self._s]

    @property
    def task(self) -> tuple[str, ...]:
        """The derived task: primitive task names in order."""
        return tuple(self._learner.layout.primitives[e] for e in self._task)

    @property
    def derivation(self) -> tuple[str, ...]:
        """The productions used, in order."""
        return tuple(self._learner.layout.production_text[i] for i in self._derivation)

    @property
    def done(self) -> bool:
        """True when every primitive task was applied, or the task was aborted."""
        return self._aborted or self._pos == len(self._task)

    @property
    def aborted(self) -> bool:
        """True when the task was stopped at a failure (`on_failure = "abort"`)."""
        return self._aborted

    @property
    def closed(self) -> bool:
        """True once the episode was ended (learned from) or discarded."""
        return self._closed

    def discard(self) -> None:
        """Close the episode without learning anything from it (e.g. the environment failed).

        The learning state is left exactly as before `begin`, believed state
        included, and the learner's random generator is put back to its state
        at `begin`, so that running the episode again derives the same task and
        picks the same actions. A new episode can then begin.
        """
        self._check_open("discard it")
        learner = self._learner
        if self._before is not None:
            belief, rng_state = self._before
            learner.state.belief[0] = belief
            learner.rng.bit_generator.state = rng_state
        self._closed = True
        self._pending = None
        if learner._open is self:
            learner._open = None

    def _check_open(self, what: str) -> None:
        if self._closed:
            raise OptionsError(f"episode {self.index} has ended: cannot {what}")

    def next(self) -> Step | None:
        """The next primitive task with its chosen action, or None when the task is done."""
        self._check_open("ask for the next action")
        if self._pending is not None:
            raise OptionsError(f"report the outcome of {self._step_text()} before asking for "
                               f"the next action")
        if self.done:
            return None
        lay, st = self._learner.layout, self._learner.state
        e = self._task[self._pos]
        acts = lay.primitive_actions[e]
        if len(acts) == 1:
            self._pending = acts.start
        else:
            if self._q is None:
                self._q = st.q[self._s, :, 0].tolist()
            self._pending = _sample(self._q, acts, self._learner.rng.random())
        return Step(lay.primitives[e], lay.actions[self._pending])

    def _step_text(self) -> str:
        lay = self._learner.layout
        a = self._pending if self._pending is not None else 0
        return f"{lay.primitives[lay.action_primitive[a]]}/{lay.actions[a]}"

    def report(self, success: bool) -> None:
        """The outcome of the pending action: True for success, False for failure."""
        self._check_open("report an outcome")
        if self._pending is None:
            raise OptionsError("no action is pending: call next() before report()")
        if not isinstance(success, bool | np.bool_):
            raise OptionsError(f"the outcome of {self._step_text()} must be True or False, "
                               f"not {success!r}")
        e = self._task[self._pos]
        self._executions.append((e, self._pending, bool(success)))
        self._pending = None
        self._pos += 1
        if not success and self._learner.options.on_failure == "abort":
            self._aborted = True

    def end(self) -> EpisodeRecord:
        """Learn from the episode (docs/runtime.md, step 4: a then b then c) and close it."""
        self._check_open("end it again")
        if self._pending is not None:
            raise OptionsError(f"the outcome of {self._step_text()} was not reported")
        if not self.done:
            raise OptionsError(f"the task is not done: {self._pos} of {len(self._task)} "
                               f"primitive tasks applied; call next() until it returns None")
        learner = self._learner
        lay, st, opt, s = learner.layout, learner.state, learner.options, self._s
        # the believed state's slice as Python floats (same IEEE arithmetic, no call overhead)
        R, W_R = st.R[s, :, 0].tolist(), st.W_R[s, :, 0].tolist()
        q, W_q = st.q[s, :, 0].tolist(), st.W_q[s, :, 0].tolist()
        p, W_p = st.p[s, :, 0].tolist(), st.W_p[s, :, 0].tolist()
        # a. every execution's reliability update, in execution order
        ex, ok = st.executions[s, :, 0].tolist(), st.successes[s, :, 0].tolist()
        for _e, a, o in self._executions:
            W_R[a] = opt.f_R * W_R[a] + 1.0
            R[a] += (float(o) - R[a]) / W_R[a]
            ex[a] += 1
            ok[a] += o
        # b. every execution of a multi-action primitive: lambda from argmin J (after a)
        lambdas: dict[int, list[float]] = {}
        for e, _a, _o in self._executions:
            acts = lay.primitive_actions[e]
            if len(acts) == 1:
                continue
            if e not in lambdas:
                lambdas[e] = tie_lambda([action_cost(lay, R, a) for a in acts])
            W_q[e] = opt.f_q * W_q[e] + 1.0
            _update(q, acts, lambdas[e], W_q[e])
        # c. every use of a conflicting nonterminal: lambda from argmin J (after a and b)
        cache: dict[int, tuple[float, float]] = {}
        plam: dict[int, list[float]] = {}
        pcost: dict[str, dict[str, float]] = {}  # J of the used subsets (final: p is not read)
        uses = st.uses[s, :, 0].tolist()
        for i in self._derivation:
            uses[i] += 1
            x = lay.production_nonterminal_list[i]
            prods = lay.nonterminal_productions[x]
            if len(prods) == 1:
                continue
            if x not in plam:
                costs = [production_cost(lay, R, q, j, opt.propagation, cache) for j in prods]
                plam[x] = tie_lambda(costs)
                pcost[lay.nonterminals[x]] = {lay.production_text[j]: c
                                              for j, c in zip(prods, costs, strict=True)}
            W_p[x] = opt.f_p * W_p[x] + 1.0
            _update(p, prods, plam[x], W_p[x])
        st.R[s, :, 0], st.W_R[s, :, 0] = R, W_R
        st.q[s, :, 0], st.W_q[s, :, 0] = q, W_q
        st.p[s, :, 0], st.W_p[s, :, 0] = p, W_p
        st.executions[s, :, 0], st.successes[s, :, 0], st.uses[s, :, 0] = ex, ok, uses
        st.episodes[s, 0] += 1
        self._closed = True
        learner._open = None
        return EpisodeRecord(
            index=self.index,
            command=lay.commands[self._command],
            state=lay.states[s],
            task=self.task,
            derivation=self.derivation,
            executions=tuple(Execution(lay.primitives[e], lay.actions[a], o)
                             for e, a, o in self._executions),
            aborted=self._aborted,
            action_costs=_action_costs(lay, R, dict.fromkeys(self._task)),
            production_costs=pcost,
        )


def _update(prob: list[float], rows: range, lam: list[float], w: float) -> None:
    """One Nikolic-Fu update `p <- p + (lambda - p)/W` of a group, then renormalise it."""
    for lk, r in zip(lam, rows, strict=True):
        prob[r] += (lk - prob[r]) / w
    total = prob[rows.start]
    for r in rows[1:]:
        total += prob[r]
    for r in rows:
        prob[r] /= total
