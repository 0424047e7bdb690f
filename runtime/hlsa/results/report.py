"""The text report of a run: per state, final probabilities, the optimum, the task.

Plain text with aligned columns and no dependencies; what `grammarc run`
prints. Per state: every conflicting subset's productions and every
primitive's actions with their final probability (mean ± spread over
replicas), their mean J estimate and their true J, the optimum marked `*`,
the fraction of replicas at the optimum, and the most probable task. Each
state's automata are judged against one state (where their believers really
were at the end: `RunResult.judged_against`) by one criterion (the run's:
per production, or as a whole task with `valuation = "task"`), and the
report says which; see `hlsa.results.run_result` for the definitions. A
single learner's run (`RunResult.of_learner`) shows its own values instead
of means and spreads, with its reliability estimates and counts, and the
optimum only when its environment knew it.

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> from hlsa.simulation.scenario import Scenario
>>> from hlsa.engines.vectorized import simulate
>>> m = Machine.model_validate(EXAMPLE)
>>> sc = Scenario.parse('[scenario]\\nepisodes = 200\\n[reliability]\\n'
...                     'a1 = 0.2\\na2 = 0.5\\na3 = 0.9\\n', m)
>>> print(format_report(simulate(m, sc, replicas=20, seed=1)))
tiny / go: 20 replicas x 200 episodes, seed 1, scenario <scenario>
options: scheme=paper valuation=production propagation=expected on_failure=continue
         f_R=1 f_q=1 f_p=1 max_derivation=10000
p/q: mean ± standard deviation over replicas; J est: mean estimate
judged per production (this run's criterion): * marks the optimum
<BLANKLINE>
nominal: 100% of replicas prefer task e2 (95% with actions a3), true J 0.400
  the optimum per production: that task (true J 0.400), 95% of replicas at it
  the optimum as a whole task: that task (true J 0.400), 95% of replicas at it
<BLANKLINE>
state nominal: 95.0% of replicas at the optimum per production
  subset  production                 p  J est  J true
  S       S -> e1 S      0.006 ± 0.011  0.984   0.900
          S -> e2     *  0.994 ± 0.011  0.408   0.400
  primitive  action                 q  J est  J true
  e1         a1      *  1.000 ± 0.000  0.984   0.900
  e2         a2         0.068 ± 0.216  0.770   0.700
             a3      *  0.932 ± 0.216  0.410   0.400
  most probable task: e2 (p = 0.994, J = 0.408 ± 0.063)
  optimal task per production: e2 (true J = 0.400)
  optimal task as a whole task: e2 (true J = 0.400)
"""

from __future__ import annotations

import numpy as np

from ..learning.detectors import DETECTORS
from ..learning.estimates import Cache, action_cost, production_cost
from ..learning.schemes import SCHEMES
from .run_result import RunResult

__all__ = ["format_report"]


def _table(rows: list[list[str]], right: set[int]) -> list[str]:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    out = []
    for r in rows:
        cells = [c.rjust(w) if i in right else c.ljust(w)
                 for i, (c, w) in enumerate(zip(r, widths, strict=True))]
        out.append("  " + "  ".join(cells).rstrip())
    return out


def _num(x: float, digits: int = 3) -> str:
    return "n/a" if not np.isfinite(x) else f"{x:.{digits}f}"


def format_report(result: RunResult) -> str:
    """The run as plain text (see the module docstring)."""
    r, lay, st, truth, scenario = result, result.layout, result.state, result.truth, \
        result.scenario
    if r.replicas == 1 and (r.environment is not None or truth is None or scenario is None):
        return _format_single(result)
    # many replicas: against a scenario, or a batch environment (which may know the truth)
    opt = r.options
    source = f"scenario {scenario.name}" if scenario is not None else \
        (r.environment or "a batch environment")
    lines = _header(r, f"{r.replicas} replicas x {r.episodes} episodes", source)
    lines.append("p/q: mean ± standard deviation over replicas; J est: mean estimate"
                 + ("" if truth is not None else
                    "; the optimum is unknown (the environment gives no true reliabilities)"))
    if truth is not None:
        lines.append(_star_legend(r))
    lines += _warnings(r)
    known = truth is not None
    nts = lay.learning_nonterminals(r.command)
    prims = lay.used_primitives(r.command)
    lines.append("")
    lines += _summary(r)
    for s, name in enumerate(lay.states):
        R_s, q_s = st.R[s], st.q[s]
        if not int(st.episodes[s].sum()):
            continue
        t = r.judged_against(s) if known else s
        star = r.starred(s)
        lines.append("")
        if not known:
            lines.append(f"state {name}: optimum unknown")
        else:
            frac = float(r.optimal_in(s, t).mean())
            lines.append(f"state {name}{_basis(r, s, t)}: {100 * frac:.1f}% of replicas at "
                         f"the optimum {_CRITERION[r.criterion]}")
        rows = [["subset", "production", "", "p", "J est", *(["J true"] * known)]]
        cache: Cache = {}
        for x in nts:
            best = star["productions"].get(x, ())
            for k, i in enumerate(lay.nonterminal_productions[x]):
                pm, ps = float(st.p[s, i].mean()), float(st.p[s, i].std())
                J = production_cost(lay, R_s, q_s, i, opt.propagation, cache)
                rows.append([lay.nonterminals[x] if k == 0 else "", lay.production_text[i],
                             "*" if i in best else "", f"{pm:.3f} ± {ps:.3f}",
                             _num(float(np.mean(J))),
                             *([_num(float(truth.production_cost[t, i]))] if truth else [])])
        if len(rows) > 1:
            lines += _table(rows, {3, 4, 5})
        rows = [["primitive", "action", "", "q", "J est", *(["J true"] * known)]]
        for e in prims:
            best = star["actions"].get(e, ())
            for k, a in enumerate(lay.primitive_actions[e]):
                qm, qs = float(st.q[s, a].mean()), float(st.q[s, a].std())
                J = action_cost(lay, R_s, a)
                rows.append([lay.primitives[e] if k == 0 else "", lay.actions[a],
                             "*" if a in best else "", f"{qm:.3f} ± {qs:.3f}",
                             _num(float(np.mean(J))),
                             *([_num(float(truth.action_cost[t, a]))] if truth else [])])
        lines += _table(rows, {3, 4, 5})
        task = r.most_probable_task(s)
        if task.task is None:
            lines.append("  most probable task: none (its derivation never ends)")
        else:
            lines.append(f"  most probable task: {' '.join(task.task) or 'ε'} "
                         f"(p = {task.probability:.3f}, J = {_num(task.J_mean)} ± "
                         f"{_num(task.J_std)})")
        lines += _grammar_line(r, s)
        if truth is not None:
            lines += _optima(r, t)
    return "\n".join(lines)


#: How the report names each criterion.
_CRITERION = {"production": "per production", "task": "as a whole task"}


def _warnings(r: RunResult) -> list[str]:
    """A context-free command's warnings: the states whose learned probabilities took its
    derivations towards a critical or supercritical grammar."""
    out = []
    for name in r.states:
        g = r.grammar(name)
        if g is not None and g["warning"] is not None:
            out.append(f"warning: {g['warning']}")
    return out


def _grammar_line(r: RunResult, s: int) -> list[str]:
    """What a context-free command's derivations do under the probabilities learned in s."""
    g = r.grammar(s)
    if g is None:
        return []
    n, length = g["expected_productions"], g["expected_length"]
    size = ("their expected length is infinite" if n is None or length is None else
            f"{n:.3g} productions and {length:.3g} primitive tasks on average")
    return [f"  learned grammar ({g['kind']}): a derivation ends with probability "
            f"{g['termination']:.6g}; {size}"]


def _star_legend(r: RunResult) -> str:
    """What `*` marks, in words."""
    return f"judged {_CRITERION[r.criterion]} (this run's criterion): * marks the optimum"


def _basis(r: RunResult, s: int, t: int) -> str:
    """`, judged against T (...)` when the automata of s are judged in another state."""
    if t == s:
        return ""
    lay = r.layout
    mine = r.state.belief == s
    assert r.final_true is not None
    share = float((r.final_true[mine] == t).mean()) if mine.any() else 1.0
    who = "the environment really was" if r.replicas == 1 else (
        "its believers really were" if share == 1.0 else
        f"{100 * share:.0f}% of its believers really were")
    return f", judged against {lay.states[t]} (where {who} in the last episode)"


def _optima(r: RunResult, t: int) -> list[str]:
    """The optimal task of true state t by each criterion, labelled."""
    truth, lay = r.truth, r.layout
    assert truth is not None
    out = []
    for criterion, label in (("production", "per production"), ("task", "as a whole task")):
        opt = truth.optimum(t, criterion)
        if opt is None:
            out.append(f"  optimal task {label}: none (the optimal derivation never ends)")
        else:
            task, _, J = opt
            out.append(f"  optimal task {label}: "
                       f"{' '.join(lay.primitives[e] for e in task) or 'ε'} (true J = {J:.3f})")
    return out


def _summary(r: RunResult) -> list[str]:
    """A few plain lines per state: what the replicas prefer, what is best and who prefers
    it (judged where the replicas believing the state really were)."""
    lines = []
    many = r.replicas > 1
    for name in r.states:
        pref = r.preference(name)
        if pref is None or pref["never_believed"]:
            lines.append(f"{name}: never believed (its automata kept their initial values)")
            continue
        if pref.get("judged_in") not in (None, name):
            lines.append(f"{name}: believed while the environment was really in "
                         f"{pref['judged_in']}; judged there:")
            lead = "  "
        else:
            lead = f"{name}: "
        undecided = pref.get("undecided", 0.0)
        if pref["task"] is None:
            lines.append(f"{lead}no preferred task: " + (
                "every preferred task passes a tie" if undecided else
                "the preferred derivation never ends"))
        else:
            who = (f"{_pct(pref['task_share'])} of replicas prefer" if many else "prefers")
            line = f"{lead}{who} task {_task(pref['task'])}"
            if many and pref["share"] != pref["task_share"]:
                line += f" ({_pct(pref['share'])} with actions {' '.join(pref['actions'])})"
            else:
                line += f" with actions {' '.join(pref['actions'])}"
            if "true_J" in pref:
                line += f", true J {pref['true_J']:.3f}"
            if undecided:
                line += (f"; {_pct(undecided)} undecided (a tie on their preferred task)"
                         if many else "")
            lines.append(line)
        if pref["task"] is None and not undecided:
            continue
        for criterion in ("production", "task"):
            label = _CRITERION[criterion]
            o = (pref.get("optimum") or {}).get(criterion, False)
            if o is False:
                continue
            if o is None:
                lines.append(f"  the optimum {label}: none (its derivation never ends)")
                continue
            same = pref["task"] is not None and o["task"] == pref["task"] and \
                o["actions"] == pref["actions"]
            desc = "that task" if same else \
                f"{_task(o['task'])} with {' '.join(o['actions'])}"
            share = (f", {_pct(o['share'])} of replicas at it" if many else
                     (", at it" if o["share"] == 1.0 else ", not at it"))
            lines.append(f"  the optimum {label}: {desc} (true J {o['true_J']:.3f}){share}")
    return lines


def _task(names: list[str]) -> str:
    return " ".join(names) or "ε"


def _pct(x: float) -> str:
    return f"{100 * x:.0f}%" if x >= 0.01 or x == 0 else f"{100 * x:.1f}%"


def _header(r: RunResult, what: str, source: str) -> list[str]:
    """The run's first lines: machine, command, size, seed, source; options; changes of state."""
    opt = r.options
    scheme = SCHEMES.of(opt).describe()
    detector = DETECTORS.of(opt)
    detect = f" detect={detector.describe()}" if detector.active else ""
    lines = [
        f"{r.layout.machine.name} / {r.command_name}: {what}, seed {r.seed}"
        f"{'' if r.engine == 'numpy' else f' ({r.engine} engine)'}, {source}",
        f"options: scheme={scheme} valuation={opt.valuation} propagation={opt.propagation} "
        f"on_failure={opt.on_failure}",
        f"         f_R={opt.f_R:g} f_q={opt.f_q:g} f_p={opt.f_p:g}{detect} "
        f"max_derivation={opt.max_derivation}",
    ]
    if r.switches:
        lines.append("switches: " + ", ".join(
            f"before episode {s.at} -> {s.to}{'' if s.observed else ' (unobserved)'}"
            for s in r.switches))
    if r.scenario is not None and r.scenario.transitions is not None:
        lines.append(f"Markov state transitions "
                     f"({'observed' if r.scenario.transitions_observed else 'unobserved'})")
    return lines


def _where_used(r: RunResult, s: int) -> list[str]:
    """A line for automata whose believers were really in several states at the end (each
    judged in its own: `where_used`); with all of them in one, the block's basis says it."""
    used = r.where_used()
    info = None if used is None else used.get(r.states[s])
    if info is None or len(info["true"]) < 2:
        return []
    where = ", ".join(f"{t} ({100 * f:.0f}%)" for t, f in info["true"].items())
    return [f"  its believers were really in {where}: each judged against the optimum of "
            f"where it was, {100 * info['at_optimum']:.1f}% at it"]


def _format_single(r: RunResult) -> str:
    """One learner's run: its own values (no spread), counts, and the optimum if known."""
    lay, st, truth, opt = r.layout, r.state, r.truth, r.options
    lines = _header(r, f"1 learner x {r.episodes} episodes",
                    r.environment or "an environment that does not know the optimum")
    lines.append("p/q: the learner's probabilities; R est: its reliability estimate (n: "
                 "executions in the state); J est: its estimate")
    if truth is not None:
        lines.append(_star_legend(r))
    lines += _warnings(r)
    nts = lay.learning_nonterminals(r.command)
    prims = lay.used_primitives(r.command)
    known = truth is not None
    lines.append("")
    lines += _summary(r)
    for s, name in enumerate(lay.states):
        R_s, q_s = st.R[s], st.q[s]
        believed = int(st.episodes[s].sum())
        if not believed:
            continue
        t = r.judged_against(s) if known else s
        star = r.starred(s)
        lines.append("")
        head = f"state {name}: {believed} episode{'s' if believed != 1 else ''}"
        if known:
            at = bool(r.optimal_in(s, t)[0])
            head += (f"{_basis(r, s, t)}; {'at' if at else 'not at'} the optimum "
                     f"{_CRITERION[r.criterion]}")
        lines.append(head)
        lines += _where_used(r, s)
        rows = [["subset", "production", "", "p", "uses", "J est", *(["J true"] * known)]]
        cache: Cache = {}
        for x in nts:
            best = star["productions"].get(x, ())
            for k, i in enumerate(lay.nonterminal_productions[x]):
                J = production_cost(lay, R_s, q_s, i, opt.propagation, cache)
                rows.append([lay.nonterminals[x] if k == 0 else "", lay.production_text[i],
                             "*" if i in best else "", f"{float(st.p[s, i, 0]):.3f}",
                             str(int(st.uses[s, i, 0])), _num(float(np.mean(J))),
                             *([_num(float(truth.production_cost[t, i]))] if truth else [])])
        if len(rows) > 1:
            lines += _table(rows, {3, 4, 5, 6})
        rows = [["primitive", "action", "", "q", "R est", "n", "J est", *(["J true"] * known)]]
        for e in prims:
            best = star["actions"].get(e, ())
            for k, a in enumerate(lay.primitive_actions[e]):
                J = action_cost(lay, R_s, a)
                rows.append([lay.primitives[e] if k == 0 else "", lay.actions[a],
                             "*" if a in best else "", f"{float(st.q[s, a, 0]):.3f}",
                             f"{float(st.R[s, a, 0]):.3f}", str(int(st.executions[s, a, 0])),
                             _num(float(np.mean(J))),
                             *([_num(float(truth.action_cost[t, a]))] if truth else [])])
        lines += _table(rows, {3, 4, 5, 6, 7})
        task = r.most_probable_task(s)
        if task.task is None:
            lines.append("  most probable task: none (its derivation never ends)")
        else:
            lines.append(f"  most probable task: {' '.join(task.task) or 'ε'} "
                         f"(p = {task.probability:.3f}, J = {_num(task.J_mean)})")
        lines += _grammar_line(r, s)
        if truth is not None:
            lines += _optima(r, t)
    return "\n".join(lines)
