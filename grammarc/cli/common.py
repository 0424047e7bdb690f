"""Helpers shared by the subcommands: colour, reading files, printing diagnostics."""

from __future__ import annotations

import argparse
import os
import sys
from typing import TextIO

__all__ = ["add_colour_option", "natural", "positive", "read_error", "use_colour"]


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
    value = natural(text)
    if value == 0:
        raise argparse.ArgumentTypeError("must be at least 1")
    return value
