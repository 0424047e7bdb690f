"""Scenario files for the built-in simulator: true reliabilities and state changes.

TOML, as docs/runtime.md ("Scenarios and the built-in simulator") describes, with an optional
Markov model of the environment state:

```toml
[scenario]
episodes = 400
initial_state = "lights_on"           # default: the first declared state
switches = [ { at = 150, to = "lights_off", observed = false } ]

[reliability]                         # every action of the machine, exactly once
a11 = 0.97                            # the same in every state
a31 = { lights_on = 0.95, lights_off = 0.45 }

[transitions]                         # optional: per-episode switch probabilities
observed = false                      # does the environment report the new state? (default true)
lights_on = { lights_off = 0.01 }     # P(lights_on -> lights_off) before each episode
lights_off = { lights_on = 0.05 }     # staying gets what remains

[[when]]                              # optional: outcomes that depend on earlier ones
after = "e3"                          # a primitive task of the machine
outcome = "success"                   # its last execution earlier in the episode succeeded
                                      # ("failure": failed; "none": it was not executed)
reliability = { a21 = 0.98, a23 = { lights_on = 0.99, lights_off = 0.97 } }
```

A `[[when]]` rule gives, in the episodes where its condition holds, the
reliabilities of the actions it names; the rules are tried in file order,
the first that holds wins, and an action no rule names (or whose rules do not
hold) succeeds with its `[reliability]`.

Markov transitions happen before every episode from episode 1 on, for each
replica independently; a switch at episode k then overrides the state of
every replica. The environment reports its state at episode 0 (the initial
state, unless an unobserved switch at 0 replaces it), at every observed switch,
and, with `observed = true` transitions, whenever a transition changed it.
Every problem is reported as `file:line: message`, all at once.

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> m = Machine.model_validate(EXAMPLE)
>>> sc = Scenario.parse('[scenario]\\nepisodes = 10\\n[reliability]\\n'
...                     'a1 = 0.9\\na2 = 0.5\\na3 = 0.7\\n', m, "tiny.toml")
>>> sc.episodes, sc.reliability.tolist()
(10, [[0.9, 0.5, 0.7]])
>>> Scenario.parse('[scenario]\\nepisodes = 10\\n[reliability]\\n'
...                'a1 = 0.9\\na2 = 0.5\\na4 = 0.7\\n', m, "tiny.toml")
Traceback (most recent call last):
hlsa.errors.ScenarioError: tiny.toml:6: reliability.a4: unknown action 'a4' (did you mean a3?)
tiny.toml:3: reliability: missing action a3 (every action needs a true reliability)
"""

from __future__ import annotations

import difflib
import math
import os
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ScenarioError, short
from ..model.layout import Layout
from ..model.machine import Machine
from ._tomlpos import KeyPath, key_lines, line_of

__all__ = ["OUTCOMES", "Rule", "Scenario", "Switch"]

_SCENARIO_KEYS = ("episodes", "initial_state", "switches")
#: Most episodes a scenario may ask for.
MAX_EPISODES = 10**9
#: The largest scenario file read, as the compiler's limit for `.hgd` files.
MAX_BYTES = 64 * 2**20
_SWITCH_KEYS = ("at", "to", "observed")
_TOP_KEYS = ("scenario", "reliability", "transitions", "when")
_WHEN_KEYS = ("after", "outcome", "reliability")
#: a `[[when]]` rule's outcome: of the primitive's last execution earlier in the episode
OUTCOMES = ("none", "success", "failure")
#: A state's outgoing transition probabilities may exceed 1 by at most this (rounding).
_SUM_SLACK = 1e-12


@dataclass(frozen=True)
class Switch:
    """Before episode `at`, the environment goes to state `to` (reported if `observed`)."""

    at: int
    to: str
    observed: bool = True


@dataclass(frozen=True, eq=False)
class Rule:
    """`[[when]]`: while primitive `after` (an index) had `outcome` (an index in
    `OUTCOMES`) earlier in the episode, `actions` succeed with `reliability` ([S, k])."""

    after: int
    outcome: int
    actions: tuple[int, ...]
    reliability: np.ndarray


def _too_large(name: str, size: int) -> str:
    return (f"{name}: {size / 2**20:,.0f} MiB, more than the {MAX_BYTES // 2**20} MiB a "
            f"scenario may have")


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario for one machine: what the built-in simulator simulates."""

    name: str
    states: tuple[str, ...]
    actions: tuple[str, ...]
    #: The primitive task of each action.
    action_primitives: tuple[str, ...]
    episodes: int
    initial_state: str
    switches: tuple[Switch, ...]
    #: [S, A] true success probability of every action in every state.
    reliability: np.ndarray
    #: [S, S] per-episode Markov transition matrix (rows sum to 1), or None.
    transitions: np.ndarray | None = None
    transitions_observed: bool = True
    #: the `[[when]]` rules, in file order
    rules: tuple[Rule, ...] = ()

    @property
    def dependent(self) -> bool:
        """True when some action's reliability depends on earlier outcomes."""
        return bool(self.rules)

    # -- loading ------------------------------------------------------------

    @classmethod
    def load(cls, path: str | Path, machine: Machine | Layout) -> Scenario:
        """Read and validate a scenario file for `machine`."""
        p = Path(path)
        try:
            with open(p, "rb") as f:
                size = os.fstat(f.fileno()).st_size
                if size > MAX_BYTES:  # refused without reading it
                    raise ScenarioError(_too_large(str(p), size))
                data = f.read(MAX_BYTES + 1)  # (a pipe has no size)
        except OSError as exc:
            raise ScenarioError(f"{p}: cannot read the scenario file: {exc.strerror}") from None
        if len(data) > MAX_BYTES:
            raise ScenarioError(_too_large(str(p), len(data)))
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ScenarioError(f"{p}: not UTF-8 text ({exc.reason})") from None
        return cls.parse(text, machine, str(p))

    @classmethod
    def parse(cls, text: str, machine: Machine | Layout, name: str = "<scenario>") -> Scenario:
        """Validate scenario TOML text (at most MAX_BYTES characters); ScenarioError lists
        every `name:line: problem`. A leading byte-order mark is ignored."""
        if len(text) > MAX_BYTES:
            raise ScenarioError(_too_large(name, len(text)))
        text = text.removeprefix("\ufeff")
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            msg = str(exc)
            m = re.search(r"at line (\d+)", msg)
            line = int(m.group(1)) if m else max(1, text.count("\n"))
            raise ScenarioError(f"{name}:{line}: TOML syntax error: {msg}") from None
        except RecursionError:
            raise ScenarioError(f"{name}:{_deep_line(text)}: arrays or inline tables nested too "
                                f"deeply to read") from None
        except ValueError:  # tomllib reads an integer of more than 4300 digits this way
            m = re.search(r"\d[\d_]{4300,}", text)
            line = text.count("\n", 0, m.start()) + 1 if m else 1
            raise ScenarioError(f"{name}:{line}: a number too long to read (over 4300 "
                                f"digits)") from None
        return cls.from_data(data, machine, name, key_lines(text))

    @classmethod
    def from_data(cls, data: dict[str, Any], machine: Machine | Layout, name: str = "<scenario>",
                  lines: dict[KeyPath, int] | None = None) -> Scenario:
        """Validate already-parsed TOML data (`lines` maps key paths to lines for messages)."""
        lay = Layout.of(machine)  # a scenario names states and actions only
        v = _Validator(lay, name, lines or {})
        scenario = v.run(data)
        if v.problems:
            raise ScenarioError("\n".join(v.problems))
        assert scenario is not None
        return scenario

    # -- queries --------------------------------------------------------------

    def fits(self, layout: Layout) -> bool:
        """True when the scenario was validated for a machine with these states and actions."""
        return self.states == layout.states and self.actions == layout.actions

    def switch_episodes(self) -> tuple[int, ...]:
        """Episodes before which a switch takes effect."""
        return tuple(s.at for s in self.switches)

    def to_dict(self) -> dict[str, Any]:
        """Plain data in the file's own shape (per-state reliabilities spelt out)."""
        out: dict[str, Any] = {
            "scenario": {"episodes": self.episodes, "initial_state": self.initial_state,
                         "switches": [{"at": s.at, "to": s.to, "observed": s.observed}
                                      for s in self.switches]},
            "reliability": {a: {s: float(self.reliability[i, j])
                                for i, s in enumerate(self.states)}
                            for j, a in enumerate(self.actions)},
        }
        if self.rules:
            out["when"] = [{"after": _prim(self, r.after),
                            "outcome": OUTCOMES[r.outcome],
                            "reliability": {self.actions[a]: {s: float(r.reliability[i, k])
                                                              for i, s in enumerate(self.states)}
                                            for k, a in enumerate(r.actions)}}
                           for r in self.rules]
        if self.transitions is not None:
            tr: dict[str, Any] = {"observed": self.transitions_observed}
            for i, s in enumerate(self.states):
                row = {t: float(self.transitions[i, j]) for j, t in enumerate(self.states)
                       if j != i and self.transitions[i, j] > 0}
                if row:
                    tr[s] = row
            out["transitions"] = tr
        return out


def _hint(word: str, known: list[str] | tuple[str, ...],
          likely: list[str] | tuple[str, ...] = ()) -> str:
    """'did you mean' the closest name, preferring `likely` ones (e.g. those still missing)."""
    close = (difflib.get_close_matches(word, list(likely), n=1, cutoff=0.5)
             or difflib.get_close_matches(word, list(known), n=1, cutoff=0.6))
    return f" (did you mean {close[0]}?)" if close else f" (known: {', '.join(known)})"


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


class _Validator:
    """Checks scenario data against a machine, collecting every problem."""

    def __init__(self, lay: Layout, name: str, lines: dict[KeyPath, int]) -> None:
        self.lay = lay
        self.name = name
        self.lines = lines
        self.problems: list[str] = []

    def error(self, path: KeyPath, message: str) -> None:
        dotted = ".".join(f"[{p}]" if isinstance(p, int) else str(p) for p in path)
        dotted = dotted.replace(".[", "[")
        where = f"{dotted}: " if dotted else ""
        self.problems.append(f"{self.name}:{line_of(self.lines, path)}: {where}{message}")

    def table(self, data: dict[str, Any], key: str, required: bool) -> dict[str, Any] | None:
        if key not in data:
            if required:
                self.error((), f"missing table [{key}]")
            return None
        value = data[key]
        if not isinstance(value, dict):
            self.error((key,), f"must be a table, not {_kind(value)}")
            return None
        return value

    def state(self, path: KeyPath, value: Any) -> str | None:
        if not isinstance(value, str):
            self.error(path, f"must be a state name (a string), not {_kind(value)}")
            return None
        if value not in self.lay.states:
            self.error(path, f"unknown state {short(value)}{_hint(value, self.lay.states)}")
            return None
        return value

    def unit(self, path: KeyPath, value: Any, what: str) -> float | None:
        if not _is_number(value):
            self.error(path, f"{what} must be a number in [0, 1], not {_kind(value)}")
            return None
        try:
            x = float(value)
        except OverflowError:  # an integer too large for a float
            x = math.inf
        if not (math.isfinite(x) and 0.0 <= x <= 1.0):
            self.error(path, f"{what} {short(value)} is out of range: it must lie in [0, 1]")
            return None
        return x

    def run(self, data: dict[str, Any]) -> Scenario | None:
        for key in data:
            if key not in _TOP_KEYS:
                self.error((key,), f"unknown table [{key}]{_hint(key, _TOP_KEYS)}")
        table = self.table(data, "scenario", required=True)
        sc = table or {}
        episodes = self.episodes(sc) if table is not None else 0
        initial = self.lay.states[0]
        if "initial_state" in sc:
            initial = self.state(("scenario", "initial_state"), sc["initial_state"]) or initial
        switches = self.switches(sc, episodes)
        for key in sc:
            if key not in _SCENARIO_KEYS:
                self.error(("scenario", key), f"unknown key{_hint(key, _SCENARIO_KEYS)}")
        reliability = self.reliability(self.table(data, "reliability", required=True))
        transitions, observed = self.transitions(self.table(data, "transitions", required=False))
        rules = self.rules(data.get("when"))
        if self.problems:
            return None
        lay = self.lay
        return Scenario(name=self.name, states=lay.states, actions=lay.actions,
                        action_primitives=tuple(lay.primitives[e] for e in lay.action_primitive),
                        episodes=episodes, initial_state=initial, switches=switches,
                        reliability=reliability, transitions=transitions,
                        transitions_observed=observed, rules=rules)

    def episodes(self, sc: dict[str, Any]) -> int:
        if "episodes" not in sc:
            self.error(("scenario",), "missing key episodes (how many episodes to run)")
            return 0
        value = sc["episodes"]
        if isinstance(value, bool) or not isinstance(value, int):
            self.error(("scenario", "episodes"), f"must be a whole number, not {_kind(value)}")
            return 0
        if not 1 <= value <= MAX_EPISODES:
            self.error(("scenario", "episodes"), f"{short(value)} is out of range: from 1 to "
                                                 f"{MAX_EPISODES:,} episodes")
            return 0
        return value

    def switches(self, sc: dict[str, Any], episodes: int) -> tuple[Switch, ...]:
        raw = sc.get("switches", [])
        base: KeyPath = ("scenario", "switches")
        if not isinstance(raw, list):
            self.error(base, f"must be an array of tables {{ at = ..., to = ... }}, "
                             f"not {_kind(raw)}")
            return ()
        out: list[Switch] = []
        seen: dict[int, int] = {}
        for i, item in enumerate(raw):
            path = (*base, i)
            if not isinstance(item, dict):
                self.error(path, f"must be a table {{ at = ..., to = ... }}, not {_kind(item)}")
                continue
            for key in item:
                if key not in _SWITCH_KEYS:
                    self.error((*path, key), f"unknown key{_hint(key, _SWITCH_KEYS)}")
            ok = True
            at = item.get("at")
            if "at" not in item:
                self.error(path, "missing key at (the episode before which the switch happens)")
                ok = False
            elif isinstance(at, bool) or not isinstance(at, int):
                self.error((*path, "at"), f"must be a whole episode index, not {_kind(at)}")
                ok = False
            elif episodes and not 0 <= at < episodes:
                self.error((*path, "at"), f"bad episode index {short(at)}: episodes count from 0 "
                                          f"and this scenario has {episodes} (0..{episodes - 1})")
                ok = False
            elif at in seen:
                self.error((*path, "at"), f"a second switch at episode {at} "
                                          f"(the first is switches[{seen[at]}])")
                ok = False
            to = None
            if "to" not in item:
                self.error(path, "missing key to (the state the environment switches to)")
            else:
                to = self.state((*path, "to"), item["to"])
            observed = item.get("observed", True)
            if not isinstance(observed, bool):
                self.error((*path, "observed"), f"must be true or false, not {_kind(observed)}")
                ok = False
            if ok and to is not None:
                seen[at] = i
                out.append(Switch(at, to, observed))
        return tuple(sorted(out, key=lambda s: s.at))

    def reliability(self, table: dict[str, Any] | None) -> np.ndarray:
        lay = self.lay
        r = np.zeros((lay.n_states, lay.n_actions))
        if table is None:
            return r
        missing = [a for a in lay.actions if a not in table]
        for key, value in table.items():
            path: KeyPath = ("reliability", key)
            if key not in lay.actions:
                self.error(path, f"unknown action {short(key)}{_hint(key, lay.actions, missing)}")
                continue
            a = lay.actions.index(key)
            if isinstance(value, dict):
                for s_name, sv in value.items():
                    if s_name not in lay.states:
                        absent = [s for s in lay.states if s not in value]
                        self.error((*path, s_name), f"unknown state {short(s_name)}"
                                                    f"{_hint(s_name, lay.states, absent)}")
                        continue
                    x = self.unit((*path, s_name), sv, "a reliability")
                    if x is not None:
                        r[lay.states.index(s_name), a] = x
                missing = [s for s in lay.states if s not in value]
                if missing:
                    self.error(path, f"missing state {', '.join(missing)}: a per-state "
                                     f"reliability names every state exactly once")
            else:
                x = self.unit(path, value, "a reliability (or a table of one per state)")
                if x is not None:
                    r[:, a] = x
        if missing:
            self.error(("reliability",), f"missing action {', '.join(missing)} "
                                         f"(every action needs a true reliability)")
        return r

    def rules(self, raw: Any) -> tuple[Rule, ...]:
        if raw is None:
            return ()
        base: KeyPath = ("when",)
        if not isinstance(raw, list):
            self.error(base, "must be an array of tables [[when]] with after, outcome and "
                             "reliability")
            return ()
        lay = self.lay
        out = []
        for n, item in enumerate(raw):
            path = (*base, n)
            if not isinstance(item, dict):
                self.error(path, f"must be a table, not {_kind(item)}")
                continue
            for key in item:
                if key not in _WHEN_KEYS:
                    self.error((*path, key), f"unknown key{_hint(key, _WHEN_KEYS)}")
            after = item.get("after")
            e = None
            if after is None:
                self.error(path, "missing key after (the primitive task whose outcome counts)")
            elif not isinstance(after, str):
                self.error((*path, "after"), f"must be a primitive task's name, "
                                             f"not {_kind(after)}")
            elif after not in lay.primitives:
                self.error((*path, "after"), f"unknown primitive task {short(after)}"
                                             f"{_hint(after, lay.primitives)}")
            else:
                e = lay.primitives.index(after)
            outcome = item.get("outcome", "success")
            if outcome not in OUTCOMES:
                self.error((*path, "outcome"), f"must be {', '.join(map(repr, OUTCOMES))}, "
                                               f"not {short(outcome)}")
                outcome = None
            table = item.get("reliability")
            values = None
            if table is None:
                self.error(path, "missing table reliability (the actions' reliabilities when "
                                 "the rule holds)")
            elif not isinstance(table, dict) or not table:
                self.error((*path, "reliability"), f"must be a table of actions, not "
                                                   f"{_kind(table)}")
            else:
                values = self._values((*path, "reliability"), table)
            if e is not None and outcome is not None and values:
                acts = tuple(sorted(values))
                out.append(Rule(e, OUTCOMES.index(outcome), acts,
                                np.array([values[a] for a in acts]).T.copy()))
        return tuple(out)

    def _values(self, path: KeyPath, table: dict[str, Any]) -> dict[int, list[float]]:
        """{action: per-state reliabilities} of a table like [reliability] (some actions)."""
        lay = self.lay
        out: dict[int, list[float]] = {}
        for key, value in table.items():
            at: KeyPath = (*path, key)
            if key not in lay.actions:
                self.error(at, f"unknown action {short(key)}{_hint(key, lay.actions)}")
                continue
            if isinstance(value, dict):
                per = [0.0] * lay.n_states
                ok = True
                for s_name, sv in value.items():
                    if s_name not in lay.states:
                        self.error((*at, s_name), f"unknown state {short(s_name)}"
                                                  f"{_hint(s_name, lay.states)}")
                        ok = False
                        continue
                    x = self.unit((*at, s_name), sv, "a reliability")
                    if x is None:
                        ok = False
                    else:
                        per[lay.states.index(s_name)] = x
                missing = [s for s in lay.states if s not in value]
                if missing:
                    self.error(at, f"missing state {', '.join(missing)}: a per-state "
                                   f"reliability names every state exactly once")
                    ok = False
                if ok:
                    out[lay.actions.index(key)] = per
            else:
                x = self.unit(at, value, "a reliability (or a table of one per state)")
                if x is not None:
                    out[lay.actions.index(key)] = [x] * lay.n_states
        return out

    def transitions(self, table: dict[str, Any] | None) -> tuple[np.ndarray | None, bool]:
        if table is None:
            return None, True
        lay = self.lay
        observed = table.get("observed", True)
        if not isinstance(observed, bool):
            self.error(("transitions", "observed"), f"must be true or false, not {_kind(observed)}")
            observed = True
        m = np.zeros((lay.n_states, lay.n_states))
        for key, row in table.items():
            if key == "observed":
                continue
            path: KeyPath = ("transitions", key)
            if key not in lay.states:
                self.error(path, f"unknown state {short(key)}"
                                 f"{_hint(key, [*lay.states, 'observed'])}")
                continue
            i = lay.states.index(key)
            if not isinstance(row, dict):
                self.error(path, f"must be a table {{ other_state = probability, ... }}, "
                                 f"not {_kind(row)}")
                continue
            for to, pv in row.items():
                if to == key:
                    self.error((*path, to), "a state's own entry is implied: staying gets "
                                            "what the switches leave")
                    continue
                if to not in lay.states:
                    self.error((*path, to), f"unknown state {short(to)}{_hint(to, lay.states)}")
                    continue
                x = self.unit((*path, to), pv, "a transition probability")
                if x is not None:
                    m[i, lay.states.index(to)] = x
            total = math.fsum(m[i])
            if total > 1.0 + _SUM_SLACK:
                self.error(path, f"switch probabilities out of {key} sum to {total:.12g}, "
                                 f"above 1")
        for i in range(lay.n_states):
            m[i, i] = max(0.0, 1.0 - math.fsum(m[i, j] for j in range(lay.n_states) if j != i))
        return m, observed


def _deep_line(text: str, limit: int = 200) -> int:
    """The line where arrays or inline tables first nest `limit` deep (outside strings and
    comments; table headers open and close on their line)."""
    depth, line, quote = 0, 1, ""
    i = 0
    while i < len(text):
        ch = text[i]
        if ch == "\n":
            line += 1
            quote = "" if len(quote) == 1 else quote
        elif quote:
            if ch == "\\" and quote[0] == '"':
                i += 1
            elif text.startswith(quote, i):
                i += len(quote) - 1
                quote = ""
        elif ch in "\"'":
            quote = ch * 3 if text.startswith(ch * 3, i) else ch
            i += len(quote) - 1
        elif ch == "#":
            end = text.find("\n", i)
            i = len(text) if end < 0 else end - 1
        elif ch in "[{":
            depth += 1
            if depth >= limit:
                return line
        elif ch in "]}":
            depth = max(0, depth - 1)
        i += 1
    return line


def _prim(sc: Scenario, e: int) -> str:
    """The name of primitive e (the scenario keeps the primitive of every action)."""
    names = list(dict.fromkeys(sc.action_primitives))
    return names[e]


def _kind(x: Any) -> str:
    if isinstance(x, bool):
        return f"a boolean ({str(x).lower()})"
    if isinstance(x, int | float):
        return f"a number ({short(x)})"
    if isinstance(x, str):
        return f"a string ({short(x)})"
    if isinstance(x, dict):
        return "a table"
    if isinstance(x, list):
        return "an array"
    return type(x).__name__
