"""Behaviour trees of a machine's commands: the node model and the two ways to build them.

*faithful*: the HLSA's own process. A conflicting subset is an `HlsaChoice`
that picks one production by its probabilities, a primitive task with several
actions an `HlsaChoice` over its actions by q, and a production's symbols run
in order: with `on_failure = continue` in an `HlsaSequence` (every child runs;
FAILURE if one failed), with `abort` in a standard `Sequence`. A grammar's
cycle (right-linear: a production ending in a nonterminal already being
expanded) is a loop: the production ends with a `Script` that sets the
nonterminal's `again` entry, and the `HlsaRepeat` around that nonterminal's
choice runs it again while the entry is set. No retries anywhere.

*deploy*: standard nodes only. A subset is a `Fallback` over its productions
and a primitive task a `Fallback` over its actions, in increasing learned J;
a production is a `Sequence`. A Fallback retries, so the tree succeeds more
often and costs more than the grammar's process. A cycle is unrolled `unroll`
times (the alternative that would enter it again is dropped after that).

A context-free command's derivation needs a stack, which a behaviour tree
(instantiated whole when it is loaded) does not have: a production's symbols
run in their order (each nonterminal its subtree, in place), and a
nonterminal nested inside itself is unrolled `unroll` times in both modes;
deeper, the faithful tree has an `AlwaysFailure` (the derivation is cut, as the
HLSA's derivation limit cuts one) and the deploy tree drops the alternatives
that would nest deeper.

A nonterminal that several productions lead to and that lies on no cycle is
its own `<BehaviorTree>` (ID `command.X`), used through `<SubTree>`.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Literal

from hlsa import Layout
from hlsa.learning.estimates import action_cost, production_cost

from .values import BtExportError, Values

__all__ = ["BUILTIN_NODES", "CUSTOM_NODES", "Kind", "Mode", "Node", "Tree", "build_trees"]

Mode = Literal["faithful", "deploy"]
Kind = Literal["action", "sequence", "fallback", "choice", "to_end", "repeat", "again",
               "success", "failure", "subtree"]

#: The custom nodes of the faithful mode (C++ reference in docs/behaviour_trees.md).
CUSTOM_NODES = ("HlsaChoice", "HlsaSequence", "HlsaRepeat")
#: BehaviorTree.CPP 4's built-in node IDs (an action may not be named like one).
BUILTIN_NODES = frozenset({
    "AlwaysFailure", "AlwaysSuccess", "AsyncFallback", "AsyncSequence", "Delay", "Fallback",
    "ForceFailure", "ForceSuccess", "IfThenElse", "Inverter", "KeepRunningUntilFailure",
    "LoopBool", "LoopDouble", "LoopInt", "LoopString", "Parallel", "ParallelAll",
    "Precondition", "ReactiveFallback", "ReactiveSequence", "Repeat", "RetryUntilSuccessful",
    "RunOnce", "Script", "ScriptCondition", "Sequence", "SequenceWithMemory", "SetBlackboard",
    "Sleep", "SubTree", "Switch2", "Switch3", "Switch4", "Switch5", "Switch6", "Timeout",
    "UnsetBlackboard", "WaitValueUpdate", "WasEntryUpdated", "WhileDoElse",
    "SkipUnlessUpdated", "EntryUpdated", "TryCatch",
})
#: More nodes than this in one command's tree is refused (a grammar with many shared
#: cyclic nonterminals can unfold exponentially).
MAX_NODES = 200_000


@dataclass(eq=False)
class Node:
    """One node: its XML element name and attributes, children, and what it does."""

    tag: str
    kind: Kind
    name: str
    children: list[Node] = field(default_factory=list)
    attrs: dict[str, str] = field(default_factory=dict)
    #: an action leaf's action id
    action: int = -1
    #: a choice's probabilities, one per child
    weights: tuple[float, ...] = ()
    #: a SubTree's tree ID, a repeat's or an again marker's blackboard entry
    ref: str = ""

    def walk(self) -> Iterator[Node]:
        """This node and every node below it, depth first."""
        yield self
        for child in self.children:
            yield from child.walk()


@dataclass(eq=False)
class Tree:
    """One `<BehaviorTree>`: a command's (`nonterminal` None) or a shared nonterminal's."""

    id: str
    command: int
    nonterminal: int | None
    root: Node


def again_key(layout: Layout, x: int) -> str:
    """The blackboard entry that makes nonterminal x's `HlsaRepeat` run it again."""
    return f"hlsa_again_{layout.nonterminals[x]}"


def build_trees(values: Values, mode: Mode, *, on_failure: str = "continue",
                unroll: int = 2, commands: tuple[int, ...] | None = None) -> list[Tree]:
    """The trees of `commands` (default: all), each command's first, then its shared
    nonterminals' (in id order)."""
    lay = values.layout
    if mode not in ("faithful", "deploy"):
        raise BtExportError(f"unknown mode {mode!r}: faithful or deploy")
    if on_failure not in ("continue", "abort"):
        raise BtExportError(f"unknown on_failure {on_failure!r}: continue or abort")
    if unroll < 0:
        raise BtExportError(f"unroll must be 0 or more, not {unroll}")
    taken = BUILTIN_NODES | set(CUSTOM_NODES)
    for a in lay.actions:
        if a in taken:
            raise BtExportError(f"action {a} has the name of a BehaviorTree.CPP node; rename "
                                f"it to export the machine as a behaviour tree")
    out: list[Tree] = []
    for c in range(len(lay.commands)) if commands is None else commands:
        builder = _Builder(values, c, mode, on_failure, unroll)
        root = builder.expand(lay.command_start[c], ())
        out.append(Tree(lay.commands[c], c, None, root))
        done: set[int] = set()
        while len(done) < len(builder.shared_used):
            for x in sorted(builder.shared_used - done):
                done.add(x)
                out.append(Tree(builder.tree_id(x), c, x, builder.expand(x, (), inline=True)))
    return out


class _Builder:
    def __init__(self, values: Values, command: int, mode: Mode, on_failure: str,
                 unroll: int) -> None:
        lay = values.layout
        self.v, self.lay, self.c, self.mode = values, lay, command, mode
        self.on_failure, self.unroll = on_failure, unroll
        self.count = 0
        self.context_free = bool(lay.command_context_free[command])
        reach = lay.reachable(command)
        below = lay.production_nonterminals
        succ = {x: {y for i in lay.nonterminal_productions[x] for y in below[i]}
                for x in reach}
        self.cyclic = {x for x in reach if _reaches(succ, x, x)}
        refs = {x: 0 for x in reach}
        for x in reach:
            for i in lay.nonterminal_productions[x]:
                for y in below[i]:
                    refs[y] += 1
        self.shared = {x for x in reach if refs[x] > 1 and x not in self.cyclic}
        self.shared_used: set[int] = set()
        R = values.R.tolist()
        q = values.q.tolist()
        self.J_action = [action_cost(lay, R, a) for a in range(lay.n_actions)]
        cache: dict[int, tuple[float, float]] = {}
        self.J_production = [float(production_cost(lay, R, q, i, "expected", cache))
                             for i in range(lay.n_productions)]

    def tree_id(self, x: int) -> str:
        return f"{self.lay.commands[self.c]}.{self.lay.nonterminals[x]}"

    def node(self, tag: str, kind: Kind, name: str, children: list[Node] | None = None,
             **kw: object) -> Node:
        self.count += 1
        if self.count > MAX_NODES:
            raise BtExportError(f"command {self.lay.commands[self.c]}: its tree would have more "
                                f"than {MAX_NODES} nodes")
        return Node(tag, kind, name, children or [], **kw)  # type: ignore[arg-type]

    # -- nonterminals ------------------------------------------------------------------

    def expand(self, x: int, path: tuple[int, ...], inline: bool = False) -> Node:
        lay = self.lay
        name = lay.nonterminals[x]
        if self.context_free and path.count(x) > self.unroll:
            return self.node("AlwaysFailure", "failure",
                             f"{name}: nested more than {self.unroll} times")
        if self.mode == "faithful" and x in path and not self.context_free:
            key = again_key(lay, x)
            return self.node("Script", "again", f"again {name}", ref=key,
                             attrs={"code": f"{key} := true"})
        if x in self.shared and not inline:
            self.shared_used.add(x)
            tid = self.tree_id(x)
            return self.node("SubTree", "subtree", name, ref=tid, attrs={"ID": tid})
        inner = (*path, x)
        prods = list(lay.nonterminal_productions[x])
        if self.mode == "deploy":
            prods = [i for i in prods
                     if all(inner.count(y) <= self.unroll for y in lay.production_nonterminals[i])]
            prods.sort(key=lambda i: (self.J_production[i], i))
            if not prods:
                return self.node("AlwaysFailure", "failure",
                                 f"{name}: cycle unrolled {self.unroll} times")
        alternatives = [self.production(i, inner) for i in prods]
        if len(alternatives) == 1:
            body = alternatives[0]
        elif self.mode == "deploy":
            body = self.node("Fallback", "fallback", name, alternatives)
        else:
            weights = tuple(float(self.v.p[i]) for i in prods)
            body = self.node("HlsaChoice", "choice", name, alternatives, weights=weights,
                             attrs={"probabilities": _probabilities(weights)})
        if self.mode == "faithful" and x in self.cyclic and not self.context_free:
            key = again_key(lay, x)
            if any(n.kind == "again" and n.ref == key for n in body.walk()):
                body = self.node("HlsaRepeat", "repeat", f"{name} again", [body], ref=key,
                                 attrs={"again": "{" + key + "}"})
        return body

    def production(self, i: int, path: tuple[int, ...]) -> Node:
        lay = self.lay
        children = [self.primitive(s) if s >= 0 else self.expand(~s, path)
                    for s in lay.production_symbols[i]]
        text = lay.production_text[i]
        if not children:
            return self.node("AlwaysSuccess", "success", text)
        if len(children) == 1:
            return children[0]
        if self.mode == "faithful" and self.on_failure == "continue":
            return self.node("HlsaSequence", "to_end", text, children)
        return self.node("Sequence", "sequence", text, children)

    # -- primitive tasks -----------------------------------------------------------------

    def primitive(self, e: int) -> Node:
        lay = self.lay
        acts = list(lay.primitive_actions[e])
        if self.mode == "deploy":
            acts.sort(key=lambda a: (self.J_action[a], a))
        leaves = [self.node(lay.actions[a], "action", lay.actions[a], action=a) for a in acts]
        if len(leaves) == 1:
            return leaves[0]
        name = lay.primitives[e]
        if self.mode == "deploy":
            return self.node("Fallback", "fallback", name, leaves)
        weights = tuple(float(self.v.q[a]) for a in acts)
        return self.node("HlsaChoice", "choice", name, leaves, weights=weights,
                         attrs={"probabilities": _probabilities(weights)})


def _probabilities(weights: tuple[float, ...]) -> str:
    """`0.5;0.5`: BehaviorTree.CPP's text of a std::vector<double> (shortest exact floats)."""
    return ";".join(repr(w) for w in weights)


def _reaches(succ: dict[int, set[int]], start: int, goal: int) -> bool:
    seen: set[int] = set()
    todo = list(succ.get(start, ()))
    while todo:
        y = todo.pop()
        if y == goal:
            return True
        if y not in seen:
            seen.add(y)
            todo.extend(succ.get(y, ()))
    return False
