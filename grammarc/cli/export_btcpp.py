"""`grammarc export --format btcpp`: a machine's commands as BehaviorTree.CPP 4 XML.

From a machine (SPEC: its initial probabilities), from a learning database
(`--db`) or from a run's JSON result (SPEC with `--run`), in one state.
"""

from __future__ import annotations

import datetime as dt
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .common import read_error

if TYPE_CHECKING:
    from hlsa import Layout, Machine

    from ..btcpp import BtExport, Values

__all__ = ["run_btcpp"]


class _Stop(Exception):
    def __init__(self, status: int, message: str = "") -> None:
        super().__init__(status)
        self.status, self.message = status, message


def _arguments(args: Any) -> None:
    if args.db is not None and args.spec is not None:
        raise _Stop(2, "give either a machine (SPEC, with --run for what a run learned) or "
                       "--db FILE, not both")
    if args.run is not None and args.spec is None:
        raise _Stop(2, "--run FILE.json needs the machine it ran: give SPEC too")
    if args.db is None and args.spec is None:
        raise _Stop(2, "give a machine (SPEC), --db FILE, or SPEC with --run FILE.json")
    if args.unroll < 0:
        raise _Stop(2, f"--unroll must be 0 or more, not {args.unroll}")


def _load(args: Any) -> tuple[Layout, Values, str, str, list[str]]:
    """The layout, the values in the chosen state, the on_failure option, the main
    command, and the header's lines."""
    from hlsa import Layout, StoreError, StoreRefusedError

    from ..btcpp import BtExportError, Values
    from .machine_input import InputError, load_machine

    if args.db is not None:
        from hlsa.durable.store import Store

        try:
            with Store.read(Path(args.db)) as store:
                info, learning, episodes = store.info, store.state(), store.episodes
        except StoreError as exc:
            raise _Stop(1 if isinstance(exc, StoreRefusedError) else 2, str(exc)) from None
        lay = Layout.of(info.machine)
        state = _state(args, lay, lay.states[int(learning.belief[0])])
        values = Values.of_state(lay, learning, state,
                                 source=f"the learning database {Path(args.db).name} "
                                        f"({episodes} episodes, seed {info.seed}, "
                                        f"backend {info.backend})")
        return (lay, values, args.on_failure or info.options.on_failure,
                _command(args, lay, info.command),
                [f"what was learned in {values.source}"])
    try:
        machine = load_machine(args.spec, args.color)
    except InputError as exc:
        raise _Stop(exc.status) from None
    lay = Layout.of(machine)
    if args.run is None:
        initial = lay.states[0]
        if args.scenario is not None:
            initial = _scenario(args.scenario, machine).initial_state
        state = _state(args, lay, initial)
        return (lay, Values.initial(lay, state), args.on_failure or "continue",
                _command(args, lay, None), [f"the initial values of {Path(args.spec).name}"])
    data = _read_json(args.run)
    state = _state(args, lay, _believed(data, lay))
    try:
        values = Values.of_run(lay, data, state, source=Path(args.run).name)
    except BtExportError as exc:
        raise _Stop(1, str(exc)) from None
    options = data.get("options") if isinstance(data.get("options"), dict) else {}
    on_failure = args.on_failure or options.get("on_failure", "continue")
    replicas = data.get("replicas")
    return (lay, values, on_failure, _command(args, lay, data.get("command")),
            [f"what was learned in the run {Path(args.run).name} (the means over its "
             f"{replicas} replicas) of {Path(args.spec).name}"])


def _state(args: Any, lay: Layout, default: str) -> str:
    if args.state is None:
        return default
    if args.state not in lay.states:
        raise _Stop(2, f"--state {args.state}: no such state; the states are "
                       f"{', '.join(lay.states)}")
    return str(args.state)


def _command(args: Any, lay: Layout, default: str | None) -> str:
    if args.command is None:
        return default if default in lay.commands else lay.commands[0]
    if args.command not in lay.commands:
        raise _Stop(2, f"--command {args.command}: no such command; the commands are "
                       f"{', '.join(lay.commands)}")
    return str(args.command)


def _believed(data: Any, lay: Layout) -> str:
    """The state the run's replicas believed at its end (the first such), else the
    machine's first state."""
    where = data.get("at_optimum_where_used") if isinstance(data, dict) else None
    if isinstance(where, dict):
        for s in lay.states:
            if s in where:
                return s
    prefs = data.get("preferences") if isinstance(data, dict) else None
    if isinstance(prefs, dict):
        for state in lay.states:
            if isinstance(prefs.get(state), dict) and \
                    prefs[state].get("never_believed") is False:
                return state
    return lay.states[0]


def _read_json(path: str) -> Any:
    try:
        text = Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise _Stop(1, f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise _Stop(2, read_error(path, exc)) from None
    try:
        return json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise _Stop(1, f"{path}: not JSON ({exc}); give what grammarc run --format json "
                       f"printed") from None


def _scenario(path: str, machine: Machine) -> Any:
    from hlsa import Scenario, ScenarioError

    try:
        text = Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise _Stop(1, f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise _Stop(2, read_error(path, exc)) from None
    try:
        return Scenario.parse(text, machine, path)
    except ScenarioError as exc:
        raise _Stop(1, str(exc)) from None


def _export(args: Any) -> tuple[BtExport, str]:
    from .. import __version__
    from ..btcpp import BtExportError, export_btcpp

    lay, values, on_failure, main, source = _load(args)
    notes = []
    if args.scenario is not None:
        scenario = _scenario(args.scenario, lay.machine)
        values = values.with_truth(scenario)
        notes.append(f"The figures use the true reliabilities of {Path(args.scenario).name}"
                     + (" (its [[when]] rules are not used: outcomes are taken as "
                        "independent)." if scenario.dependent else "."))
    else:
        notes.append("The figures use the machine's reliability estimates (export with a "
                     "scenario for true ones).")
    today = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    header = [f"Exported by grammarc {__version__} on {today}, mode {args.mode}, state "
              f"{values.state}, from {source[0]}.",
              f"Machine {lay.machine.name}; the HLSA's option on_failure = {on_failure}.",
              *notes]
    if args.mode == "faithful":
        header.append("Custom nodes HlsaChoice, HlsaSequence, HlsaRepeat: register their "
                      "reference implementation (grammarc's behaviour_trees.md).")
    try:
        out = export_btcpp(values, args.mode, on_failure=on_failure, unroll=args.unroll,
                           main=main, header=tuple(header))
    except BtExportError as exc:
        raise _Stop(1, str(exc)) from None
    return out, on_failure


def run_btcpp(args: Any) -> int:
    """Export as BehaviorTree.CPP XML; the exit status."""
    from .common import output_problem, plural
    from .outputs import put_in_place, temporary_twin

    try:
        _arguments(args)
        if args.output != "-":
            why = output_problem(args.output, "the behaviour tree")
            if why is not None:
                raise _Stop(2, why)
            for source in (args.db, args.spec, args.run, args.scenario):
                if source is not None and Path(source).exists() \
                        and Path(source).resolve() == Path(args.output).resolve():
                    raise _Stop(2, f"{args.output} is an input: refusing to overwrite it; "
                                   f"give another -o")
        out, on_failure = _export(args)
    except _Stop as stop:
        if stop.message:
            print(f"grammarc: error: {stop.message}", file=sys.stderr)
        return stop.status
    if args.output == "-":
        sys.stdout.write(out.xml)
    else:
        tmp = temporary_twin(args.output)
        try:
            if tmp is None:
                Path(args.output).write_text(out.xml, encoding="utf-8")
            else:
                tmp.write_text(out.xml, encoding="utf-8")
                put_in_place(tmp, args.output)
        except OSError as exc:
            if tmp is not None:
                tmp.unlink(missing_ok=True)
            print(f"grammarc: error: cannot write {args.output}: {exc.strerror}",
                  file=sys.stderr)
            return 2
        print(f"grammarc: exported {plural(len(out.figures), 'command')} as BehaviorTree.CPP XML "
              f"({args.mode}, state {out.state}) -> {args.output}", file=sys.stderr)
    for command, fig in out.figures.items():
        print(f"grammarc: {command}: the grammar's process (on_failure = {on_failure}): "
              f"{fig.grammar.text()}", file=sys.stderr)
        if fig.tree is not None:
            why = ("Fallbacks retry" if args.mode == "deploy"
                   else f"nesting cut after {args.unroll} levels; raise --unroll to come "
                        f"closer to the grammar")
            print(f"grammarc: {command}: the {args.mode} tree ({why}): "
                  f"{fig.tree.text()}", file=sys.stderr)
    return 0
