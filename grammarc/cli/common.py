"""Helpers shared by the subcommands: colour, reading files, printing diagnostics."""

from __future__ import annotations

import argparse
import io
import os
import stat
import sys
from pathlib import Path
from typing import Any, TextIO

__all__ = ["PipeGuard", "add_colour_option", "natural", "output_problem", "positive",
           "put_in_place", "read_error", "temporary_twin", "use_colour"]


class PipeGuard:
    """A text stream whose reader may go away (`grammarc check ... | head`): after that,
    writes are dropped (the descriptor is pointed at the null device), so the command
    still runs to its end and exits with its own status, not with a broken pipe."""

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream
        self.broken = False

    def write(self, text: str) -> int:
        if not self.broken:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self._went_away()
        return len(text)

    def writelines(self, lines: Any) -> None:
        for line in lines:
            self.write(line)

    def flush(self) -> None:
        if not self.broken:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._went_away()

    def _went_away(self) -> None:
        self.broken = True
        try:  # what is still buffered then goes nowhere, also at exit
            fd = self._stream.fileno()
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, fd)
            os.close(devnull)
        except (OSError, ValueError, AttributeError, io.UnsupportedOperation):
            pass

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def add_colour_option(p: argparse.ArgumentParser) -> None:
    """`--color auto|always|never` (auto: only on a terminal, and not when NO_COLOR is set)."""
    p.add_argument("--color", "--colour", dest="color", choices=["auto", "always", "never"],
                   default="auto", help="colour the output (default: auto)")


def use_colour(choice: str, stream: TextIO = sys.stdout) -> bool:
    """Whether to colour `stream` for the user's --color choice."""
    if choice == "always":
        return True
    if choice == "never":
        return False
    if os.environ.get("NO_COLOR") or os.environ.get("TERM") == "dumb":
        return False
    return stream.isatty()


def read_error(path: str, exc: OSError) -> str:
    """A one-line reason a file could not be read."""
    reason = exc.strerror or str(exc)
    if isinstance(exc, IsADirectoryError):
        reason = "is a directory"
    return f"cannot read {path}: {reason}"


def natural(text: str) -> int:
    """An argparse type: a whole number, 0 or more."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError("must not be negative")
    return value


def positive(text: str) -> int:
    """An argparse type: a whole number, 1 or more."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number of at least 1, not {value}")
    return value


def output_problem(path: str, what: str) -> str | None:
    """Why `path` cannot be written as `what` (None when it can, as far as one can tell
    without writing): asked before any work starts, so that a run does not fail at its end."""
    p = Path(path)
    if p.is_dir():
        return f"cannot write {what} {path}: it is a directory"
    parent = p.parent
    if not parent.exists():
        return f"cannot write {what} {path}: no directory {parent}"
    if not parent.is_dir():
        return f"cannot write {what} {path}: {parent} is not a directory"
    if p.exists():
        if not os.access(p, os.W_OK):
            return f"cannot write {what} {path}: permission denied"
    elif not os.access(parent, os.W_OK | os.X_OK):
        return f"cannot write {what} {path}: the directory {parent} is not writable"
    return None


def temporary_twin(path: str, suffix: str = "") -> Path | None:
    """A hidden file to write first and rename onto `path` when all went well
    (`put_in_place`), next to the file itself where `path` is a symbolic link; None where
    `path` is not a regular file to replace (a FIFO, /dev/stdout): that one is written
    directly."""
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):  # follows links: /dev/stdout is a pipe
            return None
    except OSError:  # no such file yet (or a link to none): made by the rename
        pass
    real = Path(os.path.realpath(path))
    return real.with_name(f".{real.name}.{os.getpid()}.tmp{suffix}")


def put_in_place(tmp: Path, path: str) -> None:
    """Rename the twin `tmp` onto `path` (onto the file a symbolic link `path` points to,
    keeping the link)."""
    os.replace(tmp, os.path.realpath(path))
