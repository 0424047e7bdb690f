"""Character offsets <-> LSP positions (0-based lines, columns in UTF-16 code units).

>>> idx = LineIndex("ab\\nεx𝔸y\\n")
>>> idx.position(5), idx.position(6)
((1, 2), (1, 4))
>>> idx.offset(1, 4), idx.offset(9, 0)
(6, 8)
"""

from __future__ import annotations

from bisect import bisect_right

__all__ = ["LineIndex"]


class LineIndex:
    """Line starts of a text, and conversions between offsets and LSP positions."""

    __slots__ = ("starts", "text")

    def __init__(self, text: str) -> None:
        self.text = text
        starts = [0]
        find = text.find
        i = find("\n")
        while i >= 0:
            starts.append(i + 1)
            i = find("\n", i + 1)
        self.starts = starts

    def position(self, offset: int) -> tuple[int, int]:
        """(line, UTF-16 column) of a character offset."""
        offset = max(0, min(offset, len(self.text)))
        line = bisect_right(self.starts, offset) - 1
        piece = self.text[self.starts[line]:offset]
        if piece.isascii():
            return line, len(piece)
        return line, len(piece.encode("utf-16-le")) // 2

    def offset(self, line: int, character: int) -> int:
        """The character offset of an LSP position (clamped to the text)."""
        if line >= len(self.starts):
            return len(self.text)
        start = self.starts[max(0, line)]
        end = self.starts[line + 1] - 1 if line + 1 < len(self.starts) else len(self.text)
        units = 0
        i = start
        while i < end and units < character:
            units += 2 if ord(self.text[i]) > 0xFFFF else 1
            i += 1
        return i
