"""Text rendering of reports, compiler style: location, message, source line, caret, hint."""

from __future__ import annotations

from typing import Any

from .diagnostics import Diagnostic, Severity
from .report import Report
from .source import Source, Span

__all__ = ["Style", "render_diagnostic", "render_report", "render_summary"]

_COLOURS = {
    Severity.ERROR: "\x1b[1;31m",
    Severity.WARNING: "\x1b[1;33m",
    Severity.NOTE: "\x1b[1;36m",
}
_BOLD, _BLUE, _GREEN, _RESET = "\x1b[1m", "\x1b[1;34m", "\x1b[32m", "\x1b[0m"


class Style:
    """ANSI colours, or none."""

    def __init__(self, colour: bool) -> None:
        self.colour = colour

    def paint(self, code: str, text: str) -> str:
        """`text` in the given ANSI style (unchanged without colour)."""
        return f"{code}{text}{_RESET}" if self.colour else text


def render_diagnostic(d: Diagnostic, source: Source, style: Style) -> str:
    """`path:line:col: error[E401]: message`, the line, a caret under the span, the hint;
    then the related places, rustc style: a labelled `-` underline under the same line, or
    a `note:` with its own line for another line."""
    line, col = source.position(d.span.start)
    sev = d.severity
    head = (f"{style.paint(_BOLD, f'{source.name}:{line}:{col}:')} "
            f"{style.paint(_COLOURS[sev], f'{sev.value}[{d.code}]')}: {d.message}")
    out = [head]
    text = source.line_text(line)
    here = sorted((r for r in d.related if source.position(r.span.start)[0] == line),
                  key=lambda r: r.span.start)
    elsewhere = [r for r in d.related if source.position(r.span.start)[0] != line]
    if text.strip() or source.text:
        gutter = len(str(line))
        bar = style.paint(_BLUE, "|")
        out += _snippet(source, d.span, style, "^", _COLOURS[sev])
        for r in here:
            start, width = _underline(source, r.span)
            out.append(f"{' ' * gutter} {bar} {' ' * start}"
                       f"{style.paint(_BLUE, '-' * width)} {r.message}")
        if d.hint:
            out.append(f"{' ' * gutter} {style.paint(_BLUE, '=')} "
                       f"{style.paint(_GREEN, 'hint')}: {d.hint}")
    elif d.hint:
        out.append(f"  = hint: {d.hint}")
    for r in elsewhere:
        r_line, r_col = source.position(r.span.start)
        out.append(f"{style.paint(_BOLD, f'{source.name}:{r_line}:{r_col}:')} "
                   f"{style.paint(_COLOURS[Severity.NOTE], 'note')}: {r.message}")
        out += _snippet(source, r.span, style, "-", _BLUE)
    return "\n".join(out)


def _underline(source: Source, span: Span) -> tuple[int, int]:
    """Display column and width of a span's underline on its first line."""
    line, col = source.position(span.start)
    end_line, end_col = source.position(span.end)
    text = source.line_text(line)
    _, start = _expand(text, col - 1)
    if end_line == line:
        _, stop = _expand(text, max(end_col - 1, col))
    else:
        _, stop = _expand(text, len(text))
    return start, max(1, stop - start)


def _snippet(source: Source, span: Span, style: Style, mark: str, colour: str) -> list[str]:
    """The span's first line with its number, and the underline under the span."""
    line, _ = source.position(span.start)
    gutter = len(str(line))
    shown, _ = _expand(source.line_text(line), 0)
    start, width = _underline(source, span)
    bar = style.paint(_BLUE, "|")
    return [f"{style.paint(_BLUE, str(line).rjust(gutter))} {bar} {shown}",
            f"{' ' * gutter} {bar} {' ' * start}{style.paint(colour, mark * width)}"]


def _expand(text: str, upto: int) -> tuple[str, int]:
    """The line with tabs expanded, and the display column of character `upto`."""
    expanded = text.expandtabs(4)
    column = len(text[:upto].expandtabs(4))
    return expanded, column


def render_summary(summary: dict[str, Any]) -> list[str]:
    """Lines describing a sound machine: its sizes and each command's."""
    states = summary["states"]
    lines = [f"machine {summary['machine']}: {_n(summary['primitives'], 'primitive task')}, "
             f"{_n(summary['actions'], 'action')}, {_n(len(states), 'state')} "
             f"({', '.join(states)})"]
    for c in summary["commands"]:
        k = c["conflicting_subsets"]
        tasks = c["tasks"]
        if tasks == "infinite":
            tasks_text = "infinitely many tasks"
        elif isinstance(tasks, int):
            tasks_text = _n(tasks, "task") if tasks < 10**15 else f"{float(tasks):.3g} tasks"
        else:
            tasks_text = "tasks not counted"
        amb = {"not checked": "ambiguity not checked"}.get(c.get("ambiguity") or "",
                                                           c.get("ambiguity"))
        lines.append(
            f"  command {c['name']} (start {c['start']}): {_n(c['nonterminals'], 'nonterminal')}, "
            f"{_n(c['productions'], 'production')}, {_n(k, 'conflicting subset')} "
            f"({_n(c['learning_automata'], 'learning automaton', 'learning automata')} over "
            f"{_n(len(states), 'state')}), {tasks_text}"
            + (f", {amb}" if amb else ""))
    return lines


def _n(count: int, word: str, plural: str | None = None) -> str:
    return f"{count:,} {word if count == 1 else (plural or word + 's')}"


def render_report(report: Report, style: Style, strict: bool = False) -> str:
    """Every diagnostic of the report, then a closing line (and the summary when sound)."""
    parts = [render_diagnostic(d, report.source, style) for d in report.diagnostics]
    errors, warnings = len(report.errors), len(report.warnings)
    counts = []
    if errors:
        counts.append(_n(errors, "error"))
    if warnings:
        counts.append(_n(warnings, "warning"))
    name = style.paint(_BOLD, report.source.name)
    if report.passed(strict):
        verdict = style.paint(_GREEN, "ok")
        tail = f" ({', '.join(counts)})" if counts else ""
        lines = [f"{name}: {verdict}{tail}"]
        if report.summary is not None:
            lines += ["  " + line for line in render_summary(report.summary)]
        parts.append("\n".join(lines))
    else:
        why = ", ".join(counts) if counts else "failed"
        if not errors and strict:
            why += " (--strict: warnings count as errors)"
        parts.append(f"{name}: {style.paint(_COLOURS[Severity.ERROR], 'failed')}: {why}")
    return "\n\n".join(parts) if report.diagnostics else parts[-1]
