"""The configurations of a study: a grid (or a union of grids), or random samples.

A *grid* is a list of axes, a key with its values; its configurations are
every combination (the product, the last axis varying fastest). A study may
give several grids: its configurations are those of each grid in turn, a
combination met twice kept once. With `samples = N` the configurations are
N random draws instead: each key independently takes one of its values
(uniformly), or a number from a `Range` (uniform, or log-uniform), from a
generator seeded with `sample_seed`.

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> from hlsa.model.layout import Layout
>>> lay = Layout.of(Machine.model_validate(EXAMPLE))
>>> space = Space.build([[("f_R", ["0.9", "1"]), ("propagation", ["expected", "greedy"])]], lay)
>>> [tuple(c.values()) for c in space.configurations()]
[(0.9, 'expected'), (0.9, 'greedy'), (1.0, 'expected'), (1.0, 'greedy')]
>>> Range.parse("1..100:log")
Range(low=1.0, high=100.0, log=True)
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import StudyError
from ..model.layout import Layout
from .keys import Key, resolve

__all__ = ["Axis", "Range", "Space", "parse_axis"]


@dataclass(frozen=True)
class Range:
    """Numbers from `low` to `high` for random sampling (log-uniform with `log`)."""

    low: float
    high: float
    log: bool = False

    @classmethod
    def parse(cls, text: str) -> Range:
        """`LO..HI` or `LO..HI:log`."""
        body, _, mode = text.partition(":")
        lo, sep, hi = body.partition("..")
        if not sep or mode not in ("", "log"):
            raise StudyError(f"{text!r} is not a range: write LO..HI or LO..HI:log")
        try:
            return cls(float(lo), float(hi), mode == "log")
        except ValueError:
            raise StudyError(f"{text!r} is not a range of numbers: write LO..HI or "
                             f"LO..HI:log") from None

    def draw(self, rng: np.random.Generator, integral: bool) -> float | int:
        if integral:
            lo, hi = math.ceil(self.low), math.floor(self.high)
            if self.log:
                return int(min(hi, max(lo, round(math.exp(rng.uniform(math.log(lo),
                                                                       math.log(hi)))))))
            return int(rng.integers(lo, hi + 1))
        if self.log:
            return float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))
        return float(rng.uniform(self.low, self.high))

    def to_data(self) -> dict[str, Any]:
        return {"range": [self.low, self.high], "log": self.log}


@dataclass(frozen=True)
class Axis:
    """A key and its values (converted), or a range to sample from."""

    key: Key
    values: tuple[Any, ...] | Range

    def to_data(self) -> dict[str, Any]:
        if isinstance(self.values, Range):
            return {"key": self.key.name, **self.values.to_data()}
        return {"key": self.key.name, "values": list(self.values)}


def parse_axis(text: str) -> tuple[str, list[str] | Range]:
    """`KEY=V1,V2,...` or `KEY=LO..HI[:log]` from the command line, not yet converted."""
    key, eq, values = text.partition("=")
    if not eq or not key.strip():
        raise StudyError(f"--grid {text!r}: expected KEY=V1,V2,... (e.g. f_R=0.9,0.95,1)")
    if ".." in values:
        return key.strip(), Range.parse(values.strip())
    items = [v.strip() for v in values.split(",")]
    if not values.strip() or any(not v for v in items):
        raise StudyError(f"--grid {text!r}: give values separated by commas, none empty")
    return key.strip(), items


def _axis(name: str, values: Any, lay: Layout) -> Axis:
    key = resolve(name, lay)
    if isinstance(values, Range):
        if not key.numeric:
            raise StudyError(f"{key.name}: a range needs a numeric key ({key.name} takes "
                             f"names)")
        if not values.low < values.high:
            raise StudyError(f"{key.name}={values.low:g}..{values.high:g}: the range is empty "
                             f"(LO must be below HI)")
        if values.log and values.low <= 0:
            raise StudyError(f"{key.name}={values.low:g}..{values.high:g}:log: a log range "
                             f"needs LO above 0")
        low = key.convert(values.low if not key.integral else math.ceil(values.low))
        high = key.convert(values.high if not key.integral else math.floor(values.high))
        if key.integral and low > high:
            raise StudyError(f"{key.name}: the range holds no whole number")
        return Axis(key, values)
    if isinstance(values, str | int | float | bool):
        values = [values]
    if not isinstance(values, Sequence) or not values:
        raise StudyError(f"{key.name}: give a list of values")
    converted: list[Any] = []
    for v in values:
        c = key.convert(v)
        if any(_same(c, d) for d in converted):
            raise StudyError(f"{key.name}: value {v!r} is given twice")
        converted.append(c)
    return Axis(key, tuple(converted))


def _same(a: Any, b: Any) -> bool:
    return type(a) is type(b) and a == b


@dataclass(frozen=True)
class Space:
    """The study's configurations: a union of grids, or samples from one grid's axes."""

    grids: tuple[tuple[Axis, ...], ...]
    samples: int | None = None
    sample_seed: int = 0

    @classmethod
    def build(cls, grids: Sequence[Sequence[tuple[str, Any]]], layout: Layout,
              samples: int | None = None, sample_seed: int = 0) -> Space:
        """Resolve and convert every axis; StudyError on an unknown key or a bad value."""
        if samples is not None and (isinstance(samples, bool) or not isinstance(samples, int)
                                    or samples < 1):
            raise StudyError(f"samples must be a positive whole number, not {samples!r}")
        if isinstance(sample_seed, bool) or not isinstance(sample_seed, int) or sample_seed < 0:
            raise StudyError(f"sample_seed must be a non-negative whole number, not "
                             f"{sample_seed!r}")
        built: list[tuple[Axis, ...]] = []
        for grid in grids or [[]]:
            axes = tuple(_axis(name, values, layout) for name, values in grid)
            seen: set[str] = set()
            for ax in axes:
                if ax.key.name in seen:
                    raise StudyError(f"key {ax.key.name} is given twice in one grid")
                seen.add(ax.key.name)
            built.append(axes)
        if samples is None:
            for axes in built:
                for ax in axes:
                    if isinstance(ax.values, Range):
                        raise StudyError(f"{ax.key.name}: a range is sampled: give --samples "
                                         f"N (or list values for a grid)")
        elif len(built) > 1:
            raise StudyError("random samples are drawn from one grid's keys, not a union of "
                             "grids")
        return cls(tuple(built), samples, sample_seed)

    @property
    def keys(self) -> dict[str, Key]:
        """Every key of the space, in order of first appearance."""
        out: dict[str, Key] = {}
        for axes in self.grids:
            for ax in axes:
                out.setdefault(ax.key.name, ax.key)
        return out

    def configurations(self) -> list[dict[str, Any]]:
        """Every configuration (key name -> value), in order, each once."""
        out: list[dict[str, Any]] = []
        seen: set[str] = set()
        if self.samples is not None:
            rng = np.random.default_rng(self.sample_seed)
            axes = self.grids[0]
            draws = []
            for _ in range(self.samples):
                config = {}
                for ax in axes:
                    if isinstance(ax.values, Range):
                        config[ax.key.name] = ax.key.convert(ax.values.draw(rng, ax.key.integral))
                    else:
                        config[ax.key.name] = ax.values[int(rng.integers(len(ax.values)))]
                draws.append(config)
            candidates: Any = draws
        else:
            candidates = (dict(zip([ax.key.name for ax in axes], combo, strict=True))
                          for axes in self.grids
                          for combo in itertools.product(*[ax.values for ax in axes]))
        for config in candidates:
            ident = config_id(config)
            if ident not in seen:
                seen.add(ident)
                out.append(config)
        return out

    def to_data(self) -> dict[str, Any]:
        """Plain data (part of the study's identity)."""
        return {"grids": [[ax.to_data() for ax in axes] for axes in self.grids],
                "samples": self.samples, "sample_seed": self.sample_seed}


def config_id(config: dict[str, Any]) -> str:
    """Canonical text of a configuration (keys sorted), its identity."""
    return json.dumps(config, sort_keys=True, separators=(",", ":"))
