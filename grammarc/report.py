"""The result of checking one file: diagnostics, the resolved machine, a summary."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from . import ast
from .diagnostics import Diagnostic, Severity
from .ir import IrMachine
from .source import Source

__all__ = ["Report"]


@dataclass
class Report:
    """What `grammarc check` found in one file."""

    source: Source
    diagnostics: list[Diagnostic] = field(default_factory=list)
    #: The resolved machine, when the file parsed (None after E000/E001).
    machine: IrMachine | None = None
    #: Sizes and facts of a sound machine (None when there are errors).
    summary: dict[str, Any] | None = None
    #: Seconds spent in each stage (parse, resolve, then each check pass).
    timings: dict[str, float] = field(default_factory=dict)
    #: The syntax tree (what parsed of it, after syntax errors); None after E000.
    tree: ast.HgdFile | None = field(default=None, repr=False)

    @property
    def errors(self) -> list[Diagnostic]:
        """The diagnostics of severity error."""
        return [d for d in self.diagnostics if d.severity is Severity.ERROR]

    @property
    def warnings(self) -> list[Diagnostic]:
        """The diagnostics of severity warning."""
        return [d for d in self.diagnostics if d.severity is Severity.WARNING]

    @property
    def ok(self) -> bool:
        """No error (warnings allowed)."""
        return not self.errors

    def passed(self, strict: bool = False) -> bool:
        """No error, and with `strict` no warning either."""
        return self.ok and not (strict and self.warnings)

    def to_json(self, strict: bool = False, limit: int | None = None) -> dict[str, Any]:
        """The object `grammarc check --format json` prints for this file: at most `limit`
        diagnostics (None or 0: all), `counts` of all of them by severity and how many
        were `omitted`."""
        shown = self.diagnostics[:limit] if limit else self.diagnostics
        counts = dict.fromkeys((s.value for s in Severity), 0)
        for d in self.diagnostics:
            counts[d.severity.value] += 1
        return {
            "file": self.source.name,
            "ok": self.passed(strict),
            "diagnostics": [d.to_json(self.source) for d in shown],
            "counts": counts,
            "omitted": len(self.diagnostics) - len(shown),
            "summary": self.summary,
        }
