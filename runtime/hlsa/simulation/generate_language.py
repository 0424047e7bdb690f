"""Generated machines with a large finite language: a chain of choices, for learning studies.

`chain_language` makes a command `S = X0 -> e X1`, `X1 -> e X2`, ...,
`X{L-1} -> e`: `layers` conflicting subsets in a row, each with `pool`
alternatives of one primitive task, every layer with primitive tasks of its
own. A task takes one alternative per layer, so the language is the product
of the layers: `pool ** layers` tasks over `pool * layers` primitive tasks
(6 layers of 5 give 15,625 tasks over 30 primitives). Distinct tasks use
distinct sets of primitive tasks, so with reliabilities drawn from a
continuum no two tasks tie, and the grammar is unambiguous.

The first `multi` primitive tasks of the layers (one per layer, from the
first) have `actions` actions, the others one: a flat bandit's arms (a task
with an action for each primitive task) stay few per task. True reliabilities
are uniform in `reliability`, costs uniform in `cost`, all drawn from `seed`.

With `switch_at`, the scenario has two states, `before` and `after`, and the
environment goes to `after` before episode `switch_at` without saying so. In
`after` every action of the first primitive task of the optimal task of
`before` (by either criterion: per production and whole task) loses `drop`
of its reliability, so that both optima change.

>>> m, sc = chain_language(layers=3, pool=2, multi=1, seed=1)
>>> [len(nt.productions) for nt in m.command().nonterminals], len(m.primitives)
([2, 2, 2], 6)
>>> [len(p.actions) for p in m.primitives]
[2, 1, 1, 1, 1, 1]
>>> m2, sc2 = chain_language(layers=3, pool=2, switch_at=50, seed=1)
>>> sc2.states, [(s.at, s.to, s.observed) for s in sc2.switches]
(('before', 'after'), [(50, 'after', False)])
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import OptionsError
from ..model.layout import Layout
from ..model.machine import Machine
from .scenario import Scenario
from .truth import GroundTruth

__all__ = ["chain_language"]


def chain_language(layers: int = 6, pool: int = 5, multi: int = 2, actions: int = 2,
                   reliability: tuple[float, float] = (0.8, 0.99),
                   cost: tuple[float, float] = (0.0, 0.1), rho: float = 1.0,
                   episodes: int = 1000, switch_at: int | None = None, drop: float = 0.3,
                   seed: int = 0) -> tuple[Machine, Scenario]:
    """A chain machine of `layers` subsets of `pool` alternatives and a scenario for it
    (see the module docstring)."""
    for name, v, low in (("layers", layers, 1), ("pool", pool, 2), ("multi", multi, 0),
                         ("actions", actions, 1), ("episodes", episodes, 1)):
        if isinstance(v, bool) or not isinstance(v, int) or v < low:
            raise OptionsError(f"{name} must be a whole number of at least {low}, not {v!r}")
    if multi > layers:
        raise OptionsError(f"multi ({multi}) cannot exceed layers ({layers})")
    if switch_at is not None and (isinstance(switch_at, bool) or not isinstance(switch_at, int)
                                  or not 0 < switch_at < episodes):
        raise OptionsError(f"switch_at must be an episode in 1..{episodes - 1}, not {switch_at!r}")
    rng = np.random.default_rng(seed)
    states = ["before", "after"] if switch_at is not None else ["nominal"]
    S = len(states)
    prims: list[dict[str, Any]] = []
    for layer in range(layers):
        for k in range(pool):
            n_act = actions if (k == 0 and layer < multi) else 1
            prims.append({"name": f"e{layer}_{k}", "actions": [
                {"name": f"a{layer}_{k}_{j}",
                 "cost": round(float(rng.uniform(*cost)), 4),
                 "prior": [0.5] * S, "confidence": [0.0] * S,
                 "probability": [1.0 / n_act] * S}
                for j in range(n_act)]})
    nts = []
    for layer in range(layers):
        nxt = f"X{layer + 1}" if layer + 1 < layers else None
        nts.append({"name": "S" if layer == 0 else f"X{layer}", "productions": [
            {"terminals": [f"e{layer}_{k}"], "next": nxt, "probability": [1.0 / pool] * S}
            for k in range(pool)]})
    machine = Machine.model_validate({
        "name": f"chain_{layers}x{pool}",
        "settings": {"rho": rho, "null_reliability": 0.5, "null_cost": 0.0},
        "states": states, "primitives": prims,
        "commands": [{"name": "go", "start": "S", "nonterminals": nts}]})
    lay = Layout.of(machine)
    rel = np.empty((S, lay.n_actions))
    rel[0] = np.round(rng.uniform(*reliability, lay.n_actions), 4)
    if switch_at is not None:
        rel[1] = rel[0]
        truth = GroundTruth.compute(lay, rel[:1].repeat(S, axis=0))
        hit: set[int] = set()
        for criterion in ("production", "task"):
            best = truth.optimum(0, criterion)
            assert best is not None             # a chain always ends
            hit.add(best[0][0])
        for e in sorted(hit):
            for a in lay.primitive_actions[e]:
                rel[1, a] = round(max(0.0, rel[0, a] - drop), 4)
        after = GroundTruth.compute(lay, rel)
        for criterion in ("production", "task"):
            if after.optimum(0, criterion) == after.optimum(1, criterion):
                raise OptionsError(f"drop={drop} does not change the optimal task by the "
                                   f"{criterion} criterion (seed {seed}): take a larger drop")
    lines = ["[scenario]", f"episodes = {episodes}"]
    if switch_at is not None:
        lines.append(f'switches = [ {{ at = {switch_at}, to = "after", observed = false }} ]')
    lines.append("[reliability]")
    for j, a in enumerate(lay.actions):
        cells = ", ".join(f"{states[s]} = {float(rel[s, j])!r}" for s in range(S))
        lines.append(f"{a} = {{ {cells} }}")
    return machine, Scenario.parse("\n".join(lines) + "\n", machine, f"generated {machine.name}")
