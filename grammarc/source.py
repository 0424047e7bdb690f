"""Source text of an `.hgd` file: its name, text, and offset -> line/column map.

CR, LF and CRLF all end a line. `normalise_newlines` turns every lone CR into
an LF (the same length, so offsets do not move), which is what the lexer sees.
"""

from __future__ import annotations

import re
from bisect import bisect_right
from dataclasses import dataclass, field
from typing import NamedTuple

__all__ = ["MAX_BYTES", "Source", "Span", "normalise_newlines"]

#: Files larger than this are refused with a diagnostic instead of being parsed.
MAX_BYTES = 64 * 1024 * 1024

_line_end_rx = re.compile(r"\r\n?|\n")
_lone_cr_rx = re.compile(r"\r(?!\n)")


def normalise_newlines(text: str) -> str:
    """`text` with every lone CR replaced by LF (CRLF and LF stay): same length, same offsets.

    >>> normalise_newlines("a\\rb\\r\\nc\\n")
    'a\\nb\\r\\nc\\n'
    """
    return _lone_cr_rx.sub("\n", text) if "\r" in text else text


class Span(NamedTuple):
    """A half-open range of character offsets `[start, end)` into a source text."""

    start: int
    end: int

    def cover(self, other: Span) -> Span:
        """The smallest span containing both."""
        return Span(min(self.start, other.start), max(self.end, other.end))


@dataclass(slots=True)
class Source:
    """A named text with a lazily built line index (lines and columns are 1-based).

    >>> src = Source("x", "ab\\rcd\\r\\nef")
    >>> src.position(3), src.position(7), src.line_text(2)
    ((2, 1), (3, 1), 'cd')
    """

    name: str
    text: str
    _starts: list[int] | None = field(default=None, repr=False)

    def _line_starts(self) -> list[int]:
        if self._starts is None:
            starts = [0]
            text = self.text
            if "\r" in text:
                starts += [m.end() for m in _line_end_rx.finditer(text)]
            else:
                find = text.find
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

    @property
    def lines(self) -> int:
        """How many lines the text has (an empty last line counts)."""
        return len(self._line_starts())

    def line_bounds(self, line: int) -> tuple[int, int]:
        """Offsets `[begin, end)` of a 1-based line's text, without its line end."""
        starts = self._line_starts()
        if not 1 <= line <= len(starts):
            return len(self.text), len(self.text)
        begin = starts[line - 1]
        end = starts[line] if line < len(starts) else len(self.text)
        text = self.text
        while end > begin and text[end - 1] in "\r\n":
            end -= 1
        return begin, end

    def line_text(self, line: int) -> str:
        """The text of a 1-based line, without its line end."""
        begin, end = self.line_bounds(line)
        return self.text[begin:end]

    def snippet(self, span: Span) -> str:
        """The text covered by a span."""
        return self.text[span.start:span.end]
