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

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from ..errors import DerivationLimitError, OptionsError, StoreRefusedError
from ..learning.contexts import Contexts, Graph
from ..learning.coverage import check_context_free, cycle_note
from ..learning.detectors import DETECTORS
from ..learning.detectors.page_hinkley import scale
from ..learning.estimates import action_cost, primitive_estimate, production_cost, tie_lambda
from ..learning.estimators import ESTIMATORS
from ..learning.moments import limit_note
from ..learning.options import Options, Propagation
from ..learning.schemes import SCHEMES, EstimatorScheme, RewardScheme, action_reward, reward_bounds
from ..learning.state import LearningState
from ..learning.tree_hulls import TreeHulls, TreeStack
from ..learning.valuation import Hulls, task_value
from ..learning.valuations import VALUATIONS
from ..model.derivation import Stack, yield_of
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
        self.estimator = ESTIMATORS.of(self.options)
        check_context_free(self.options, self.layout)
        #: the contexts of the conditioned estimates (None: one estimate per action)
        self.contexts = self.estimator.contexts(self.layout)
        given = state is not None
        if state is None:
            state = LearningState.initial(self.layout, 1,
                                          compact=self.options.precision == "compact")
        elif state.precision != self.options.precision:
            raise OptionsError(f"the learning state's precision is {state.precision}, the "
                               f"options' {self.options.precision}")
        if self.detector.active:
            state = state.with_detector()
        if self.contexts is not None:
            state = state.with_contexts(self.contexts.n_slots)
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
        if chooser is not None and self.scheme.challenges:
            chooser = self._challenge(c, s, chooser)
            theta = chooser.theta
        derivation: list[int]
        if lay.command_context_free[c]:
            derivation = self._derive_leftmost(c, s, p, chooser)
        else:
            graph = _graph(lay, self.contexts, c)
            derivation = []
            sites: list[int] = []                   # of the terminals so far (primitives, plain)
            x = lay.command_start[c]
            node = graph.start
            while x >= 0:
                if len(derivation) >= limit:
                    self._limit(c, s)
                prods = lay.nonterminal_productions[x]
                if len(prods) == 1:
                    i = prods.start
                elif chooser is not None:
                    i = chooser.production(node, sites)
                else:
                    i = _sample(p, prods, self.rng.random())
                derivation.append(i)
                _i, here, node = graph.productions(node)[i - prods.start]
                sites.extend(here)
                x = lay.production_next_list[i]
        self.state.belief[0] = s
        ep = Episode(self, c, s, derivation)
        ep._theta = theta
        ep._chooser = chooser
        ep._before = (belief, rng_state)
        self._open = ep
        return ep

    def _challenge(self, c: int, s: int, leader: _SampledChoice) -> _SampledChoice:
        """Top-two sampling: the leader's sample with probability `leader`, else the first of
        up to `challenges` new samples whose best task differs (the leader's if none)."""
        if self.rng.random() < self.options.leader:
            return leader
        lead = _plan(self, leader, c)
        for _ in range(self.options.challenges):
            other = _SampledChoice(self, c, s, self._sample_theta(s))
            if _plan(self, other, c) != lead:
                return other
        return leader

    def _derive_leftmost(self, c: int, s: int, p: list[float],
                         chooser: _SampledChoice | None) -> list[int]:
        """A context-free command's derivation: leftmost, with a stack (docs/runtime.md)."""
        lay = self.layout
        limit = self.options.max_derivation
        stack = Stack(lay, lay.command_start[c])
        walk = None if chooser is None else chooser.walk()
        while (x := stack.next()) >= 0:
            if len(stack.derivation) >= limit:
                self._limit(c, s)
            if walk is not None:
                walk.next()
            prods = lay.nonterminal_productions[x]
            if len(prods) == 1:
                i = prods.start
            elif chooser is not None:
                i = chooser.tree_production(x, walk)
            else:
                i = _sample(p, prods, self.rng.random())
            stack.expand(i)
            if walk is not None:
                walk.expand(i)
        return stack.derivation

    def _limit(self, c: int, s: int) -> None:
        lay = self.layout
        note = cycle_note(self.options, lay, c) or ""
        if not note and lay.command_context_free[c]:
            note = limit_note(lay, c, s, self.state.p[s, :, 0])
        raise DerivationLimitError(
            f"command {lay.commands[c]}: the derivation of the task used more than "
            f"{self.options.max_derivation} productions (max_derivation); nothing was learned "
            f"from it{note}")

    def _sample_theta(self, s: int) -> list[float]:
        """A sampling scheme's reliabilities of every action of state s for one episode,
        drawn from the estimates R and their weights W; with conditioned estimates, then
        those of every clean context slot, drawn given their actions' (the list holds the
        A actions' reliabilities, then the slots')."""
        R, W = self.state.R[s, :, 0], self.state.W_R[s, :, 0]
        theta = self.scheme.draw(self.rng, R, W)
        ctx = self.contexts
        if ctx is None:
            return theta.tolist()
        half = ctx.half
        assert self.state.R_ctx is not None and self.state.W_ctx is not None
        Rc, Wc = self.state.R_ctx[s, :half, 0], self.state.W_ctx[s, :half, 0]
        of = theta[np.asarray(ctx.slot_action[:half], dtype=np.int64)]
        return theta.tolist() + self.estimator.draw(self.rng, of, Rc, Wc).tolist()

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
        #: for a context-free command: the position in the derivation of the production
        #: each primitive task of the task belongs to (None: a regular command's chain)
        self._owner: list[int] | None = None
        if lay.command_context_free[command]:
            self._task, self._owner = yield_of(lay, derivation, lay.command_start[command])
        else:
            self._task = [e for i in derivation for e in lay.production_terminals[i]]
        ctx = learner.contexts
        #: with conditioned estimates, the site (context) of every primitive task of the task
        self._sites = None if ctx is None else ctx.sites_of(command, derivation)
        self._pos = 0
        self._pending: int | None = None
        self._executions: list[tuple[int, int, bool]] = []
        self._aborted = False
        self._closed = False
        self._q: list[float] | None = None
        #: a sampling scheme's reliabilities for this episode and its choices (None for the
        #: other schemes)
        self._theta: list[float] | None = None
        self._chooser: _SampledChoice | None = None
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
        elif self._chooser is not None:
            self._pending = self._chooser.action(e, e if self._sites is None
                                                 else self._sites[self._pos])
        else:
            if self._q is None:
                self._q = st.q[self._s, :, 0].tolist()
            self._pending = _sample(self._q, acts, self._learner.rng.random())
        return Step(lay.primitives[e], lay.actions[self._pending])

    def _learn_productions(self, R: list[float], q: list[float], p: list[float],
                           W_p: list[float], cond: _Conditioned | None,
                           plan: _Targets | None = None) -> dict[str, dict[str, float]]:
        """Step c: every use of a conflicting nonterminal in the derivation, in order, by the
        scheme and the valuation (estimates after steps a and b; with conditioned estimates,
        those of the contexts where the productions' terminals would run); the J of the
        productions of every subset used (at its first use)."""
        learner = self._learner
        lay, opt, scheme = learner.layout, learner.options, learner.scheme
        by_task = learner.valuation.whole_task
        cache: dict[int, tuple[float, float]] = {}
        graph = _graph(lay, learner.contexts, self._command)
        values: Mapping[int, tuple[float, float]]
        if cond is None:
            values = {e: primitive_estimate(lay, R, q, e, opt.propagation)
                      for e in lay.used_primitives(self._command)}
        else:
            # a scheme that samples chooses the action of least J where it runs (its lambda
            # there), whatever q says: its primitive tasks are valued so
            values = cond.values(q, "greedy" if scheme.samples else opt.propagation)
        cf = lay.command_context_free[self._command]
        hulls = Hulls(lay, self._command, values, graph) if by_task and not cf else None
        walk = None
        if by_task and cf:   # the derivation replayed with the rest of its stack's hulls
            walk = TreeStack(TreeHulls(lay, self._command, values, track=False),
                             lay.command_start[self._command])
        rewarded = isinstance(scheme, RewardScheme)
        bounds = reward_bounds(lay, self._command, by_task) if rewarded else {}
        realized = self._realized() if rewarded else []
        pcost: dict[str, dict[str, float]] = {}
        local: dict[int, list[float]] = {}
        node = graph.start
        sites: list[int] = []                   # of the terminals before this use

        def own_costs(x: int, prods: range) -> list[float]:
            """Each production of x valued by its own terminals (computed once)."""
            if x not in local:
                local[x] = [production_cost(lay, R, q, j, opt.propagation, cache)
                            for j in prods]
            return local[x]

        def learn_use(k: int, i: int, x: int, prods: range, costs: list[float]) -> None:
            """Step c for the k-th production of the derivation, i, with these costs."""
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

        for k, i in enumerate(self._derivation):
            x = lay.production_nonterminal_list[i]
            prods = lay.nonterminal_productions[x]
            if cf:
                if walk is not None:
                    walk.next()
                if len(prods) > 1:
                    # whole tasks: the rest of the stack's hulls; else own terminals
                    costs = walk.alternatives(x) if walk is not None else own_costs(x, prods)
                    learn_use(k, i, x, prods, costs)
                if walk is not None:
                    walk.expand(i)
                continue
            edges = graph.productions(node)
            if len(prods) > 1:
                at, before = node, sites
                if plan is not None and x in plan.node:
                    at, before = plan.node[x], plan.before[x]
                if hulls is not None:
                    costs = hulls.alternatives(at, *_prefix(before, values))
                elif cond is not None:
                    costs = [_sites_cost(lay, values, here)
                             for _j, here, _n in graph.productions(at)]
                else:
                    costs = own_costs(x, prods)
                learn_use(k, i, x, prods, costs)
            _i, here, node = edges[i - prods.start]
            sites.extend(here)
        return pcost

    def _realized(self) -> list[float | None]:
        """The realized J of each production of the derivation by its own terminals (None
        where some were not executed), and last that of the whole task."""
        lay = self._learner.layout
        null = (1.0 - lay.null_reliability) + lay.rho * lay.null_cost
        out: list[float | None] = []
        pos = 0
        ok_all, cost_all = True, 0.0
        if self._owner is not None:          # context-free: its terminals lie apart
            out = self._realized_apart(null)
        for i in self._derivation if self._owner is None else ():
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

    def _realized_apart(self, null: float) -> list[float | None]:
        """`_realized`'s per-production values for a context-free command, whose productions'
        terminals need not be next to each other in the task."""
        lay = self._learner.layout
        assert self._owner is not None
        done = len(self._executions)
        ok = [True] * len(self._derivation)
        cost = [0.0] * len(self._derivation)
        complete = [True] * len(self._derivation)
        for j, k in enumerate(self._owner):
            if j >= done:
                complete[k] = False
                continue
            _e, a, o = self._executions[j]
            ok[k] = ok[k] and o
            cost[k] += lay.cost_list[a]
        out: list[float | None] = []
        for k, i in enumerate(self._derivation):
            if not lay.production_terminals[i]:
                out.append(null)
            elif not complete[k]:
                out.append(None)
            else:
                out.append((1.0 - float(ok[k])) + lay.rho * cost[k])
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
        cond = None if learner.contexts is None else _Conditioned(learner, s, R)
        # a. every execution's reliability update, in execution order (and the detector);
        # with conditioned estimates also its context's, clean until an action failed
        ex, ok = st.executions[s, :, 0].tolist(), st.successes[s, :, 0].tolist()
        fired: list[int] = []
        clean = True
        errors = detector.active and detector.errors()
        scaled = errors and detector.scaled()
        for t, (_e, a, o) in enumerate(self._executions):
            watched: float | bool = o
            if errors:                          # the prediction error, before learning
                if cond is None:
                    watched = float(o) - R[a]
                    if scaled:
                        watched = float(scale(watched, W_R[a]))
                else:
                    site = self._sites[t]  # type: ignore[index]
                    watched = float(o) - cond.prediction(site, a, clean)
                    if scaled:
                        watched = float(scale(watched, cond.weight(site, a, clean)))
            W_R[a] = opt.f_R * W_R[a] + 1.0
            R[a] += (float(o) - R[a]) / W_R[a]
            ex[a] += 1
            ok[a] += o
            if cond is not None:
                assert self._sites is not None
                cond.learn(self._sites[t], a, o, clean, opt.f_R)
                clean = clean and o
            if detector.active:
                assert st.detector is not None
                if detector.update(st.detector[:, s, a:a + 1, 0], np.array([watched]))[0]:
                    fired.append(a)
        # with conditioned estimates, a sampling scheme's p and q say what the estimates
        # favour where the task they make best runs each subset and primitive
        plan = (_Targets(learner, self._command, s, cond)
                if cond is not None and scheme.samples else None)
        # b. every execution of a multi-action primitive, by the scheme
        lambdas: dict[int, list[float]] = {}
        for t, (e, a, o) in enumerate(self._executions):
            acts = lay.primitive_actions[e]
            if len(acts) == 1:
                continue
            W_q[e] = opt.f_q * W_q[e] + 1.0
            if isinstance(scheme, EstimatorScheme):
                # towards the action of least J where it ran (conditioned: at its site, or
                # where the estimates' best task runs it)
                key = e if self._sites is None else self._sites[t]
                if plan is not None:
                    key = plan.site.get(e, key)
                if key not in lambdas:
                    Rv = R if cond is None else cond.view(key)
                    lambdas[key] = tie_lambda([action_cost(lay, Rv, b) for b in acts])
                scheme.update(q, acts, lambdas[key], W_q[e])
            else:
                assert isinstance(scheme, RewardScheme)
                scheme.update(q, acts, a - acts.start, action_reward(lay, a, o))
        # c. every use of a conflicting nonterminal, by the scheme and the valuation
        pcost = self._learn_productions(R, q, p, W_p, cond, plan)
        uses = st.uses[s, :, 0].tolist()
        for i in self._derivation:
            uses[i] += 1
        st.R[s, :, 0], st.W_R[s, :, 0] = R, W_R
        st.q[s, :, 0], st.W_q[s, :, 0] = q, W_q
        st.p[s, :, 0], st.W_p[s, :, 0] = p, W_p
        st.executions[s, :, 0], st.successes[s, :, 0], st.uses[s, :, 0] = ex, ok, uses
        if cond is not None:
            cond.store(st, s)
        st.episodes[s, 0] += 1
        for a in fired:                         # d. restart what the detector says changed
            restart(lay, self._command, st, s, a, 0, learner.contexts)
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
    reliabilities (with conditioned estimates, those of the contexts where the terminals
    would run)."""

    def __init__(self, learner: Learner, command: int, s: int, theta: list[float],
                 forcing: bool = True) -> None:
        lay = learner.layout
        self.lay, self.theta, self.options = lay, theta, learner.options
        ctx = learner.contexts
        #: with conditioned estimates, each site's action of least sampled J
        self.best: dict[int, int] | None = None
        if ctx is None:
            # each primitive's R and C under the sample: those of its action of least J
            self.values = {e: (theta[a], lay.cost_list[a]) for e in lay.used_primitives(command)
                           for a in [_least_sampled(lay, theta, lay.primitive_actions[e])]}
        else:
            A = lay.n_actions
            self.best, self.values = {}, {}
            for site in ctx.site_range[command]:
                acts = lay.primitive_actions[ctx.site_primitive[site]]
                first = A + ctx.slot(site, acts.start)
                a = min(acts, key=lambda b: ((1.0 - theta[first + b - acts.start])
                                             + lay.rho * lay.cost_list[b], b))
                self.best[site] = a
                self.values[site] = (theta[first + a - acts.start], lay.cost_list[a])
        self.graph = _graph(lay, ctx, command)
        by_task = learner.valuation.whole_task
        self.start = lay.command_start[command]
        self.hulls: Hulls | None = None
        #: a context-free command's hulls of derivation trees (whole-task valuation)
        self.trees: TreeHulls | None = None
        if by_task and lay.command_context_free[command]:
            self.trees = TreeHulls(lay, command, self.values, track=False)
        elif by_task:
            self.hulls = Hulls(lay, command, self.values, self.graph)
        #: forced exploration: the counts at the start of the episode (None: none)
        self.explore = learner.options.explore if forcing else 0.0
        self.uses = learner.state.uses[s, :, 0].tolist() if self.explore else []
        self.executions = learner.state.executions[s, :, 0].tolist() if self.explore else []

    def walk(self) -> TreeStack | None:
        """A context-free derivation's stack of hulls, valuing whole tasks (else None)."""
        return None if self.trees is None else TreeStack(self.trees, self.start)

    def tree_production(self, x: int, walk: TreeStack | None) -> int:
        """A context-free command's production of x, the rest of the derivation valued by
        `walk` (whole tasks) or each production by its own terminals."""
        lay = self.lay
        prods = lay.nonterminal_productions[x]
        if self.explore:
            k = _forced([self.uses[i] for i in prods], self.explore)
            if k >= 0:
                return prods.start + k
        if walk is not None:
            costs = walk.alternatives(x)
        else:
            costs = [task_value(lay, lay.production_terminals[i], self.values) for i in prods]
        return prods.start + min(range(len(costs)), key=lambda k: (costs[k], k))

    def production(self, node: int, sites: list[int]) -> int:
        """The production taken at a node after the terminals of these sites."""
        edges = self.graph.productions(node)
        if self.explore:
            k = _forced([self.uses[i] for i, _h, _n in edges], self.explore)
            if k >= 0:
                return edges[k][0]
        if self.hulls is None:
            costs = [task_value(self.lay, here, self.values) for _i, here, _n in edges]
        else:
            R_pre, C_pre, empty = _prefix(sites, self.values)
            costs = self.hulls.alternatives(node, R_pre, C_pre, empty)
        return edges[min(range(len(costs)), key=lambda k: (costs[k], k))][0]

    def action(self, e: int, site: int) -> int:
        """The action run for primitive e (several actions) at a site (the primitive, without
        contexts)."""
        acts = self.lay.primitive_actions[e]
        if self.explore:
            k = _forced([self.executions[a] for a in acts], self.explore)
            if k >= 0:
                return acts.start + k
        if self.best is not None:
            return self.best[site]
        return _least_sampled(self.lay, self.theta, acts)


def _forced(counts: list[int], explore: float) -> int:
    """`hlsa.learning.schemes.thompson.forced` for one choice: the least-taken index (the
    first) if it was taken fewer than explore*sqrt(total) times, else -1."""
    low = min(counts)
    if low < explore * math.sqrt(float(sum(counts))):
        return counts.index(low)
    return -1


def _plan(learner: Learner, chooser: _SampledChoice, command: int) -> tuple[int, ...]:
    """The task a sample makes best: its derivation's productions, each followed by the
    actions of its terminals (as -1 - action), up to the derivation limit."""
    lay = learner.layout
    graph = chooser.graph
    x, node = lay.command_start[command], graph.start
    sites: list[int] = []
    out: list[int] = []
    steps = 0
    while x >= 0 and steps < learner.options.max_derivation:
        steps += 1
        prods = lay.nonterminal_productions[x]
        i = prods.start if len(prods) == 1 else chooser.production(node, sites)
        out.append(i)
        _i, here, node = graph.productions(node)[i - prods.start]
        for site, e in zip(here, lay.production_terminals[i], strict=True):
            acts = lay.primitive_actions[e]
            out.append(-1 - (acts.start if len(acts) == 1 else chooser.action(e, site)))
        sites.extend(here)
        x = lay.production_next_list[i]
    return tuple(out)


def _graph(lay: Layout, contexts: Contexts | None, command: int) -> Graph:
    """The derivation graph valuations run on: the nonterminals, or the contexts'."""
    return Graph.plain(lay, command) if contexts is None else contexts.graphs[command]


def _prefix(sites: Iterable[int], values: Mapping[int, tuple[float, float]]
            ) -> tuple[float, float, bool]:
    """R (product, in order), C (sum) of the terminals derived so far (their sites); and
    whether there are none."""
    R, C, empty = 1.0, 0.0, True
    for e in sites:
        r, c = values[e]
        R *= r
        C += c
        empty = False
    return R, C, empty


def _sites_cost(lay: Layout, values: Mapping[int, tuple[float, float]],
                sites: tuple[int, ...]) -> float:
    """J of a production valued by its own terminals' sites (as `string_cost` adds)."""
    if not sites:
        return (1.0 - lay.null_reliability) + lay.rho * lay.null_cost
    R, C = values[sites[0]]
    for site in sites[1:]:
        r, c = values[site]
        R = R * r
        C = C + c
    return (1.0 - R) + lay.rho * C


class _Targets:
    """Where the task the estimates make best (the least J under the estimates themselves,
    each site valued by its action of least J) runs each primitive task (`site`: its first
    site) and each subset (`node`, and `before`: the sites of the terminals before it), for
    a sampling scheme's p and q with conditioned estimates."""

    def __init__(self, learner: Learner, command: int, s: int, cond: _Conditioned) -> None:
        lay, ctx = learner.layout, cond.ctx
        theta = cond.R + [cond.est.combine(cond.R[a], cond.Rc[m], cond.Wc[m])
                          for m, a in enumerate(ctx.slot_action[:ctx.half])]
        chooser = _SampledChoice(learner, command, s, theta, forcing=False)
        graph = chooser.graph
        self.site: dict[int, int] = {}
        self.node: dict[int, int] = {}
        self.before: dict[int, list[int]] = {}
        x, node = lay.command_start[command], graph.start
        sites: list[int] = []
        for _ in range(learner.options.max_derivation):
            if x < 0:
                break
            prods = lay.nonterminal_productions[x]
            if x not in self.node:
                self.node[x], self.before[x] = node, list(sites)
            i = prods.start if len(prods) == 1 else chooser.production(node, sites)
            _i, here, node = graph.productions(node)[i - prods.start]
            for site, e in zip(here, lay.production_terminals[i], strict=True):
                self.site.setdefault(e, site)
            sites.extend(here)
            x = lay.production_next_list[i]


class _Conditioned:
    """One replica's conditioned estimates in one state, as Python floats (the reference
    arithmetic, which the numpy engine repeats)."""

    def __init__(self, learner: Learner, s: int, R: list[float]) -> None:
        st = learner.state
        assert learner.contexts is not None and st.R_ctx is not None and st.W_ctx is not None
        self.lay, self.ctx, self.est = learner.layout, learner.contexts, learner.estimator
        self.R = R                              # the actions' own estimates, updated in step a
        self.Rc, self.Wc = st.R_ctx[s, :, 0].tolist(), st.W_ctx[s, :, 0].tolist()

    def learn(self, site: int, a: int, outcome: bool, clean: bool, f_R: float) -> None:
        """Step a in the context of one execution."""
        m = self.ctx.slot(site, a, clean)
        self.Wc[m] = f_R * self.Wc[m] + 1.0
        self.Rc[m] += (float(outcome) - self.Rc[m]) / self.Wc[m]

    def reliability(self, site: int, a: int) -> float:
        """The estimate of action a at a site (clean: every action before it succeeded)."""
        return self.prediction(site, a, True)

    def prediction(self, site: int, a: int, clean: bool) -> float:
        """The estimate of action a at a site, clean or after a failure."""
        m = self.ctx.slot(site, a, clean)
        return self.est.combine(self.R[a], self.Rc[m], self.Wc[m])

    def weight(self, site: int, a: int, clean: bool) -> float:
        """The weight of that estimate."""
        return float(self.est.weight(self.Wc[self.ctx.slot(site, a, clean)]))

    def view(self, site: int) -> dict[int, float]:
        """The estimates of the site's primitive's actions there, by action id."""
        acts = self.lay.primitive_actions[self.ctx.site_primitive[site]]
        return {a: self.reliability(site, a) for a in acts}

    def values(self, q: list[float], propagation: Propagation
               ) -> Mapping[int, tuple[float, float]]:
        """R and C of each site's primitive task there (computed when first asked for)."""
        lay, ctx = self.lay, self.ctx
        out = _Lazy(lambda site: primitive_estimate(lay, self.view(site), q,
                                                    ctx.site_primitive[site], propagation))
        return out

    def store(self, st: LearningState, s: int) -> None:
        assert st.R_ctx is not None and st.W_ctx is not None
        st.R_ctx[s, :, 0], st.W_ctx[s, :, 0] = self.Rc, self.Wc


class _Lazy(dict[int, tuple[float, float]]):
    """Values computed by a function of the key when first read."""

    def __init__(self, make: Callable[[int], tuple[float, float]]) -> None:
        super().__init__()
        self._make = make

    def __missing__(self, key: int) -> tuple[float, float]:
        value = self[key] = self._make(key)
        return value


def restart(lay: Layout, command: int, st: LearningState, s: int, a: int, r: int,
            contexts: Contexts | None = None) -> None:
    """After the change detector fired for action a of replica r in state s: a's estimate
    back to its prior and confidence (and its conditioned estimates to no data), its
    primitive's q and every conflicting subset of the command valuing that primitive back
    to their initial values."""
    st.R[s, a, r] = lay.prior[s, a]
    st.W_R[s, a, r] = lay.confidence[s, a]
    if contexts is not None:
        assert st.R_ctx is not None and st.W_ctx is not None
        slots = contexts.slots_of_action(a)
        st.R_ctx[s, slots, r] = 0.0
        st.W_ctx[s, slots, r] = 0.0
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
