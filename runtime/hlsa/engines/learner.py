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
from ..learning.detectors import DETECTORS
from ..learning.estimates import action_cost, primitive_estimate, production_cost, tie_lambda
from ..learning.options import Options
from ..learning.schemes import SCHEMES, EstimatorScheme, RewardScheme, action_reward, reward_bounds
from ..learning.state import LearningState
from ..learning.valuation import Hulls, task_value
from ..learning.valuations import VALUATIONS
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
        #: the scheme, valuation and change detector the options name
        self.scheme = SCHEMES.of(self.options)
        self.valuation = VALUATIONS.of(self.options)
        self.detector = DETECTORS.of(self.options)
        given = state is not None
        if state is None:
            state = LearningState.initial(self.layout, 1,
                                          compact=self.options.precision == "compact")
        elif state.precision != self.options.precision:
            raise OptionsError(f"the learning state's precision is {state.precision}, the "
                               f"options' {self.options.precision}")
        if self.detector.active:
            state = state.with_detector()
        state.check(self.layout)
        if state.n_replicas != 1:
            raise OptionsError(f"a Learner holds one replica; the state has {state.n_replicas} "
                               f"(take one with state.replica(i))")
        if given:  # never learn from values that are not a learning state's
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
        theta = self._sample_theta(s) if self.scheme.samples else None
        chooser = None if theta is None else _SampledChoice(self, c, s, theta)
        derivation: list[int] = []
        x = lay.command_start[c]
        while x >= 0:
            if len(derivation) >= limit:
                raise DerivationLimitError(
                    f"command {lay.commands[c]}: the derivation of the task used more than "
                    f"{limit} productions (max_derivation); nothing was learned from it")
            prods = lay.nonterminal_productions[x]
            if len(prods) == 1:
                i = prods.start
            elif chooser is not None:
                i = chooser.production(x, derivation)
            else:
                i = _sample(p, prods, self.rng.random())
            derivation.append(i)
            x = lay.production_next_list[i]
        self.state.belief[0] = s
        ep = Episode(self, c, s, derivation)
        ep._theta = theta
        ep._before = (belief, rng_state)
        self._open = ep
        return ep

    def _sample_theta(self, s: int) -> list[float]:
        """A sampling scheme's reliabilities of every action of state s for one episode,
        drawn from the estimates R and their weights W."""
        R, W = self.state.R[s, :, 0], self.state.W_R[s, :, 0]
        return self.scheme.draw(self.rng, R, W).tolist()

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

        See `hlsa.learning.saved`; `Learner.load` reads it back.
        """
        from ..learning.saved import save_learner

        save_learner(self, path)

    @classmethod
    def load(cls, path: str | Path, machine: Machine | Layout, *, command: str | None = None,
             options: Options | None = None) -> Learner:
        """A learner from a `save`d file, validated against `machine` (its sha256) and,
        when given, `command` and `options` (StoreError says what differs)."""
        from ..learning.saved import read_learner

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
        #: a sampling scheme's reliabilities for this episode (None for the other schemes)
        self._theta: list[float] | None = None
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
        elif self._theta is not None:
            self._pending = _least_sampled(lay, self._theta, acts)
        else:
            if self._q is None:
                self._q = st.q[self._s, :, 0].tolist()
            self._pending = _sample(self._q, acts, self._learner.rng.random())
        return Step(lay.primitives[e], lay.actions[self._pending])

    def _learn_productions(self, R: list[float], q: list[float], p: list[float],
                           W_p: list[float]) -> dict[str, dict[str, float]]:
        """Step c: every use of a conflicting nonterminal in the derivation, in order, by the
        scheme and the valuation (estimates after steps a and b); the J of the productions
        of every subset used (at its first use)."""
        learner = self._learner
        lay, opt, scheme = learner.layout, learner.options, learner.scheme
        by_task = learner.valuation.whole_task
        cache: dict[int, tuple[float, float]] = {}
        values = {e: primitive_estimate(lay, R, q, e, opt.propagation)
                  for e in lay.used_primitives(self._command)}
        hulls = Hulls(lay, self._command, values) if by_task else None
        rewarded = isinstance(scheme, RewardScheme)
        bounds = reward_bounds(lay, self._command, by_task) if rewarded else {}
        realized = self._realized() if rewarded else []
        pcost: dict[str, dict[str, float]] = {}
        local: dict[int, list[float]] = {}
        for k, i in enumerate(self._derivation):
            x = lay.production_nonterminal_list[i]
            prods = lay.nonterminal_productions[x]
            if len(prods) == 1:
                continue
            if hulls is not None:
                costs = hulls.alternatives(x, *_prefix(lay, self._derivation[:k], values))
            else:
                if x not in local:
                    local[x] = [production_cost(lay, R, q, j, opt.propagation, cache)
                                for j in prods]
                costs = local[x]
            name = lay.nonterminals[x]
            if name not in pcost:
                pcost[name] = {lay.production_text[j]: c
                               for j, c in zip(prods, costs, strict=True)}
            W_p[x] = opt.f_p * W_p[x] + 1.0
            if isinstance(scheme, EstimatorScheme):
                scheme.update(p, prods, tie_lambda(costs), W_p[x])
            else:
                assert isinstance(scheme, RewardScheme)
                J = realized[-1] if by_task else realized[k]
                if J is not None:
                    beta = max(0.0, 1.0 - J / bounds[x])
                    scheme.update(p, prods, i - prods.start, beta)
        return pcost

    def _realized(self) -> list[float | None]:
        """The realized J of each production of the derivation by its own terminals (None
        where some were not executed), and last that of the whole task."""
        lay = self._learner.layout
        null = (1.0 - lay.null_reliability) + lay.rho * lay.null_cost
        out: list[float | None] = []
        pos = 0
        ok_all, cost_all = True, 0.0
        for i in self._derivation:
            terms = lay.production_terminals[i]
            if not terms:
                out.append(null)
                continue
            done = self._executions[pos:pos + len(terms)]
            pos += len(terms)
            if len(done) < len(terms):
                out.append(None)
            else:
                ok = all(o for _e, _a, o in done)
                out.append((1.0 - float(ok)) + lay.rho * sum(lay.cost_list[a]
                                                            for _e, a, _o in done))
        for _e, a, o in self._executions:
            ok_all = ok_all and o
            cost_all += lay.cost_list[a]
        if not self._task:
            out.append(null)
        else:
            out.append((1.0 - float(ok_all)) + lay.rho * cost_all)
        return out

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
        scheme, detector = learner.scheme, learner.detector
        # the believed state's slice as Python floats (same IEEE arithmetic, no call overhead)
        R, W_R = st.R[s, :, 0].tolist(), st.W_R[s, :, 0].tolist()
        q, W_q = st.q[s, :, 0].tolist(), st.W_q[s, :, 0].tolist()
        p, W_p = st.p[s, :, 0].tolist(), st.W_p[s, :, 0].tolist()
        # a. every execution's reliability update, in execution order (and the detector)
        ex, ok = st.executions[s, :, 0].tolist(), st.successes[s, :, 0].tolist()
        fired: list[int] = []
        for _e, a, o in self._executions:
            W_R[a] = opt.f_R * W_R[a] + 1.0
            R[a] += (float(o) - R[a]) / W_R[a]
            ex[a] += 1
            ok[a] += o
            if detector.active:
                assert st.detector is not None
                if detector.update(st.detector[:, s, a:a + 1, 0], np.array([o]))[0]:
                    fired.append(a)
        # b. every execution of a multi-action primitive, by the scheme
        lambdas: dict[int, list[float]] = {}
        for e, a, o in self._executions:
            acts = lay.primitive_actions[e]
            if len(acts) == 1:
                continue
            W_q[e] = opt.f_q * W_q[e] + 1.0
            if isinstance(scheme, EstimatorScheme):
                if e not in lambdas:
                    lambdas[e] = tie_lambda([action_cost(lay, R, b) for b in acts])
                scheme.update(q, acts, lambdas[e], W_q[e])
            else:
                assert isinstance(scheme, RewardScheme)
                scheme.update(q, acts, a - acts.start, action_reward(lay, a, o))
        # c. every use of a conflicting nonterminal, by the scheme and the valuation
        pcost = self._learn_productions(R, q, p, W_p)
        uses = st.uses[s, :, 0].tolist()
        for i in self._derivation:
            uses[i] += 1
        st.R[s, :, 0], st.W_R[s, :, 0] = R, W_R
        st.q[s, :, 0], st.W_q[s, :, 0] = q, W_q
        st.p[s, :, 0], st.W_p[s, :, 0] = p, W_p
        st.executions[s, :, 0], st.successes[s, :, 0], st.uses[s, :, 0] = ex, ok, uses
        st.episodes[s, 0] += 1
        for a in fired:                         # d. restart what the detector says changed
            restart(lay, self._command, st, s, a, 0)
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


def _least_sampled(lay: Layout, theta: list[float], acts: range) -> int:
    """The action of least sampled J = 1 - theta + rho*C (the first on a tie)."""
    return min(acts, key=lambda a: ((1.0 - theta[a]) + lay.rho * lay.cost_list[a], a))


class _SampledChoice:
    """A sampling scheme's choices of productions: the least J under the sampled
    reliabilities."""

    def __init__(self, learner: Learner, command: int, s: int, theta: list[float]) -> None:
        lay = learner.layout
        self.lay, self.theta, self.options = lay, theta, learner.options
        # each primitive's R and C under the sample: those of its action of least sampled J
        self.values = {e: (theta[a], lay.cost_list[a]) for e in lay.used_primitives(command)
                       for a in [_least_sampled(lay, theta, lay.primitive_actions[e])]}
        self.hulls = Hulls(lay, command, self.values) if learner.valuation.whole_task else None

    def production(self, x: int, derivation: list[int]) -> int:
        lay = self.lay
        prods = lay.nonterminal_productions[x]
        if self.hulls is None:
            costs = [task_value(lay, lay.production_terminals[i], self.values) for i in prods]
        else:
            R_pre, C_pre, empty = _prefix(lay, derivation, self.values)
            costs = self.hulls.alternatives(x, R_pre, C_pre, empty)
        return prods.start + min(range(len(costs)), key=lambda k: (costs[k], k))


def _prefix(lay: Layout, derivation: Iterable[int], values: Mapping[int, tuple[float, float]]
            ) -> tuple[float, float, bool]:
    """R (product, in order), C (sum) of the terminals of a derivation so far; and whether
    it has none."""
    R, C, empty = 1.0, 0.0, True
    for i in derivation:
        for e in lay.production_terminals[i]:
            r, c = values[e]
            R *= r
            C += c
            empty = False
    return R, C, empty


def restart(lay: Layout, command: int, st: LearningState, s: int, a: int, r: int) -> None:
    """After the change detector fired for action a of replica r in state s: a's estimate
    back to its prior and confidence, its primitive's q and every conflicting subset of the
    command valuing that primitive back to their initial values."""
    st.R[s, a, r] = lay.prior[s, a]
    st.W_R[s, a, r] = lay.confidence[s, a]
    e = int(lay.action_primitive[a])
    acts = lay.primitive_actions[e]
    st.q[s, acts.start:acts.stop, r] = lay.q0[s, acts.start:acts.stop]
    st.W_q[s, e, r] = 1.0
    for x in _valuing(lay, command, e):
        prods = lay.nonterminal_productions[x]
        st.p[s, prods.start:prods.stop, r] = lay.p0[s, prods.start:prods.stop]
        st.W_p[s, x, r] = 1.0


def _valuing(lay: Layout, command: int, e: int) -> list[int]:
    """Conflicting nonterminals of the command with a production holding primitive e."""
    return [x for x in lay.learning_nonterminals(command)
            if any(e in lay.production_terminals[i] for i in lay.nonterminal_productions[x])]
