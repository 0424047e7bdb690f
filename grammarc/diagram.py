"""A command's grammar as a picture: Graphviz `dot` and Mermaid text.

Nonterminals are nodes and productions are edges, from the premise to the
nonterminal the production ends with (or to the end of the task), labelled
with the production's primitive tasks and its probability in one state. In a
context-free command a production that is not right-linear is a small box of
its own, its right-hand side with its nonterminals numbered, with a dotted
edge to each of them in that order (a nonterminal may stand in the middle).
A conflicting subset (a nonterminal with several productions, so one learning
automaton per state) is a filled node with coloured edges; an edge is as
wide as it is probable, and the most probable task (Viterbi over the
right-linear grammar; Knuth's generalisation of Dijkstra for a context-free one)
is drawn in red. Beside the grammar, a table per
primitive task lists its actions with their cost, choice probability and
reliability estimate. The probabilities are the machine's initial ones, or
learned ones (grammarc.learned).

>>> from grammarc import compile_file
>>> d = Diagram.of(compile_file("specs/grab_strut.hgd"))
>>> d.best_task, round(d.best_probability, 3)
(('e3', 'e4', 'e1', 'e2'), 0.25)
>>> print(to_mermaid(d).splitlines()[0])
flowchart LR
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from hlsa import Layout, Machine

__all__ = ["Diagram", "Edge", "Values", "initial_values", "to_dot", "to_mermaid"]

_CONFLICT_FILL = "#dbe9f6"
_CONFLICT_EDGE = "#2b6cb0"
_PLAIN_EDGE = "#4a5568"
_BEST = "#c53030"
_ZERO = "#a0aec0"


@dataclass(frozen=True)
class Values:
    """Probabilities in one state: of every production [P] and action [A] of the layout.

    `reliability` [A] is the reliability estimate R of each action; `origin`
    says where the values come from, for the picture's title.
    """

    state: str
    production: tuple[float, ...]
    action: tuple[float, ...]
    reliability: tuple[float, ...]
    origin: str = "initial probabilities"


def initial_values(lay: Layout, state: int) -> Values:
    """The machine's initial probabilities and prior reliabilities in a state."""
    return Values(lay.states[state], tuple(float(v) for v in lay.p0[state]),
                  tuple(float(v) for v in lay.q0[state]),
                  tuple(float(v) for v in lay.prior[state]))


@dataclass(frozen=True)
class Edge:
    """One production drawn as an edge (`target` None: the task ends). A production of a
    context-free command that is not right-linear has `children`, its nonterminals in
    order, and `symbols`, its whole right-hand side: it is drawn as a small node of its
    own, with an edge to each of its nonterminals, numbered in order."""

    production: int
    source: str
    target: str | None
    terminals: tuple[str, ...]
    probability: float
    conflicting: bool
    best: bool
    symbols: tuple[str, ...] = ()
    children: tuple[str, ...] = ()

    @property
    def branches(self) -> bool:
        """Whether the production is drawn as a node of its own (see the class)."""
        return bool(self.children)


@dataclass(frozen=True)
class Action:
    """A row of a primitive's table."""

    name: str
    cost: float
    probability: float
    reliability: float


@dataclass(frozen=True)
class PrimitiveBox:
    """A primitive task the command uses, with its actions."""

    name: str
    description: str
    actions: tuple[Action, ...]


@dataclass
class Diagram:
    """What the picture shows, independent of the output format."""

    machine: str
    command: str
    description: str
    state: str
    origin: str
    start: str
    nonterminals: list[str]
    conflicting: set[str]
    edges: list[Edge]
    primitives: list[PrimitiveBox]
    best_task: tuple[str, ...] | None = None
    best_probability: float = 0.0
    #: Whether another task is as probable as the one highlighted.
    best_tied: bool = False
    states: list[str] = field(default_factory=list)
    #: How many other tasks are as probable (None: too many derivations to count them).
    best_ties: int | None = 0

    @classmethod
    def of(cls, machine: Machine | Layout, command: str | None = None,
           values: Values | None = None) -> Diagram:
        """The diagram of a command (default: the first) in the values' state (default:
        the first state, initial probabilities)."""
        from hlsa import Layout

        lay = Layout.of(machine)
        c = lay.command_index(command)
        vals = values if values is not None else initial_values(lay, 0)
        nts = list(lay.command_nonterminals[c])
        cf = lay.command_context_free[c]
        best, best_p, ties = (_most_probable_cf if cf else _most_probable)(lay, c,
                                                                           vals.production)
        on_best = set(best or ())
        conflicting = {lay.nonterminals[x] for x in nts if len(lay.nonterminal_productions[x]) > 1}
        edges = []
        for x in nts:
            for i in lay.nonterminal_productions[x]:
                syms = lay.production_symbols[i]
                kids = lay.production_nonterminals[i]
                linear = not kids or (len(kids) == 1 and syms[-1] < 0)
                nxt = kids[0] if linear and kids else -1
                target = lay.nonterminals[nxt] if nxt >= 0 else None
                names = tuple(lay.primitives[v] if v >= 0 else lay.nonterminals[~v]
                              for v in syms)
                edges.append(Edge(i, lay.nonterminals[x], target,
                                  tuple(lay.primitives[t] for t in lay.production_terminals[i]),
                                  vals.production[i], lay.nonterminals[x] in conflicting,
                                  i in on_best, names if not linear else (),
                                  tuple(lay.nonterminals[y] for y in kids) if not linear
                                  else ()))
        used = lay.used_primitives(c)
        m = lay.machine
        boxes = []
        for e in used:
            prim = m.primitives[e]
            acts = tuple(Action(lay.actions[a], float(lay.cost[a]), vals.action[a],
                                vals.reliability[a]) for a in lay.primitive_actions[e])
            boxes.append(PrimitiveBox(prim.name, prim.description, acts))
        task = None
        if best is not None and cf:  # a leftmost derivation's productions: emit in order
            task = _yield(lay, best)
        elif best is not None:
            task = tuple(lay.primitives[t] for i in best for t in lay.production_terminals[i])
        cmd = m.commands[c]
        return cls(m.name, cmd.name, cmd.description, vals.state, vals.origin,
                   lay.nonterminals[lay.command_start[c]], [lay.nonterminals[x] for x in nts],
                   conflicting, edges, boxes, task, best_p, ties != 0, list(lay.states), ties)

    def title(self) -> str:
        """One line saying what is shown."""
        desc = f" ({self.description})" if self.description else ""
        return (f"machine {self.machine}, command {self.command}{desc}: state {self.state}, "
                f"{self.origin}")

    def best_line(self) -> str:
        """The most probable task, for the caption."""
        if self.best_task is None:
            return "no task has a positive probability in this state"
        shown = " ".join(self.best_task) or "ε"
        ties = self.best_ties
        tie = ("" if ties == 0 else ", tied with another task" if ties == 1
               else ", tied with many other tasks" if ties is None
               else f", tied with {ties} other tasks")
        return f"most probable task: {shown} (f = {_p(self.best_probability)}{tie})"


#: Most tied derivations whose tasks `_most_probable` tells apart.
TIES_COUNTED = 1000


def _most_probable(lay: Layout, c: int,
                   p: tuple[float, ...]) -> tuple[list[int] | None, float, int | None]:
    """The most probable derivation's productions, its probability, and how many other
    tasks are as probable (None: more than TIES_COUNTED derivations are; Dijkstra on
    -log p backwards from the end)."""
    nts = lay.command_nonterminals[c]
    into: dict[int, list[int]] = {}  # nonterminal (-1: the end) -> productions that lead to it
    for x in nts:
        for i in lay.nonterminal_productions[x]:
            if p[i] > 0:
                into.setdefault(int(lay.production_next[i]), []).append(i)
    cost: dict[int, float] = {-1: 0.0}
    heap = [(0.0, -1)]
    done: set[int] = set()
    while heap:
        d, y = heapq.heappop(heap)
        if y in done:
            continue
        done.add(y)
        for i in into.get(y, ()):
            x = int(lay.production_nonterminal[i])
            nd = d - math.log(p[i])
            if nd < cost.get(x, math.inf):
                cost[x] = nd
                heapq.heappush(heap, (nd, x))
    x = lay.command_start[c]
    if x not in cost:
        return None, 0.0, 0

    def best(x: int) -> list[int]:
        """The productions of x on a most probable derivation from x."""
        options = [(cost.get(int(lay.production_next[i]), math.inf) - math.log(p[i]), i)
                   for i in lay.nonterminal_productions[x] if p[i] > 0]
        here = min(v for v, _ in options)
        return [i for v, i in options if v - here <= 1e-12]

    path: list[int] = []
    while x != -1 and len(path) <= len(lay.production_next):
        path.append(best(x)[0])
        x = int(lay.production_next[path[-1]])
    start = lay.command_start[c]
    return path, math.exp(-cost[start]), _ties(lay, start, best)


def _ties(lay: Layout, start: int, best: Callable[[int], list[int]]) -> int | None:
    """How many other tasks the most probable derivations from `start` derive (None: more
    than TIES_COUNTED derivations)."""
    tasks: set[tuple[int, ...]] = set()
    derivations = 0
    todo: list[tuple[int, tuple[int, ...], int]] = [(start, (), 0)]
    while todo:
        x, task, depth = todo.pop()
        if x == -1:
            derivations += 1
            if derivations > TIES_COUNTED:
                return None
            tasks.add(task)
            continue
        if depth > len(lay.production_next):  # a cycle of probability 1 derives nothing
            continue
        for i in best(x):
            todo.append((int(lay.production_next[i]),
                         task + tuple(lay.production_terminals[i]), depth + 1))
    return max(0, len(tasks) - 1)


def _most_probable_cf(lay: Layout, c: int,
                      p: tuple[float, ...]) -> tuple[list[int] | None, float, int | None]:
    """The most probable derivation of a context-free command (Knuth's generalisation of
    Dijkstra: the cost -log f of a production is its own plus its nonterminals' best), as
    the productions of its leftmost derivation; its probability; and how many other tasks
    are as probable (None: more than TIES_COUNTED derivations are)."""
    from hlsa.model.derivation import least_costs

    cost, _choice = least_costs(lay, lay.command_nonterminals[c], p)
    start = lay.command_start[c]
    if start not in cost:
        return None, 0.0, 0

    def best(x: int) -> list[int]:
        """The productions of x on a most probable derivation from x."""
        options = [(-math.log(p[j]) + sum(cost[y] for y in lay.production_nonterminals[j]), j)
                   for j in lay.nonterminal_productions[x] if p[j] > 0 and all(
                       y in cost for y in lay.production_nonterminals[j])]
        here = min(v for v, _ in options)
        return [j for v, j in options if v - here <= 1e-12]

    path: list[int] = []
    stack = [start]
    while stack and len(path) <= 10 * len(lay.production_symbols):
        i = best(stack.pop())[0]
        path.append(i)
        stack.extend(reversed(lay.production_nonterminals[i]))
    return path, math.exp(-cost[start]), _ties_cf(lay, start, best)


def _ties_cf(lay: Layout, start: int, best: Callable[[int], list[int]]) -> int | None:
    """How many other tasks the most probable leftmost derivations from `start` derive
    (None: more than TIES_COUNTED derivations)."""
    tasks: set[tuple[int, ...]] = set()
    derivations = 0
    limit = 10 * len(lay.production_symbols)
    todo: list[tuple[tuple[int, ...], tuple[int, ...], int]] = [((~start,), (), 0)]
    while todo:
        stack, task, used = todo.pop()
        while stack and stack[-1] >= 0:         # terminals on top: emitted in order
            task, stack = (*task, stack[-1]), stack[:-1]
        if not stack:
            derivations += 1
            if derivations > TIES_COUNTED:
                return None
            tasks.add(task)
            continue
        if used > limit:                        # a loop of probability 1 derives nothing
            continue
        x = ~stack[-1]
        for i in best(x):
            todo.append(((*stack[:-1], *reversed(lay.production_symbols[i])), task, used + 1))
    return max(0, len(tasks) - 1)


def _yield(lay: Layout, path: list[int]) -> tuple[str, ...]:
    """The task of a leftmost derivation given by its productions."""
    out: list[str] = []
    stack: list[int] = [~int(lay.production_nonterminal[path[0]])] if path else []
    k = 0
    while stack:
        v = stack.pop()
        if v >= 0:
            out.append(lay.primitives[v])
            continue
        i = path[k]
        k += 1
        stack.extend(reversed(lay.production_symbols[i]))
    return tuple(out)


def _p(v: float) -> str:
    if v == 0:
        return "0"
    if v == 1:
        return "1"
    return f"{v:.3g}" if v >= 0.001 else f"{v:.2e}"


def _unique_top(box: PrimitiveBox) -> Action | None:
    """The action most probably chosen, when there is one (not a tie, not alone)."""
    ranked = sorted(box.actions, key=lambda a: -a.probability)
    if len(ranked) > 1 and ranked[0].probability > ranked[1].probability:
        return ranked[0]
    return None


def _width(p: float) -> float:
    return round(1.0 + 4.0 * max(0.0, min(1.0, p)), 2)


# ---------------------------------------------------------------- Graphviz


def _q(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _html(text: str) -> str:
    return (text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
            .replace('"', "&quot;"))


def to_dot(d: Diagram) -> str:
    """Graphviz text (`dot -Tsvg` draws it)."""
    out = [f"digraph {_q(d.command)} {{",
           "  graph [rankdir=LR, fontname=\"Helvetica\", fontsize=12, nodesep=0.35, ranksep=0.6,"
           " labelloc=b, labeljust=l, pad=0.25,",
           f"         label={_caption(d)}];",
           "  node [fontname=\"Helvetica\", fontsize=12];",
           "  edge [fontname=\"Helvetica\", fontsize=11, arrowsize=0.7];",
           "  start [shape=point, width=0.12, label=\"\"];",
           "  end [shape=doublecircle, width=0.18, label=\"\", style=filled,"
           " fillcolor=\"#2d3748\"];"]
    for name in d.nonterminals:
        if name in d.conflicting:
            k = sum(1 for e in d.edges if e.source == name)
            label = f"<<b>{_html(name)}</b><br/><font point-size=\"9\">{k} alternatives</font>>"
            out.append(f"  {_q('nt:' + name)} [shape=ellipse, style=filled, "
                       f"fillcolor=\"{_CONFLICT_FILL}\", color=\"{_CONFLICT_EDGE}\", "
                       f"label={label}];")
        else:
            out.append(f"  {_q('nt:' + name)} [shape=ellipse, label={_q(name)}];")
    best_start = any(e.best for e in d.edges)
    out.append(f"  start -> {_q('nt:' + d.start)} [color=\"{_BEST if best_start else _PLAIN_EDGE}\""
               f", penwidth={2.5 if best_start else 1}];")
    for e in d.edges:
        target = _q("nt:" + e.target) if e.target is not None else "end"
        label = " ".join(e.terminals) or "ε"
        colour = _BEST if e.best else (_ZERO if e.probability == 0 else
                                       _CONFLICT_EDGE if e.conflicting else _PLAIN_EDGE)
        if e.branches:  # a node for the production, then one edge per nonterminal, in order
            node = _q(f"p:{e.production}")
            out.append(f"  {node} [shape=box, style=rounded, fontsize=10, color=\"{colour}\", "
                       f"label={_q(_marked(e))}];")
            target, label = node, ""
        attrs = [f"label={_q(f'{label}  {_p(e.probability)}'.strip())}", f"color=\"{colour}\"",
                 f"fontcolor=\"{colour}\"", f"penwidth={_width(e.probability)}"]
        if e.probability == 0:
            attrs.append("style=dashed")
        if e.best:
            attrs.append("fontname=\"Helvetica-Bold\"")
        out.append(f"  {_q('nt:' + e.source)} -> {target} [{', '.join(attrs)}];")
        for k, child in enumerate(e.children, start=1):
            out.append(f"  {_q(f'p:{e.production}')} -> {_q('nt:' + child)} [label=\"{k}\", "
                       f"style=dotted, color=\"{colour}\", fontcolor=\"{colour}\", "
                       f"arrowsize=0.5];")
    out.append("}")
    return "\n".join(out) + "\n"


def _marked(e: Edge) -> str:
    """A context-free production's right-hand side with its nonterminals numbered: the
    numbers are those of the edges to them (`pick ①T place`)."""
    out, k = [], 0
    kids = set(e.children)
    for s in e.symbols:
        if s in kids:
            k += 1
            out.append(f"{k}:{s}")
        else:
            out.append(s)
    return " ".join(out)


def _caption(d: Diagram) -> str:
    """The graph's label, under the grammar: what is shown, the best task, the primitives."""
    desc = f" ({d.description})" if d.description else ""
    shown = [f"machine {d.machine}, command {d.command}{desc}", f"state {d.state}: {d.origin}",
             d.best_line()]
    key = ('<font point-size="9" color="#4a5568">blue: a conflicting subset (one learning '
           "automaton per state); red: the most probable task; edge width: probability<br/>"
           "q: the probability of choosing an action; R: its reliability estimate</font>")
    lines = ('<tr><td align="left" balign="left">' + "<br/>".join(_html(x) for x in shown)
             + f"<br/>{key}</td></tr>")
    table = _dot_primitives(d)
    more = f'<tr><td align="left">{table}</td></tr>' if table else ""
    return f'<<table border="0" cellspacing="6">{lines}{more}</table>>'


def _dot_primitives(d: Diagram) -> str:
    """A table of every primitive task the command uses, with its actions."""
    if not d.primitives:
        return ""
    small = '<font point-size="9">{}</font>'
    rows = ["<tr>" + "".join(f'<td bgcolor="#edf2f7">{small.format(h)}</td>' for h in (
        "primitive task", "action", "cost", "q", "R")) + "</tr>"]
    for box in d.primitives:
        top = _unique_top(box)
        desc = f'<br/><font point-size="10"><i>{_html(box.description)}</i></font>' if (
            box.description) else ""
        for k, a in enumerate(box.actions):
            name = f"<b>{_html(a.name)}</b>" if a is top else _html(a.name)
            head = (f'<td rowspan="{len(box.actions)}" align="left" balign="left" '
                    f'valign="top"><b>{_html(box.name)}</b>{desc}</td>') if k == 0 else ""
            rows.append(f'<tr>{head}<td align="left">{name}</td><td>{_p(a.cost)}</td>'
                        f"<td>{_p(a.probability)}</td><td>{_p(a.reliability)}</td></tr>")
    return ('<table border="0" cellborder="1" cellspacing="0" cellpadding="3" color="#a0aec0">'
            + "".join(rows) + "</table>")


# ---------------------------------------------------------------- Mermaid


def _mq(text: str) -> str:
    return '"' + text.replace('"', "#quot;") + '"'


def to_mermaid(d: Diagram) -> str:
    """Mermaid flowchart text (renders in Markdown on most code hosts)."""
    ids = {name: f"n{k}" for k, name in enumerate(d.nonterminals)}
    out = ["flowchart LR", f"  %% {d.title()}", f"  %% {d.best_line()}",
           "  start(( )) --> " + ids[d.start], "  finish((( )))"]
    for name in d.nonterminals:
        k = sum(1 for e in d.edges if e.source == name)
        label = f"{name}<br/><small>{k} alternatives</small>" if name in d.conflicting else name
        out.append(f"  {ids[name]}({_mq(label)})")
    styles = []
    link = 0  # link 0 is start --> S
    for e in d.edges:
        link += 1
        target = ids[e.target] if e.target is not None else "finish"
        label = f"{' '.join(e.terminals) or 'ε'}  {_p(e.probability)}"
        colour = _BEST if e.best else (_ZERO if e.probability == 0 else
                                       _CONFLICT_EDGE if e.conflicting else _PLAIN_EDGE)
        if e.branches:
            node = f"q{e.production}"
            out.append(f"  {node}[{_mq(_marked(e))}]")
            target, label = node, _p(e.probability)
        arrow = "-.->" if e.probability == 0 else "-->"
        out.append(f"  {ids[e.source]} {arrow}|{_mq(label)}| {target}")
        styles.append(f"  linkStyle {link} stroke:{colour},stroke-width:{_width(e.probability)}px,"
                      f"color:{colour}")
        for k, child in enumerate(e.children, start=1):
            link += 1
            out.append(f"  q{e.production} -.->|{k}| {ids[child]}")
            styles.append(f"  linkStyle {link} stroke:{colour},color:{colour}")
    if d.primitives:
        out.append('  subgraph primitives ["primitive tasks: action, cost, q, R"]')
        out.append("    direction TB")
        for k, box in enumerate(d.primitives):
            lines = [f"<b>{box.name}</b>" + (f" {box.description}" if box.description else "")]
            lines += [f"{a.name}: cost {_p(a.cost)}, q {_p(a.probability)}, R {_p(a.reliability)}"
                      for a in box.actions]
            out.append(f"    p{k}[{_mq('<br/>'.join(lines))}]")
        out.append("  end")
    out.append(f"  classDef conflict fill:{_CONFLICT_FILL},stroke:{_CONFLICT_EDGE}")
    conflict = [ids[n] for n in d.nonterminals if n in d.conflicting]
    if conflict:
        out.append(f"  class {','.join(conflict)} conflict")
    out += styles
    return "\n".join(out) + "\n"
