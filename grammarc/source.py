"""Source text of an `.hgd` file: its name, text, and offset -> line/column map."""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass, field
from typing import NamedTuple

__all__ = ["MAX_BYTES", "Source", "Span"]

#: Files larger than this are refused with a diagnostic instead of being parsed.
MAX_BYTES = 64 * 1024 * 1024


class Span(NamedTuple):
    """A half-open range of character offsets `[start, end)` into a source text."""

    start: int
    end: int

    def cover(self, other: Span) -> Span:
        """The smallest span containing both."""
        return Span(min(self.start, other.start), max(self.end, other.end))


@dataclass(slots=True)
class Source:
    """A named text with a lazily built line index (lines and columns are 1-based)."""

    name: str
    text: str
    _starts: list[int] | None = field(default=None, repr=False)

    def _line_starts(self) -> list[int]:
        if self._starts is None:
            starts = [0]
            find = self.text.find
            i = find("\n")
            while i >= 0:
                starts.append(i + 1)
                i = find("\n", i + 1)
            self._starts = starts
        return self._starts

    def position(self, offset: int) -> tuple[int, int]:
        """(line, column) of a character offset, both 1-based."""
        starts = self._line_starts()
        offset = max(0, min(offset, len(self.text)))
        line = bisect_right(starts, offset) - 1
        return line + 1, offset - starts[line] + 1

    def line_text(self, line: int) -> str:
        """The text of a 1-based line, without its newline."""
        starts = self._line_starts()
        if not 1 <= line <= len(starts):
            return ""
        begin = starts[line - 1]
        end = starts[line] - 1 if line < len(starts) else len(self.text)
        return self.text[begin:end].rstrip("\r")

    def snippet(self, span: Span) -> str:
        """The text covered by a span."""
        return self.text[span.start:span.end]
