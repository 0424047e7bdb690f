"""Generated machines and scenarios: layered grammars of any size, for benchmarks and studies.

A layered machine has a start symbol and `layers` layers of `width`
nonterminals; each nonterminal has `alternatives` productions, each with one
or two primitive tasks and (except in the last layer) a nonterminal of the
next layer. A task therefore uses one production per layer, and the machine's
size (primitives, actions, productions, states) is independent of the length
of a task: exactly what separates an engine whose cost follows the work from
one whose cost follows the machine. Everything is drawn from `seed`.

>>> m, sc = layered(primitives=6, actions=2, layers=3, width=2, alternatives=2, seed=1)
>>> len(m.primitives), sum(len(nt.productions) for nt in m.command().nonterminals)
(6, 10)
>>> sc.reliability.shape
(3, 12)

A nested machine is context-free: its productions hold nonterminals of the
next layer anywhere among their primitive tasks, up to two of them, so a
derivation is a tree (of at most 2^layers - 1 productions: the language is
finite, whatever learning does to p) and a task nests the tasks of a
production's nonterminals between its primitive tasks.

>>> m, sc = nested(primitives=6, actions=2, layers=3, width=2, alternatives=2, seed=1)
>>> m.command().context_free, m.version
(True, 2)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..model.machine import Machine
from .scenario import Scenario

__all__ = ["layered", "nested"]


def layered(primitives: int = 40, actions: int = 4, layers: int = 10, width: int = 5,
            alternatives: int = 3, states: int = 3, episodes: int = 100,
            markov: float = 0.0, terminals: tuple[int, int] = (1, 2),
            seed: int = 0) -> tuple[Machine, Scenario]:
    """A layered machine and a scenario for it (true reliabilities in [0.5, 1) per state;
    with `markov` > 0, each episode every replica leaves its state with that probability,
    observed)."""
    rng = np.random.default_rng(seed)
    names = [f"s{k}" for k in range(states)]
    prims = _primitives(rng, primitives, actions, states)
    levels = [["S"]] + [[f"X{layer}_{w}" for w in range(width)] for layer in range(1, layers)]
    nts = []
    lo, hi = terminals
    for layer, level in enumerate(levels):
        below = levels[layer + 1] if layer + 1 < len(levels) else None
        for name in level:
            prods: list[dict[str, Any]] = []
            seen: set[tuple[tuple[str, ...], str | None]] = set()
            while len(prods) < alternatives:    # distinct alternatives: an unambiguous subset
                k = int(rng.integers(lo, hi + 1))
                terms = [f"e{int(x)}" for x in rng.integers(0, primitives, k)]
                nxt = None if below is None else below[int(rng.integers(0, len(below)))]
                if (tuple(terms), nxt) in seen:
                    continue
                seen.add((tuple(terms), nxt))
                prods.append({"terminals": terms, "next": nxt,
                              "probability": [1.0 / alternatives] * states})
            nts.append({"name": name, "productions": prods})
    machine = Machine.model_validate({
        "name": f"layered_{primitives}x{actions}_{layers}x{width}x{alternatives}",
        "states": names, "primitives": prims,
        "commands": [{"name": "go", "start": "S", "nonterminals": nts}]})
    return machine, _scenario(machine, prims, names, rng, episodes, markov)


def _scenario(machine: Machine, prims: list[dict[str, Any]], names: list[str],
              rng: np.random.Generator, episodes: int, markov: float) -> Scenario:
    """True reliabilities in [0.5, 1) per state; with `markov` > 0, observed transitions."""
    states = len(names)
    actions = sum(len(p["actions"]) for p in prims)
    rel = rng.uniform(0.5, 1.0, (states, actions))
    lines = ["[scenario]", f"episodes = {episodes}", "[reliability]"]
    for j, a in enumerate(a["name"] for p in prims for a in p["actions"]):
        cells = ", ".join(f"{names[s]} = {rel[s, j]:.4f}" for s in range(states))
        lines.append(f"{a} = {{ {cells} }}")
    if markov > 0 and states > 1:
        lines.append("[transitions]")
        for s in range(states):
            share = markov / (states - 1)
            cells = ", ".join(f"{names[t]} = {share:.6g}" for t in range(states) if t != s)
            lines.append(f"{names[s]} = {{ {cells} }}")
    return Scenario.parse("\n".join(lines) + "\n", machine, "generated")


def nested(primitives: int = 12, actions: int = 3, layers: int = 4, width: int = 3,
           alternatives: int = 3, states: int = 2, episodes: int = 100, markov: float = 0.0,
           seed: int = 0) -> tuple[Machine, Scenario]:
    """A nested (context-free) machine and a scenario for it: a start symbol and `layers`
    layers of `width` nonterminals; each has `alternatives` productions of zero to two
    primitive tasks and zero to two nonterminals of the next layer (at least one symbol;
    the last layer's, one or two primitive tasks and no nonterminal), in a random order.
    Scenario as `layered`'s."""
    rng = np.random.default_rng(seed)
    names = [f"s{k}" for k in range(states)]
    prims = _primitives(rng, primitives, actions, states)
    levels = [["S"]] + [[f"X{layer}_{w}" for w in range(width)] for layer in range(1, layers)]
    nts = []
    for layer, level in enumerate(levels):
        below = levels[layer + 1] if layer + 1 < len(levels) else None
        for name in level:
            prods: list[dict[str, Any]] = []
            seen: set[tuple[str, ...]] = set()
            while len(prods) < alternatives:    # distinct alternatives
                kids = 0 if below is None else int(rng.integers(0, 3))
                k = int(rng.integers(1 if kids == 0 else 0, 3))
                terms = [f"e{int(x)}" for x in rng.integers(0, primitives, k)]
                symbols = terms + [below[int(rng.integers(0, len(below)))]  # type: ignore[index]
                                   for _ in range(kids)]
                order = rng.permutation(len(symbols))
                symbols = [symbols[j] for j in order]
                if tuple(symbols) in seen:
                    continue
                seen.add(tuple(symbols))
                prods.append({"terminals": [t for t in symbols if t.startswith("e")],
                              "symbols": symbols,
                              "probability": [1.0 / alternatives] * states})
            nts.append({"name": name, "productions": prods})
    machine = Machine.model_validate({
        "format": "hlsa-machine", "version": 2,
        "name": f"nested_{primitives}x{actions}_{layers}x{width}x{alternatives}",
        "states": names, "primitives": prims,
        "commands": [{"name": "go", "start": "S", "context_free": True, "nonterminals": nts}]})
    return machine, _scenario(machine, prims, names, rng, episodes, markov)


def _primitives(rng: np.random.Generator, primitives: int, actions: int, states: int
                ) -> list[dict[str, Any]]:
    per = [1.0 / actions] * states
    return [{"name": f"e{e}", "actions": [
        {"name": f"a{e}_{k}", "cost": round(float(rng.uniform(0.0, 0.1)), 4),
         "prior": [0.5] * states, "confidence": [0.0] * states, "probability": per}
        for k in range(actions)]} for e in range(primitives)]
