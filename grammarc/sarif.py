"""`grammarc check --format sarif`: diagnostics as a SARIF 2.1.0 log for code-scanning services.

One run of the tool `grammarc`, every diagnostic code as a rule (its id,
description and default level), one result per diagnostic with its place
(1-based lines and columns counted in Unicode code points, the end column
exclusive, as in `--format json`) and its related places as related
locations. Files that could not be read are tool execution notifications,
and make the invocation unsuccessful.
"""

from __future__ import annotations

from pathlib import PurePath
from typing import Any
from urllib.parse import quote

from . import __version__
from .diagnostics import CODES, Diagnostic
from .report import Report
from .source import Source

__all__ = ["SCHEMA_URI", "to_sarif"]

#: The OASIS schema of SARIF 2.1.0 (errata 01).
SCHEMA_URI = "https://docs.oasis-open.org/sarif/sarif/v2.1.0/errata01/os/schemas/sarif-schema-2.1.0.json"
_RULE_INDEX = {code: i for i, code in enumerate(CODES)}


def _uri(name: str) -> str:
    path = PurePath(name)
    if path.is_absolute():
        return path.as_uri()
    return quote(path.as_posix(), safe="/")


def _region(source: Source, start: int, end: int) -> dict[str, int]:
    line, column = source.position(start)
    end_line, end_column = source.position(end)
    return {"startLine": line, "startColumn": column, "endLine": end_line,
            "endColumn": end_column}


def _location(source: Source, start: int, end: int, message: str | None = None,
              ident: int | None = None) -> dict[str, Any]:
    loc: dict[str, Any] = {"physicalLocation": {
        "artifactLocation": {"uri": _uri(source.name)},
        "region": _region(source, start, end)}}
    if message is not None:
        loc["message"] = {"text": message}
    if ident is not None:
        loc["id"] = ident
    return loc


def _result(d: Diagnostic, source: Source) -> dict[str, Any]:
    text = d.message + (f"\nhint: {d.hint}" if d.hint else "")
    out: dict[str, Any] = {
        "ruleId": d.code,
        "ruleIndex": _RULE_INDEX[d.code],
        "level": d.severity.value,
        "message": {"text": text},
        "locations": [_location(source, d.span.start, d.span.end)],
    }
    if d.related:
        out["relatedLocations"] = [_location(source, r.span.start, r.span.end, r.message, k)
                                   for k, r in enumerate(d.related)]
    if d.hint:
        out["properties"] = {"hint": d.hint}
    return out


def to_sarif(reports: list[Report], unreadable: list[tuple[str, str]] | None = None
             ) -> dict[str, Any]:
    """The SARIF log of checked files (`unreadable`: (path, reason) of files not read)."""
    rules = [{"id": code, "name": code,
              "shortDescription": {"text": what},
              "defaultConfiguration": {"level": severity.value}}
             for code, (severity, what) in CODES.items()]
    results = [_result(d, r.source) for r in reports for d in r.diagnostics]
    notes = [{"level": "error", "message": {"text": reason},
              "locations": [{"physicalLocation": {"artifactLocation": {"uri": _uri(path)}}}]}
             for path, reason in unreadable or []]
    invocation: dict[str, Any] = {"executionSuccessful": not notes}
    if notes:
        invocation["toolExecutionNotifications"] = notes
    return {
        "$schema": SCHEMA_URI,
        "version": "2.1.0",
        "runs": [{
            "tool": {"driver": {"name": "grammarc", "version": __version__,
                                "semanticVersion": __version__, "rules": rules}},
            "invocations": [invocation],
            "artifacts": [{"location": {"uri": _uri(r.source.name)}, "sourceLanguage": "hgd"}
                          for r in reports],
            "columnKind": "unicodeCodePoints",
            "results": results,
        }],
    }
