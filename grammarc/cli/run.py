"""`grammarc run SPEC --scenario FILE | --backend NAME`: learn against an environment.

With `--scenario` alone, many replicas learn at once against the built-in
simulator (vectorised). With `--db FILE` or `--backend NAME`, one learner
runs episode by episode (`hlsa.run_session`) against the simulator or the
backend; with `--db` every completed episode is committed to a learning
database, and running the same command again resumes it.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .common import (
    add_colour_option,
    natural,
    output_problem,
    positive,
    put_in_place,
    read_error,
    temporary_twin,
)

if TYPE_CHECKING:
    from hlsa import Machine, Options, RunResult, Scenario
    from hlsa.backends import Environment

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
    p.add_argument("--forgetting", type=_factor, default=1.0, metavar="F",
                   help="forgetting factor of the bottom stage (reliabilities and action "
                        "probabilities), in (0, 1]; 1 = none (default)")
    p.add_argument("--forgetting-top", type=_factor, default=1.0, metavar="F",
                   help="forgetting factor of the top stage (production probabilities)")
    p.add_argument("--propagation", choices=["expected", "greedy"], default="expected",
                   help="how a primitive task's R and C come from its actions (default expected)")
    p.add_argument("--on-failure", choices=["continue", "abort"], default="continue",
                   help="after a failed action: apply the rest of the task, or stop it")
    p.add_argument("--scheme", choices=["paper", "lri", "pursuit", "thompson"],
                   default="paper",
                   help="how the automata learn (default paper: Nikolic & Fu's running means "
                        "towards the choice of least estimated J); see docs/runtime.md")
    p.add_argument("--valuation", choices=["production", "task"], default="production",
                   help="value a production by its own terminals (production, the paper's) "
                        "or by the best whole task it leads to (task)")
    p.add_argument("--step", type=_unit_step, default=0.1, metavar="A",
                   help="step of the lri, pursuit and thompson schemes, in (0, 1] "
                        "(default 0.1)")
    p.add_argument("--resolution", type=natural, default=0, metavar="N",
                   help="discretised pursuit: steps of 1/(K*N) (default 0: continuous)")
    p.add_argument("--detect", choices=["none", "page-hinkley"], default="none",
                   help="a change detector on every action's outcomes that restarts what a "
                        "change invalidates (default none)")
    p.add_argument("--ph-delta", type=_non_negative, default=0.1, metavar="D",
                   help="the change the detector tolerates (default 0.1)")
    p.add_argument("--ph-threshold", type=_positive_number, default=8.0, metavar="L",
                   help="how much evidence makes the detector fire (default 8)")
    p.add_argument("--max-derivation", type=positive, default=10000, metavar="N",
                   help="most productions one task derivation may use (default 10000)")
    p.add_argument("--engine", choices=["numpy", "compiled"], default="numpy",
                   help="how the simulator's replicas run: numpy (default) or compiled "
                        "(numba, the 'compiled' extra: faster on large machines, its own "
                        "random streams; the paper's scheme only); see docs/runtime.md")
    p.add_argument("--format", choices=["text", "json"], default="text")
    p.add_argument("--plot", metavar="FILE.png",
                   help="draw the production probabilities and J estimates against the episode")
    p.add_argument("--trace", metavar="FILE",
                   help="write a per-episode JSON-lines record of the traced replicas")
    p.add_argument("--trace-replicas", type=_replica_list, default=None, metavar="I,J,...",
                   help="replicas recorded by --trace (default 0)")
    add_colour_option(p)
    p.set_defaults(handler=run)




def _factor(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0.0 < value <= 1.0:
        raise argparse.ArgumentTypeError(f"a forgetting factor lies in (0, 1], not {text}")
    return value


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return value


def _unit_step(text: str) -> float:
    value = _number(text)
    if not 0.0 < value <= 1.0:
        raise argparse.ArgumentTypeError(f"a step lies in (0, 1], not {text}")
    return value


def _non_negative(text: str) -> float:
    value = _number(text)
    if value < 0.0:
        raise argparse.ArgumentTypeError(f"must not be negative: {text}")
    return value


def _positive_number(text: str) -> float:
    value = _number(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"must be above 0: {text}")
    return value


def _replica_list(text: str) -> list[int]:
    try:
        values = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a list of replica numbers: {text!r}") from None
    if not values or min(values) < 0:
        raise argparse.ArgumentTypeError("give replica numbers from 0, separated by commas")
    return values


def _usage(message: str) -> int:
    print(f"grammarc run: error: {message}", file=sys.stderr)
    return 2


#: Image formats `--plot` can write (matplotlib's Agg canvas); a name without one gets .png.
PLOT_FORMATS = ("png", "pdf", "svg", "svgz", "eps", "ps", "jpg", "jpeg", "tif", "tiff",
                "webp", "gif", "avif", "pgf", "raw", "rgba")


def _plot_path(path: str) -> str | tuple[str]:
    """The file --plot writes (FILE.png for a name without a suffix), or (why not,)."""
    suffix = Path(path).suffix.lower().lstrip(".")
    if not suffix:
        return path + ".png"
    if suffix not in PLOT_FORMATS:
        return (f"--plot {path}: cannot draw .{suffix} images (the formats are: "
                f"{', '.join(PLOT_FORMATS[:9])}, ...; a name without a suffix gets .png)",)
    return path


def _problem(args: argparse.Namespace) -> str | None:
    """What is wrong with the options, alone or together, if anything: all of it is known
    before the machine is read, so a run never fails at its end because of an option."""
    single = args.db is not None or args.backend is not None
    if args.scenario is None and args.backend is None:
        return "give --scenario FILE (the built-in simulator) or --backend NAME"
    if args.scenario is not None and args.backend is not None:
        return ("--scenario runs the built-in simulator; with --backend give the backend's "
                "options with --backend-arg (e.g. --backend simulator --backend-arg "
                "scenario=FILE)")
    if args.backend_args and args.backend is None:
        return "--backend-arg goes with --backend NAME"
    if single:
        if args.replicas not in (None, 1):
            why = "--db keeps one learner" if args.db else "a backend runs one learner"
            return f"{why}: --replicas must be 1 (or left out)"
        for flag, value in (("--plot", args.plot), ("--trace", args.trace)):
            if value:
                return (f"{flag} works with the vectorised simulator (--scenario without --db); "
                        f"a durable run keeps its episode log: see `grammarc log --db FILE`")
    elif args.retries:
        return "--retries applies to runs against a backend or with --db"
    if single and args.engine != "numpy":
        return ("--engine compiled runs the vectorised simulator's replicas (--scenario "
                "without --db)")
    if args.trace_replicas is not None:
        if not args.trace:
            return "--trace-replicas goes with --trace FILE"
        replicas = 50 if args.replicas is None else args.replicas
        over = [r for r in args.trace_replicas if r >= replicas]
        if over:
            return (f"--trace-replicas {over[0]}: the run has {replicas} replicas "
                    f"(0 to {replicas - 1}; --replicas R for more)")
    bargs = _backend_args(args.backend_args)
    if isinstance(bargs, str):
        return bargs
    if args.backend is not None and args.episodes is None:
        return ("--episodes N is needed with --backend (how many episodes to run"
                + (", or until the database holds N)" if args.db else ")"))
    for flag, path in (("--trace", args.trace), ("--db", args.db)):
        if path:
            why = output_problem(path, "the trace" if flag == "--trace" else "the database")
            if why is not None:
                return f"{flag} {path}: {why}"
    return None


def _backend_args(items: list[str]) -> dict[str, str] | str:
    """KEY=VALUE strings as a dict, or what is wrong with them."""
    out: dict[str, str] = {}
    for item in items:
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq or not key.isidentifier():
            return f"--backend-arg {item!r}: expected KEY=VALUE (e.g. port=7070)"
        if key in out:
            return f"--backend-arg {key} is given twice"
        out[key] = value
    return out


def _read_scenario(path: str, machine: Machine) -> Scenario | int:
    """The validated scenario, or the exit status after printing why not."""
    from hlsa import Scenario, ScenarioError

    try:
        with open(path, encoding="utf-8", errors="strict") as f:
            text = f.read()
    except UnicodeDecodeError as exc:
        print(f"grammarc: error: {path}: not UTF-8 text ({exc.reason} at byte {exc.start})",
              file=sys.stderr)
        return 1
    except OSError as exc:
        print(f"grammarc: error: {read_error(path, exc)}", file=sys.stderr)
        return 2
    try:
        return Scenario.parse(text, machine, path)
    except ScenarioError as exc:
        print(f"grammarc: error: {exc}", file=sys.stderr)
        return 1


def _options(args: argparse.Namespace) -> Options:
    from hlsa import Options

    return Options(scheme=args.scheme, valuation=args.valuation,
                   propagation=args.propagation, on_failure=args.on_failure,
                   f_R=args.forgetting, f_q=args.forgetting, f_p=args.forgetting_top,
                   step=args.step, resolution=args.resolution, detect=args.detect,
                   ph_delta=args.ph_delta, ph_threshold=args.ph_threshold,
                   max_derivation=args.max_derivation)


def _print_result(result: RunResult, fmt: str) -> None:
    from hlsa import format_report

    if fmt == "json":
        json.dump(result.to_json(), sys.stdout, indent=2, ensure_ascii=False)
        sys.stdout.write("\n")
    else:
        print(format_report(result))


def run(args: argparse.Namespace) -> int:
    """Check the options, load the machine (and scenario), learn, report."""
    from .machine_input import InputError, load_machine

    problem = _problem(args)
    if problem is not None:
        return _usage(problem)
    from hlsa import OptionsError

    try:  # options that do not go together (a scheme's own options with another scheme)
        _options(args)
    except OptionsError as exc:
        return _usage(str(exc))
    if args.engine == "compiled":
        from hlsa.engines.compiled import available, covers

        why = covers(_options(args))
        if why is not None:
            return _usage(f"--engine compiled: {why}")
        if not available():
            print("grammarc: error: --engine compiled needs numba: "
                  "pip install 'grammarc[compiled]'", file=sys.stderr)
            return 2
    if args.plot:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            print("grammarc: error: --plot needs matplotlib: pip install 'grammarc[plot]'",
                  file=sys.stderr)
            return 2
        plot = _plot_path(args.plot)
        if isinstance(plot, tuple):
            return _usage(plot[0])
        why = output_problem(plot, "the plot")
        if why is not None:
            return _usage(f"--plot {args.plot}: {why}")
        args.plot = plot
    try:
        machine = load_machine(args.spec, args.color)
    except InputError as exc:
        return exc.status
    if args.command is not None and args.command not in {c.name for c in machine.commands}:
        from ..suggest import did_you_mean

        names = [c.name for c in machine.commands]
        hint = did_you_mean(args.command, names, f"the commands are: {', '.join(names)}")
        return _usage(f"--command {args.command}: no such command in {args.spec}; {hint}")
    scenario = None
    if args.scenario is not None:
        read = _read_scenario(args.scenario, machine)
        if isinstance(read, int):
            return read
        scenario = read
    if args.db is not None or args.backend is not None:
        return _run_single(args, machine, scenario)
    assert scenario is not None
    return _run_vectorised(args, machine, scenario)


def _run_vectorised(args: argparse.Namespace, machine: Machine, scenario: Scenario) -> int:
    """Many replicas at once against the built-in simulator (hlsa.simulate). The trace and
    the plot are written next to their names and renamed when the run succeeded: a failed
    or interrupted run (Ctrl-C, SIGTERM) leaves no file behind, and never a half-written
    one."""
    from hlsa import HlsaError, Layout, plot_run, simulate

    from .progress import ProgressBar

    command = machine.command(args.command).name
    if args.plot:
        lay = Layout.of(machine)
        if not lay.learning_nonterminals(lay.command_index(command)):
            return _usage(f"--plot: command {command} has no conflicting subset, so there is "
                          f"nothing to draw")
    made: dict[Path, str] = {}  # temporary file -> where it goes when all went well
    previous_term = _stop_on_sigterm()
    try:
        options = _options(args)
        trace = None
        if args.trace:
            tmp = temporary_twin(args.trace)
            if tmp is not None:  # before it exists: an interrupt may come at any moment
                made[tmp] = args.trace
            try:
                trace = open(tmp or args.trace, "w", encoding="utf-8")  # noqa: SIM115
            except OSError as exc:
                print(f"grammarc: error: cannot write {args.trace}: {exc.strerror}",
                      file=sys.stderr)
                return 2
        replicas = 50 if args.replicas is None else args.replicas
        bar = ProgressBar(f"{command}: {replicas} replicas", stream=sys.stderr)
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
            tmp = temporary_twin(args.plot, Path(args.plot).suffix)
            if tmp is not None:
                made[tmp] = args.plot
            plot_run(result, tmp or args.plot)
        for tmp, final in made.items():
            put_in_place(tmp, final)
        made.clear()
    except KeyboardInterrupt as exc:
        what = "terminated" if isinstance(exc, _Terminated) else "interrupted"
        print(f"grammarc: {what}", file=sys.stderr)
        return 143 if isinstance(exc, _Terminated) else 130
    except HlsaError as exc:
        print(f"grammarc: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        final = made.get(Path(exc.filename)) if exc.filename else None
        print(f"grammarc: error: cannot write {final or 'an output file'}: "
              f"{exc.strerror or exc}", file=sys.stderr)
        return 2
    finally:
        for tmp in made:
            with contextlib.suppress(OSError):
                tmp.unlink()
        _restore_sigterm(previous_term)
    _print_result(result, args.format)
    if args.plot:
        print(f"grammarc: wrote {args.plot}", file=sys.stderr)
    return 0


def _run_single(args: argparse.Namespace, machine: Machine, scenario: Scenario | None) -> int:
    """One learner, episode by episode, against the simulator or a backend; with --db,
    durably (each completed episode committed; resumed by running again)."""
    from hlsa import (
        BackendError,
        EpisodeFailed,
        HlsaError,
        Learner,
        RunResult,
        Scenario,
        Simulator,
        StoreError,
        StoreRefusedError,
        run_session,
        seed_streams,
    )
    from hlsa.durable.store import Store
    from hlsa.simulation.simulator import scenario_fingerprint

    from .. import __version__
    from .progress import ProgressBar

    bargs = _backend_args(args.backend_args)
    assert not isinstance(bargs, str)  # checked by _problem
    command = machine.command(args.command).name
    options = _options(args)
    backend = args.backend or "simulator"
    options_record: dict[str, Any] = dict(bargs)
    if scenario is not None:
        options_record = {"scenario": args.scenario,
                          "scenario_sha256": scenario_fingerprint(scenario)}
    learner_rng, env_rng = seed_streams(args.seed)
    target = args.episodes if args.episodes is not None else (
        scenario.episodes if scenario is not None else None)
    assert target is not None  # checked by _problem
    store = None
    if args.db is not None:
        try:
            store = Store.open(args.db, machine, command=command, options=options,
                               seed=args.seed, backend=backend, backend_options=options_record,
                               note=f"grammarc {__version__}")
            learner = store.learner()
        except StoreError as exc:
            if store is not None:
                store.close()
            print(f"grammarc: error: {exc}", file=sys.stderr)
            return 1 if isinstance(exc, StoreRefusedError) else 2
        todo = max(0, target - store.episodes)
    else:
        learner = Learner(machine, command, options, seed=learner_rng)
        todo = target
    env: Environment | None = None
    label = f"scenario {scenario.name}" if scenario is not None else f"backend {backend}"
    if backend == "simulator" and scenario is None:
        label += f" (its own seed {bargs.get('seed', 0)}; --seed {args.seed} is the learner's)"
    previous_term = _stop_on_sigterm()
    ok = False  # a run that fails before its first episode leaves no new database
    try:
        if todo == 0 and store is not None:
            print(f"grammarc: {args.db} already holds {store.episodes} episodes (asked for "
                  f"{target}): nothing to run", file=sys.stderr)
        else:
            if scenario is not None:
                env = Simulator(scenario, env_rng)
            else:
                from hlsa.backends import create

                try:
                    env = create(backend, machine, bargs)
                except BackendError as exc:
                    print(f"grammarc: error: {exc}", file=sys.stderr)
                    return 2
                except HlsaError as exc:
                    print(f"grammarc: error: {exc}", file=sys.stderr)
                    return 1
            if store is not None:
                try:
                    store.restore_environment(env)
                except StoreError as exc:
                    print(f"grammarc: error: {exc}", file=sys.stderr)
                    return 1 if isinstance(exc, StoreRefusedError) else 2
                if store.episodes:
                    print(f"grammarc: {args.db}: resuming at episode {store.episodes} "
                          f"(until it holds {target})", file=sys.stderr)
            assert env is not None
            bar = ProgressBar(f"{command}: {label}", stream=sys.stderr)
            try:
                def retrying(err: EpisodeFailed) -> None:
                    bar.close()
                    print(f"grammarc: warning: {err}; reconnecting to run it again (attempt "
                          f"{err.attempts + 1} of {args.retries + 1})", file=sys.stderr)

                run_session(learner, env, todo, store=store, retries=args.retries,
                            progress=bar, on_retry=retrying, keep_records=False)
            finally:
                bar.close()
        ok = True
    except BackendError as exc:
        print(f"grammarc: error: {exc}", file=sys.stderr)
        if store is not None and store.made_from is not None and not store.episodes:
            print(f"grammarc: nothing was learned, so {args.db} was not kept; run the same "
                  f"command again to start", file=sys.stderr)
        elif store is not None:
            hint = "" if args.retries else " (or add --retries N)"
            print(f"grammarc: {args.db} holds {store.episodes} completed episodes; run the "
                  f"same command again to resume{hint}", file=sys.stderr)
        else:
            print("grammarc: what was learned is lost when the run ends: add --db FILE to "
                  "keep it across failures", file=sys.stderr)
        return 3
    except KeyboardInterrupt as exc:
        what = "terminated" if isinstance(exc, _Terminated) else "interrupted"
        if store is not None and store.made_from is not None and not store.episodes:
            print(f"grammarc: {what}: nothing was learned, so {args.db} was not kept",
                  file=sys.stderr)
        elif store is not None:
            print(f"grammarc: {what}: {args.db} holds {store.episodes} completed "
                  f"episodes (the one in flight was not learned); run the same command again "
                  f"to resume", file=sys.stderr)
        else:
            print(f"grammarc: {what}", file=sys.stderr)
        return 143 if isinstance(exc, _Terminated) else 130
    except StoreError as exc:  # refused or damaged: 1; the file system's problem: 2
        print(f"grammarc: error: {exc}", file=sys.stderr)
        return 1 if isinstance(exc, StoreRefusedError) else 2
    except HlsaError as exc:
        print(f"grammarc: error: {exc}", file=sys.stderr)
        return 1
    finally:
        _restore_sigterm(previous_term)
        final_true = getattr(env, "true_state", None)
        if store is not None and store.episodes:  # where the environment was at the end
            try:
                final_true = store.log(1)[-1].true_state
            except StoreError:  # a damaged last row: the report does without it
                final_true = None
        if env is not None:
            try:
                env.close()
            except BackendError as exc:
                print(f"grammarc: warning: closing the environment: {exc}", file=sys.stderr)
        if store is not None:
            if ok:
                store.close()
            else:
                store.abandon()
    # the simulator knows the optimum (also as --backend simulator)
    env_scenario = getattr(env, "scenario", None)
    known = scenario if scenario is not None else (
        env_scenario if isinstance(env_scenario, Scenario) else None)
    true_state = final_true if known is not None and isinstance(final_true, str) else None
    _print_result(RunResult.of_learner(learner, seed=args.seed, environment=label,
                                       scenario=known, true_state=true_state), args.format)
    return 0


class _Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C: the environment is closed and the database left clean."""


def _on_sigterm(signum: int, frame: object) -> None:
    raise _Terminated()


def _stop_on_sigterm() -> Any:
    """Turn SIGTERM into _Terminated while a run or a sweep is going (main thread only);
    returns the handler to restore."""
    import signal

    try:
        return signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread: leave signals alone
        return None


def _restore_sigterm(previous: Any) -> None:
    import signal

    if previous is not None:
        signal.signal(signal.SIGTERM, previous)
