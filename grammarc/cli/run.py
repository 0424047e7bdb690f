"""`grammarc run SPEC --scenario FILE | --backend NAME`: learn against an environment.

With `--scenario` alone, many replicas learn at once against the built-in
simulator (`hlsa.simulate`). With `--db FILE` or `--backend NAME`, one
learner runs episode by episode against the simulator or the backend
(`hlsa.DurableRun`); with `--db` every completed episode is committed to a
learning database, and running the same command again resumes it. This
module checks the options, loads the inputs, calls and prints.
"""

from __future__ import annotations

import argparse
from types import ModuleType
from typing import TYPE_CHECKING, Any

from .common import Exit, add_colour_option, natural, positive
from .common import replica_list as _replica_list
from .options import add_learning_options, options_from_args
from .stopping import Terminated as _Terminated  # noqa: F401 (its old place, for callers)

if TYPE_CHECKING:
    from hlsa import Options

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    """Register the subcommand."""
    p = sub.add_parser(
        "run", help="learn tasks and actions against the simulator or an environment backend",
        description="Run the machine's HLSA. With --scenario: many independent replicas learn "
                    "at once against the built-in simulator; the report gives, per state, the "
                    "final probabilities (mean and spread over replicas) of every conflicting "
                    "subset and every primitive's actions, the optimum the simulator knows, "
                    "and the fraction of replicas at the optimum. With --backend or --db: one "
                    "learner, episode by episode; --db keeps it in a learning database and "
                    "resumes it. Exit 3 when the environment fails during the run.")
    p.add_argument("spec", metavar="SPEC", help="the machine: an .hgd file or a compiled .json")
    p.add_argument("--scenario", metavar="FILE",
                   help="scenario TOML of the built-in simulator: true reliabilities, state "
                        "switches, episodes")
    p.add_argument("--backend", metavar="NAME",
                   help="the environment backend (simulator, python, gymnasium, process, tcp, "
                        "cell, an installed one, or module:attr): one learner runs against it")
    p.add_argument("--backend-arg", action="append", default=[], metavar="KEY=VALUE",
                   dest="backend_args", help="an option of the backend (repeatable)")
    p.add_argument("--db", metavar="FILE",
                   help="learn into this database (SQLite): every completed episode is kept; "
                        "run again to resume (one learner; --episodes N: until it holds N)")
    p.add_argument("--retries", type=natural, default=0, metavar="N",
                   help="after an environment failure, reconnect and run the same episode "
                        "again, up to N failures in a row (default 0: stop)")
    p.add_argument("--command", "-c", metavar="C", help="the command (default: the first one)")
    p.add_argument("--episodes", "-n", type=positive, metavar="N",
                   help="episodes (task runs) per replica (default: the scenario's); with "
                        "--db: until the database holds N episodes")
    p.add_argument("--replicas", "-r", type=positive, default=None, metavar="R",
                   help="independent learners run at once by the simulator (default 50; "
                        "1 with --db or --backend)")
    p.add_argument("--seed", type=natural, default=0, metavar="S",
                   help="the run's seed: same seed, same results (default 0)")
    add_learning_options(p)
    p.add_argument("--engine", choices=["numpy", "compiled"], default="numpy",
                   help="how the simulator's replicas run: numpy (default) or compiled "
                        "(numba, the 'compiled' extra: faster on large machines, its own "
                        "random streams; regular commands, every scheme but top-two); see "
                        "docs/runtime.md")
    p.add_argument("--format", choices=["text", "json"], default="text")
    p.add_argument("--plot", metavar="FILE.png",
                   help="draw the production probabilities and J estimates against the episode")
    p.add_argument("--trace", metavar="FILE",
                   help="write a per-episode JSON-lines record of the traced replicas")
    p.add_argument("--trace-replicas", type=_replica_list, default=None, metavar="I,J,...",
                   help="replicas recorded by --trace (default 0)")
    add_colour_option(p)
    p.set_defaults(handler=run)




def _problem(args: argparse.Namespace) -> str | None:
    """What is wrong with the options, alone or together, if anything: all of it is known
    before the machine is read, so a run never fails at its end because of an option."""
    if args.scenario is None and args.backend is None:
        return "give --scenario FILE (the built-in simulator) or --backend NAME"
    if args.scenario is not None and args.backend is not None:
        return ("--scenario runs the built-in simulator; with --backend give the backend's "
                "options with --backend-arg (e.g. --backend simulator --backend-arg "
                "scenario=FILE)")
    if args.backend_args and args.backend is None:
        return "--backend-arg goes with --backend NAME"
    return _mode(args).problem(args)


def _mode(args: argparse.Namespace) -> ModuleType:
    """The module of this kind of run: one learner (--db, --backend), or many replicas."""
    if args.db is not None or args.backend is not None:
        from . import run_single as mode
    else:
        from . import run_vectorised as mode
    return mode


def _options(args: argparse.Namespace) -> Options:
    return options_from_args(args)


def run(args: argparse.Namespace) -> int:
    """Check the options, load the machine (and scenario), learn, report."""
    from hlsa import OptionsError

    from .machine_input import load_machine, read_scenario

    problem = _problem(args)
    if problem is not None:
        raise Exit(2, problem)
    try:  # options that do not go together (a scheme's own options with another scheme)
        options = _options(args)
    except OptionsError as exc:
        raise Exit(2, str(exc)) from None
    mode = _mode(args)
    mode.prepare(args, options)
    machine = load_machine(args.spec, args.color)
    if args.command is not None and args.command not in {c.name for c in machine.commands}:
        from ..suggest import did_you_mean

        names = [c.name for c in machine.commands]
        hint = did_you_mean(args.command, names, f"the commands are: {', '.join(names)}")
        raise Exit(2, f"--command {args.command}: no such command in {args.spec}; {hint}")
    _check_context_free(options, machine)
    scenario = None if args.scenario is None else read_scenario(args.scenario, machine)
    return int(mode.learn(args, machine, scenario, options))


def _check_context_free(options: Options, machine: Any) -> None:
    """Exit 2 when the options cannot learn the machine's context-free commands."""
    from hlsa import Layout, OptionsError
    from hlsa.learning.coverage import check_context_free

    try:
        check_context_free(options, Layout.of(machine))
    except OptionsError as exc:
        raise Exit(2, str(exc)) from None
