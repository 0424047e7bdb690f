"""`grammarc graph SPEC [--command C] [--state S] [--format F] [-o FILE]`: the grammar drawn."""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

from .common import add_colour_option, output_problem

__all__ = ["add_parser", "run"]

_FORMATS = ("dot", "mermaid", "svg", "png")
_SUFFIXES = {".dot": "dot", ".gv": "dot", ".mmd": "mermaid", ".mermaid": "mermaid",
             ".svg": "svg", ".png": "png"}


def add_parser(sub: Any) -> None:
    """Register the subcommand."""
    p = sub.add_parser(
        "graph", help="draw a command's grammar (Graphviz dot, Mermaid, SVG, PNG)",
        description="Draw a command's grammar: nonterminals as nodes, productions as edges "
                    "labelled with their primitive tasks and probability in one state, "
                    "conflicting subsets filled, edge width by probability, the most probable "
                    "task in red, and a table of the primitive tasks' actions. With --db or "
                    "--run, the learned probabilities. svg and png need Graphviz's `dot`; dot "
                    "and mermaid text do not.")
    p.add_argument("spec", metavar="SPEC", help="the .hgd file or compiled .json machine")
    p.add_argument("--command", "-c", metavar="C", help="the command (default: the first, or "
                   "the one learned)")
    p.add_argument("--state", "-s", metavar="S", help="the state (default: the first)")
    p.add_argument("--format", "-f", choices=_FORMATS, default=None,
                   help="dot, mermaid, svg or png (default: from -o's suffix, else dot)")
    p.add_argument("-o", "--output", metavar="FILE", default="-",
                   help="where to write (default: standard output)")
    learned = p.add_mutually_exclusive_group()
    learned.add_argument("--db", metavar="FILE", help="draw what a durable run learned")
    learned.add_argument("--run", metavar="RESULT", dest="run_json",
                         help="draw what a run learned (its `--format json` report)")
    add_colour_option(p)
    p.set_defaults(handler=run)


def _fail(message: str, status: int) -> int:
    print(f"grammarc: error: {message}", file=sys.stderr)
    return status


def run(args: argparse.Namespace) -> int:
    """Load, pick the command and state, draw, write."""
    from hlsa import Layout

    from ..diagram import Diagram, initial_values, to_dot, to_mermaid
    from ..learned import LearnedError, values_from_run, values_from_store
    from ..suggest import did_you_mean
    from .machine_input import InputError, load_machine

    if args.output != "-":  # before any work: a drawing never fails at its end
        why = output_problem(args.output, "the drawing")
        if why is not None:
            return _fail(why, 2)
    fmt = args.format or _SUFFIXES.get(Path(args.output).suffix.lower(), "dot")
    if args.output == "-" and fmt == "png" and sys.stdout.isatty():
        return _fail("a PNG picture is not for a terminal: give -o FILE.png", 2)
    dot = shutil.which("dot")
    if fmt in ("svg", "png") and dot is None:
        return _fail(f"--format {fmt} needs Graphviz's `dot` program, which is not installed "
                     "(not found on PATH); install Graphviz (for example `apt-get install "
                     "graphviz` or `brew install graphviz`), or write --format dot or mermaid "
                     "text", 2)
    try:
        machine = load_machine(args.spec, args.color)
    except InputError as exc:
        return exc.status
    lay = Layout.of(machine)
    names = list(lay.commands)
    if args.command is not None and args.command not in names:
        hint = did_you_mean(args.command, names, f"the commands are: {', '.join(names)}")
        return _fail(f"no command `{args.command}` in {args.spec}; {hint}", 2)
    states = list(lay.states)
    if args.state is not None and args.state not in states:
        hint = did_you_mean(args.state, states, f"the states are: {', '.join(states)}")
        return _fail(f"no state `{args.state}` in {args.spec}; {hint}", 2)
    state = states.index(args.state) if args.state is not None else 0
    command = args.command
    try:
        if args.db is not None:
            if not os.path.exists(args.db):
                return _fail(f"cannot read {args.db}: No such file or directory", 2)
            values, learned_command = values_from_store(args.db, lay, 0, state)
            if command is not None and command != learned_command:
                return _fail(f"{args.db} learned command {learned_command}, not {command}", 1)
            command = learned_command
        elif args.run_json is not None:
            if not os.path.exists(args.run_json):
                return _fail(f"cannot read {args.run_json}: No such file or directory", 2)
            values, command = values_from_run(args.run_json, lay, command, state)
        else:
            values = initial_values(lay, state)
    except LearnedError as exc:
        return _fail(str(exc), 1)
    diagram = Diagram.of(machine, command, values)
    text = to_mermaid(diagram) if fmt == "mermaid" else to_dot(diagram)
    if fmt in ("dot", "mermaid"):
        data = text.encode("utf-8")
    else:
        assert dot is not None
        proc = subprocess.run([dot, f"-T{fmt}"], input=text.encode("utf-8"), capture_output=True,
                              timeout=120, check=False)
        if proc.returncode != 0:
            reason = proc.stderr.decode("utf-8", "replace").strip().splitlines()
            return _fail(f"Graphviz's dot failed: {reason[-1] if reason else 'no message'}", 2)
        data = proc.stdout
    if args.output == "-" and fmt in ("dot", "mermaid"):
        sys.stdout.write(text)
        return 0
    if args.output == "-":
        sys.stdout.flush()
        sys.stdout.buffer.write(data)
        sys.stdout.buffer.flush()
        return 0
    out = Path(args.output)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    try:
        tmp.write_bytes(data)
        tmp.replace(out)
    except OSError as exc:
        if tmp.exists():
            tmp.unlink()
        return _fail(f"cannot write {out}: {exc.strerror}", 2)
    print(f"grammarc: drew command {diagram.command} in state {diagram.state} -> {out}",
          file=sys.stderr)
    return 0
