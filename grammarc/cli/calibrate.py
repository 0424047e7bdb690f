"""`grammarc calibrate SPEC --backend NAME --trials N [-o scenario.toml]`: measure an
environment's reliabilities, per action and state and per whole task, and write them as a
scenario file for the built-in simulator.

Exit status: 0 measured (and written); 1 the inputs have problems (a machine with errors, a
command without a finite language, a state the environment never visited when a scenario is
to be written); 2 it could not run (bad arguments, a missing optional dependency such as
MuJoCo for the cell, a backend that cannot be made); 3 the environment failed while measured;
130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from .common import add_colour_option, output_problem, positive
from .outputs import put_in_place, temporary_twin

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    """Register the subcommand."""
    p = sub.add_parser(
        "calibrate", help="measure an environment's reliabilities and write them as a scenario",
        description="Run every task of the command (every derivation with every choice of "
                    "actions) --trials times in every state of the environment, and report "
                    "each action's success rate per state (overall and by the outcome of the "
                    "primitive tasks before it, where that matters), each whole task's success "
                    "rate and J, with 95% Wilson intervals, and the measured optimum. With -o, "
                    "write the rates as a scenario file (TOML, with [[when]] rules for the "
                    "dependent outcomes) that the built-in simulator runs: the table-driven "
                    "twin of the environment. The cell: --backend cell --backend-arg "
                    "lights=alternate (both states).")
    p.add_argument("spec", metavar="SPEC", help="the machine: an .hgd file or a compiled .json")
    p.add_argument("--backend", metavar="NAME", required=True,
                   help="the environment backend (cell, simulator, python, process, tcp, ...)")
    p.add_argument("--backend-arg", action="append", default=[], metavar="KEY=VALUE",
                   dest="backend_args", help="an option of the backend (repeatable)")
    p.add_argument("--trials", "-t", type=positive, default=100, metavar="N",
                   help="runs of every task in every state (default 100)")
    p.add_argument("--command", "-c", metavar="C", help="the command (default: the first one)")
    p.add_argument("--jobs", "-j", type=positive, default=1, metavar="J",
                   help="environments measured at once in worker processes (the backend must "
                        "take a replica option, as the cell does; default 1)")
    p.add_argument("--alpha", type=_probability, default=0.001, metavar="A",
                   help="significance of the test that keeps a dependence on an earlier "
                        "outcome (default 0.001)")
    p.add_argument("--episodes", "-n", type=positive, default=400, metavar="N",
                   help="the episodes the written scenario asks for (default 400)")
    p.add_argument("--output", "-o", metavar="FILE.toml", help="write the scenario file")
    p.add_argument("--unmeasured-as", metavar="STATE",
                   help="in the scenario, give the states no episode was in the values of "
                        "this measured state (default: refuse to write it)")
    p.add_argument("--json", metavar="FILE", help="write every measured number as JSON")
    p.add_argument("--format", choices=["text", "json"], default="text",
                   help="what to print on standard output (default text)")
    add_colour_option(p)
    p.set_defaults(handler=run)


def _probability(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0.0 < value < 1.0:
        raise argparse.ArgumentTypeError(f"{text} is not in (0, 1)")
    return value


def _backend_args(items: list[str]) -> dict[str, str] | str:
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            return f"--backend-arg {item!r}: expected KEY=VALUE (e.g. lights=alternate)"
        if key in out:
            return f"--backend-arg {key} is given twice"
        out[key] = value
    return out


def _write(path: str, text: str, what: str) -> str | None:
    """Write `text` to `path` by way of a temporary twin; the problem, or None."""
    tmp = temporary_twin(path)
    try:
        if tmp is None:
            with open(path, "w", encoding="utf-8") as f:
                f.write(text)
        else:
            tmp.write_text(text, encoding="utf-8")
            put_in_place(tmp, path)
    except OSError as exc:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        return f"cannot write {what} {path}: {exc.strerror}"
    return None


def run(args: argparse.Namespace) -> int:
    """Load the machine, measure the environment, report and write."""
    from hlsa import BackendError, HlsaError

    from .. import __version__
    from .machine_input import InputError, load_machine
    from .progress import ProgressBar

    bargs = _backend_args(args.backend_args)
    if isinstance(bargs, str):
        print(f"grammarc: error: {bargs}", file=sys.stderr)
        return 2
    for path, what in ((args.output, "the scenario"), (args.json, "the JSON")):
        if path is not None and (why := output_problem(path, what)) is not None:
            print(f"grammarc: error: {why}", file=sys.stderr)
            return 2
    try:
        machine = load_machine(args.spec, args.color)
    except InputError as exc:
        return exc.status
    try:
        command = machine.command(args.command).name
    except HlsaError as exc:
        print(f"grammarc: error: {exc}", file=sys.stderr)
        return 2
    from hlsa.backends import create, find
    from hlsa.cell.calibration import calibrate, measure_backend, takes_replica

    try:
        if args.jobs > 1 and not takes_replica(find(args.backend)):
            print(f"grammarc: error: --jobs {args.jobs} needs a backend with a replica option "
                  f"(to give every worker its own episodes, as the cell has); backend "
                  f"{args.backend!r} has none", file=sys.stderr)
            return 2
    except BackendError as exc:
        print(f"grammarc: error: {exc}", file=sys.stderr)
        return 2

    try:   # made here first, so that bad options and missing extras are told apart
        env = create(args.backend, machine, bargs)
    except BackendError as exc:
        print(f"grammarc: error: {exc}", file=sys.stderr)
        return 2
    except HlsaError as exc:
        print(f"grammarc: error: {exc}", file=sys.stderr)
        return 1
    bar = ProgressBar(f"calibrate {command}: backend {args.backend}", stream=sys.stderr)
    try:
        if args.jobs == 1:
            cal = calibrate(machine, env, args.trials, command, alpha=args.alpha, progress=bar)
        else:
            env.close()
            cal = measure_backend(machine, args.backend, bargs, args.trials, command,
                                  jobs=args.jobs, alpha=args.alpha)
    except BackendError as exc:
        bar.close()
        print(f"grammarc: error: the environment failed: {exc}", file=sys.stderr)
        return 3
    except HlsaError as exc:
        bar.close()
        print(f"grammarc: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        bar.close()
        print("grammarc: interrupted", file=sys.stderr)
        return 130
    finally:
        bar.close()
        try:
            env.close()
        except BackendError as exc:
            print(f"grammarc: warning: closing the environment: {exc}", file=sys.stderr)
    text = None
    if args.output:   # made before anything is written: a command that fails writes nothing
        opts = "".join(f" --backend-arg {k}={v}" for k, v in bargs.items())
        jobs = f" --jobs {args.jobs}" if args.jobs > 1 else ""
        header = (f"Calibrated by grammarc {__version__}: grammarc calibrate {args.spec} "
                  f"--backend {args.backend}{opts} --trials {args.trials}{jobs}")
        try:
            text = cal.scenario_text(args.episodes, header=header, fill=args.unmeasured_as)
        except HlsaError as exc:
            print(cal.format())
            print(f"grammarc: error: {exc}", file=sys.stderr)
            return 1
    data = cal.to_dict()
    data["backend"] = {"name": args.backend, "options": bargs, "jobs": args.jobs}
    if args.format == "json":
        json.dump(data, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(cal.format())
    if args.json and (why := _write(args.json, json.dumps(data, indent=2) + "\n",
                                    "the JSON")) is not None:
        print(f"grammarc: error: {why}", file=sys.stderr)
        return 2
    if text is not None:
        if (why := _write(args.output, text, "the scenario")) is not None:
            if args.json:
                Path(args.json).unlink(missing_ok=True)
            print(f"grammarc: error: {why}", file=sys.stderr)
            return 2
        print(f"grammarc: wrote {args.output}", file=sys.stderr)
    return 0
