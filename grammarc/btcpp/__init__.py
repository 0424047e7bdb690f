"""Export a machine's commands as BehaviorTree.CPP 4 behaviour trees (XML for Groot).

`export_btcpp(values, mode)` gives one `<BehaviorTree>` per command (plus one per
nonterminal that several productions share) and a `TreeNodesModel`, in one of
two modes (see `grammarc.btcpp.tree`): *faithful* (custom nodes that run the
HLSA's process: pick a production by p and an action by q, no retries) or
*deploy* (standard Fallbacks ordered by learned J). It also computes, exactly,
each command's reliability and expected cost: the grammar's (the faithful
tree's) and, in deploy mode, the tree's, which retries.

>>> from grammarc import compile_file
>>> from hlsa import Layout
>>> lay = Layout.of(compile_file("specs/grab_strut.hgd"))
>>> out = export_btcpp(Values.initial(lay, "lights_on"), "deploy")
>>> [t.id for t in out.trees]
['grab_strut', 'grab_strut.A']
>>> print(out.figures["grab_strut"].grammar.text())
reliability 0.093750, expected cost 0.907500, J 1.813750
>>> print(out.figures["grab_strut"].tree.text())
reliability 0.536762, expected cost 1.034954, J 1.498192
>>> "<Fallback name=\\"e1\\">" in out.xml
True
"""

from __future__ import annotations

from dataclasses import dataclass

from .measure import Figures, grammar_figures, tree_figures
from .tree import BUILTIN_NODES, CUSTOM_NODES, Mode, Node, Tree, build_trees
from .values import BtExportError, Values
from .xml import CUSTOM_MODELS, to_xml

__all__ = [
    "BUILTIN_NODES",
    "CUSTOM_MODELS",
    "CUSTOM_NODES",
    "BtExport",
    "BtExportError",
    "CommandFigures",
    "Figures",
    "Mode",
    "Node",
    "Tree",
    "Values",
    "build_trees",
    "export_btcpp",
    "grammar_figures",
    "tree_figures",
]


@dataclass(frozen=True)
class CommandFigures:
    """A command's figures: its grammar's process, and its tree's where they differ (a
    deploy tree's, or a faithful tree's whose context-free nesting is cut; None where the
    tree is the grammar's process)."""

    grammar: Figures
    tree: Figures | None


@dataclass(frozen=True)
class BtExport:
    """The exported document and what was computed for it."""

    mode: Mode
    state: str
    trees: list[Tree]
    figures: dict[str, CommandFigures]
    xml: str


def export_btcpp(values: Values, mode: Mode, *, on_failure: str = "continue",
                 unroll: int = 2, main: str | None = None,
                 header: tuple[str, ...] = ()) -> BtExport:
    """The trees of every command in `values`' state, as BehaviorTree.CPP 4 XML.

    `main` is the command to execute (`main_tree_to_execute`, default the first);
    `on_failure` the HLSA's option (faithful mode: continue or abort the task after a
    failed action); `unroll` how often a deploy tree may enter a cycle again, and how
    often a context-free command's nonterminal may nest inside itself (both modes).
    """
    lay = values.layout
    main = lay.commands[0] if main is None else main
    if main not in lay.commands:
        raise BtExportError(f"unknown command {main!r}: the machine's commands are "
                            f"{', '.join(lay.commands)}")
    trees = build_trees(values, mode, on_failure=on_failure, unroll=unroll)
    figures: dict[str, CommandFigures] = {}
    notes: dict[str, list[str]] = {}
    truth = "true reliabilities" if values.truth is not None else "reliability estimates"
    for t in trees:
        if t.nonterminal is not None:
            continue
        grammar = grammar_figures(values, t.command, on_failure)
        cut = mode == "faithful" and lay.command_context_free[t.command]
        tree = tree_figures(values, trees, t) if mode == "deploy" or cut else None
        figures[t.id] = CommandFigures(grammar, tree)
        cmd = lay.machine.commands[t.command]
        lines = [f"command {cmd.name}" + (f" ({cmd.description})" if cmd.description else "")
                 + f", state {values.state}, with the {truth}:"]
        lines.append(f"  the grammar's process (on_failure = {on_failure}): {grammar.text()}")
        if tree is not None:
            why = (f"its nesting cut after {unroll} levels" if cut
                   else "its Fallbacks retry")
            lines.append(f"  this tree ({why}): {tree.text()}")
        notes[t.id] = ["\n     ".join(lines)]
    xml = to_xml(lay, trees, main=main, header=header, notes=notes)
    return BtExport(mode, values.state, trees, figures, xml)
