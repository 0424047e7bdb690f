"""Load the machine a subcommand works on: an `.hgd` file (compiled) or a machine JSON file."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

from .common import read_error, use_colour

if TYPE_CHECKING:
    from hlsa import Machine

__all__ = ["InputError", "load_machine"]


class InputError(Exception):
    """The machine could not be had; `status` is the exit status to return."""

    def __init__(self, status: int) -> None:
        super().__init__(status)
        self.status = status


def load_machine(path: str, colour: str = "auto", quiet_warnings: bool = False) -> Machine:
    """Compile `path` (`.hgd`) or load it (`.json`); print problems on stderr."""
    from hlsa import Machine, MachineError

    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        print(f"grammarc: error: {read_error(path, exc)}", file=sys.stderr)
        raise InputError(2) from None
    if path.endswith(".json") or data.lstrip()[:1] == b"{":
        try:
            return Machine.loads(data, name=path)
        except MachineError as exc:
            print(f"grammarc: error: {exc}", file=sys.stderr)
            raise InputError(1) from None
    from ..driver import check_bytes
    from ..lower import lower
    from ..render import Style, render_diagnostic

    report = check_bytes(data, path)
    style = Style(use_colour(colour, sys.stderr))
    shown = report.errors if quiet_warnings else report.diagnostics
    for d in shown:
        print(render_diagnostic(d, report.source, style), file=sys.stderr)
    if not report.ok or report.machine is None:
        print(f"grammarc: {path} has {len(report.errors)} error(s); nothing was run",
              file=sys.stderr)
        raise InputError(1)
    return lower(report.machine, report.source)
