"""The compiled machine: plain, versioned data that the runtime loads.

A machine is what `grammarc compile` writes and what a robot loads with
numpy and pydantic alone. Everything is validated on load (names, references,
per-state lengths, properness, cost bounds), so a machine file that came from
anywhere either loads into a sound machine or fails with a message that says
where and why.

>>> m = Machine.model_validate(EXAMPLE)
>>> m.command().start, [p.name for p in m.primitives]
('S', ['e1', 'e2'])
>>> Machine.loads(m.to_json()) == m
True
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from ..errors import MachineError, short

__all__ = [
    "FORMAT",
    "VERSION",
    "VERSIONS",
    "VERSION_CONTEXT_FREE",
    "Action",
    "Command",
    "Machine",
    "Nonterminal",
    "Primitive",
    "Production",
    "Settings",
    "SourceInfo",
]

FORMAT = "hlsa-machine"
#: The format version of a machine whose commands are all regular.
VERSION = 1
#: The format version of a machine with a context-free command (version 2 of the language):
#: productions then carry `symbols`, commands `context_free` and the expected figures.
VERSION_CONTEXT_FREE = 2
#: Every version this runtime reads.
VERSIONS = (VERSION, VERSION_CONTEXT_FREE)
#: Fields only context-free commands (and their productions) have: left out of the JSON of a
#: regular command, so that a version-1 machine is written exactly as before.
_CF_COMMAND_FIELDS = ("context_free", "expected_productions", "expected_length",
                      "expected_cost")
#: The largest machine JSON read (a machine compiled from the largest `.hgd`, 64 MiB, is
#: smaller): a file beyond it is refused before it is read.
MAX_BYTES = 256 * 2**20


def _too_large(name: str, size: int) -> str:
    return (f"{name}: {size / 2**20:,.0f} MiB, more than the {MAX_BYTES // 2**20} MiB a "
            f"compiled machine may have")
#: Probabilities of one subset must sum to 1 within this (they were exact in the source).
SUM_TOLERANCE = 1e-9

Name = Annotated[str, Field(pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")]
Unit = Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Settings(_Model):
    """Machine-wide constants of the cost function J = 1 - R + rho*C."""

    rho: NonNegative = 1.0
    null_reliability: Unit = 0.5
    null_cost: NonNegative = 0.0


class Action(_Model):
    """A primitive action (an algorithm) that can translate its primitive task."""

    name: Name
    cost: NonNegative
    #: Initial reliability estimate R(0), one per state.
    prior: list[Unit]
    #: How many observations R(0) is worth, one per state.
    confidence: list[NonNegative]
    #: Initial probability of being chosen for its primitive task, one per state.
    probability: list[Unit]


class Primitive(_Model):
    """A primitive task (a terminal symbol) with the actions that can translate it."""

    name: Name
    description: str = ""
    actions: list[Action] = Field(min_length=1)


class Production(_Model):
    """`premise -> terminals next`: a right-linear production; in a context-free command,
    `premise -> symbols`, any sequence of primitive tasks and nonterminals."""

    #: The primitive tasks of the production, in order (in a context-free command too).
    terminals: list[Name] = []
    #: The nonterminal that ends a right-linear production; always null in a context-free
    #: command.
    next: Name | None = None
    #: Initial probability, one per state.
    probability: list[Unit]
    #: A context-free command's production: the whole right-hand side in order, primitive
    #: tasks and nonterminals by name (a name is one or the other); null in a regular one.
    symbols: list[Name] | None = None

    def text(self, premise: str) -> str:
        """The production as users write it: `S -> e3 A`, `B -> ε`, `T -> pick T place`."""
        if self.symbols is not None:
            rhs = list(self.symbols)
        else:
            rhs = [*self.terminals, *([self.next] if self.next else [])]
        return f"{premise} -> {' '.join(rhs) if rhs else 'ε'}"


class Nonterminal(_Model):
    """A nonterminal with its subset of productions (conflicting when more than one)."""

    name: Name
    productions: list[Production] = Field(min_length=1)


class Command(_Model):
    """A command: the start symbol of a stochastic grammar over primitive tasks, regular
    (right-linear) or, with `context_free`, context-free."""

    name: Name
    description: str = ""
    start: Name
    nonterminals: list[Nonterminal] = Field(min_length=1)
    #: Version 2: productions are `symbols` in any order (a leftmost derivation with a stack).
    context_free: bool = False
    #: For a context-free command, per state, with the initial probabilities: the expected
    #: number of productions a derivation uses, of primitive tasks of its task, and the
    #: task's expected cost (sum of its primitive tasks' expected action costs). Informative,
    #: computed by the compiler; null when not known. Null in a regular command.
    expected_productions: list[NonNegative] | None = None
    expected_length: list[NonNegative] | None = None
    expected_cost: list[NonNegative] | None = None

    def nonterminal(self, name: str) -> Nonterminal:
        """The nonterminal called `name`."""
        for nt in self.nonterminals:
            if nt.name == name:
                return nt
        raise KeyError(name)


class SourceInfo(_Model):
    """Where the machine came from (informative; not part of its identity)."""

    file: str = ""
    sha256: str = ""
    compiler: str = ""


class Machine(_Model):
    """A compiled HGD machine, validated on construction."""

    format: Literal["hlsa-machine"] = FORMAT
    #: 1, or 2 exactly when a command is context-free.
    version: Literal[1, 2] = VERSION
    name: Name
    settings: Settings = Settings()
    states: list[Name] = Field(min_length=1)
    primitives: list[Primitive] = Field(min_length=1)
    commands: list[Command] = Field(min_length=1)
    source: SourceInfo = SourceInfo()

    @model_validator(mode="after")
    def _consistent(self) -> Machine:
        problems = list(_problems(self))
        if problems:
            raise ValueError("; ".join(problems))
        return self

    # -- loading and saving -------------------------------------------------

    @classmethod
    def load(cls, path: str | Path) -> Machine:
        """Read and validate a machine file; `MachineError` says what is wrong."""
        p = Path(path)
        try:
            with open(p, "rb") as f:
                size = os.fstat(f.fileno()).st_size
                if size > MAX_BYTES:  # refused without reading it
                    raise MachineError(_too_large(str(p), size))
                data = f.read(MAX_BYTES + 1)  # (a pipe has no size)
        except OSError as exc:
            raise MachineError(f"{p}: cannot read the machine file: {exc.strerror}") from None
        return cls.loads(data, name=str(p))

    @classmethod
    def loads(cls, text: str | bytes, name: str = "<machine>") -> Machine:
        """Parse and validate machine JSON text (UTF-8; a leading byte-order mark is
        ignored; at most MAX_BYTES). Whatever the text, the result is a machine or a
        MachineError."""
        if len(text) > MAX_BYTES:
            raise MachineError(_too_large(name, len(text)))
        try:
            if isinstance(text, bytes | bytearray):
                text = bytes(text).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise MachineError(
                f"{name}: not UTF-8 text ({exc.reason} at byte {exc.start})"
            ) from None
        text = text.removeprefix("\ufeff")
        try:
            raw = json.loads(text, parse_int=_integer)
        except json.JSONDecodeError as exc:
            raise MachineError(
                f"{name}:{exc.lineno}:{exc.colno}: not valid JSON: {exc.msg}"
            ) from None
        except RecursionError:
            line, col = deep_position(text)
            raise MachineError(f"{name}:{line}:{col}: not a machine: arrays or objects nested "
                               f"too deeply to read") from None
        return cls.from_data(raw, name=name)

    @classmethod
    def from_data(cls, raw: Any, name: str = "<machine>") -> Machine:
        """Validate already-decoded JSON data."""
        if isinstance(raw, dict):
            fmt, ver = raw.get("format"), raw.get("version")
            if fmt != FORMAT:
                raise MachineError(f"{name}: not a compiled machine (format is {short(fmt)}, "
                                   f"expected {FORMAT!r})")
            if ver not in VERSIONS or isinstance(ver, bool):
                raise MachineError(f"{name}: machine format version {short(ver)} is not "
                                   f"supported (this runtime reads versions "
                                   f"{' and '.join(map(str, VERSIONS))}); recompile it")
        try:
            return cls.model_validate(raw)
        except ValidationError as exc:
            raise MachineError(f"{name}: invalid machine:\n{_explain(exc)}") from None
        except RecursionError:
            raise MachineError(f"{name}: invalid machine: nested too deeply") from None

    def to_data(self) -> dict[str, Any]:
        """The machine as plain JSON-ready data (a regular command without the fields only
        context-free commands have, so that version 1 is written as it always was)."""
        data = self.model_dump(mode="json")
        for cmd in data["commands"]:
            if cmd.get("context_free"):
                continue
            for key in _CF_COMMAND_FIELDS:
                cmd.pop(key, None)
            for nt in cmd["nonterminals"]:
                for prod in nt["productions"]:
                    if prod.get("symbols") is None:
                        prod.pop("symbols", None)
        return data

    def to_json(self, indent: int | None = 2) -> str:
        """The machine as JSON text (what `grammarc compile` writes): indented, with each
        list of numbers or names on one line (a machine of many states has long ones)."""
        data = self.to_data()
        if indent is None:
            return json.dumps(data, ensure_ascii=False) + "\n"
        return _pretty(data, indent, 0) + "\n"

    def save(self, path: str | Path) -> None:
        """Write the machine as JSON, atomically (a reader never sees half a file, and a
        failed write leaves no temporary file behind)."""
        p = Path(path)
        tmp = p.with_name(f".{p.name}.{os.getpid()}.tmp")
        try:
            tmp.write_text(self.to_json(), encoding="utf-8")
            tmp.replace(p)
        except BaseException:
            with contextlib.suppress(OSError):
                tmp.unlink()
            raise

    def sha256(self) -> str:
        """Identity of what the machine does: hash of its canonical JSON without `source`."""
        data = self.to_data()
        data.pop("source", None)
        canon = json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
        return hashlib.sha256(canon.encode("utf-8")).hexdigest()

    # -- lookups --------------------------------------------------------------

    def command(self, name: str | None = None) -> Command:
        """The command called `name` (default: the first one declared)."""
        if name is None:
            return self.commands[0]
        for c in self.commands:
            if c.name == name:
                return c
        known = ", ".join(c.name for c in self.commands)
        raise MachineError(f"machine {self.name} has no command {name!r} (it has: {known})")

    def primitive(self, name: str) -> Primitive:
        """The primitive task called `name`."""
        for p in self.primitives:
            if p.name == name:
                return p
        raise KeyError(name)

    def state_index(self, name: str) -> int:
        """Position of the state called `name` in `states`."""
        try:
            return self.states.index(name)
        except ValueError:
            raise MachineError(f"machine {self.name} has no state {name!r} "
                               f"(it has: {', '.join(self.states)})") from None


def _pretty(x: Any, indent: int, level: int) -> str:
    """JSON like `json.dumps(x, indent=indent)`, but a list of scalars on one line (written
    by the C encoder: the per-state lists of a large machine are most of it)."""
    if isinstance(x, dict) and x:
        pad = " " * (indent * (level + 1))
        items = [f"{pad}{json.dumps(k, ensure_ascii=False)}: {_pretty(v, indent, level + 1)}"
                 for k, v in x.items()]
        return "{\n" + ",\n".join(items) + "\n" + " " * (indent * level) + "}"
    if isinstance(x, list) and x and any(isinstance(v, dict | list) for v in x):
        pad = " " * (indent * (level + 1))
        items = [pad + _pretty(v, indent, level + 1) for v in x]
        return "[\n" + ",\n".join(items) + "\n" + " " * (indent * level) + "]"
    return json.dumps(x, ensure_ascii=False)


_surrogate_rx = re.compile("[\ud800-\udfff]")


def has_surrogate(text: str) -> bool:
    """Whether `text` holds a lone surrogate (Python text that is not Unicode: no UTF-8)."""
    return _surrogate_rx.search(text) is not None


def deep_position(text: str, limit: int = 500) -> tuple[int, int]:
    """(line, column), 1-based, of the first `[` or `{` nested `limit` deep in JSON text."""
    depth, in_string, escape = 0, False, False
    line, col = 1, 0
    for ch in text:
        col += 1
        if ch == "\n":
            line, col = line + 1, 0
        elif in_string:
            if escape:
                escape = False
            elif ch == "\\":
                escape = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            if depth >= limit:
                return line, col
        elif ch in "]}":
            depth -= 1
    return line, max(col, 1)


def _integer(text: str) -> int | float:
    """A JSON integer; one too long to read (over 4300 digits) is infinite, which every
    field refuses with its place."""
    if len(text.lstrip("-")) <= 4300:
        return int(text)
    return float("-inf") if text.startswith("-") else float("inf")


def _problems(m: Machine):
    """Cross-reference checks that single fields cannot express."""
    n = len(m.states)
    seen: dict[str, str] = {}
    texts = [(f"primitive {p.name}: description", p.description) for p in m.primitives]
    texts += [(f"command {c.name}: description", c.description) for c in m.commands]
    texts += [(f"source.{k}", getattr(m.source, k)) for k in ("file", "sha256", "compiler")]
    for where, text in texts:
        if has_surrogate(text):
            yield f"{where} is not Unicode text (it holds a lone surrogate)"

    def declare(name: str, kind: str) -> str | None:
        if name in seen:
            return f"{kind} {name!r} clashes with the {seen[name]} of the same name"
        seen[name] = kind
        return None

    for s in m.states:
        if (msg := declare(s, "state")) is not None:
            yield msg
    prims: dict[str, Primitive] = {}
    for prim in m.primitives:
        if (msg := declare(prim.name, "primitive")) is not None:
            yield msg
        prims[prim.name] = prim
        for a in prim.actions:
            if (msg := declare(a.name, "action")) is not None:
                yield msg
            for field in ("prior", "confidence", "probability"):
                if len(getattr(a, field)) != n:
                    yield (f"action {a.name}: {field} has {len(getattr(a, field))} values, "
                           f"expected one per state ({n})")
            if m.settings.rho * a.cost > 1.0 + SUM_TOLERANCE:
                yield f"action {a.name}: rho*C = {m.settings.rho * a.cost:g} is above 1"
        for s in range(n):
            total = math.fsum(a.probability[s] for a in prim.actions if len(a.probability) == n)
            if abs(total - 1.0) > SUM_TOLERANCE:
                yield (f"primitive {prim.name}: action probabilities sum to {total:.12g} "
                       f"in state {m.states[s]}, not 1")
    context_free = [c.name for c in m.commands if c.context_free]
    if context_free and m.version != VERSION_CONTEXT_FREE:
        yield (f"command {context_free[0]} is context-free, so the machine's format version "
               f"must be {VERSION_CONTEXT_FREE}, not {m.version}")
    if not context_free and m.version != VERSION:
        yield (f"format version {m.version} is for machines with a context-free command; "
               f"this machine has none (its version is {VERSION})")
    for cmd in m.commands:
        if (msg := declare(cmd.name, "command")) is not None:
            yield msg
        nts = {nt.name for nt in cmd.nonterminals}
        for key in _CF_COMMAND_FIELDS[1:]:
            values = getattr(cmd, key)
            if values is None:
                continue
            if not cmd.context_free:
                yield f"command {cmd.name}: {key} is only for context-free commands"
            elif len(values) != n:
                yield (f"command {cmd.name}: {key} has {len(values)} values, expected one per "
                       f"state ({n})")
        if len(nts) != len(cmd.nonterminals):
            yield f"command {cmd.name}: a nonterminal is listed twice"
        if cmd.start not in nts:
            yield f"command {cmd.name}: start symbol {cmd.start!r} has no productions"
        for nt in cmd.nonterminals:
            if nt.name in prims:
                yield f"command {cmd.name}: {nt.name!r} is both a primitive and a nonterminal"
            for prod in nt.productions:
                where = f"command {cmd.name}, production {prod.text(nt.name)!r}"
                for t in prod.terminals:
                    if t not in prims:
                        yield f"{where}: {t!r} is not a primitive"
                if prod.next is not None and prod.next not in nts:
                    yield f"{where}: nonterminal {prod.next!r} has no productions"
                if cmd.context_free:
                    yield from _cf_production(where, prod, prims, nts)
                elif prod.symbols is not None:
                    yield (f"{where}: symbols are only for the productions of context-free "
                           f"commands")
                if len(prod.probability) != n:
                    yield (f"{where}: {len(prod.probability)} probabilities, expected one per "
                           f"state ({n})")
            for s in range(n):
                total = math.fsum(p.probability[s] for p in nt.productions
                                  if len(p.probability) == n)
                if abs(total - 1.0) > SUM_TOLERANCE:
                    yield (f"command {cmd.name}: productions of {nt.name} sum to {total:.12g} "
                           f"in state {m.states[s]}, not 1")


def _cf_production(where: str, prod: Production, prims: dict[str, Primitive],
                   nts: set[str]) -> Iterator[str]:
    """What a production of a context-free command must hold: its symbols, each a primitive
    or a nonterminal of the command, whose primitives are its terminals in order."""
    if prod.symbols is None:
        yield f"{where}: a production of a context-free command needs its symbols"
        return
    if prod.next is not None:
        yield f"{where}: next must be null in a context-free command (the symbols say it all)"
    for s in prod.symbols:
        if s not in prims and s not in nts:
            yield f"{where}: symbol {s!r} is neither a primitive nor a nonterminal with productions"
    if [s for s in prod.symbols if s in prims] != list(prod.terminals):
        yield f"{where}: terminals must be the primitives of its symbols, in order"


def _explain(exc: ValidationError) -> str:
    lines = []
    for err in exc.errors():
        loc = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in err["loc"]).lstrip(".")
        msg = err["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, "):]
        lines.append(f"  {loc or '(top level)'}: {msg}")
    return "\n".join(lines)


#: A tiny machine used by the doctests.
EXAMPLE: dict[str, Any] = {
    "name": "tiny",
    "states": ["nominal"],
    "primitives": [
        {"name": "e1", "actions": [{"name": "a1", "cost": 0.1, "prior": [0.5], "confidence": [0.0],
                                    "probability": [1.0]}]},
        {"name": "e2", "actions": [{"name": "a2", "cost": 0.2, "prior": [0.5], "confidence": [0.0],
                                    "probability": [0.5]},
                                   {"name": "a3", "cost": 0.3, "prior": [0.5], "confidence": [0.0],
                                    "probability": [0.5]}]},
    ],
    "commands": [{"name": "go", "start": "S", "nonterminals": [
        {"name": "S", "productions": [
            {"terminals": ["e1"], "next": "S", "probability": [0.25]},
            {"terminals": ["e2"], "probability": [0.75]},
        ]},
    ]}],
}

#: A context-free machine for examples: `S -> e1 S S [0.3] | e2 [0.7]` (a derivation is a tree).
EXAMPLE_CF: dict[str, Any] = {
    "format": FORMAT, "version": VERSION_CONTEXT_FREE,
    "name": "branch",
    "states": ["nominal"],
    "primitives": EXAMPLE["primitives"],
    "commands": [{"name": "grow", "start": "S", "context_free": True, "nonterminals": [
        {"name": "S", "productions": [
            {"terminals": ["e1"], "symbols": ["e1", "S", "S"], "probability": [0.3]},
            {"terminals": ["e2"], "symbols": ["e2"], "probability": [0.7]},
        ]},
    ]}],
}
