"""`grammarc run SPEC --scenario FILE`: learn against the built-in simulator."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from .common import add_colour_option, read_error

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    """Register the subcommand."""
    p = sub.add_parser(
        "run", help="learn tasks and actions against the simulator",
        description="Run the machine's HLSA against the built-in simulator of a scenario: many "
                    "independent replicas learn at once; the report gives, per state, the final "
                    "probabilities (mean and spread over replicas) of every conflicting subset "
                    "and every primitive's actions, the optimum the simulator knows, and the "
                    "fraction of replicas at the optimum.")
    p.add_argument("spec", metavar="SPEC", help="the machine: an .hgd file or a compiled .json")
    p.add_argument("--scenario", required=True, metavar="FILE",
                   help="scenario TOML: true reliabilities, state switches, episodes")
    p.add_argument("--command", "-c", metavar="C", help="the command (default: the first one)")
    p.add_argument("--episodes", "-n", type=_positive, metavar="N",
                   help="episodes (task runs) per replica (default: the scenario's)")
    p.add_argument("--replicas", "-r", type=_positive, default=50, metavar="R",
                   help="independent learners run at once (default 50)")
    p.add_argument("--seed", type=_natural, default=0, metavar="S",
                   help="the run's seed: same seed, same results (default 0)")
    p.add_argument("--forgetting", type=_factor, default=1.0, metavar="F",
                   help="forgetting factor of the bottom stage (reliabilities and action "
                        "probabilities), in (0, 1]; 1 = none (default)")
    p.add_argument("--forgetting-top", type=_factor, default=1.0, metavar="F",
                   help="forgetting factor of the top stage (production probabilities)")
    p.add_argument("--propagation", choices=["expected", "greedy"], default="expected",
                   help="how a primitive task's R and C come from its actions (default expected)")
    p.add_argument("--on-failure", choices=["continue", "abort"], default="continue",
                   help="after a failed action: apply the rest of the task, or stop it")
    p.add_argument("--max-derivation", type=_positive, default=10000, metavar="N",
                   help="most productions one task derivation may use (default 10000)")
    p.add_argument("--format", choices=["text", "json"], default="text")
    p.add_argument("--plot", metavar="FILE.png",
                   help="draw the production probabilities and J estimates against the episode")
    p.add_argument("--trace", metavar="FILE",
                   help="write a per-episode JSON-lines record of the traced replicas")
    p.add_argument("--trace-replicas", type=_replica_list, default=[0], metavar="I,J,...",
                   help="replicas recorded by --trace (default 0)")
    add_colour_option(p)
    p.set_defaults(handler=run)


def _positive(text: str) -> int:
    value = _natural(text)
    if value == 0:
        raise argparse.ArgumentTypeError("must be at least 1")
    return value


def _natural(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError("must not be negative")
    return value


def _factor(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0.0 < value <= 1.0:
        raise argparse.ArgumentTypeError(f"a forgetting factor lies in (0, 1], not {text}")
    return value


def _replica_list(text: str) -> list[int]:
    try:
        values = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a list of replica numbers: {text!r}") from None
    if not values or min(values) < 0:
        raise argparse.ArgumentTypeError("give replica numbers from 0, separated by commas")
    return values


def run(args: argparse.Namespace) -> int:
    """Compile or load the machine, validate the scenario, simulate, report."""
    from hlsa import HlsaError, Options, Scenario, format_report, plot_run, simulate

    from .machine_input import InputError, load_machine
    from .progress import ProgressBar

    if args.plot:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            print("grammarc: error: --plot needs matplotlib: pip install 'grammarc[plot]'",
                  file=sys.stderr)
            return 2
    try:
        machine = load_machine(args.spec, args.color)
    except InputError as exc:
        return exc.status
    try:
        with open(args.scenario, encoding="utf-8", errors="strict") as f:
            scenario_text = f.read()
    except UnicodeDecodeError as exc:
        print(f"grammarc: error: {args.scenario}: not UTF-8 text ({exc.reason} at byte "
              f"{exc.start})", file=sys.stderr)
        return 1
    except OSError as exc:
        print(f"grammarc: error: {read_error(args.scenario, exc)}", file=sys.stderr)
        return 2
    trace = None
    try:
        scenario = Scenario.parse(scenario_text, machine, args.scenario)
        command = machine.command(args.command).name
        options = Options(propagation=args.propagation, on_failure=args.on_failure,
                          f_R=args.forgetting, f_q=args.forgetting, f_p=args.forgetting_top,
                          max_derivation=args.max_derivation)
        if args.trace:
            try:
                trace = open(args.trace, "w", encoding="utf-8")  # noqa: SIM115 - closed below
            except OSError as exc:
                print(f"grammarc: error: cannot write {args.trace}: {exc.strerror}",
                      file=sys.stderr)
                return 2
        bar = ProgressBar(f"{command}: {args.replicas} replicas")
        try:
            result = simulate(machine, scenario, command=command, episodes=args.episodes,
                              replicas=args.replicas, seed=args.seed, options=options,
                              trace=trace, trace_replicas=args.trace_replicas,
                              progress=bar)
        finally:
            bar.close()
    except HlsaError as exc:
        print(f"grammarc: error: {exc}", file=sys.stderr)
        return 1
    finally:
        if trace is not None:
            trace.close()
    if args.format == "json":
        json.dump(result.to_json(), sys.stdout, indent=2, ensure_ascii=False)
        sys.stdout.write("\n")
    else:
        print(format_report(result))
    if args.plot:
        try:
            plot_run(result, args.plot)
        except HlsaError as exc:
            print(f"grammarc: error: {exc}", file=sys.stderr)
            return 1
        except OSError as exc:
            print(f"grammarc: error: cannot write {args.plot}: {exc.strerror}", file=sys.stderr)
            return 2
        print(f"grammarc: wrote {args.plot}", file=sys.stderr)
    return 0
