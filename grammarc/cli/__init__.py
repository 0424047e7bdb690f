"""The `grammarc` command line: one module per subcommand, imports deferred to the handler.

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
import sys
from collections.abc import Sequence

from .. import __version__
from . import check, export, fmt, graph, log, lsp, run, schema, sweep, tasks
from . import compile as compile_cmd
from .common import PipeGuard

__all__ = ["main"]

_SUBCOMMANDS = [check, compile_cmd, tasks, run, sweep, export, log, fmt, graph, schema, lsp]
_SUBCOMMANDS.append(__import__(f"{__name__}.calibrate", fromlist=["add_parser"]))


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="grammarc",
        description="Compile HGD machines (stochastic regular grammars of robot tasks) and learn "
                    "which tasks and algorithms to use.")
    parser.add_argument("--version", action="version", version=f"grammarc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in _SUBCOMMANDS:
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (whatever happens to standard output:
    a reader that goes away, as `| head` does, does not change it)."""
    out, err = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = PipeGuard(out), PipeGuard(err)  # type: ignore[assignment]
    try:
        return _main(argv)
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        sys.stdout, sys.stderr = out, err


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args))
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
