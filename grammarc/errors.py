"""The compiler's exceptions: one root; diagnostics travel inside them across the API."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .report import Report

__all__ = ["CompileError", "GrammarcError"]


class GrammarcError(Exception):
    """Root of every error grammarc raises on purpose."""


class CompileError(GrammarcError):
    """A machine that cannot be compiled: `report` holds the diagnostics (errors first)."""

    def __init__(self, report: Report) -> None:
        self.report = report
        errors = report.errors
        first = errors[0] if errors else None
        where = report.source.name
        if first is not None:
            line, col = report.source.position(first.span.start)
            msg = (f"{where}:{line}:{col}: error[{first.code}]: {first.message}"
                   + (f" (and {len(errors) - 1} more errors)" if len(errors) > 1 else ""))
        else:
            msg = f"{where}: cannot be compiled"
        super().__init__(msg)

    @property
    def diagnostics(self) -> list:  # type: ignore[type-arg]
        """All diagnostics of the failed check."""
        return self.report.diagnostics
