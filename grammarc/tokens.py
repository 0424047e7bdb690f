"""Every token of an `.hgd` text, comments included, for tools that keep the layout.

The compiler's own lexer (grammarc.lexer) skips comments and reads a whole
right-hand side as one token; the formatter, the language server and the
graph need each symbol, bracket and comment on its own. This tokenizer is
meant for text that parses (a file without E000/E001): on anything else it
still yields tokens, marking characters it cannot read as `error`.

>>> [(t.kind, t.text) for t in tokenize("S -> e1 [a=0.5] # why")]
... # doctest: +NORMALIZE_WHITESPACE
[('name', 'S'), ('punct', '->'), ('name', 'e1'), ('punct', '['), ('name', 'a'),
 ('punct', '='), ('number', '0.5'), ('punct', ']'), ('comment', '# why')]
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass

from .lexer import KEYWORDS

__all__ = ["Tok", "tokenize"]

_DECIMAL = r"(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?"
_rx = re.compile(
    r"(?P<space>\s+)"
    r"|(?P<comment>#[^\n]*)"
    r'|(?P<string>"(?:[^"\\\n]|\\.)*")'
    r"|(?P<arrow>->)"
    rf"|(?P<number>-?{_DECIMAL}(?:/{_DECIMAL})?)"
    r"|(?P<name>[A-Za-z_][A-Za-z0-9_]*|ε)"
    r"|(?P<punct>[{}=,|\[\]])"
    r"|(?P<error>.)", re.S)


@dataclass(frozen=True, slots=True)
class Tok:
    """A token: `kind` is keyword, name, number, string, punct, comment or error."""

    kind: str
    text: str
    start: int
    end: int


def tokenize(text: str) -> Iterator[Tok]:
    """The tokens of `text` in order (whitespace left out; `eps` and `ε` are names)."""
    for m in _rx.finditer(text):
        kind = m.lastgroup
        assert kind is not None
        if kind == "space":
            continue
        value = m.group()
        if kind == "arrow":
            kind = "punct"
        elif kind == "name" and value in KEYWORDS and value != "eps":
            kind = "keyword"
        elif kind == "comment":
            value = value.rstrip("\r")
        yield Tok(kind, value, m.start(), m.start() + len(value))
