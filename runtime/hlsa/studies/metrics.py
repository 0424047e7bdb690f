"""What a study measures at each point: metric expressions and the columns they expand to.

A metric is written `NAME`, `NAME(ARGS)`, optionally followed by `@K` (after
episode K, counting from 1; without it, at the end of the run). A metric
that leaves out its state (or its production, action) stands for one column
per state (and per production, action):

- `at_optimum(STATE)`: the fraction of replicas at the optimum in STATE (as
  `RunResult.at_optimum`);
- `where_used(STATE)`: of the replicas believing STATE at the end, the
  fraction at the optimum of where they really were (at the end only);
- `p(PRODUCTION, STATE)`: the probability of a production (`p(S)`: each of
  S's; `p`: those of every conflicting subset);
- `q(ACTION, STATE)`: the probability of an action (`q(e1)`: each of e1's;
  `q`: those of every learning primitive); `R(ACTION, STATE)`: its
  reliability estimate (`R`: every action the command uses);
- `most_probable(PRODUCTION, STATE)`: the fraction of replicas whose most
  probable production of the subset is this one (ties count against it);
- `regret`: the cumulative regret, the sum over episodes of the true J of
  what ran minus the optimal true J of the state the environment was in;
- `prefers_optimum(production)`, `prefers_optimum(task)`: the fraction of
  replicas whose automata prefer the optimal task of the state they are
  really in, by either criterion;
- `reach(METRIC, X)`: the first episode after which the mean over replicas
  of METRIC (p, q, at_optimum or prefers_optimum, without `@`) is at least X
  (0: already before the first episode; none: never).

All but `reach` are means over replicas, with their spread.

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> from hlsa.model.layout import Layout
>>> lay = Layout.of(Machine.model_validate(EXAMPLE))
>>> [m.column for m in parse_metric("p@10", lay, 0)]
['p(S -> e1 S, nominal)@10', 'p(S -> e2, nominal)@10']
>>> parse_metric("reach(at_optimum, 0.9)", lay, 0)[0].column
'reach(at_optimum(nominal), 0.9)'
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

from ..errors import StudyError
from ..model.layout import Layout

__all__ = ["DEFAULT", "Metric", "parse_metric", "parse_metrics"]

#: Names of the metrics, with the arguments they take (for messages).
NAMES = {
    "at_optimum": "at_optimum(STATE)",
    "where_used": "where_used(STATE)",
    "p": "p(PRODUCTION, STATE)",
    "q": "q(ACTION, STATE)",
    "R": "R(ACTION, STATE)",
    "most_probable": "most_probable(PRODUCTION, STATE)",
    "regret": "regret",
    "prefers_optimum": "prefers_optimum(production|task)",
    "reach": "reach(METRIC, THRESHOLD)",
}
#: What a study measures when it is not told.
DEFAULT = ("at_optimum", "where_used", "regret", "reach(at_optimum, 0.9)", "p", "q")
CRITERIA = ("production", "task")
_CURVES = ("p", "q", "at_optimum", "prefers_optimum")


@dataclass(frozen=True)
class Metric:
    """One column: a metric of one state (production, action) at one episode."""

    name: str
    #: State index (None: not per state).
    state: int | None = None
    #: Production id (p, most_probable), action id (q, R), criterion (prefers_optimum).
    target: int | None = None
    #: After episode `at` (None: the run's last).
    at: int | None = None
    #: reach: the threshold and the metric followed.
    threshold: float | None = None
    inner: Metric | None = None
    column: str = ""

    @property
    def higher_is_better(self) -> bool:
        """Sort order of "best first": more at the optimum, less regret, fewer episodes."""
        return self.name not in ("regret", "reach")

    @property
    def curve(self) -> bool:
        """Whether the value is a property of the mean trajectory (no spread over replicas)."""
        return self.name == "reach"

    @property
    def fraction(self) -> bool:
        """Whether its values are fractions of replicas or probabilities (in [0, 1])."""
        return self.name not in ("regret", "reach")


def parse_metrics(texts: Sequence[str], layout: Layout, command: int) -> list[Metric]:
    """Every column of the given metric expressions, in order, each once."""
    out: list[Metric] = []
    seen: set[str] = set()
    for text in texts:
        for m in parse_metric(text, layout, command):
            if m.column not in seen:
                seen.add(m.column)
                out.append(m)
    return out


def parse_metric(text: str, layout: Layout, command: int) -> list[Metric]:
    """The columns of one metric expression; StudyError says what is wrong with it."""
    if not isinstance(text, str) or not text.strip():
        raise StudyError(f"a metric must be an expression such as at_optimum or "
                         f"p(S -> e3 A)@150, not {text!r}")
    try:
        return _Resolver(layout, command).expr(text.strip(), allow_at=True)
    except StudyError as exc:
        raise StudyError(f"metric {text.strip()!r}: {exc}") from None


def _split(text: str) -> tuple[str, list[str] | None, int | None]:
    """NAME, its arguments (None: no parentheses) and the episode after `@`."""
    at: int | None = None
    m = re.fullmatch(r"(.*?)\s*@\s*([^()@]*)", text, re.S)
    if m and m.group(1).count("(") == m.group(1).count(")"):
        text, raw = m.group(1), m.group(2).strip()
        try:
            at = int(raw)
        except ValueError:
            raise StudyError(f"@{raw}: the episode after @ is a whole number (e.g. @150)") \
                from None
        if at < 1:
            raise StudyError(f"@{at}: episodes count from 1 (@K is after the K-th episode)")
    m = re.fullmatch(r"([A-Za-z_][A-Za-z0-9_]*)\s*(?:\((.*)\))?", text, re.S)
    if not m:
        raise StudyError("expected NAME, NAME(ARGUMENTS) or either followed by @EPISODE")
    name, inner = m.group(1), m.group(2)
    if inner is None:
        return name, None, at
    args, depth, cur = [], 0, ""
    for ch in inner:
        if ch == "," and depth == 0:
            args.append(cur.strip())
            cur = ""
            continue
        depth += (ch == "(") - (ch == ")")
        if depth < 0:
            raise StudyError("unbalanced parentheses")
        cur += ch
    if depth != 0:
        raise StudyError("unbalanced parentheses")
    args.append(cur.strip())
    if any(not a for a in args):
        raise StudyError("an empty argument")
    return name, args, at


def _number(x: float) -> str:
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


class _Resolver:
    def __init__(self, lay: Layout, command: int) -> None:
        self.lay, self.command = lay, command
        self.prods = lay.command_productions(command)
        self.conflicting = [i for x in lay.learning_nonterminals(command)
                            for i in lay.nonterminal_productions[x]]
        self.learning_actions = [a for e in lay.learning_primitives(command)
                                 for a in lay.primitive_actions[e]]
        self.used_actions = [a for e in lay.used_primitives(command)
                             for a in lay.primitive_actions[e]]
        self.texts = {_normal(lay.production_text[i]): i for i in self.prods}

    def expr(self, text: str, allow_at: bool) -> list[Metric]:
        name, args, at = _split(text)
        if name not in NAMES:
            close = difflib.get_close_matches(name, list(NAMES), n=1)
            hint = f" (did you mean {close[0]}?)" if close else \
                f" (known: {', '.join(NAMES)})"
            raise StudyError(f"unknown metric {name!r}{hint}")
        if at is not None and not allow_at:
            raise StudyError("reach follows a metric over every episode: no @ inside it")
        if at is not None and name in ("where_used", "reach"):
            raise StudyError(f"{name} is measured at the end of the run only: no @")
        args = args or []
        if name == "reach":
            return self.reach(args)
        if name == "regret":
            if args:
                raise StudyError("regret takes no arguments")
            return [self.make("regret", at=at)]
        if name == "prefers_optimum":
            if len(args) > 1 or (args and args[0] not in CRITERIA):
                raise StudyError("write prefers_optimum, prefers_optimum(production) or "
                                 "prefers_optimum(task)")
            crit = [CRITERIA.index(args[0])] if args else [0, 1]
            return [self.make(name, target=c, at=at) for c in crit]
        if name in ("at_optimum", "where_used"):
            if len(args) > 1:
                raise StudyError(f"write {name} or {NAMES[name]}")
            return [self.make(name, state=s, at=at) for s in self.states(args)]
        if len(args) > 2:
            raise StudyError(f"write {NAMES[name]}")
        if name in ("p", "most_probable"):
            if not args and name == "most_probable":
                raise StudyError(f"write {NAMES[name]} (the state may be left out)")
            targets = self.productions(args[0]) if args else self.conflicting
        else:
            default = self.learning_actions if name == "q" else self.used_actions
            targets = self.actions(args[0], name) if args else default
        return [self.make(name, state=s, target=t, at=at)
                for t in targets for s in self.states(args[1:])]

    def reach(self, args: list[str]) -> list[Metric]:
        if len(args) != 2:
            raise StudyError("write reach(METRIC, THRESHOLD), e.g. reach(p(S -> e3 A), 0.9)")
        try:
            threshold = float(args[1])
        except ValueError:
            raise StudyError(f"reach threshold {args[1]!r} is not a number") from None
        if not math.isfinite(threshold):
            raise StudyError(f"reach threshold {args[1]!r} is not a number")
        inner_name = _split(args[0])[0]
        if inner_name not in _CURVES:
            raise StudyError(f"reach follows {', '.join(_CURVES)}, not {inner_name}")
        return [self.make("reach", threshold=threshold, inner=m)
                for m in self.expr(args[0], allow_at=False)]

    def states(self, args: list[str]) -> list[int]:
        if not args:
            return list(range(self.lay.n_states))
        name = args[0]
        if name not in self.lay.states:
            close = difflib.get_close_matches(name, list(self.lay.states), n=1)
            hint = f" (did you mean {close[0]}?)" if close else \
                f" (it has: {', '.join(self.lay.states)})"
            raise StudyError(f"machine {self.lay.machine.name} has no state {name!r}{hint}")
        return [self.lay.states.index(name)]

    def productions(self, text: str) -> list[int]:
        lay = self.lay
        if "->" not in text:
            xs = [x for x in lay.learning_nonterminals(self.command) if lay.nonterminals[x] == text]
            if xs:
                return list(lay.nonterminal_productions[xs[0]])
            names = [lay.nonterminals[x] for x in lay.learning_nonterminals(self.command)]
            if not self.conflicting:
                raise StudyError(f"command {lay.commands[self.command]} has no conflicting "
                                 f"subset")
            example = lay.production_text[self.conflicting[0]]
            raise StudyError(f"{text!r} is no conflicting nonterminal of command "
                             f"{lay.commands[self.command]} (they are: {', '.join(names)}); "
                             f"or give a production, e.g. {example!r}")
        i = self.texts.get(_normal(text))
        if i is None:
            known = [lay.production_text[j] for j in self.prods]
            close = difflib.get_close_matches(text, known, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise StudyError(f"command {lay.commands[self.command]} has no production "
                             f"{text!r}{hint}")
        return [i]

    def actions(self, text: str, name: str) -> list[int]:
        lay = self.lay
        if text in lay.actions:
            return [lay.actions.index(text)]
        if text in lay.primitives:
            return list(lay.primitive_actions[lay.primitives.index(text)])
        close = difflib.get_close_matches(text, [*lay.actions, *lay.primitives], n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        raise StudyError(f"{text!r} is no action or primitive of machine "
                         f"{lay.machine.name}{hint}")

    def make(self, name: str, state: int | None = None, target: int | None = None,
             at: int | None = None, threshold: float | None = None,
             inner: Metric | None = None) -> Metric:
        lay = self.lay
        args: list[str] = []
        if name in ("p", "most_probable") and target is not None:
            args.append(lay.production_text[target])
        elif name in ("q", "R") and target is not None:
            args.append(lay.actions[target])
        elif name == "prefers_optimum" and target is not None:
            args.append(CRITERIA[target])
        if inner is not None:
            args.append(inner.column)
        if threshold is not None:
            args.append(_number(threshold))
        if state is not None:
            args.append(lay.states[state])
        column = name + (f"({', '.join(args)})" if args else "") + \
            ("" if at is None else f"@{at}")
        return Metric(name, state, target, at, threshold, inner, column)


def _normal(text: str) -> str:
    """A production's text with canonical spacing (`S->e3  A` is `S -> e3 A`); eps is ε."""
    head, _, rhs = text.partition("->")
    symbols = ["ε" if s in ("eps", "ε") else s for s in rhs.split()]
    return f"{head.strip()} -> {' '.join(symbols) or 'ε'}"
