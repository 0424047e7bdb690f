"""`grammarc run SPEC --scenario FILE`: many replicas at once against the built-in simulator.

`hlsa.simulate` runs them; this module checks the options of such a run and
writes its trace and plot next to their names, renamed when the run
succeeded (a failed or interrupted run, Ctrl-C or SIGTERM, leaves neither).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from .common import Exit, output_problem, print_result
from .outputs import Outputs, plot_path
from .stopping import stopped, terminating

if TYPE_CHECKING:
    from hlsa import Machine, Options, Scenario

__all__ = ["compiling", "learn", "prepare", "problem"]


def problem(args: argparse.Namespace) -> str | None:
    """What is wrong with the options of a vectorised run, if anything."""
    if args.retries:
        return "--retries applies to runs against a backend or with --db"
    if args.trace_replicas is not None:
        if not args.trace:
            return "--trace-replicas goes with --trace FILE"
        replicas = 50 if args.replicas is None else args.replicas
        over = [r for r in args.trace_replicas if r >= replicas]
        if over:
            return (f"--trace-replicas {over[0]}: the run has {replicas} replicas "
                    f"(0 to {replicas - 1}; --replicas R for more)")
    if args.trace and (why := output_problem(args.trace, "the trace")) is not None:
        return f"--trace {args.trace}: {why}"
    return None


def compiling(engine: str, options: Options | None = None, context_free: bool = False
              ) -> tuple[float, str] | None:
    """Say that the compiled engine's kernels are being compiled: at once when numba's cache
    does not hold the variant these options (and a context-free command, or not) need (any
    variant when None: a sweep's points differ), else (the `waiting` of a progress bar) if
    the first episodes are slow in coming (new array types, or a variant the options alone
    did not tell: dependent outcomes)."""
    if engine != "compiled":
        return None
    from hlsa.engines.compiled import COMPILE_SECONDS, kernels_cached, variant

    which = (variant(options, False, context_free) if options is not None
             else "context-free" if context_free else None)
    seconds = COMPILE_SECONDS[which or "general"]
    line = (f"grammarc: compiling the kernels (once, about {seconds} s; later runs "
            f"load them from numba's cache)")
    if kernels_cached(which) is False:
        print(line, file=sys.stderr)
        return None
    return 5.0, line.replace("(once,", "for this run's array types (once,")


def prepare(args: argparse.Namespace, options: Options) -> None:
    """Exit unless the engine and the plot can be had here (args.plot: the file to write)."""
    if args.engine == "compiled":
        from hlsa.engines.compiled import available, covers

        why = covers(options)
        if why is not None:
            raise Exit(2, f"--engine compiled: {why}")
        if not available():
            raise Exit(2, "--engine compiled needs numba: pip install 'grammarc[compiled]'")
    if args.plot:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            raise Exit(2, "--plot needs matplotlib: pip install 'grammarc[plot]'") from None
        plot = plot_path(args.plot)
        if isinstance(plot, tuple):
            raise Exit(2, plot[0])
        why = output_problem(plot, "the plot")
        if why is not None:
            raise Exit(2, f"--plot {args.plot}: {why}")
        args.plot = plot


def learn(args: argparse.Namespace, machine: Machine, scenario: Scenario | None,
          options: Options) -> int:
    """Run the replicas, write the trace and the plot, print the report."""
    from hlsa import HlsaError, Layout, plot_run, simulate

    from .progress import ProgressBar

    assert scenario is not None
    command = machine.command(args.command).name
    lay = Layout.of(machine)
    c = lay.command_index(command)
    if args.engine == "compiled":
        from hlsa.engines.compiled import covers

        why = covers(options, lay, c)
        if why is not None:
            raise Exit(2, f"--engine compiled: {why}")
    if args.plot and not lay.learning_nonterminals(c):
        raise Exit(2, f"--plot: command {command} has no conflicting subset, so there is "
                      f"nothing to draw")
    replicas = 50 if args.replicas is None else args.replicas
    with Outputs() as outputs, terminating():
        try:
            trace = None
            if args.trace:
                try:
                    trace = open(outputs.file(args.trace), "w", encoding="utf-8")  # noqa: SIM115
                except OSError as exc:
                    raise Exit(2, f"cannot write {args.trace}: {exc.strerror}") from None
            bar = ProgressBar(f"{command}: {replicas} replicas", stream=sys.stderr,
                              waiting=compiling(args.engine, options,
                                                bool(lay.command_context_free[c])))
            try:
                result = simulate(machine, scenario, command=command, episodes=args.episodes,
                                  replicas=replicas, seed=args.seed, options=options,
                                  trace=trace, trace_replicas=args.trace_replicas or [0],
                                  progress=bar, record=True if args.plot else ("metrics",),
                                  engine=args.engine)
            finally:
                bar.close()
                if trace is not None:
                    trace.close()
            if args.plot:
                plot_run(result, outputs.file(args.plot, Path(args.plot).suffix))
            outputs.done()
        except KeyboardInterrupt as exc:
            what, status = stopped(exc)
            print(f"grammarc: {what}", file=sys.stderr)
            return status
        except HlsaError as exc:
            raise Exit(1, str(exc)) from None
        except OSError as exc:
            raise Exit(2, f"cannot write {outputs.named(exc) or 'an output file'}: "
                          f"{exc.strerror or exc}") from None
    print_result(result, args.format)
    if args.plot:
        print(f"grammarc: wrote {args.plot}", file=sys.stderr)
    return 0
