"""Load the machine a subcommand works on: an `.hgd` file (checked) or a machine JSON file."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

from .common import read_error, use_colour

if TYPE_CHECKING:
    from hlsa import Machine

    from ..report import Report

__all__ = ["InputError", "checked_report", "load_machine", "read_input"]


class InputError(Exception):
    """The machine could not be had; `status` is the exit status to return."""

    def __init__(self, status: int) -> None:
        super().__init__(status)
        self.status = status


def read_input(path: str) -> bytes:
    """The file's bytes; on failure say why on stderr and raise InputError(2)."""
    try:
        return Path(path).read_bytes()
    except OSError as exc:
        print(f"grammarc: error: {read_error(path, exc)}", file=sys.stderr)
        raise InputError(2) from None


def checked_report(path: str, colour: str, failure: str, *, warnings: bool = True,
                   data: bytes | None = None) -> Report:
    """Check an `.hgd` file, print its diagnostics on stderr (errors only without
    `warnings`); with errors print `failure` (formatted with `path` and `errors`) and
    raise InputError(1)."""
    from ..driver import check_bytes
    from ..render import DEFAULT_MAX_DIAGNOSTICS, Style, render_diagnostics

    report = check_bytes(read_input(path) if data is None else data, path)
    style = Style(use_colour(colour, sys.stderr))
    shown = report.diagnostics if warnings else report.errors
    for block in render_diagnostics(shown, report.source, style, DEFAULT_MAX_DIAGNOSTICS,
                                    f"grammarc check --max-diagnostics 0 {path} shows all"):
        print(block, file=sys.stderr)
    if not report.ok or report.machine is None:
        print(failure.format(path=path, errors=len(report.errors)), file=sys.stderr)
        raise InputError(1)
    return report


def load_machine(path: str, colour: str = "auto") -> Machine:
    """Compile `path` (`.hgd`) or load it (`.json`); print problems on stderr."""
    from hlsa import Machine, MachineError

    data = read_input(path)
    if path.endswith(".json") or data.lstrip()[:1] == b"{":
        try:
            return Machine.loads(data, name=path)
        except MachineError as exc:
            print(f"grammarc: error: {exc}", file=sys.stderr)
            raise InputError(1) from None
    from ..lower import lower

    report = checked_report(path, colour, "grammarc: {path} has {errors} error(s); nothing was run",
                            data=data)
    assert report.machine is not None
    return lower(report.machine, report.source)
