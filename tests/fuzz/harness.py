"""Fuzzing grammarc and hlsa: inputs of every kind a user can hand them, and what must hold.

Kinds, each with a seed corpus from the repository and mutators:

* `hgd`: `.hgd` text (every spec and golden file), mutated byte by byte and token
  by token; checked, rendered, and when sound compiled and round-tripped.
* `machine`: compiled machine JSON (every spec, compiled), mutated as bytes, as
  tokens and as JSON trees; loaded, hashed, laid out, learned from, exported.
* `scenario`: scenario TOML (every spec's), mutated as bytes and tokens; parsed
  against its machine and simulated.
* `database`: learning databases made by short runs, damaged as bytes (bit
  flips, truncation, zeroed pages) and as cells (any value of any type in any
  table, row and column, the learning state's header and arrays, JSON values);
  read through `grammarc log`, `log --verify`, `export` and a resumed `run --db`.
* `generated`: wild but valid machines made from scratch (many states, deep
  chains, cycles, unit cycles, ambiguity, per-state values, long names), and
  context-free commands (critical, supercritical, near-critical, nested,
  branching, long alternatives of nonterminals).

An input passes when it is accepted or refused the project's way (diagnostics
with a location, an `HlsaError` or `GrammarcError`, a CLI exit status of 0, 1
or 2 with no traceback) within `TIME_LIMIT` seconds of CPU time, or `PER_BYTE`
per byte of a larger input (what other processes do on the machine does not
count). Anything else is a crash,
recorded with its input so that it can be kept as a regression case.
"""

from __future__ import annotations

import contextlib
import io
import json
import random
import sqlite3
import tempfile
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from fractions import Fraction
from functools import cache
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
SPECS = ROOT / "specs"
GOLDEN = ROOT / "tests" / "grammarc" / "golden"
FIXTURES = Path(__file__).resolve().parent / "fixtures"
#: Longest CPU time one input may take, in seconds: TIME_LIMIT, or PER_BYTE per byte of a
#: larger input (the whole pipeline of check, compile, format and export takes about 20 us
#: per byte of a generated machine here; a hang is many times that, whatever the size).
TIME_LIMIT = 1.0
PER_BYTE = 50e-6


def time_limit(size: int) -> float:
    """The CPU time an input of `size` bytes may take."""
    return max(TIME_LIMIT, PER_BYTE * size)
KINDS = ("hgd", "machine", "scenario", "database", "generated")


class Crash(Exception):
    """What must never happen: an uncaught exception, a wrong exit status, a bad report."""


@dataclass
class Tally:
    """What a fuzzing run of one kind saw."""

    kind: str
    inputs: int = 0
    accepted: int = 0
    refused: int = 0
    slow: int = 0
    slowest: float = 0.0
    seconds: float = 0.0
    #: Distinct crashes: signature -> (first input, traceback).
    crashes: dict[str, tuple[bytes, str]] = field(default_factory=dict)
    #: Inputs over their time limit (`time_limit`): (seconds, input), the slowest few.
    slow_inputs: list[tuple[float, bytes]] = field(default_factory=list)
    #: Inputs the mutators failed to make (a bug of the harness, not of the program).
    harness_errors: int = 0

    def merge(self, other: Tally) -> None:
        for k in ("inputs", "accepted", "refused", "slow", "seconds", "harness_errors"):
            setattr(self, k, getattr(self, k) + getattr(other, k))
        self.slowest = max(self.slowest, other.slowest)
        for sig, item in other.crashes.items():
            self.crashes.setdefault(sig, item)
        self.slow_inputs = sorted(self.slow_inputs + other.slow_inputs, reverse=True)[:5]

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "inputs": self.inputs, "accepted": self.accepted,
                "refused": self.refused, "crashes": len(self.crashes), "slow": self.slow,
                "slowest_seconds": round(self.slowest, 4), "seconds": round(self.seconds, 1),
                "harness_errors": self.harness_errors,
                "crash_signatures": sorted(self.crashes)}


# -- corpora -----------------------------------------------------------------------------------

@cache
def hgd_corpus() -> tuple[bytes, ...]:
    files = sorted(SPECS.glob("*.hgd")) + sorted(GOLDEN.glob("*.hgd"))
    return tuple(p.read_bytes() for p in files)


@cache
def spec_pairs() -> tuple[tuple[str, str], ...]:
    """(machine .hgd, scenario .toml) of every spec with a scenario."""
    out = []
    for toml in sorted(SPECS.glob("*.toml")):
        stem = toml.stem
        hgd = next((SPECS / f"{s}.hgd" for s in (stem, stem.rsplit("_lights", 1)[0])
                    if (SPECS / f"{s}.hgd").exists()), None)
        if hgd is not None:
            out.append((str(hgd), str(toml)))
    return tuple(out)


@cache
def machine_corpus() -> tuple[bytes, ...]:
    import grammarc

    return tuple(grammarc.compile_file(p).to_json().encode() for p in sorted(SPECS.glob("*.hgd")))


@cache
def scenario_corpus() -> tuple[tuple[str, bytes], ...]:
    return tuple((hgd, Path(toml).read_bytes()) for hgd, toml in spec_pairs())


@cache
def compiled(path: str) -> Any:
    import grammarc

    return grammarc.compile_file(path)


# -- mutators ---------------------------------------------------------------------------------

_TOKEN = __import__("re").compile(
    rb'\s+|[A-Za-z_][A-Za-z0-9_]*|-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?|"(?:[^"\\\n]|\\.)*"|.', 16)
INTERESTING_NUMBERS = [b"0", b"1", b"-1", b"0.5", b"1/3", b"1/0", b"-0", b"1e300", b"1e-300",
                       b"1e301", b"1e-301", b"1e999", b"nan", b"inf", b"-inf", b"0x7fffffff",
                       b"9" * 300, b"9" * 4301, b"0." + b"0" * 400 + b"1",
                       b"0x" + b"f" * 4000, b"18446744073709551616", b"1_000", b"2.5e-1/1.5"]
SPECIAL_BYTES = [b"\x00", b"\r", b"\r\n", b"\n", b"\t", b"\xff", b"\xef\xbb\xbf", b"\xe2\x80\xa8",
                 b"\xc3", b"\xed\xa0\x80", b"\\", b'"', b"#", b"\x7f", b"\xce\xb5"]


def mutate_bytes(rng: random.Random, data: bytes, others: tuple[bytes, ...] = ()) -> bytes:
    """A few random byte-level changes."""
    buf = bytearray(data)
    for _ in range(rng.choice((1, 1, 2, 3, 5, 8))):
        op = rng.randrange(8)
        i = rng.randrange(len(buf) + 1)
        if op == 0 and buf:  # flip a bit
            j = rng.randrange(len(buf))
            buf[j] ^= 1 << rng.randrange(8)
        elif op == 1 and buf:  # a random byte
            buf[rng.randrange(len(buf))] = rng.randrange(256)
        elif op == 2:  # insert special bytes
            buf[i:i] = rng.choice(SPECIAL_BYTES) * rng.choice((1, 1, 2, 50))
        elif op == 3:  # delete a range
            buf[i:i + rng.randrange(1, 40)] = b""
        elif op == 4:  # duplicate a range
            j = rng.randrange(len(buf) + 1)
            lo, hi = min(i, j), min(max(i, j), min(i, j) + 200)
            buf[hi:hi] = buf[lo:hi]
        elif op == 5:  # truncate
            del buf[i:]
        elif op == 6 and others:  # splice another input
            other = rng.choice(others)
            j = rng.randrange(len(other) + 1)
            buf[i:] = other[j:j + rng.randrange(1, 400)]
        else:  # a random run
            buf[i:i] = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 8)))
    return bytes(buf)


def mutate_tokens(rng: random.Random, data: bytes, words: list[bytes]) -> bytes:
    """A few token-level changes: delete, duplicate, swap, replace or insert tokens."""
    toks = _TOKEN.findall(data)
    if not toks:
        return rng.choice(words)
    for _ in range(rng.choice((1, 1, 2, 3, 6))):
        op = rng.randrange(9)
        i = rng.randrange(len(toks))
        if op == 0:
            del toks[i]
        elif op == 1:
            toks[i:i] = toks[i:i + rng.randrange(1, 30)] * rng.choice((1, 1, 2, 100))
        elif op == 2:
            j = rng.randrange(len(toks))
            toks[i], toks[j] = toks[j], toks[i]
        elif op == 3:
            toks[i] = rng.choice(words)
        elif op == 4:
            toks.insert(i, rng.choice(words))
        elif op == 5 and any(t[:1].isdigit() for t in toks):
            nums = [k for k, t in enumerate(toks) if t[:1].isdigit()]
            toks[rng.choice(nums)] = rng.choice(INTERESTING_NUMBERS)
        elif op == 6 and any(t[:1].isalpha() for t in toks):
            names = [k for k, t in enumerate(toks) if t[:1].isalpha()]
            k = rng.choice(names)
            toks[k] = rng.choice((toks[k] * rng.choice((2, 40, 3000)),
                                  rng.choice(words), b"nominal", b"\xce\xb5"))
        elif op == 7:  # nest deeply
            depth = rng.choice((50, 999, 1200, 5000))
            toks.insert(i, rng.choice((b"[", b"{", b"(")) * depth)
        else:
            toks.insert(i, rng.choice((b" ", b"\n", b"\r", b"\t", b"#", b'"')))
        if not toks:
            break
        if len(toks) > 50_000:
            del toks[50_000:]
    return b"".join(toks)


HGD_WORDS = [w.encode() for w in (
    "primitive", "action", "cost", "prior", "confidence", "command", "start", "states",
    "settings", "machine", "eps", "ε", "->", "|", "{", "}", "[", "]", "=", ",", "0.5", "1/3",
    "-1", "S", "A", "B", "X", "e1", "a1", "nominal", "rho", "null_reliability", "null_cost",
    '"d"', "#c\n", "\n", " ", "[0.5]", "[s=1]", "[lights_on=0.5, lights_off=0.5]", "S -> e1 S",
    "S -> S", "S -> ε", "| eps", "[1e-300]", "[0]", "states a, b, a", "command go { S -> e }",
    "primitive e { action a cost 0.1 }", "context_free", "S -> S S", "S -> e1 S e1",
    "command go context_free { S -> S S [1/2] | e1 [1/2] }", "A -> B B A")]
JSON_WORDS = [w.encode() for w in (
    "{", "}", "[", "]", ",", ":", '"name"', '"states"', '"primitives"', '"commands"',
    '"actions"', '"cost"', '"prior"', '"confidence"', '"probability"', '"terminals"', '"next"',
    '"start"', '"nonterminals"', '"productions"', '"settings"', '"rho"', '"format"',
    '"version"', '"hlsa-machine"', "null", "true", "false", "0", "1", "-1", "0.5", "1e309",
    '"\\ud800"', '"\\u0000"', '"S"', '"e1"', "[]", "{}", '""', '"symbols"',
    '"context_free"', '"expected_length"', '"expected_cost"', "2")]
TOML_WORDS = [w.encode() for w in (
    "[scenario]", "[reliability]", "[transitions]", "[[scenario.switches]]", "episodes",
    "initial_state", "switches", "at", "to", "observed", "=", "{", "}", "[", "]", ",", ".",
    "true", "false", "0", "1", "-1", "0.5", "1e999", "nan", "inf", "0x" + "f" * 64,
    '"lights_on"', '"lights_off"', '"nowhere"', "a11", "a31", "2024-01-01T00:00:00Z",
    "\n", '"""', "'", "#", "1979-05-27", "12:00:00", "+inf", "0o777", "0b101")]


def mutate_json_tree(rng: random.Random, data: bytes) -> bytes:
    """Parse, replace one node by something interesting, write back."""
    try:
        tree = json.loads(data)
    except ValueError:
        return data
    nodes: list[tuple[Any, Any]] = []  # (container, key)

    def walk(x: Any) -> None:
        if isinstance(x, dict):
            for k in x:
                nodes.append((x, k))
                walk(x[k])
        elif isinstance(x, list):
            for i in range(len(x)):
                nodes.append((x, i))
                walk(x[i])

    walk(tree)
    if not nodes:
        return data
    for _ in range(rng.choice((1, 1, 2, 4))):
        container, key = rng.choice(nodes)
        container[key] = interesting_value(rng, container[key])
    try:
        return json.dumps(tree).encode()
    except (ValueError, RecursionError):
        return data


def interesting_value(rng: random.Random, old: Any) -> Any:
    """Something a damaged or hostile file might hold instead of `old`."""
    try:
        return _interesting(rng, old)
    except (OverflowError, ValueError, RecursionError):  # arithmetic on a huge value
        return old


def _interesting(rng: random.Random, old: Any) -> Any:
    choice = rng.randrange(16)
    if choice == 0:
        return None
    if choice == 1:
        return rng.choice((0, -1, 1, 2**63, -(2**63), 10**300, 10**4000, True, False))
    if choice == 2:
        return rng.choice((0.0, -0.0, 1e308, 1e-320, 0.999999999, 1.0000001, -1.5))
    if choice == 3:
        return rng.choice(("", "x", "\ud800", "a" * 10_000, "nominal", "S", "e1", "lights_on"))
    if choice == 4:
        nest: Any = 0
        for _ in range(rng.choice((10, 500, 900))):
            nest = [nest]
        return nest
    if choice == 5:
        return [] if not isinstance(old, list) else old * rng.choice((0, 2, 50))
    if choice == 6:
        return {} if not isinstance(old, dict) else {**old, "extra": 1}
    if choice == 7 and isinstance(old, list) and old:
        return old[:-1]
    if choice == 8 and isinstance(old, str):
        return old + rng.choice(("x", "_", " ", "\u0301"))
    if choice == 9 and isinstance(old, int | float) and not isinstance(old, bool):
        return rng.choice((old * 2, -old, old + 1e-12, old / 3 if old else 1))
    if choice == 10:
        return str(old)[:50]
    if choice == 11 and isinstance(old, dict) and old:
        drop = rng.choice(list(old))
        return {k: v for k, v in old.items() if k != drop}
    if choice == 12:
        return float("inf") if rng.random() < 0.5 else float("nan")
    return old


# -- checks of what comes out -----------------------------------------------------------------

def well_formed(report: Any) -> None:
    """Every diagnostic has a known code, a message and a place inside the text."""
    from grammarc.diagnostics import CODES

    text = report.source.text
    for d in report.diagnostics:
        if d.code not in CODES or not d.message:
            raise Crash(f"diagnostic without a code or message: {d!r}")
        if not 0 <= d.span.start <= d.span.end <= len(text) + 1:
            raise Crash(f"{d.code} span {d.span} outside the text of {len(text)} characters")
        j = d.to_json(report.source)
        if j["line"] < 1 or j["column"] < 1 or (j["end_line"], j["end_column"]) < (
                j["line"], j["column"]):
            raise Crash(f"{d.code} has a bad position {j}")
    if report.ok and report.summary is None:
        raise Crash("a sound report without a summary")


# -- targets: one input each ----------------------------------------------------------------

def target_hgd(data: bytes) -> bool:
    """True when the text was sound (and compiled)."""
    from hlsa import Machine

    import grammarc
    from grammarc.formatter import format_source
    from grammarc.render import Style, render_report

    report = grammarc.check_bytes(data, "fuzz.hgd")
    well_formed(report)
    render_report(report, Style(True), max_diagnostics=0).encode("utf-8")
    json.dumps(report.to_json(), ensure_ascii=False).encode("utf-8")
    if not any(d.code in ("E000", "E001") for d in report.diagnostics):
        formatted = format_source(report.source)  # `grammarc fmt`: the layout, idempotent
        if formatted.text is not None and format_source(
                type(report.source)("fuzz.hgd", formatted.text)).text != formatted.text:
            raise Crash("formatting twice does not give what formatting once gave")
    if not report.ok:
        return False
    from grammarc.driver import _compile  # compile_text without checking a second time

    try:
        machine = _compile(report)
    except grammarc.CompileError as exc:  # check must report what compile refuses
        raise Crash(f"check passed but compile refused: {exc}") from None
    except Exception as exc:
        raise Crash(f"check passed but compile failed: {type(exc).__name__}: {exc}") from exc
    if Machine.loads(machine.to_json()) != machine:
        raise Crash("the compiled machine does not round-trip through JSON")
    machine.sha256()
    return True


def target_machine(data: bytes) -> bool:
    from hlsa import HlsaError, Layout, Learner, Machine, MachineError, Options

    import grammarc.export

    try:
        m = Machine.loads(data, name="fuzz.json")
    except MachineError:
        return False
    m.sha256()
    m.to_json()
    Layout.of(m)
    if any(c.context_free for c in m.commands):
        return _refused_until_the_runtime_derives_with_a_stack(m)
    learner = Learner(m, options=Options(max_derivation=200), seed=1)
    try:
        for _ in range(3):
            learner.run_episode(lambda e, a: a.endswith("1"))
    except HlsaError:
        pass
    text = grammarc.export.export_hgd(m, learner.state)
    well_formed(grammarc.check_text(text, "exported.hgd"))
    return True


def _refused_until_the_runtime_derives_with_a_stack(m: Any) -> bool:
    """A machine with a context-free command: the runtime refuses to learn with it (one
    clear error), and what reads it still works."""
    from hlsa import Learner, MachineError

    import grammarc.export

    try:
        Learner(m, seed=1)
    except MachineError as exc:
        if "context-free" not in str(exc):
            raise
    else:
        raise Crash("the runtime accepted a context-free command it cannot run yet")
    well_formed(grammarc.check_text(grammarc.export.export_hgd(m), "exported.hgd"))
    return True


def target_scenario(item: tuple[str, bytes]) -> bool:
    from hlsa import Scenario, ScenarioError, Simulator, simulate

    path, data = item
    machine = compiled(path)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return False
    try:
        scenario = Scenario.parse(text, machine, "fuzz.toml")
    except ScenarioError:
        return False
    if any(c.context_free for c in machine.commands):  # refused until the runtime has them
        from hlsa import MachineError
        try:
            simulate(machine, scenario, replicas=2, episodes=3, seed=1)
        except MachineError as exc:
            if "context-free" not in str(exc):
                raise
    else:
        simulate(machine, scenario, replicas=2, episodes=3, seed=1)
    sim = Simulator(scenario, 2)
    sim.observe()
    again = Simulator(scenario, 3)
    again.restore(sim.snapshot())
    return True


def target_generated(text: str) -> bool:
    return target_hgd(text.encode("utf-8"))


_CLI_OK = {0, 1, 2}


def cli(args: list[str]) -> tuple[int, str]:
    """Run the command line in this process; (exit status, stderr)."""
    from grammarc.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main(args)
        except SystemExit as exc:
            status = int(exc.code or 0)
    return status, err.getvalue()


def target_database(case: tuple[bytes, str, str]) -> bool:
    """`case`: (the database file's bytes, its machine .hgd, its scenario .toml)."""
    from hlsa import HlsaError
    from hlsa.durable.store import Store
    from hlsa.durable.verify import verify

    data, hgd, toml = case
    with tempfile.TemporaryDirectory() as tmp:
        db = Path(tmp) / "learn.db"
        db.write_bytes(data)
        try:  # the API first: an exception that is not the project's shows its traceback
            verify(db)
            with Store.read(db) as store:
                store.log()
                store.runs()
                store.learner()
                store.environment_snapshot()
        except HlsaError:
            pass
        accepted = True
        for args in (["log", "--db", str(db)], ["log", "--db", str(db), "--verify"],
                     ["log", "--db", str(db), "--format", "json", "--last", "3"],
                     ["export", "--db", str(db), "-o", str(Path(tmp) / "out.hgd")],
                     ["run", hgd, "--scenario", toml, "--db", str(db), "--episodes",
                      str(_DB_EPISODES + 2), "--seed", str(_DB_SEED), "--format", "json"]):
            status, err = cli(args)
            if status not in _CLI_OK or "Traceback" in err or "internal error" in err:
                raise Crash(f"grammarc {args[0]} exited {status}: {err.strip()[-600:]}")
            accepted = accepted and status == 0
        if accepted:  # what verify refuses, the commands refuse (judged before the run wrote)
            original = Path(tmp) / "original.db"
            original.write_bytes(data)
            found = verify(original)
            if not found.ok:
                raise Crash(f"every command accepted a database that verify refuses: "
                            f"{found.problems[:3]}")
        return accepted


# -- databases ----------------------------------------------------------------------------------

_DB_EPISODES = 6
_DB_SEED = 3


@cache
def database_corpus() -> tuple[tuple[bytes, str, str], ...]:
    """Small learning databases, one per spec with a scenario (a few episodes each)."""
    out = []
    # not the context-free specs: the runtime refuses them until it derives with a stack
    regular = [(hgd, toml) for hgd, toml in spec_pairs()
               if not any(c.context_free for c in compiled(hgd).commands)]
    with tempfile.TemporaryDirectory() as tmp:
        for hgd, toml in regular[:4]:
            db = Path(tmp) / f"{Path(toml).stem}.db"
            status, err = cli(["run", hgd, "--scenario", toml, "--db", str(db), "--episodes",
                               str(_DB_EPISODES), "--seed", str(_DB_SEED)])
            assert status == 0, err
            out.append((db.read_bytes(), hgd, toml))
    return tuple(out)


_TABLE_COLUMNS = {
    "meta": ("key", "value"),
    "episodes": ("idx", "believed", "reported", "true_state", "task", "derivation", "actions",
                 "outcomes", "aborted", "action_costs", "production_costs", "wall_time",
                 "finished"),
    "snapshot": ("id", "episodes", "state", "rng", "environment"),
    "runs": ("id", "started", "episodes_at_start", "backend_options", "note"),
}


def damage_database(rng: random.Random, data: bytes) -> bytes:
    """The database's bytes after a byte-level or a cell-level change."""
    if rng.random() < 0.35:
        buf = bytearray(data)
        op = rng.randrange(4)
        if op == 0:
            for _ in range(rng.choice((1, 2, 8))):
                j = rng.randrange(len(buf))
                buf[j] ^= 1 << rng.randrange(8)
        elif op == 1:
            del buf[rng.randrange(len(buf)):]
        elif op == 2:
            page = rng.randrange(len(buf) // 4096 or 1)
            buf[page * 4096:(page + 1) * 4096] = bytes(4096)
        else:
            j = rng.randrange(len(buf))
            buf[j:j + 16] = bytes(rng.randrange(256) for _ in range(16))
        return bytes(buf)
    with tempfile.TemporaryDirectory() as tmp:
        db = Path(tmp) / "x.db"
        db.write_bytes(data)
        conn = sqlite3.connect(db, isolation_level=None)
        try:
            _damage_cells(rng, conn)
        finally:
            conn.close()
        return db.read_bytes()


def _damage_cells(rng: random.Random, conn: sqlite3.Connection) -> None:
    conn.execute("PRAGMA ignore_check_constraints = ON")  # a file edited by hand has none
    with contextlib.suppress(sqlite3.Error):  # a change SQLite refuses leaves the file be
        _damage(rng, conn)


def _damage(rng: random.Random, conn: sqlite3.Connection) -> None:
    table = rng.choice(list(_TABLE_COLUMNS))
    rows = [r[0] for r in conn.execute(f"SELECT rowid FROM {table}")]
    op = rng.randrange(10)
    if op == 0 and rows:
        conn.execute(f"DELETE FROM {table} WHERE rowid = ?", (rng.choice(rows),))
        return
    if op == 1:
        conn.execute(f"DROP TABLE {table}")
        return
    if op == 2 and rows:
        conn.execute(f"INSERT INTO {table} SELECT * FROM {table} WHERE rowid = ? LIMIT 1",
                     (rng.choice(rows),)) if table != "episodes" and table != "snapshot" \
            else conn.execute(f"UPDATE {table} SET rowid = rowid + 7 WHERE rowid = ?",
                              (rng.choice(rows),))
        return
    if not rows:
        return
    column = rng.choice(_TABLE_COLUMNS[table])
    rowid = rng.choice(rows)
    old = conn.execute(f"SELECT {column} FROM {table} WHERE rowid = ?", (rowid,)).fetchone()[0]
    if column == "state" and isinstance(old, bytes) and rng.random() < 0.7:
        new: Any = damage_state_blob(rng, old)
    elif isinstance(old, str) and old[:1] in "[{" and rng.random() < 0.7:
        new = mutate_json_tree(rng, old.encode()).decode("utf-8", "surrogatepass") \
            if rng.random() < 0.6 else mutate_tokens(rng, old.encode(), JSON_WORDS).decode(
                "utf-8", "replace")
    else:
        new = rng.choice((None, 0, -1, 2**63 - 1, 1.5, float("inf"), "", "x", "nowhere",
                          b"\xff\xfe", b"", "[]", "{}", "null", "[" * 2000, "9" * 5000,
                          '{"bit_generator": "PCG64"}', "true", str(old)[:3]))
    try:
        if isinstance(new, bytes) and rng.random() < 0.5:
            conn.execute(f"UPDATE {table} SET {column} = CAST(? AS TEXT) WHERE rowid = ?",
                         (new, rowid))
        else:
            conn.execute(f"UPDATE {table} SET {column} = ? WHERE rowid = ?", (new, rowid))
    except (sqlite3.Error, OverflowError, UnicodeEncodeError):
        pass


def damage_state_blob(rng: random.Random, blob: bytes) -> bytes:
    """A learning state's bytes with a damaged header or damaged arrays."""
    import numpy as np

    magic_end = blob.index(b"\n") + 1
    head_end = blob.index(b"\n", magic_end)
    header = json.loads(blob[magic_end:head_end])
    body = bytearray(blob[head_end + 1:])
    op = rng.randrange(5)
    if op == 0:
        item = rng.choice(header)
        item["shape"] = rng.choice(([2**62], [2**31, 2**31, 2], [-1, 2, 1], [1.5], "x",
                                    item["shape"][::-1], [*item["shape"], 1], []))
    elif op == 1:
        rng.choice(header)["dtype"] = rng.choice(("f8,(", "<f4", "O", "V99999999999", "<i8",
                                                 ">f8", "(2**62,)f8", 7))
    elif op == 2:
        rng.choice(header)["name"] = rng.choice(("R", "zzz", "", None))
    elif op == 3 and len(body) >= 8:
        values = np.frombuffer(bytes(body), dtype="<f8").copy() if len(body) % 8 == 0 \
            else np.zeros(0)
        if values.size:
            k = rng.randrange(values.size)
            values[k] = rng.choice((np.nan, np.inf, -1.0, 0.0, 2.0, 1e300, -1e-300))
            body = bytearray(values.tobytes())
    else:
        del body[rng.randrange(len(body) + 1):]
    return blob[:magic_end] + json.dumps(header).encode() + b"\n" + bytes(body)


# -- generated machines --------------------------------------------------------------------------

#: Largest generated machine, in characters and in values per state and production (bigger
#: ones are the scaling tests' and the benchmarks' business).
GENERATED_SIZE = 100_000
GENERATED_VALUES = 50_000


def generate_machine(rng: random.Random) -> str:
    """A wild but valid machine: many states, deep chains, cycles, unit cycles, ambiguity,
    per-state values, long names (exact probabilities, so it checks sound unless a shape
    makes it inconsistent on purpose); at most GENERATED_SIZE characters."""
    while True:
        text = _generate(rng)
        states = text.split("\n", 1)[0].count(",") + 1 if text.startswith("states") else 1
        productions = text.count(" -> ") + text.count(" | ")
        # the compiled machine holds a value per state and production: keep it moderate
        if len(text) <= GENERATED_SIZE and states * productions <= GENERATED_VALUES:
            return text


def _generate(rng: random.Random) -> str:
    long = rng.random() < 0.2
    n_states = rng.choice((1, 1, 2, 3, 40, 300))
    states = [("state_" * (12 if long else 0)) + f"s{i}" for i in range(n_states)]
    n_prims = rng.choice((1, 2, 5, 30))
    out = [f"states {', '.join(states)}"] if n_states > 1 or rng.random() < 0.5 else []
    if rng.random() < 0.3:
        out.append(f"settings {{ rho = {rng.choice(('0', '1', '0.5', '2'))} }}")
    prims = [("primitive_" * (8 if long else 0)) + f"p{i}" for i in range(n_prims)]
    for p in prims:
        k = rng.choice((1, 1, 2, 3))
        acts = []
        for j in range(k):
            cost = rng.choice(("0", "0.1", "1/3", "0.25"))
            extra = ""
            if rng.random() < 0.3 and len(states) > 1:
                extra = " prior [" + ", ".join(f"{s}={rng.choice(('0', '0.5', '1'))}"
                                               for s in (states if n_states > 1 else
                                                         ["nominal"])) + "]"
            acts.append(f"action {p}_a{j} cost {cost}{extra}")
        out.append(f"primitive {p} {{ {' '.join(acts)} }}")
    if rng.random() < 0.4:
        out += _context_free(rng, prims, states)
        return "\n".join(out) + "\n"
    shape = rng.choice(("chain", "cycle", "unit", "ambiguous", "wide", "mixed"))
    n = rng.choice((1, 3, 20, 200, 2000 if shape == "chain" else 200))
    nts = [("Nonterminal_" * (6 if long else 0)) + f"N{i}" for i in range(n)]

    def prob(k: int) -> list[str]:
        """Exact probabilities of k alternatives: once, or per state (each state's own)."""
        if n_states > 1 and n_states * n <= 12_000 and rng.random() < 0.3:
            columns = []
            for _ in states:
                w = [rng.randrange(0 if k > 1 else 1, 4) or 0 for _ in range(k)]
                if not any(w):
                    w[0] = 1
                columns.append([f"{x}/{sum(w)}" for x in w])
            return ["[" + ", ".join(f"{s}={col[i]}" for s, col in zip(states, columns,
                                                                       strict=True)) + "]"
                    for i in range(k)]
        w = [rng.randrange(1, 5) for _ in range(k)]
        return [f"[{x}/{sum(w)}]" for x in w]

    lines = []
    for i, x in enumerate(nts):
        alts = []
        if shape in ("chain", "mixed") or i == n - 1:
            nxt = nts[i + 1] if i + 1 < n else ""
            alts.append(f"{rng.choice(prims)} {nxt}".strip())
        if shape == "cycle":
            alts.append(f"{rng.choice(prims)} {nts[(i + 1) % n]}")
            alts.append(rng.choice(prims))
        elif shape == "unit":
            alts.append(nts[(i + 1) % n])
            alts.append(rng.choice(prims))
        elif shape == "ambiguous":
            p = rng.choice(prims)
            alts += [p, p] if rng.random() < 0.5 else [f"{p} {nts[min(i + 1, n - 1)]}", "ε"]
        elif shape == "wide":
            alts += [f"{rng.choice(prims)} {rng.choice(nts[i + 1:] or [''])}".strip()
                     for _ in range(rng.choice((2, 5, 50)))]
        elif shape == "mixed" and rng.random() < 0.3:
            alts.append(nts[rng.randrange(n)])
        if not alts:
            alts.append(rng.choice(prims))
        ps = prob(len(alts))
        lines.append(f"  {x} -> " + " | ".join(f"{a or 'ε'} {q}" for a, q in zip(alts, ps,
                                                                                strict=True)))
    out.append("command go {")
    out += lines
    out.append("}")
    return "\n".join(out) + "\n"


def _context_free(rng: random.Random, prims: list[str], states: list[str]) -> list[str]:
    """A context-free command of one shape: critical, supercritical or near-critical
    branching (one nonterminal or a component of several), deep nesting, random trees
    with recursion anywhere, long alternatives of nonterminals; probabilities once or per
    state."""
    shape = rng.choice(("critical", "super", "near", "nested", "branching", "mixed", "long"))
    n = rng.choice((1, 2, 5, 40, 300))
    nts = [f"N{i}" for i in range(n)]
    t = lambda: rng.choice(prims)  # noqa: E731

    def split(p: Fraction) -> tuple[str, str]:
        if len(states) > 1 and rng.random() < 0.3:  # another value in some state
            other = Fraction(rng.randrange(0, 5), 8)
            values = [p if rng.random() < 0.5 else other for _ in states]
            return ("[" + ", ".join(f"{s}={v}" for s, v in zip(states, values, strict=True))
                    + "]", "[" + ", ".join(f"{s}={1 - v}" for s, v in zip(states, values,
                                                                         strict=True)) + "]")
        return f"[{p}]", f"[{1 - p}]"

    lines: list[str] = []
    if shape in ("critical", "super", "near"):
        mean = {"critical": Fraction(1), "super": Fraction(rng.randrange(9, 20), 8),
                "near": 1 + Fraction(rng.choice((-1, 1)), 10 ** rng.randrange(3, 40))}[shape]
        for i, x in enumerate(nts):  # a ring of n, each use makes `mean` uses of the next
            y = nts[(i + 1) % n]
            k = rng.choice((2, 2, 3))
            a, b = split(min(Fraction(1), mean / k))
            lines.append(f"  {x} -> {' '.join([y] * k)} {a} | {t()} {b}")
    elif shape == "nested":
        for i, x in enumerate(nts):
            inner = nts[i + 1] if i + 1 < n else t()
            a, b = split(Fraction(rng.randrange(1, 8), 8))
            lines.append(f"  {x} -> {t()} {inner} {t()} {a} | {t()} {b}")
    elif shape == "long":
        k = rng.choice((10, 100, 1000))
        a, b = split(Fraction(1, 2 * k) if rng.random() < 0.8 else Fraction(1, k))
        lines.append(f"  N0 -> {' '.join(['N0'] * k)} {a} | {t()} {b}")
    else:
        for i, x in enumerate(nts):
            alts = []
            for _ in range(rng.choice((1, 2, 3))):
                syms = [t() for _ in range(rng.randrange(0, 3))]
                for _ in range(rng.choice((0, 1, 1, 2, 3))):
                    j = rng.randrange(n) if shape == "mixed" else rng.randrange(i, n)
                    syms.insert(rng.randrange(len(syms) + 1), nts[j])
                alts.append(" ".join(syms) or "ε")
            if shape == "branching":
                alts.append(t())  # a way out
            w = [rng.randrange(1, 5) for _ in alts]
            lines.append(f"  {x} -> " + " | ".join(f"{a} [{Fraction(v, sum(w))}]"
                                                   for a, v in zip(alts, w, strict=True)))
    return ["command go context_free {", *lines, "}"]


# -- the loop ---------------------------------------------------------------------------------

def inputs(kind: str, rng: random.Random) -> Iterator[Any]:
    """An endless stream of inputs of `kind`."""
    if kind == "hgd":
        corpus = hgd_corpus()
        while True:
            seed = rng.choice(corpus)
            yield (mutate_bytes(rng, seed, corpus) if rng.random() < 0.4
                   else mutate_tokens(rng, seed, HGD_WORDS))
    elif kind == "machine":
        corpus = machine_corpus()
        while True:
            seed = rng.choice(corpus)
            r = rng.random()
            yield (mutate_json_tree(rng, seed) if r < 0.5 else mutate_tokens(rng, seed, JSON_WORDS)
                   if r < 0.8 else mutate_bytes(rng, seed, corpus))
    elif kind == "scenario":
        corpus = scenario_corpus()
        raw = tuple(d for _, d in corpus)
        while True:
            path, seed = rng.choice(corpus)
            yield (path, mutate_bytes(rng, seed, raw) if rng.random() < 0.4
                   else mutate_tokens(rng, seed, TOML_WORDS))
    elif kind == "database":
        corpus = database_corpus()
        while True:
            data, hgd, toml = rng.choice(corpus)
            yield (damage_database(rng, data), hgd, toml)
    elif kind == "generated":
        while True:
            yield generate_machine(rng)
    else:
        raise ValueError(kind)


TARGETS: dict[str, Callable[[Any], bool]] = {
    "hgd": target_hgd, "machine": target_machine, "scenario": target_scenario,
    "database": target_database, "generated": target_generated,
}


def as_bytes(kind: str, item: Any) -> bytes:
    """An input as bytes, to keep it (a scenario names its machine on a first line)."""
    if kind == "scenario":
        return f"# machine: {Path(item[0]).name}\n".encode() + item[1]
    if kind == "database":
        return item[0]
    if kind == "generated":
        return item.encode("utf-8")
    return item  # type: ignore[no-any-return]


def signature(exc: BaseException) -> str:
    """Type and innermost project frame of an exception: crashes with one signature are one."""
    frames = [f for f in traceback.extract_tb(exc.__traceback__)
              if "/grammarc/" in f.filename or "/hlsa/" in f.filename]
    where = f"{Path(frames[-1].filename).name}:{frames[-1].name}" if frames else "?"
    text = str(exc).split(":")[0][:60] if isinstance(exc, Crash) else ""
    return f"{type(exc).__name__} at {where}" + (f" ({text})" if text else "")


def fuzz(kind: str, seed: int, *, count: int | None = None, seconds: float | None = None,
         keep: int = 20) -> Tally:
    """Run inputs of `kind` until `count` inputs or `seconds` have passed."""
    import gc

    rng = random.Random(seed)
    tally = Tally(kind)
    stream = inputs(kind, rng)
    target = TARGETS[kind]
    start = time.perf_counter()
    warm = next(stream)  # the first call pays for imports and caches: not timed
    with contextlib.suppress(Exception):
        target(warm)
    gc.collect()
    gc.freeze()  # what lives already (a test session's heap) is not scanned by the
    try:         # collections an input's work triggers: its time is the input's own
        _fuzz_loop(kind, rng, stream, target, tally, start, count, seconds, keep)
    finally:
        gc.unfreeze()
    tally.seconds = time.perf_counter() - start
    return tally


def _fuzz_loop(kind: str, rng: random.Random, stream: Any, target: Any, tally: Tally,
               start: float, count: int | None, seconds: float | None, keep: int) -> None:
    import gc

    while (count is None or tally.inputs < count) and (
            seconds is None or time.perf_counter() - start < seconds):
        try:
            item = next(stream)
        except Exception:  # a mutator's own failure is not the program's: start the stream anew
            tally.harness_errors += 1
            stream = inputs(kind, rng)
            continue
        t0 = time.process_time()  # CPU time: other processes on the machine do not count
        try:
            accepted = target(item)
        except (KeyboardInterrupt, MemoryError):
            raise
        except BaseException as exc:
            sig = signature(exc)
            if sig not in tally.crashes and len(tally.crashes) < keep:
                tally.crashes[sig] = (as_bytes(kind, item), traceback.format_exc(limit=8))
            accepted = False
        dt = time.process_time() - t0
        tally.inputs += 1
        tally.accepted += bool(accepted)
        tally.refused += not accepted
        tally.slowest = max(tally.slowest, dt)
        limit = TIME_LIMIT if dt <= TIME_LIMIT else time_limit(len(as_bytes(kind, item)))
        if dt > limit:
            gc.collect()  # a collection may have hit this input: time it again
            t0 = time.process_time()
            with contextlib.suppress(BaseException):
                target(item)
            again = time.process_time() - t0
            if again > limit:
                tally.slow += 1
                tally.slow_inputs = sorted([*tally.slow_inputs, (again, as_bytes(kind, item))],
                                           reverse=True)[:5]


def save_findings(tally: Tally, folder: Path) -> list[Path]:
    """Write every crash and slow input of `tally` into `folder` (for a regression case)."""
    folder.mkdir(parents=True, exist_ok=True)
    ext = {"hgd": ".hgd", "generated": ".hgd", "machine": ".json", "scenario": ".toml",
           "database": ".db"}[tally.kind]
    out = []
    for i, (sig, (data, tb)) in enumerate(sorted(tally.crashes.items())):
        p = folder / f"{tally.kind}_crash_{i}{ext}"
        p.write_bytes(data)
        p.with_suffix(p.suffix + ".txt").write_text(f"{sig}\n\n{tb}", encoding="utf-8")
        out.append(p)
    for i, (secs, data) in enumerate(tally.slow_inputs):
        p = folder / f"{tally.kind}_slow_{i}{ext}"
        p.write_bytes(data)
        p.with_suffix(p.suffix + ".txt").write_text(f"{secs:.2f} s\n", encoding="utf-8")
        out.append(p)
    return out


def budget() -> float | None:
    """Seconds per kind from GRAMMARC_FUZZ_BUDGET (None: the CI default)."""
    import os

    value = os.environ.get("GRAMMARC_FUZZ_BUDGET")
    return float(value) if value else None


def describe(tallies: list[Tally]) -> str:
    """A table of the tallies."""
    head = ["kind", "inputs", "accepted", "refused", "crashes", "too slow", "slowest s",
            "seconds"]
    rows = [[t.kind, f"{t.inputs:,}", f"{t.accepted:,}", f"{t.refused:,}",
             str(len(t.crashes)), str(t.slow), f"{t.slowest:.3f}", f"{t.seconds:.0f}"]
            for t in tallies]
    total = Tally("all")
    for t in tallies:
        total.merge(t)
    rows.append(["all", f"{total.inputs:,}", f"{total.accepted:,}", f"{total.refused:,}",
                 str(len(total.crashes)), str(total.slow), f"{total.slowest:.3f}",
                 f"{total.seconds:.0f}"])
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(head, widths, strict=True))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(lines)
