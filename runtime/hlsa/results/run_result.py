"""What a run produced: trajectories, final per-replica state, ground truth, JSON.

Definitions used throughout (and in the text report and plots):

- *spread* is the population standard deviation over replicas (per-episode
  quantiles would cost more than the learning itself at 10^4 replicas; the
  final per-replica arrays in `state` give any quantile of the end result);
- the *criterion* of a run is that of its valuation: with `valuation = "task"`
  a task is optimal when its whole-task J is least, otherwise (the paper's)
  a production is optimal when its J by its own terminals is least and the
  optimal task is the derivation of optimal productions;
- a replica's automata of state s are *at the optimum of state t* when, along
  the optimal task of t (by the criterion), every conflicting subset's most
  probable productions and every multi-action primitive's most probable
  actions (exact ties included: all of them) are among those that task needs;
  choices the optimal task does not use are not judged. `at_optimum[s]` is
  the fraction of replicas at the optimum of s itself (so is the
  trajectories' per-episode `at_optimum`);
- after an unobserved change of state the machine goes on learning in the old
  state's automata, so the report judges the automata of s against the state
  their believers were really in at the last episode (`judged_against`; the
  most of them): its stars, its "J true" column, its figure at the optimum
  and its lead lines all use that one state, and the JSON's "judgements"
  give it; `where_used()` judges each replica against its own true state
  (`at_optimum_where_used[s]` is the fraction of those replicas at it);
- a replica *prefers* the task its most probable choices derive (the first
  on a tie), with its most probable actions; it is *undecided* when a choice
  along that task is a tie. Each replica at an optimum prefers that task, or
  is undecided between choices that are all optimal;
- the *most probable task* in a state is the task of greatest probability
  under the replicas' mean production probabilities (Viterbi over the
  right-linear grammar; Knuth's generalisation of Dijkstra's algorithm over
  a context-free one, whose derivation is a tree); its J is 1 - prod R_e + rho * sum C_e with each
  replica's own estimates, reported as mean and spread over replicas.

`to_json()` gives JSON-ready data of a stable schema: `{"command", "episodes", "replicas", "seed",
"engine", "options", "criterion", "final": {STATE: {"productions": {X: {"X -> ...": mean_p}},
"actions": {e: {a: mean_q}}, "reliability": {a: mean_R}}}, "optimal": {STATE:
{"productions": {X: "X -> ..."}, "actions": {e: a}}}, "at_optimum": {STATE:
fraction}, "at_optimum_where_used": {STATE: fraction}, "preferences": {STATE:
{"state", "never_believed", "undecided", "task", "task_share", "actions", "share",
"judged_in", "true_J", "optimum": {"production": {"task", "actions",
"true_J", "share"}, "task": {...}}}}, "judgements": {STATE: {"judged_in",
"criterion", "at_optimum", "starred": {"productions": {X: [...]}, "actions":
{e: [...]}}}}, "grammar": null or {STATE: {"termination", "expected_productions",
"expected_length", "spectral_radius", "kind", "replicas", "termination_min",
"warning"}}}` ("grammar": a context-free command's learned grammar, see
`grammar()`; "at_optimum_where_used" lists the states believed in the
last episode; "preferences" is `preference()`: the task most replicas prefer,
with the optimum by each criterion; "judgements" is `judgements()`: for every
state believed, what the text report and the plot judge against, and its
figure). "productions"
lists the conflicting subsets reachable in the command; "actions",
"reliability" and "optimal.actions" list every primitive the command uses
(single-action ones too) and their actions. A single
learner's run (`RunResult.of_learner`, what `grammarc run --db` or
`--backend` reports) has the same schema with "replicas": 1, its own values
as the means, and "optimal", "judgements" and the "at_optimum"s null unless the
environment was the simulator, which knows the optimum. So are they for
`simulate` against a batch environment that exposes no true `reliability`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from ..errors import OptionsError
from ..learning.estimates import string_cost
from ..learning.moments import GRAMMAR_KINDS, Moments, moments
from ..learning.options import Options
from ..learning.state import LearningState
from ..model.derivation import fixed_derivation, most_probable, yield_of
from ..model.layout import Layout
from ..simulation.dependence import Dependence
from ..simulation.scenario import Scenario, Switch
from ..simulation.truth import CRITERIA, GroundTruth, criterion_of

__all__ = ["RECORDABLE", "RunResult", "TaskSummary", "Trajectories"]


#: What a run can record per episode (`simulate(record=...)`).
RECORDABLE = ("p", "q", "J", "metrics")


class Learned(Protocol):
    """What `RunResult.of_learner` reads of a single learner (`hlsa.Learner`): the engines
    sit above the results, so this names no class of theirs."""

    layout: Layout
    command: int
    options: Options
    state: LearningState

    @property
    def episodes(self) -> int: ...


@dataclass(eq=False)
class Trajectories:
    """Per-episode statistics over all replicas, after each episode's learning.

    A kind of statistics the run did not record is None (see `simulate`'s `record`).
    """

    #: [T, S, P_c] mean / std of the probability of each of the command's productions.
    p_mean: np.ndarray | None
    p_std: np.ndarray | None
    #: [T, S, P_c] mean / std of each production's J estimate.
    J_mean: np.ndarray | None
    J_std: np.ndarray | None
    #: [T, S, A] mean / std of each action's probability.
    q_mean: np.ndarray | None
    q_std: np.ndarray | None
    #: [T, S] fraction of replicas believing / truly in each state during the episode.
    believed: np.ndarray
    true: np.ndarray
    #: [T, S] fraction of replicas at the optimum in each state (NaN: truth unknown).
    at_optimum: np.ndarray | None = None
    #: [T, 2] fraction of replicas whose automata (of the state they believe) prefer the
    #: optimal task of the state they are really in, by the per-production criterion
    #: (column 0) and the whole-task criterion (column 1); NaN: truth unknown.
    prefers_optimum: np.ndarray | None = None
    #: [T] mean over replicas of the true J of the task and actions run, minus the least
    #: whole-task J of the state they were really in (NaN: truth unknown).
    regret: np.ndarray | None = None

    @classmethod
    def empty(cls, lay: Layout, command: int, episodes: int,
              kinds: tuple[str, ...] = RECORDABLE) -> Trajectories:
        """Zeroed trajectories for `episodes` episodes, with the kinds recorded."""
        T, S, P, A = episodes, lay.n_states, len(lay.command_productions(command)), lay.n_actions

        def z(shape: tuple[int, ...], kind: str, fill: float = 0.0) -> np.ndarray | None:
            return np.full(shape, fill) if kind in kinds else None

        return cls(z((T, S, P), "p"), z((T, S, P), "p"), z((T, S, P), "J"), z((T, S, P), "J"),
                   z((T, S, A), "q"), z((T, S, A), "q"), np.zeros((T, S)), np.zeros((T, S)),
                   z((T, S), "metrics", np.nan), z((T, 2), "metrics", np.nan),
                   z((T,), "metrics", np.nan))


@dataclass(frozen=True)
class TaskSummary:
    """The most probable task in one state."""

    task: tuple[str, ...] | None   # None: the most probable derivation never ends
    probability: float
    J_mean: float
    J_std: float


@dataclass(eq=False)
class RunResult:
    """The outcome of `simulate`: numbers as numpy arrays, summaries as dicts."""

    layout: Layout
    command: int
    #: The simulated scenario (None: a single learner against another environment).
    scenario: Scenario | None
    episodes: int
    replicas: int
    seed: int
    options: Options
    #: Final per-replica learning arrays (p, q, R, weights, counters, beliefs).
    state: LearningState
    #: The optimum, when the environment is a simulator that knows it (else None).
    truth: GroundTruth | None
    #: Per-episode means and spreads (None when run with record=False, or for one learner).
    trajectories: Trajectories | None
    #: What a single learner ran against (e.g. "simulator", a backend name), or the batch
    #: environment `simulate` ran against; None for `simulate` against a scenario.
    environment: str | None = None
    #: Per replica, the state the environment was really in at the last episode (None
    #: when the environment does not say).
    final_true: np.ndarray | None = None
    #: [N] per replica, the sum over episodes of its regret (see `Trajectories.regret`);
    #: None when the truth is unknown or metrics were not recorded.
    cumulative_regret: np.ndarray | None = None
    #: Learning states after the episodes asked for (`simulate(snapshots=...)`), by the
    #: number of episodes run (1 = after the first).
    snapshots: dict[int, LearningState] = field(default_factory=dict)
    #: The engine that ran (`simulate(engine=...)`): a seed reproduces a run on its engine.
    engine: str = "numpy"

    @classmethod
    def of_learner(cls, learner: Learned, *, seed: int, environment: str,
                   scenario: Scenario | None = None,
                   true_state: str | None = None) -> RunResult:
        """The result of a single learner's run (replicas = 1); with the `scenario` it was
        simulated from, the optimum too; `true_state`: where the environment really was at
        the end, if it knows."""
        lay, c = learner.layout, learner.command
        truth = None if scenario is None else GroundTruth.compute(
            lay, scenario.reliability, c, Dependence(scenario) if scenario.dependent else None)
        final_true = None if true_state is None else np.array([lay.state_index(true_state)])
        return cls(layout=lay, command=c, scenario=scenario, episodes=learner.episodes,
                   replicas=1, seed=seed, options=learner.options, state=learner.state.copy(),
                   truth=truth, trajectories=None, environment=environment,
                   final_true=final_true)

    # -- names ----------------------------------------------------------------

    @property
    def command_name(self) -> str:
        return self.layout.commands[self.command]

    @property
    def states(self) -> tuple[str, ...]:
        return self.layout.states

    @property
    def productions(self) -> range:
        """Flat ids of the command's productions (the last axis of p trajectories)."""
        return self.layout.command_productions(self.command)

    @property
    def switches(self) -> tuple[Switch, ...]:
        """The scenario's state switches (those before the run's last episode)."""
        if self.scenario is None:
            return ()
        return tuple(s for s in self.scenario.switches if s.at < self.episodes)

    def _nonterminals(self) -> tuple[int, ...]:
        return self.layout.learning_nonterminals(self.command)

    def _primitives(self) -> tuple[int, ...]:
        return self.layout.used_primitives(self.command)

    # -- at the optimum ----------------------------------------------------------

    @property
    def criterion(self) -> str:
        """The criterion this run is judged by: "task" (whole-task J) when it valued
        whole tasks, else "production" (the paper's)."""
        return criterion_of(self.options)

    def at_optimum_replicas(self) -> np.ndarray:
        """[S, N] True where a replica's automata of s are at the optimum of s (by the run's
        criterion; see `optimal_in`)."""
        return np.stack([self.optimal_in(s, s) for s in range(self.layout.n_states)])

    def optimal_in(self, automata: int, truth_state: int, criterion: str | None = None
                   ) -> np.ndarray:
        """[N] True where the replica's `automata` state's learning automata are at the
        optimum of the true state `truth_state` by `criterion` (default the run's): along
        the optimal task, every conflicting subset's most probable productions and every
        multi-action primitive's most probable actions (ties: all of them) are among those
        the task needs (`GroundTruth.required`). Choices the optimal task does not use are
        not judged; where no task is optimal by that criterion, no replica is at it."""
        lay, st, truth = self.layout, self.state, self.truth
        if truth is None:
            raise OptionsError("this run's environment does not know the optimum")
        s, t = automata, truth_state
        need = truth.required(t, self.criterion if criterion is None else criterion)
        if need is None:
            return np.zeros(self.replicas, dtype=bool)
        out = np.ones(self.replicas, dtype=bool)
        groups = [(st.p[s], lay.nonterminal_productions[x], best)
                  for x, best in need.productions.items()]
        groups += [(st.q[s], lay.primitive_actions[e], best)
                   for e, best in need.actions.items()]
        for probs, rows, best in groups:
            top = probs[rows.start:rows.stop].max(axis=0)
            for r in rows:
                if r not in best:
                    out &= probs[r] != top
        return out

    def starred(self, automata: int) -> dict[str, dict[int, tuple[int, ...]]]:
        """What the report and the plot mark `*` for the automata of a state: the optimum
        of the state they are judged against (`judged_against`), by the run's criterion.
        "productions": per conflicting subset, the productions that optimal task needs (by
        the production criterion, every subset's optimal productions); "actions": per
        primitive the command uses, its optimal actions (those the task needs at its
        primitives). Empty when the truth is unknown."""
        truth = self.truth
        if truth is None:
            return {"productions": {}, "actions": {}}
        t = self.judged_against(automata)
        need = truth.required(t, self.criterion)
        prods: dict[int, tuple[int, ...]] = {}
        if self.criterion == "production":
            prods = dict(truth.optimal_productions[t])
        elif need is not None:
            prods = dict(need.productions)
        acts = dict(truth.optimal_actions[t])
        if need is not None:
            acts.update(need.actions)
        return {"productions": prods, "actions": acts}

    def where_used(self) -> dict[str, dict[str, Any]] | None:
        """Per state s: of the replicas that believed s in the last episode, where the
        environment really was, and the fraction whose s automata are at the optimum of
        that true state. None when the truth or the final true states are unknown."""
        if self.truth is None or self.final_true is None:
            return None
        belief, true = self.state.belief, self.final_true
        out: dict[str, dict[str, Any]] = {}
        for s, name in enumerate(self.states):
            mine = belief == s
            n = int(mine.sum())
            if n == 0:
                continue
            ok = np.zeros(self.replicas, dtype=bool)
            for t in np.unique(true[mine]):
                sel = mine & (true == t)
                ok[sel] = self.optimal_in(s, int(t))[sel]
            out[name] = {
                "believers": n / self.replicas,
                "true": {self.states[int(t)]: float((true[mine] == t).mean())
                         for t in np.unique(true[mine])},
                "at_optimum": float(ok[mine].mean()),
            }
        return out

    @property
    def at_optimum(self) -> dict[str, float] | None:
        """Fraction of replicas at the optimum, per state (see the module docstring);
        None when the environment does not know the optimum."""
        if self.truth is None:
            return None
        frac = self.at_optimum_replicas().mean(axis=1)
        return {name: float(frac[s]) for s, name in enumerate(self.states)}

    def optimal(self) -> dict[str, dict[str, dict[str, str]]] | None:
        """The ground truth's optimal production per subset and action per primitive
        (None when the environment does not know it)."""
        return None if self.truth is None else self.truth.to_dict()

    # -- final means --------------------------------------------------------------

    def final(self) -> dict[str, dict[str, Any]]:
        """Mean over replicas of final p, q and R, per state (the JSON's "final")."""
        lay, st = self.layout, self.state
        p, q, R = st.p.mean(axis=2), st.q.mean(axis=2), st.R.mean(axis=2)
        out: dict[str, dict[str, Any]] = {}
        for s, name in enumerate(self.states):
            out[name] = {
                "productions": {lay.nonterminals[x]: {lay.production_text[i]: float(p[s, i])
                                                      for i in lay.nonterminal_productions[x]}
                                for x in self._nonterminals()},
                "actions": {lay.primitives[e]: {lay.actions[a]: float(q[s, a])
                                                for a in lay.primitive_actions[e]}
                            for e in self._primitives()},
                "reliability": {lay.actions[a]: float(R[s, a])
                                for e in self._primitives() for a in lay.primitive_actions[e]},
            }
        return out

    def most_probable_task(self, state: str | int) -> TaskSummary:
        """The task most probable under the mean production probabilities, with its J."""
        lay = self.layout
        s = state if isinstance(state, int) else lay.state_index(state)
        mean_p = self.state.p[s].mean(axis=1)
        if lay.command_context_free[self.command]:
            return self._most_probable_leftmost(s, mean_p)
        nts = lay.reachable(self.command)
        best = {x: -1.0 for x in nts}     # -1: no terminating derivation found yet
        choice: dict[int, int] = {}
        for _ in range(len(nts) + 1):     # Bellman-Ford: best paths are simple
            changed = False
            for x in nts:
                for i in lay.nonterminal_productions[x]:
                    nxt = int(lay.production_next[i])
                    tail = 1.0 if nxt < 0 else best[nxt]
                    if tail >= 0.0 and float(mean_p[i]) * tail > best[x]:
                        best[x], choice[x], changed = float(mean_p[i]) * tail, i, True
            if not changed:
                break
        x, task, seen = lay.command_start[self.command], [], set()
        while x >= 0:
            if x in seen or x not in choice:
                return TaskSummary(None, 0.0, float("nan"), float("nan"))
            seen.add(x)
            i = choice[x]
            task.extend(lay.production_terminals[i])
            x = int(lay.production_next[i])
        J = string_cost(lay, self.state.R[s], self.state.q[s], task, self.options.propagation)
        return TaskSummary(tuple(lay.primitives[e] for e in task),
                           best[lay.command_start[self.command]], float(J.mean()), float(J.std()))

    def _most_probable_leftmost(self, s: int, mean_p: np.ndarray) -> TaskSummary:
        """`most_probable_task` of a context-free command (Knuth's algorithm)."""
        lay, c = self.layout, self.command
        derivation, probability = most_probable(lay, c, mean_p.tolist())
        if derivation is None:
            return TaskSummary(None, 0.0, float("nan"), float("nan"))
        task, _ = yield_of(lay, derivation, lay.command_start[c])
        J = string_cost(lay, self.state.R[s], self.state.q[s], task, self.options.propagation)
        return TaskSummary(tuple(lay.primitives[e] for e in task), probability,
                           float(J.mean()), float(J.std()))

    # -- what was learned, in plain terms -------------------------------------------

    def preferred(self, state: str | int) -> list[tuple[tuple[int, ...], tuple[int, ...]] | None]:
        """Per replica, the task its automata of `state` prefer, with the actions: at every
        nonterminal its most probable production (the first on a tie), for every primitive
        its most probable action; None where that derivation never ends."""
        return [None if p is None else p[:2] for p in self._preferred(state)]

    def _preferred(self, state: str | int
                   ) -> list[tuple[tuple[int, ...], tuple[int, ...], bool] | None]:
        """`preferred`, with whether a choice along the task was a tie (two or more most
        probable productions of a subset it passes, or actions of one of its primitives)."""
        lay, st = self.layout, self.state
        s = state if isinstance(state, int) else lay.state_index(state)
        start = lay.command_start[self.command]

        def best(probs: np.ndarray, rows: range) -> tuple[list[int], np.ndarray]:
            block = probs[s, rows.start:rows.stop]
            tied = (block == block.max(axis=0)).sum(axis=0) > 1
            return [rows.start + int(k) for k in np.argmax(block, axis=0)], tied

        c = self.command
        best_p = {x: best(st.p, lay.nonterminal_productions[x]) for x in lay.reachable(c)}
        best_a = {e: best(st.q, lay.primitive_actions[e]) for e in lay.used_primitives(c)}
        out: list[tuple[tuple[int, ...], tuple[int, ...], bool] | None] = []
        if lay.command_context_free[c]:
            for r in range(self.replicas):
                deriv = fixed_derivation(lay, start, {x: b[0][r] for x, b in best_p.items()})
                if deriv is None:
                    out.append(None)
                    continue
                task = yield_of(lay, deriv, start)[0]
                tie = any(bool(best_p[lay.production_nonterminal_list[i]][1][r]) for i in deriv)
                tie = tie or any(bool(best_a[e][1][r]) for e in task)
                out.append((tuple(task), tuple(best_a[e][0][r] for e in task), tie))
            return out
        for r in range(self.replicas):
            x, task, seen, tie = start, [], set(), False
            while x >= 0 and x not in seen:
                seen.add(x)
                i = best_p[x][0][r]
                tie = tie or bool(best_p[x][1][r])
                task.extend(lay.production_terminals[i])
                x = int(lay.production_next[i])
            if x >= 0:
                out.append(None)
                continue
            tie = tie or any(bool(best_a[e][1][r]) for e in task)
            out.append((tuple(task), tuple(best_a[e][0][r] for e in task), tie))
        return out

    def true_J(self, truth_state: int, task: tuple[int, ...], actions: tuple[int, ...]) -> float:
        """The true J of a task run with these actions in a state (the probability that all
        succeed, with the scenario's dependent outcomes if it has them)."""
        lay, truth = self.layout, self.truth
        if truth is None:
            raise OptionsError("this run's environment does not know the truth")
        if not task:
            return (1.0 - lay.null_reliability) + lay.rho * lay.null_cost
        dep = (Dependence(self.scenario) if self.scenario is not None and
               self.scenario.dependent else None)
        status = None if dep is None else dep.fresh(1)
        R, C = 1.0, 0.0
        for e, a in zip(task, actions, strict=True):
            if dep is None or status is None:
                R *= float(truth.reliability[truth_state, a])
            else:
                zero = np.zeros(1, dtype=np.int64)
                R *= float(dep.reliability(np.array([a]), np.array([truth_state]), status,
                                           zero)[0])
                dep.record(status, np.array([e]), np.array([True]), zero)
            C += float(lay.cost[a])
        return (1.0 - R) + lay.rho * C

    def judged_against(self, s: int) -> int:
        """The true state the automata of s are judged against in the report, the plot and
        the JSON's "judgements": where their believers really were in the last episode
        (the most of them), else s itself."""
        if self.final_true is None:
            return s
        mine = self.state.belief == s
        if not mine.any():
            return s
        return int(np.bincount(self.final_true[mine]).argmax())

    def preference(self, state: str | int) -> dict[str, Any] | None:
        """What the automata of `state` prefer, in plain terms (the report's lead lines and
        the JSON's "preferences").

        "task" and "actions": the task (and its actions) most replicas prefer (see
        `preferred`), counting only replicas that prefer one task: "undecided" is the
        share whose preferred task passes a tie (two most probable productions of a
        subset, or actions of a primitive, of equal probability); "task_share" and "share"
        the shares that prefer that task, and that task with those actions. When the
        truth is known: "judged_in", the state they are judged against (see
        `judged_against`); "true_J" of that task there; and per criterion the "optimum"
        with the "share" of replicas at it (`optimal_in`): each of those prefers it, or is
        undecided between choices that are all optimal. None entries: no derivation that
        ends."""
        lay = self.layout
        s = state if isinstance(state, int) else lay.state_index(state)
        prefs = self._preferred(s)
        counts: dict[tuple[tuple[int, ...], tuple[int, ...]], int] = {}
        undecided = 0
        for pr in prefs:
            if pr is None:
                continue
            if pr[2]:
                undecided += 1
                continue
            counts[pr[:2]] = counts.get(pr[:2], 0) + 1
        out: dict[str, Any] = {"state": lay.states[s], "never_believed":
                               int(self.state.episodes[s].sum()) == 0,
                               "undecided": undecided / self.replicas}
        if not counts:
            out["task"] = None
        else:
            tasks: dict[tuple[int, ...], int] = {}
            for (tk, _), n in counts.items():
                tasks[tk] = tasks.get(tk, 0) + n
            task, n_task = max(tasks.items(), key=lambda kv: (kv[1], kv[0]))
            actions, n = max(((a, n) for (tk, a), n in counts.items() if tk == task),
                             key=lambda kv: (kv[1], kv[0]))
            out.update(task=[lay.primitives[e] for e in task],
                       task_share=n_task / self.replicas,
                       actions=[lay.actions[a] for a in actions], share=n / self.replicas)
        if self.truth is None:
            return out
        t = self.judged_against(s)
        out["judged_in"] = lay.states[t]
        if out["task"] is not None:
            out["true_J"] = self.true_J(t, task, actions)
        optimum: dict[str, Any] = {}
        for criterion in CRITERIA:
            opt = self.truth.optimum(t, criterion)
            if opt is None:
                optimum[criterion] = None
                continue
            otask, _, J = opt
            best = self.truth.task_optimum[t] if criterion == "task" else None
            sets = (list(best.actions) if best is not None and best.actions else
                    [self.truth.optimal_actions[t][e] for e in otask])
            optimum[criterion] = {"task": [lay.primitives[e] for e in otask],
                                  "actions": [lay.actions[ok[0]] for ok in sets],
                                  "true_J": J,
                                  "share": float(self.optimal_in(s, t, criterion).mean())}
        out["optimum"] = optimum
        return out

    # -- JSON -------------------------------------------------------------------

    def judgements(self) -> dict[str, dict[str, Any]] | None:
        """Per state some replica believed: what the report judges its automata against:
        "judged_in" (`judged_against`), "criterion" (the run's), "at_optimum" (the share of
        replicas at that optimum, `optimal_in`) and the "starred" choices (`starred`), by
        name. None when the truth is unknown."""
        if self.truth is None:
            return None
        lay = self.layout
        out: dict[str, dict[str, Any]] = {}
        for s, name in enumerate(self.states):
            if not int(self.state.episodes[s].sum()):
                continue
            t = self.judged_against(s)
            star = self.starred(s)
            out[name] = {
                "judged_in": lay.states[t], "criterion": self.criterion,
                "at_optimum": float(self.optimal_in(s, t).mean()),
                "starred": {
                    "productions": {lay.nonterminals[x]: [lay.production_text[i] for i in ids]
                                    for x, ids in star["productions"].items()},
                    "actions": {lay.primitives[e]: [lay.actions[a] for a in ids]
                                for e, ids in star["actions"].items()}},
            }
        return out

    # -- a context-free command's learned grammar ------------------------------------

    def grammar(self, state: str | int) -> dict[str, Any] | None:
        """For a context-free command, what its derivations do under the probabilities
        learned in `state` (None for a regular command): from the replicas' mean p, the
        probability that a derivation ends ("termination"), the expected numbers of
        productions and primitive tasks ("expected_productions", "expected_length"; None
        when infinite), the largest spectral radius of the first-moment matrices reached
        ("spectral_radius") and the verdict ("kind", one of `GRAMMAR_KINDS`); per replica,
        the share of each verdict ("replicas") and the least termination probability
        ("termination_min"); and a "warning" (None when every replica's grammar and the
        mean's are subcritical)."""
        lay, c = self.layout, self.command
        if not lay.command_context_free[c]:
            return None
        s = state if isinstance(state, int) else lay.state_index(state)
        mean = moments(lay, c, self.state.p[s].mean(axis=1))
        each = moments(lay, c, self.state.p[s])
        kinds = each.kinds
        shares = {k: float((kinds == j).mean()) for j, k in enumerate(GRAMMAR_KINDS)}
        return {
            "termination": float(mean.termination),
            "expected_productions": _finite(float(mean.productions)),
            "expected_length": _finite(float(mean.length)),
            "spectral_radius": float(mean.radius),
            "kind": mean.kind,
            "replicas": shares,
            "termination_min": float(each.termination.min()),
            "warning": _grammar_warning(lay.states[s], mean, shares, self.replicas,
                                        self.options.max_derivation),
        }

    def to_json(self) -> dict[str, Any]:
        """The stable JSON schema (see the module docstring) as JSON-ready data:
        `json.dumps(result.to_json())` gives the text."""
        return {
            "command": self.command_name,
            "episodes": self.episodes,
            "replicas": self.replicas,
            "seed": self.seed,
            "engine": self.engine,
            "options": self.options.to_dict(),
            "criterion": self.criterion,
            "final": self.final(),
            "optimal": self.optimal(),
            "at_optimum": self.at_optimum,
            "at_optimum_where_used": (None if (w := self.where_used()) is None else
                                      {s: v["at_optimum"] for s, v in w.items()}),
            "preferences": {name: self.preference(s) for s, name in enumerate(self.states)},
            "judgements": self.judgements(),
            "grammar": (None if not self.layout.command_context_free[self.command] else
                        {name: self.grammar(s) for s, name in enumerate(self.states)}),
        }


def _finite(x: float) -> float | None:
    return x if np.isfinite(x) else None


def _grammar_warning(state: str, mean: Moments, shares: dict[str, float], replicas: int,
                     limit: int) -> str | None:
    """What the report says when learning took a context-free command's derivations
    towards a critical or supercritical grammar (None when it did not)."""
    where = f"the probabilities learned in state {state}"
    kind = mean.kind
    if kind == "supercritical":
        head = (f"{where} make the grammar supercritical: a derivation ends with probability "
                f"{float(mean.termination):.6g}, and the others stop at the derivation limit "
                f"({limit} productions)")
    elif kind == "critical":
        head = (f"{where} make the grammar critical: derivations end, but their expected "
                f"length is infinite")
    elif kind == "near-critical":
        head = (f"{where} make the grammar near-critical (spectral radius "
                f"{float(mean.radius):.6g}): a derivation uses {float(mean.productions):.6g} "
                f"productions on average, against a limit of {limit}")
    else:
        head = None
    worse = [(k, v) for k, v in shares.items() if k != "subcritical" and v > 0]
    tail = None
    if worse and replicas > 1:
        tail = "; ".join(f"{100 * v:.3g}% of replicas {k}" for k, v in reversed(worse))
    if head is None and tail is None:
        return None
    if head is None:
        return f"{where}: {tail}"
    return head if tail is None else f"{head} ({tail})"
