"""Every message the documentation quotes is one the code prints.

The convention (docs/testing.md): an error or warning of the command line is
quoted as it is printed, prefix included, on a line of its own in a fenced
block or as a code span in the text: a line starting with `grammarc: error: `
(or `warning: `, `internal error: `; also after `grammarc SUBCOMMAND`); `...`
in a quote stands for any text.
A rendered diagnostic is a fenced block whose first line is
`PATH:LINE:COL: error[CODE]: ...` (or warning, note), and is what
`grammarc check PATH` prints. Messages of the Python API are quoted in doctests
(`>>>`), whose output tests/test_docs.py compares.

Each quoted command-line message must be in `PRODUCERS`, which knows how to make
the code print it; the test runs that and looks for the quote among the lines
printed. A quote with no producer, a producer whose quote went away, and a
quote the code no longer prints all fail.
"""

from __future__ import annotations

import json
import os
import re
import sqlite3
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]

_FENCE = re.compile(r"^( *)```[^\n`]*\n(.*?)^\1```", re.S | re.M)
_SPAN = re.compile(r"(?<!`)`([^`\n]+)`(?!`)")
_MESSAGE = re.compile(r"grammarc(?: [A-Za-z]+)?: (?:error|warning|internal error): ")
#: A mention of the prefix itself (`grammarc: error: ...`), not a message.
_PREFIX_ONLY = re.compile(r"grammarc(?: [A-Za-z]+)?: (?:error|warning|internal error): "
                          r"(?:\.\.\.)?")
_DIAGNOSTIC = re.compile(r"(\S+\.hgd):\d+:\d+: (?:error|warning|note)\[[A-Z]\d+\]: ")


@dataclass(frozen=True)
class Quote:
    """A message quoted on a page, at a line."""

    page: str
    line: int
    text: str

    def matches(self, printed: str) -> bool:
        """Whether a printed line is this message (`...` stands for any text)."""
        pattern = ".*?".join(re.escape(part) for part in self.text.split("..."))
        return re.fullmatch(pattern, printed) is not None


def _is_message(text: str) -> bool:
    return _MESSAGE.match(text) is not None and _PREFIX_ONLY.fullmatch(text) is None


def quoted_messages(page: str, text: str) -> list[Quote]:
    """The command-line errors and warnings a page quotes: lines of fenced blocks and
    code spans of the text that start with `grammarc: error: ` (or warning, internal
    error; or `grammarc SUBCOMMAND: error: `...), but the prefix alone."""
    found: list[Quote] = []
    prose = text
    for fence in _FENCE.finditer(text):
        first = text.count("\n", 0, fence.start(2)) + 1
        for i, line in enumerate(fence.group(2).splitlines()):
            if _is_message(line.strip()):
                found.append(Quote(page, first + i, line.strip()))
        # keep the line numbers of the prose: blank the block, not its newlines
        prose = prose[:fence.start()] + re.sub(r"[^\n]", " ", fence.group(0)) + \
            prose[fence.end():]
    for span in _SPAN.finditer(prose):
        if _is_message(span.group(1)):
            found.append(Quote(page, prose.count("\n", 0, span.start()) + 1, span.group(1)))
    return sorted(found, key=lambda q: q.line)


def diagnostic_blocks(page: str, text: str) -> list[Quote]:
    """Fenced blocks that show `grammarc check`'s rendering of a file's diagnostics."""
    out = []
    for fence in _FENCE.finditer(text):
        body = fence.group(2)
        if _DIAGNOSTIC.match(body):
            out.append(Quote(page, text.count("\n", 0, fence.start(2)) + 1, body))
    return out


def _all(find: Callable[[str, str], list[Quote]]) -> list[Quote]:
    return [q for p in DOCS for q in find(str(p.relative_to(ROOT)), p.read_text("utf-8"))]


# --- how to make the code print each message -------------------------------------------

def _grammarc(cwd: Path, *args: str) -> tuple[int, str]:
    """Run the command line in `cwd` (with the repository's specs/ and examples/ linked in,
    and `python` the interpreter of the tests); its status and everything it printed."""
    for name in ("specs", "examples"):
        if not (cwd / name).exists():
            (cwd / name).symlink_to(ROOT / name)
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    proc = subprocess.run([sys.executable, "-m", "grammarc", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)
    return proc.returncode, proc.stdout + proc.stderr


def _edit(db: Path, sql: str, *params: object) -> None:
    conn = sqlite3.connect(db)
    try:
        conn.execute(sql, params)
        conn.commit()
    finally:
        conn.close()


def _damaged_learning_db(cwd: Path) -> tuple[int, str]:
    status, out = _grammarc(cwd, "run", "specs/grab_strut.hgd", "--scenario",
                            "specs/grab_strut_lights_off.toml", "--db", "learn.db",
                            "--episodes", "20", "--seed", "3")
    assert status == 0, out
    _edit(cwd / "learn.db", "UPDATE episodes SET outcomes = '[true}' WHERE idx = 17")
    return _grammarc(cwd, "log", "--db", "learn.db")


_TINY_STUDY = ("sweep", "specs/grab_strut.hgd", "--scenario", "specs/grab_strut_lights_on.toml",
               "--grid", "f_q=0.9,1", "--replicas", "4", "--episodes", "6", "--workers", "1",
               "--db", "study.db")


def _damaged_study_db(cwd: Path) -> tuple[int, str]:
    status, out = _grammarc(cwd, *_TINY_STUDY)
    assert status == 0, out
    conn = sqlite3.connect(cwd / "study.db")
    try:
        rowid, text = conn.execute("SELECT rowid, result FROM points ORDER BY idx").fetchone()
    finally:
        conn.close()
    result = json.loads(text)
    del result["q(a11, lights_on)"]
    _edit(cwd / "study.db", "UPDATE points SET result = ? WHERE rowid = ?",
          json.dumps(result), rowid)
    return _grammarc(cwd, *_TINY_STUDY)


def _bad_sweep_value(cwd: Path) -> tuple[int, str]:
    return _grammarc(cwd, "sweep", "specs/grab_strut.hgd", "--scenario",
                     "specs/grab_strut_lights_on.toml", "--grid", "f_R=1.5")


def _bad_run_option(cwd: Path) -> tuple[int, str]:
    return _grammarc(cwd, "run", "specs/grab_strut.hgd", "--scenario",
                     "specs/grab_strut_lights_on.toml", "--forgetting", "1.5")


def _silent_peer(cwd: Path) -> tuple[int, str]:
    return _grammarc(cwd, "run", "specs/grab_strut.hgd", "--backend", "process",
                     "--backend-arg", "command=python examples/robot_peer.py --fault timeout "
                                      "--fault-at 40",
                     "--backend-arg", "timeout=1", "--episodes", "30")


@dataclass(frozen=True)
class Producer:
    """How to make the code print the message a page quotes starting with `start`."""

    page: str
    start: str
    make: Callable[[Path], tuple[int, str]]
    status: int


PRODUCERS = [
    Producer("docs/durability.md", "grammarc: error: learn.db is damaged: ",
             _damaged_learning_db, 1),
    Producer("docs/sweep.md", "grammarc: error: study.db is damaged: ", _damaged_study_db, 1),
    Producer("docs/sweep.md", "grammarc: error: f_R=1.5: ", _bad_sweep_value, 2),
    Producer("docs/cli.md", "grammarc: error: --forgetting: ", _bad_run_option, 2),
    Producer("docs/backends/protocol.md", "grammarc: error: episode 7, step 2: ",
             _silent_peer, 3),
]

QUOTES = _all(quoted_messages)


def _producer(quote: Quote) -> Producer:
    found = [p for p in PRODUCERS if p.page == quote.page and quote.text.startswith(p.start)]
    assert found, (f"{quote.page}:{quote.line} quotes a message no test produces: "
                   f"{quote.text!r}; add to PRODUCERS in {Path(__file__).name} how to make "
                   "the code print it")
    assert len(found) == 1, f"several producers for {quote.text!r}"
    return found[0]


@pytest.mark.parametrize("quote", QUOTES, ids=[f"{q.page}:{q.line}" for q in QUOTES])
def test_the_code_prints_each_quoted_message(quote: Quote, tmp_path: Path) -> None:
    producer = _producer(quote)
    status, printed = producer.make(tmp_path)
    lines = printed.splitlines()
    assert any(quote.matches(line) for line in lines), (
        f"{quote.page}:{quote.line} quotes\n  {quote.text}\nwhich the code does not print; "
        "it prints:\n" + printed)
    assert status == producer.status, printed


def test_every_producer_has_its_quote() -> None:
    """A producer whose message is no longer quoted is stale (or its quote lost its form)."""
    stale = [p.start for p in PRODUCERS
             if not any(q.page == p.page and q.text.startswith(p.start) for q in QUOTES)]
    assert not stale


DIAGNOSTICS = _all(diagnostic_blocks)


def test_the_docs_show_diagnostics() -> None:
    assert len(DIAGNOSTICS) >= 2   # the README's two examples, at least


@pytest.mark.parametrize("block", DIAGNOSTICS, ids=[f"{q.page}:{q.line}" for q in DIAGNOSTICS])
def test_each_diagnostics_block_is_what_check_prints(block: Quote) -> None:
    path = _DIAGNOSTIC.match(block.text).group(1)  # type: ignore[union-attr]
    assert (ROOT / path).exists(), path
    proc = subprocess.run([sys.executable, "-m", "grammarc", "check", "--color", "never", path],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert block.text in proc.stdout, proc.stdout


# --- the finders themselves --------------------------------------------------------------

_SAMPLE = """\
Intro `grammarc run x` and `grammarc: error: a ... b` inline; the prefix
`grammarc: error: ...` and `grammarc SUBCOMMAND: warning: ` alone is none.

```text
grammarc: error: in a block
not a message: grammarc: error: mid-line
grammarc: output, not an error
```

* item

  ```text
  grammarc run: error: indented
  ```

```text
specs/x.hgd:1:2: error[E102]: unknown
1 | y
```
"""


def test_quoted_messages_finds_what_it_should() -> None:
    found = quoted_messages("p.md", _SAMPLE)
    assert [(q.line, q.text) for q in found] == [
        (1, "grammarc: error: a ... b"), (5, "grammarc: error: in a block"),
        (13, "grammarc run: error: indented")]
    assert [q.line for q in diagnostic_blocks("p.md", _SAMPLE)] == [17]


def test_a_quote_matches_only_its_own_wording() -> None:
    quote = Quote("p.md", 1, "grammarc: error: x.db is damaged: ...; it was not changed")
    assert quote.matches("grammarc: error: x.db is damaged: row 3; it was not changed")
    assert not quote.matches("grammarc: error: x.db is damaged: row 3; it was changed")
    assert not quote.matches("note: grammarc: error: x.db is damaged: ; it was not changed")
