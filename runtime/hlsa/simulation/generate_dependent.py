"""Generated machines whose outcomes depend on what the episode did before: learning studies.

`dependent_chain` makes a chain of `layers` conflicting subsets of `pool`
alternatives (as `hlsa.simulation.generate_language.chain_language`: one
primitive task per alternative, one good alternative per layer) in which the
success of an alternative of layer `source` changes what an alternative of
layer `source + distance` can do, through a `[[when]]` rule of the scenario:

- `kind = "refine"`: the source layer has a cheap, reliable *direct*
  alternative and a dearer *refine* one; the target layer's *grasp* has two
  actions, a *fast* one that mostly fails unless the refine alternative
  succeeded earlier in the episode, and a *careful* one that does not depend
  on it. Valued by their own terminals, direct and careful look best; as a
  whole task, refine followed by the fast grasp is (the paper's argument for
  stereo vision, with the best action depending on the context);
- `kind = "clash"`: the source layer's best alternative spoils the target
  layer's best one (after it succeeded, the target's best alternative mostly
  fails): the whole-task optimum takes the source layer's second best.

The other layers have one good alternative each (reliability in `best`, the
others in `other`). The generator checks, with the ground truth, that the
whole-task optimum is the intended task and that the per-production optimum
is another (OptionsError otherwise), and returns the machine and a
stationary scenario of `episodes` episodes.

>>> m, sc = dependent_chain(layers=3, pool=3, distance=1, seed=1)
>>> len(m.primitives), len(sc.rules)
(9, 1)
>>> m2, sc2 = dependent_chain(layers=4, pool=3, distance=2, kind="clash", seed=2)
>>> sc2.rules[0].outcome
1
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import OptionsError
from ..model.layout import Layout
from ..model.machine import Machine
from .dependence import Dependence
from .scenario import Scenario
from .truth import GroundTruth

__all__ = ["KINDS", "dependent_chain"]

#: The patterns of dependence `dependent_chain` makes.
KINDS = ("refine", "clash")


def dependent_chain(layers: int = 4, pool: int = 3, distance: int = 1, kind: str = "refine",
                    source: int = 0, best: tuple[float, float] = (0.95, 0.99),
                    other: tuple[float, float] = (0.55, 0.85), episodes: int = 1000,
                    seed: int = 0) -> tuple[Machine, Scenario]:
    """A chain machine with one dependency between layers `source` and `source + distance`
    and its scenario (see the module docstring)."""
    for name, v, low in (("layers", layers, 2), ("pool", pool, 3), ("distance", distance, 1),
                         ("source", source, 0), ("episodes", episodes, 1)):
        if isinstance(v, bool) or not isinstance(v, int) or v < low:
            raise OptionsError(f"{name} must be a whole number of at least {low}, not {v!r}")
    target = source + distance
    if target >= layers:
        raise OptionsError(f"source + distance ({target}) must be a layer (0..{layers - 1})")
    if kind not in KINDS:
        raise OptionsError(f"kind must be one of {', '.join(KINDS)}, not {kind!r}")
    rng = np.random.default_rng(seed)
    # per layer: the alternatives' actions as (name suffix, reliability, cost)
    table: list[list[list[tuple[str, float, float]]]] = []
    for _layer in range(layers):
        good = int(rng.integers(0, pool))
        alts = []
        for k in range(pool):
            band = best if k == good else other
            alts.append([("", round(float(rng.uniform(*band)), 4),
                          round(float(rng.uniform(0.0, 0.05)), 4))])
        table.append(alts)
    # the two special layers take their first alternatives (the others stay as drawn, bad)
    for layer in (source, target):
        for k in range(pool):
            table[layer][k] = [("", round(float(rng.uniform(0.3, 0.5)), 4), 0.05)]
    rules: list[tuple[int, int, str, float]] = []       # (layer, alternative, action, value)
    if kind == "refine":
        table[source][0] = [("", 0.99, 0.02)]                       # direct
        table[source][1] = [("", round(float(rng.uniform(0.85, 0.92)), 4), 0.25)]  # refine
        table[target][0] = [("fast", 0.40, 0.05), ("careful", 0.60, 0.15)]         # grasp
        after, fast_after = 1, round(float(rng.uniform(0.97, 0.99)), 4)
        rules.append((target, 0, "fast", fast_after))
        want = {source: (1, 0), target: (0, 0)}        # alternative, action index
    else:
        table[source][0] = [("", 0.98, 0.02)]                       # the spoiler
        table[source][1] = [("", round(float(rng.uniform(0.92, 0.95)), 4), 0.05)]
        table[target][0] = [("", 0.97, 0.03)]                       # spoiled after it
        table[target][1] = [("", 0.80, 0.05)]
        after = 0
        rules.append((target, 0, "", 0.40))
        want = {source: (1, 0), target: (0, 0)}
    machine, text = _build(table, layers, pool, source, after, rules, episodes)
    sc = Scenario.parse(text, machine, f"generated {machine.name}")
    _check(machine, sc, table, want)
    return machine, sc


def _name(layer: int, k: int, suffix: str) -> str:
    return f"a{layer}_{k}" + (f"_{suffix}" if suffix else "")


def _build(table: list[list[list[tuple[str, float, float]]]], layers: int, pool: int,
           source: int, after: int, rules: list[tuple[int, int, str, float]],
           episodes: int) -> tuple[Machine, str]:
    prims: list[dict[str, Any]] = []
    for layer, alts in enumerate(table):
        for k, acts in enumerate(alts):
            prims.append({"name": f"e{layer}_{k}", "actions": [
                {"name": _name(layer, k, suffix), "cost": cost, "prior": [0.5],
                 "confidence": [0.0], "probability": [1.0 / len(acts)]}
                for suffix, _r, cost in acts]})
    nts = []
    for layer in range(layers):
        nxt = f"X{layer + 1}" if layer + 1 < layers else None
        nts.append({"name": "S" if layer == 0 else f"X{layer}", "productions": [
            {"terminals": [f"e{layer}_{k}"], "next": nxt, "probability": [1.0 / pool]}
            for k in range(pool)]})
    machine = Machine.model_validate({
        "name": f"dependent_{layers}x{pool}",
        "settings": {"rho": 1.0, "null_reliability": 0.5, "null_cost": 0.0},
        "states": ["nominal"], "primitives": prims,
        "commands": [{"name": "go", "start": "S", "nonterminals": nts}]})
    lines = ["[scenario]", f"episodes = {episodes}", "[reliability]"]
    for layer, alts in enumerate(table):
        for k, acts in enumerate(alts):
            for suffix, r, _c in acts:
                lines.append(f"{_name(layer, k, suffix)} = {r!r}")
    for layer, k, suffix, value in rules:
        lines += ["[[when]]", f'after = "e{source}_{after}"', 'outcome = "success"',
                  f"reliability = {{ {_name(layer, k, suffix)} = {value!r} }}"]
    return machine, "\n".join(lines) + "\n"


def _check(machine: Machine, sc: Scenario, table: list[list[list[tuple[str, float, float]]]],
           want: dict[int, tuple[int, int]]) -> None:
    """The whole-task optimum takes the intended alternatives and actions of the two special
    layers, and the per-production optimum is another task."""
    lay = Layout.of(machine)
    truth = GroundTruth.compute(lay, sc.reliability, 0, Dependence(sc))
    whole = truth.task_optimum[0]
    local = truth.optimum(0, "production")
    assert whole is not None and local is not None      # a chain always ends
    for layer, (k, j) in want.items():
        e = lay.primitives.index(f"e{layer}_{k}")
        if e not in whole.task:
            raise OptionsError(f"the whole-task optimum does not take e{layer}_{k}: draw "
                               f"another seed")
        a = lay.primitive_actions[e].start + j
        if a not in whole.actions[whole.task.index(e)]:
            raise OptionsError(f"the whole-task optimum does not run {lay.actions[a]}: draw "
                               f"another seed")
    if local[0] == whole.task:
        raise OptionsError("the per-production optimum is the whole-task optimum: no "
                           "dependency to learn (draw another seed)")
