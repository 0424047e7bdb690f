"""Where keys are in TOML text: tomllib parses values but forgets positions.

`key_lines(text)` maps every key path (`("scenario", "switches", 0, "at")`)
to the 1-based line it is written on. It understands what tomllib accepts:
tables and arrays of tables, dotted and quoted keys, inline tables, arrays
(of inline tables too) spread over lines, all string forms and comments. It
assumes the text already parsed, so it never reports errors itself.

>>> lines = key_lines('[a]\\nx = 1\\ny = [ {b = 2},\\n  {b = 3} ]\\n[[c]]\\nd.e = "]"\\n')
>>> lines["a", "x"], lines["a", "y", 1], lines["a", "y", 1, "b"], lines["c", 0, "d", "e"]
(2, 4, 4, 6)
"""

from __future__ import annotations

import bisect
import re

__all__ = ["KeyPath", "key_lines", "line_of"]

KeyPath = tuple[str | int, ...]

_BARE = re.compile(r"[A-Za-z0-9_-]+")
_SCALAR = re.compile(r"[^\s,\]\}#]+(?: \d{2}:\d{2}[^\s,\]\}#]*)?")
_ESCAPE = re.compile(r"\\(u[0-9A-Fa-f]{4}|U[0-9A-Fa-f]{8}|.)", re.S)


class _Scanner:
    def __init__(self, text: str) -> None:
        self.t = text
        self.i = 0
        self.breaks = [m.start() for m in re.finditer("\n", text)]
        self.lines: dict[KeyPath, int] = {}
        self.tables: dict[KeyPath, int] = {}

    def line(self, pos: int | None = None) -> int:
        return bisect.bisect_left(self.breaks, self.i if pos is None else pos) + 1

    def record(self, path: KeyPath, line: int) -> None:
        self.lines.setdefault(path, line)

    def skip(self, newlines: bool = True) -> None:
        t = self.t
        while self.i < len(t):
            c = t[self.i]
            if c in " \t\r" or (newlines and c == "\n"):
                self.i += 1
            elif c == "#":
                end = t.find("\n", self.i)
                self.i = len(t) if end < 0 else end
            else:
                return

    def key(self) -> list[str]:
        parts: list[str] = []
        while True:
            self.skip(newlines=False)
            c = self.t[self.i:self.i + 1]
            if c in ('"', "'"):
                parts.append(self.string())
            else:
                m = _BARE.match(self.t, self.i)
                if not m:
                    return parts
                parts.append(m.group())
                self.i = m.end()
            self.skip(newlines=False)
            if self.t[self.i:self.i + 1] != ".":
                return parts
            self.i += 1

    def string(self) -> str:
        t, i = self.t, self.i
        for q in ('"""', "'''"):
            if t.startswith(q, i):
                j = i + 3
                while True:
                    if q == '"""' and t[j] == "\\":
                        j += 2
                    elif t.startswith(q, j):
                        j += 3
                        while t[j:j + 1] == q[0]:   # up to two quotes just before the end
                            j += 1
                        self.i = j
                        return t[i + 3:j - 3]
                    else:
                        j += 1
        q = t[i]
        j = i + 1
        while t[j] != q:
            j += 2 if (q == '"' and t[j] == "\\") else 1
        self.i = j + 1
        raw = t[i + 1:j]
        return _unescape(raw) if q == '"' else raw

    def keyval(self, prefix: KeyPath) -> None:
        line = self.line()
        parts = self.key()
        for n in range(1, len(parts) + 1):
            self.record((*prefix, *parts[:n]), line)
        self.skip(newlines=False)
        if self.t[self.i:self.i + 1] == "=":
            self.i += 1
        self.skip(newlines=False)
        self.value((*prefix, *parts))

    def value(self, path: KeyPath) -> None:
        t = self.t
        c = t[self.i:self.i + 1]
        if c in ('"', "'"):
            self.string()
        elif c == "{":
            self.i += 1
            while True:
                self.skip()
                if self.i >= len(t) or t[self.i] == "}":
                    self.i += 1
                    return
                if t[self.i] == ",":
                    self.i += 1
                    continue
                before = self.i
                self.keyval(path)
                if self.i == before:
                    self.i += 1
        elif c == "[":
            self.i += 1
            n = 0
            while True:
                self.skip()
                if self.i >= len(t) or t[self.i] == "]":
                    self.i += 1
                    return
                if t[self.i] == ",":
                    self.i += 1
                    continue
                self.record((*path, n), self.line())
                before = self.i
                self.value((*path, n))
                if self.i == before:
                    self.i += 1
                n += 1
        else:
            m = _SCALAR.match(t, self.i)
            self.i = m.end() if m else self.i + 1

    def document(self) -> dict[KeyPath, int]:
        t = self.t
        table: KeyPath = ()
        while True:
            self.skip()
            if self.i >= len(t):
                return self.lines
            line = self.line()
            if t[self.i] == "[":
                array = t.startswith("[[", self.i)
                self.i += 2 if array else 1
                parts = tuple(self.key())
                for n in range(1, len(parts) + 1):
                    self.record(parts[:n], line)
                if array:
                    index = self.tables.get(parts, 0)
                    self.tables[parts] = index + 1
                    table = (*parts, index)
                    self.record(table, line)
                else:
                    table = parts
                end = t.find("\n", self.i)
                self.i = len(t) if end < 0 else end
            else:
                before = self.i
                self.keyval(table)
                if self.i == before:
                    self.i += 1


def _unescape(raw: str) -> str:
    simple = {"b": "\b", "t": "\t", "n": "\n", "f": "\f", "r": "\r", '"': '"', "\\": "\\"}

    def sub(m: re.Match[str]) -> str:
        e = m.group(1)
        if e[0] in "uU":
            return chr(int(e[1:], 16))
        return simple.get(e, e)

    return _ESCAPE.sub(sub, raw)


def key_lines(text: str) -> dict[KeyPath, int]:
    """Line (1-based) of every key path, array element and table header in `text`."""
    return _Scanner(text).document()


def line_of(lines: dict[KeyPath, int], path: KeyPath, default: int = 1) -> int:
    """Line of `path`, else of its longest recorded prefix, else `default`."""
    for n in range(len(path), 0, -1):
        if path[:n] in lines:
            return lines[path[:n]]
    return default
