"""The `grammarc` command line: one module per subcommand, each loaded only when it runs.

Exit status (per subcommand: the table of docs/cli.md): 0 success; 1 the
inputs have problems (errors in a machine, an invalid scenario or machine file,
a refused or damaged database; with --strict, warnings; `sweep`: some points
failed); 2 the command could not run (bad arguments, unreadable files, a
missing optional dependency, a database in use); 3 an environment backend
failed during a run (the learning state is left as it was after the last
completed episode); 70 an internal error, a bug in grammarc; 130 interrupted
(Ctrl-C); 143 terminated (SIGTERM) during a run or a sweep.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from types import ModuleType
from typing import NoReturn

from .. import __version__
from .common import Exit, PipeGuard

__all__ = ["COMMANDS", "build_parser", "main"]

#: The subcommands, in the order `grammarc --help` lists them; `grammarc.cli.NAME` defines
#: each (`add_parser(sub)`, and the handler it registers).
COMMANDS = ("check", "compile", "tasks", "run", "sweep", "export", "log", "fmt", "graph",
            "schema", "lsp", "calibrate")


class ArgumentParser(argparse.ArgumentParser):
    """argparse with grammarc's one style of usage error: `grammarc: error: ...` on one line
    (with where the options are listed), never the whole usage."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"grammarc: error: {message} (see {self.prog} --help)\n")


def __getattr__(name: str) -> ModuleType:
    """A subcommand's module, loaded when asked for (`compile_cmd`: `compile`'s, whose own
    name is a builtin's)."""
    module = "compile" if name == "compile_cmd" else name
    if module not in COMMANDS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return importlib.import_module(f".{module}", __name__)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser: with every subcommand, or only `command` (which then is the
    only subcommand module loaded)."""
    parser = ArgumentParser(
        prog="grammarc",
        description="Compile HGD machines (stochastic regular grammars of robot tasks) and learn "
                    "which tasks and algorithms to use.")
    parser.add_argument("--version", action="version", version=f"grammarc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS if command not in COMMANDS else (command,):
        importlib.import_module(f".{name}", __name__).add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (whatever happens to standard output:
    a reader that goes away, as `| head` does, does not change it)."""
    out, err = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = PipeGuard(out), PipeGuard(err)  # type: ignore[assignment]
    try:
        return _main(sys.argv[1:] if argv is None else list(argv))
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        sys.stdout, sys.stderr = out, err


def _main(argv: list[str]) -> int:
    # a subcommand loads only its own module; anything else (--help, --version, no or an
    # unknown subcommand) gets all of them, for the help or the error
    command = argv[0] if argv and argv[0] in COMMANDS else None
    args = build_parser(command).parse_args(argv)
    try:
        return int(args.handler(args))
    except Exit as exc:
        if exc.message is not None:
            print(f"grammarc: error: {exc.message}", file=sys.stderr)
        return exc.status
    except KeyboardInterrupt:
        print("grammarc: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        from ..errors import GrammarcError

        try:
            from hlsa import HlsaError
        except ImportError:  # pragma: no cover
            HlsaError = GrammarcError
        if isinstance(exc, GrammarcError | HlsaError):
            print(f"grammarc: error: {exc}", file=sys.stderr)
            return 1
        print(f"grammarc: internal error: {type(exc).__name__}: {exc}\n"
              "this is a bug in grammarc; please report it with the input that caused it",
              file=sys.stderr)
        return 70
