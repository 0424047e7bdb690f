"""Calibration: measure an environment's reliabilities and write them as a scenario.

Works with any environment backend. The state of an episode is the one the
environment knows to be true (a `true_state` attribute naming it, as the
simulator and the cell have), else the one it reports, else the previous
one (as a learner believes it: an environment without `true_state` must
report every change). Every state must occur (the cell with
`lights=alternate` visits both of its). Every *arm* of the
command (a task with an action for each of its primitive tasks, as
`hlsa.Arms` lists them) is run `trials` times in every state: each episode
runs the arm with the fewest trials so far in the state the environment
reports. From the outcomes it estimates, with 95 % Wilson intervals:

* every action's success rate per state, overall and by the outcome of each
  earlier primitive task of the episode (`none`: not run before, `success`,
  `failure`, as a scenario's `[[when]]` rules say it);
* every arm's whole-task success rate and its J = 1 - R + rho*C (the
  machine's declared costs), hence the measured optimum by the whole-task
  criterion, and whether its interval separates it from the runner-up;
* the mean cost each action took, when the environment says (an environment
  with a `last_cost` attribute after `execute`, as the cell has: its time over
  10 s), beside the declared cost.

An action's rates *depend* on an earlier primitive task when a chi-square
test of independence between its outcome and that task's status rejects at
`alpha` (default 0.001) with at least 5 expected counts per cell; of several,
the strongest is kept (a scenario's rule conditions on one primitive task).
The scenario then gets the rate with that task not run (or overall, if it
always ran) in `[reliability]`, and a `[[when]]` rule per outcome with the
rates after it. The scenario's own optimum (`hlsa.GroundTruth`, which
follows the rules) is reported beside the measured one, so that the model is
checked against the data.

>>> import copy, hlsa
>>> from hlsa.model.machine import EXAMPLE, Machine
>>> data = copy.deepcopy(EXAMPLE)          # S -> e1 S | e2, made finite: S -> e1 e2 | e2
>>> data["commands"][0]["nonterminals"][0]["productions"][0] = {
...     "terminals": ["e1", "e2"], "probability": [0.25]}
>>> m = Machine.model_validate(data)
>>> sc = hlsa.Scenario.parse('[scenario]\\nepisodes = 10\\n[reliability]\\n'
...                          'a1 = 0.9\\na2 = 0.3\\na3 = 0.8\\n', m)
>>> cal = calibrate(m, hlsa.Simulator(sc, seed=1), trials=400)
>>> round(cal.rate("nominal", "a3").value, 1), cal.optimum("nominal").name
(0.8, 'e2:a3')
>>> hlsa.Scenario.parse(cal.scenario_text(episodes=10), m).reliability.round(1).tolist()
[[0.9, 0.3, 0.8]]
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..backends.base import Environment, hook
from ..errors import BackendError, OptionsError
from ..model.layout import Layout
from ..model.machine import Machine
from ..simulation.dependence import Dependence
from ..simulation.scenario import OUTCOMES, Scenario

__all__ = ["ALPHA", "Calibration", "Counts", "Rate", "TaskRate", "calibrate", "measure_backend",
           "merge", "takes_replica", "wilson"]

#: Significance of the dependence test.
ALPHA = 0.001
_Z = 1.959963984540054


@dataclass(frozen=True)
class Rate:
    """A measured success rate: successes of trials, with its 95 % Wilson interval."""

    successes: int
    trials: int

    @property
    def value(self) -> float:
        return self.successes / self.trials if self.trials else float("nan")

    @property
    def interval(self) -> tuple[float, float]:
        return wilson(self.successes, self.trials)

    def text(self) -> str:
        lo, hi = self.interval
        return f"{self.value:.3f} [{lo:.3f}, {hi:.3f}] n={self.trials}"


def wilson(successes: int, trials: int, z: float = _Z) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion ((nan, nan) without trials).

    >>> [round(x, 4) for x in wilson(9, 10)]
    [0.5958, 0.9821]
    """
    if trials <= 0:
        return (float("nan"), float("nan"))
    p = successes / trials
    d = 1.0 + z * z / trials
    c = (p + z * z / (2 * trials)) / d
    h = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / d
    return (max(0.0, c - h), min(1.0, c + h))


@dataclass(frozen=True)
class TaskRate:
    """A whole task (an arm) in one state: its success rate and J with intervals."""

    arm: int
    name: str
    rate: Rate
    rho_cost: float

    @property
    def J(self) -> float:
        return 1.0 - self.rate.value + self.rho_cost

    @property
    def J_interval(self) -> tuple[float, float]:
        lo, hi = self.rate.interval
        return (1.0 - hi + self.rho_cost, 1.0 - lo + self.rho_cost)


class Counts:
    """Raw outcomes: per state, action and context (each primitive's status) and per arm."""

    def __init__(self, lay: Layout, n_arms: int) -> None:
        S, A = lay.n_states, lay.n_actions
        self.lay = lay
        #: (s, a, context) -> [trials, successes]; context: a status per primitive task
        self.actions: dict[tuple[int, int, tuple[int, ...]], list[int]] = {}
        self.arms = np.zeros((S, n_arms, 2), dtype=np.int64)
        self.cost = np.zeros((S, A, 2))          # sum of costs, how many
        self.episodes = np.zeros(S, dtype=np.int64)

    def to_data(self) -> dict[str, Any]:
        return {"actions": [[s, a, list(c), n, k] for (s, a, c), (n, k) in self.actions.items()],
                "arms": self.arms.tolist(), "cost": self.cost.tolist(),
                "episodes": self.episodes.tolist()}

    def add(self, data: dict[str, Any]) -> None:
        """Add the counts of `to_data()` of another run."""
        for s, a, c, n, k in data["actions"]:
            row = self.actions.setdefault((s, a, tuple(c)), [0, 0])
            row[0] += n
            row[1] += k
        self.arms += np.asarray(data["arms"], dtype=np.int64)
        self.cost += np.asarray(data["cost"])
        self.episodes += np.asarray(data["episodes"], dtype=np.int64)


def _run(env: Environment, lay: Layout, arms: Any, trials: int, max_episodes: int,
         progress: Callable[[int, int], None] | None, first_episode: int = 0) -> Counts:
    """The measuring loop (see the module docstring)."""
    K = len(arms)
    counts = Counts(lay, K)
    learnable = np.flatnonzero(arms.learnable)
    S = lay.n_states
    seen = np.zeros(S, dtype=bool)
    set_episode = hook(env, "set_episode")
    end_episode = hook(env, "end_episode")
    target = trials * len(learnable)
    belief: str | None = None
    for t in range(max_episodes):
        # every state seen so far done: stop (a state not seen by then is not measured)
        if seen.any() and all(counts.arms[s, learnable, 0].min() >= trials
                              for s in np.flatnonzero(seen)):
            break
        if set_episode is not None:
            set_episode(first_episode + t)
        reported = env.observe()
        truth = getattr(env, "true_state", None)
        if isinstance(truth, str):
            state = truth
        elif reported is not None:
            state = reported
        elif belief is not None:
            state = belief
        else:
            raise BackendError(f"calibration needs the state of every episode, and the "
                               f"environment reported none in episode {first_episode + t}")
        belief = state
        s = lay.state_index(state)
        seen[s] = True
        counts.episodes[s] += 1
        n = counts.arms[s, learnable, 0]
        k = int(learnable[int(np.argmin(n))])
        if counts.arms[s, k, 0] < trials:
            ok = _episode(env, lay, arms, k, s, counts)
            counts.arms[s, k, 0] += 1
            counts.arms[s, k, 1] += int(ok)
        if end_episode is not None:
            end_episode(False)
        if progress is not None:
            done = int(np.minimum(counts.arms[seen][:, learnable, 0], trials).sum())
            progress(done, target * max(1, int(seen.sum())))
    return counts


def _episode(env: Environment, lay: Layout, arms: Any, k: int, s: int,
             counts: Counts) -> bool:
    status = [0] * lay.n_primitives
    ok = True
    for e, a in zip(arms.tasks[k], arms.actions[k, :arms.length[k]].tolist(), strict=True):
        out = env.execute(lay.primitives[e], lay.actions[a])
        if type(out) is not bool:
            raise BackendError(f"execute({lay.primitives[e]!r}, {lay.actions[a]!r}) returned "
                               f"{out!r}, not a bool")
        row = counts.actions.setdefault((s, a, tuple(status)), [0, 0])
        row[0] += 1
        row[1] += int(out)
        cost = getattr(env, "last_cost", None)
        if isinstance(cost, int | float) and not isinstance(cost, bool):
            counts.cost[s, a] += (float(cost), 1.0)
        status[e] = 1 if out else 2
        ok = ok and out
    return ok


def calibrate(machine: Machine | Layout, env: Environment, trials: int = 100,
              command: str | None = None, *, max_episodes: int | None = None,
              alpha: float = ALPHA,
              progress: Callable[[int, int], None] | None = None,
              counts: Counts | None = None) -> Calibration:
    """Measure `env` (see the module docstring); `counts` instead of measuring: analyse
    counts gathered elsewhere (e.g. by several environments, `merge`)."""
    from ..baselines.arms import Arms

    lay = Layout.of(machine)
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise OptionsError(f"trials must be a positive whole number, not {trials!r}")
    arms = Arms.of(lay, command)
    if counts is None:
        limit = max_episodes if max_episodes is not None else \
            2 * trials * len(arms) * lay.n_states + 100
        counts = _run(env, lay, arms, trials, limit, progress)
    return Calibration(lay, arms, counts, trials, alpha)


def merge(parts: Sequence[dict[str, Any]], lay: Layout, n_arms: int) -> Counts:
    """The counts of several runs (`Counts.to_data()` of each) added up."""
    out = Counts(lay, n_arms)
    for p in parts:
        out.add(p)
    return out


def _chi2_p(table: np.ndarray) -> float | None:
    """p-value of the chi-square test of independence of a 2 x k table (k = 2 or 3), or
    None when some expected count is below 5."""
    table = table[:, table.sum(axis=0) > 0]
    if table.shape[1] < 2:
        return None
    total = table.sum()
    expected = table.sum(axis=1, keepdims=True) @ table.sum(axis=0, keepdims=True) / total
    if (expected < 5).any():
        return None
    chi2 = float(((table - expected) ** 2 / expected).sum())
    df = table.shape[1] - 1
    if df == 1:
        return math.erfc(math.sqrt(chi2 / 2.0))
    return math.exp(-chi2 / 2.0) if df == 2 else None


class Calibration:
    """What a calibration measured, and the scenario it makes (`from_dict` reads back
    `to_dict()`, e.g. to write the scenario again with another `alpha`)."""

    def __init__(self, lay: Layout, arms: Any, counts: Counts, trials: int,
                 alpha: float) -> None:
        self.layout = lay
        self.arms = arms
        self.counts = counts
        self.trials = trials
        self.alpha = alpha
        self.measured = counts.arms[:, :, 0].sum(axis=1) > 0          # [S]
        self.dependence = self._dependence()

    @classmethod
    def from_dict(cls, data: dict[str, Any], machine: Machine | Layout,
                  alpha: float | None = None) -> Calibration:
        """A calibration from its `to_dict()` data, for the same machine."""
        from ..baselines.arms import Arms

        lay = Layout.of(machine)
        if data.get("machine") != lay.machine.name:
            raise OptionsError(f"the calibration is of machine {data.get('machine')!r}, not "
                               f"{lay.machine.name}")
        arms = Arms.of(lay, data.get("command"))
        counts = Counts(lay, len(arms))
        try:
            counts.add(data["counts"])
        except (KeyError, TypeError, ValueError) as exc:
            raise OptionsError(f"not the data of a calibration: {exc}") from None
        return cls(lay, arms, counts, int(data["trials"]),
                   float(data["alpha"] if alpha is None else alpha))

    # -- rates ----------------------------------------------------------------

    def _table(self, s: int, a: int) -> dict[tuple[int, ...], list[int]]:
        return {c: v for (s_, a_, c), v in self.counts.actions.items() if s_ == s and a_ == a}

    def rate(self, state: str, action: str, after: str | None = None,
             outcome: str | None = None) -> Rate:
        """The success rate of `action` in `state`; with `after` and `outcome`, in the
        executions where primitive `after` last had that outcome (`none`, `success`,
        `failure`)."""
        lay = self.layout
        s, a = lay.state_index(state), lay.actions.index(action)
        e = None if after is None else lay.primitives.index(after)
        o = None if outcome is None else OUTCOMES.index(outcome)
        n = k = 0
        for c, (ni, ki) in self._table(s, a).items():
            if e is None or c[e] == o:
                n += ni
                k += ki
        return Rate(k, n)

    def _split(self, s: int, a: int, e: int) -> np.ndarray:
        """[2, 3]: failures and successes of action a by the status of primitive e."""
        out = np.zeros((2, 3), dtype=np.int64)
        for c, (n, k) in self._table(s, a).items():
            out[1, c[e]] += k
            out[0, c[e]] += n - k
        return out

    def _dependence(self) -> dict[int, int]:
        """action -> the primitive its rates depend on most (in any state), if any."""
        lay = self.layout
        out: dict[int, int] = {}
        for a in range(lay.n_actions):
            best: tuple[float, int] | None = None
            own = int(lay.action_primitive[a])
            for e in range(lay.n_primitives):
                if e == own:
                    continue
                for s in np.flatnonzero(self.measured):
                    p = _chi2_p(self._split(int(s), a, e))
                    if p is not None and p < self.alpha and (best is None or p < best[0]):
                        best = (p, e)
            if best is not None:
                out[a] = best[1]
        return out

    def base_rate(self, s: int, a: int) -> Rate:
        """The rate the scenario's `[reliability]` gets: with the action's dependence, when
        that primitive had not run (if ever), else overall."""
        e = self.dependence.get(a)
        t = self._split(s, a, e) if e is not None else None
        if t is not None and t[:, 0].sum() > 0:
            return Rate(int(t[1, 0]), int(t[:, 0].sum()))
        return self.rate(self.layout.states[s], self.layout.actions[a])

    # -- whole tasks ------------------------------------------------------------

    def task_rates(self, state: str) -> list[TaskRate]:
        """Every arm measured in `state`, least J first."""
        s = self.layout.state_index(state)
        out = []
        for k in np.flatnonzero(self.arms.learnable):
            n, succ = self.counts.arms[s, k]
            if n:
                out.append(TaskRate(int(k), self.arms.name(int(k)), Rate(int(succ), int(n)),
                                    float(self.arms.rho_cost[k])))
        return sorted(out, key=lambda r: (r.J, r.arm))

    def optimum(self, state: str) -> TaskRate:
        """The measured whole-task optimum of `state`."""
        rates = self.task_rates(state)
        if not rates:
            raise OptionsError(f"state {state} was not measured")
        return rates[0]

    def resolved(self, state: str) -> bool:
        """True when the optimum's J interval lies below every other arm's."""
        rates = self.task_rates(state)
        return len(rates) < 2 or all(rates[0].J_interval[1] < r.J_interval[0]
                                     for r in rates[1:])

    # -- the scenario -------------------------------------------------------------

    def scenario(self, episodes: int = 400, initial_state: str | None = None,
                 fill: str | None = None) -> Scenario:
        """The calibrated scenario, validated for the machine (`fill`: see `scenario_text`)."""
        return Scenario.parse(self.scenario_text(episodes, initial_state, fill=fill),
                              self.layout, "<calibrated>")

    def model_optimum(self, state: str) -> str:
        """The whole-task optimum the calibrated scenario implies (its rules followed)."""
        sc = self.scenario(fill=state)
        s = self.layout.state_index(state)
        J = self.arms.true_J(sc.reliability, Dependence(sc) if sc.rules else None)[s]
        J = np.where(self.arms.learnable, J, np.inf)
        return self.arms.name(int(np.argmin(J)))

    def _missing(self) -> list[str]:
        return [st for st, m in zip(self.layout.states, self.measured, strict=True) if not m]

    def scenario_text(self, episodes: int = 400, initial_state: str | None = None,
                      header: str = "", fill: str | None = None) -> str:
        """The scenario as TOML: measured rates, intervals in comments. A state that was
        not measured is an error, unless `fill` names a measured state whose values it
        then gets (said in a comment)."""
        lay = self.layout
        missing = self._missing()
        if missing and (fill is None or fill in missing):
            why = "" if fill is None else f", and neither was {fill}"
            raise OptionsError(f"no episode was in state {', '.join(missing)}{why}: a "
                               f"scenario needs every state's reliabilities (make the "
                               f"environment visit it; the cell: --backend-arg "
                               f"lights=alternate; or give its values of a measured state)")
        # the state whose measurements each state gets
        src = [s if self.measured[s] else lay.state_index(fill)  # type: ignore[arg-type]
               for s in range(lay.n_states)]
        lines = [f"# {line}".rstrip() for line in header.splitlines()] if header else []
        lines += ["# Measured by calibration: success rates with 95% Wilson intervals "
                  "(n = trials)."]
        if missing:
            lines.append(f"# Not measured: {', '.join(missing)}; given the values of {fill}.")
        lines += ["", "[scenario]", f"episodes = {episodes}",
                  f'initial_state = "{initial_state or lay.states[0]}"', "", "[reliability]"]
        for a, name in enumerate(lay.actions):
            rates = [self.base_rate(src[s], a) for s in range(lay.n_states)]
            lines.append(f"{name} = {_values(lay, rates)}"
                         f"   # {'; '.join(r.text() for r in rates)}")
        by_rule: dict[tuple[int, int], list[int]] = {}
        for a, e in sorted(self.dependence.items()):
            for o in (1, 2):
                if any(self._split(s, a, e)[:, o].sum() for s in range(lay.n_states)):
                    by_rule.setdefault((e, o), []).append(a)
        for (e, o), acts in sorted(by_rule.items()):
            lines += ["", "[[when]]", f'after = "{lay.primitives[e]}"',
                      f'outcome = "{OUTCOMES[o]}"']
            parts, notes = [], []
            for a in acts:
                rates, texts = [], []
                for s in range(lay.n_states):
                    t = self._split(src[s], a, e)
                    r = Rate(int(t[1, o]), int(t[:, o].sum()))
                    rates.append(r if r.trials else self.base_rate(src[s], a))
                    texts.append(r.text() if r.trials else "never seen: its [reliability]")
                parts.append(f"{lay.actions[a]} = {_values(lay, rates)}")
                notes.append(f"# {lay.actions[a]}: {'; '.join(texts)}")
            lines += [*notes, f"reliability = {{ {', '.join(parts)} }}"]
        return "\n".join(lines) + "\n"

    # -- reports ------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """Everything measured, as JSON-able data."""
        lay = self.layout
        states: dict[str, Any] = {}
        for s, st in enumerate(lay.states):
            if not self.measured[s]:
                states[st] = None
                continue
            acts = {}
            for a, name in enumerate(lay.actions):
                r = self.rate(st, name)
                n_cost = self.counts.cost[s, a, 1]
                acts[name] = {"successes": r.successes, "trials": r.trials,
                              "rate": r.value, "interval": list(r.interval),
                              "declared_cost": float(lay.cost[a]),
                              "measured_cost": (float(self.counts.cost[s, a, 0] / n_cost)
                                                if n_cost else None)}
                e = self.dependence.get(a)
                if e is not None:
                    acts[name]["depends_on"] = lay.primitives[e]
                    acts[name]["by_outcome"] = {
                        OUTCOMES[o]: {"successes": int(t[1, o]), "trials": int(t[:, o].sum())}
                        for t in [self._split(s, a, e)] for o in range(3) if t[:, o].sum()}
            tasks = [{"task": r.name, "successes": r.rate.successes, "trials": r.rate.trials,
                      "rate": r.rate.value, "interval": list(r.rate.interval), "J": r.J,
                      "J_interval": list(r.J_interval)} for r in self.task_rates(st)]
            states[st] = {"episodes": int(self.counts.episodes[s]), "actions": acts,
                          "tasks": tasks, "optimum": tasks[0]["task"] if tasks else None,
                          "resolved": self.resolved(st), "model_optimum":
                          self.model_optimum(st)}
        return {"machine": lay.machine.name, "command": lay.commands[self.arms.command],
                "trials": self.trials, "alpha": self.alpha, "states": states,
                "counts": self.counts.to_data()}

    def format(self, top: int = 5) -> str:
        """A plain-text report: actions, the best whole tasks, the optima."""
        lay = self.layout
        out = [f"calibration of machine {lay.machine.name}, command "
               f"{lay.commands[self.arms.command]}: {self.trials} trials of every task "
               f"per state (95% Wilson intervals)"]
        for s, st in enumerate(lay.states):
            if not self.measured[s]:
                out.append(f"\nstate {st}: not measured (no episode was in it)")
                continue
            out.append(f"\nstate {st} ({int(self.counts.episodes[s])} episodes)")
            out.append(f"  {'action':<8} {'success rate [interval] n':<32} {'cost':>6} "
                       f"{'declared':>8}  depends on")
            for a, name in enumerate(lay.actions):
                r = self.rate(st, name)
                n_cost = self.counts.cost[s, a, 1]
                cost = f"{self.counts.cost[s, a, 0] / n_cost:6.3f}" if n_cost else f"{'-':>6}"
                e = self.dependence.get(a)
                dep = ""
                if e is not None:
                    t = self._split(s, a, e)
                    dep = f"{lay.primitives[e]}: " + ", ".join(
                        f"{OUTCOMES[o]} {t[1, o] / t[:, o].sum():.3f} (n={t[:, o].sum()})"
                        for o in range(3) if t[:, o].sum())
                out.append(f"  {name:<8} {r.text():<32} {cost} {float(lay.cost[a]):8.3f}  "
                           f"{dep}")
            rates = self.task_rates(st)
            out.append(f"  best whole tasks (of {len(rates)}):")
            for r in rates[:top]:
                lo, hi = r.J_interval
                out.append(f"    J {r.J:.3f} [{lo:.3f}, {hi:.3f}]  R {r.rate.text():<30} "
                           f"{r.name}")
            verdict = "resolved" if self.resolved(st) else "not resolved by the intervals"
            out.append(f"  measured optimum: {rates[0].name} ({verdict})")
            out.append(f"  the calibrated scenario's optimum: {self.model_optimum(st)}")
        return "\n".join(out)


def _values(lay: Layout, rates: list[Rate]) -> str:
    """One number, or a per-state table when the states differ."""
    vals = [round(r.value, 4) if r.trials else 0.0 for r in rates]
    if len(set(vals)) == 1:
        return f"{vals[0]}"
    return "{ " + ", ".join(f"{st} = {v}" for st, v in zip(lay.states, vals, strict=True)) + " }"


def _measure_part(args: tuple[str, str, dict[str, Any], int, str | None, int, int]
                  ) -> dict[str, Any]:
    """One worker of `measure_backend`: its own environment (`replica`), its share."""
    from ..backends.registry import create

    backend, machine_json, options, trials, command, limit, first = args
    machine = Machine.model_validate_json(machine_json)
    from ..baselines.arms import Arms

    lay = Layout.of(machine)
    arms = Arms.of(lay, command)
    env = create(backend, machine, options)
    try:
        return _run(env, lay, arms, trials, limit, None, first).to_data()
    finally:
        env.close()


def takes_replica(factory: Callable[..., Any]) -> bool:
    """True when a backend's factory has a `replica` option."""
    import inspect

    try:
        return "replica" in inspect.signature(factory).parameters
    except (TypeError, ValueError):
        return False


def measure_backend(machine: Machine, backend: str, options: dict[str, Any], trials: int,
                    command: str | None = None, *, jobs: int = 1, alpha: float = ALPHA,
                    progress: Callable[[int, int], None] | None = None,
                    start_method: str = "spawn") -> Calibration:
    """Calibrate backend `backend` with `options`: with `jobs` > 1, that many environments
    in worker processes (the backend must take a `replica` option, which tells them
    apart; each runs its share of the trials). BackendError when the environment fails."""
    from ..backends.registry import create, find
    from ..baselines.arms import Arms

    lay = Layout.of(machine)
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise OptionsError(f"trials must be a positive whole number, not {trials!r}")
    arms = Arms.of(lay, command)
    limit = 2 * trials * len(arms) * lay.n_states + 100
    if jobs <= 1:
        env = create(backend, machine, options)
        try:
            counts = _run(env, lay, arms, trials, limit, progress)
        finally:
            env.close()
        return Calibration(lay, arms, counts, trials, alpha)
    if not takes_replica(find(backend)):
        raise OptionsError(f"jobs={jobs} needs a backend with a replica option (to give every "
                           f"worker its own episodes); backend {backend!r} has none")
    if "replica" in options:
        raise OptionsError("with jobs > 1 every worker gets its own replica option: do not "
                           "give one")
    import multiprocessing as mp

    shares = [trials // jobs + (1 if j < trials % jobs else 0) for j in range(jobs)]
    work = [(backend, machine.model_dump_json(), {**options, "replica": str(j)}, n, command,
             2 * n * len(arms) * lay.n_states + 100, 0) for j, n in enumerate(shares) if n]
    with mp.get_context(start_method).Pool(len(work)) as pool:
        parts = pool.map(_measure_part, work)
    return Calibration(lay, arms, merge(parts, lay, len(arms)), trials, alpha)
