"""Generated machines with a large finite language: a chain of choices, for learning studies.

`chain_language` makes a command `S -> e X1`, `X1 -> e X2`, ..., `X{L-1} -> e`:
`layers` conflicting subsets in a row, each with `pool` alternatives of one
primitive task, every layer with primitive tasks of its own. A task takes one
alternative per layer, so the language is the product of the layers:
`pool ** layers` tasks over `pool * layers` primitive tasks (6 layers of 5 give
15,625 tasks over 30 primitives). Distinct tasks use distinct sets of
primitive tasks, so with reliabilities drawn from a continuum no two tasks
tie, and the grammar is unambiguous.

Each layer has one good alternative, at a position drawn from `seed`: its
action's true reliability is uniform in `best`, the other alternatives' in
`other`, so the optimal task (the same by the per-production and the
whole-task criterion) stands out. The good alternatives of the first `multi`
layers have `actions` actions, one of them good and the others from
`other`; every other primitive task has one action. A flat bandit's arms (a
task with an action for each primitive task) stay few per task. Costs are
uniform in `cost`.

With `switch_at`, the scenario has two states, `before` and `after`, and the
environment goes to `after` before episode `switch_at` without saying so. The
first layer then has a second-best alternative, its action's reliability
uniform in `second`; in `after` every action of the first primitive task of
the optimal task of `before` loses `drop` of its reliability, so that the
second-best alternative takes over and the optimum changes (by both criteria;
OptionsError if `drop` is too small for that).

>>> m, sc = chain_language(layers=3, pool=2, multi=1, seed=1)
>>> [len(nt.productions) for nt in m.command().nonterminals], len(m.primitives)
([2, 2, 2], 6)
>>> sorted(len(p.actions) for p in m.primitives)
[1, 1, 1, 1, 1, 2]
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
                   best: tuple[float, float] = (0.95, 0.99),
                   other: tuple[float, float] = (0.55, 0.85),
                   second: tuple[float, float] = (0.86, 0.9),
                   cost: tuple[float, float] = (0.0, 0.05), rho: float = 1.0,
                   episodes: int = 1000, switch_at: int | None = None, drop: float = 0.4,
                   seed: int = 0) -> tuple[Machine, Scenario]:
    """A chain machine of `layers` subsets of `pool` alternatives and a scenario for it
    (see the module docstring)."""
    for name, v, low in (("layers", layers, 1), ("pool", pool, 2), ("multi", multi, 0),
                         ("actions", actions, 1), ("episodes", episodes, 1)):
        if isinstance(v, bool) or not isinstance(v, int) or v < low:
            raise OptionsError(f"{name} must be a whole number of at least {low}, not {v!r}")
    if multi > layers:
        raise OptionsError(f"multi ({multi}) cannot exceed layers ({layers})")
    for name, (lo, hi) in (("best", best), ("other", other), ("second", second),
                           ("cost", cost)):
        if not 0.0 <= lo <= hi <= (1.0 if name != "cost" else float("inf")):
            raise OptionsError(f"{name} must be a range (low, high) with 0 <= low <= high"
                               f"{' <= 1' if name != 'cost' else ''}, not {(lo, hi)!r}")
    if switch_at is not None and (isinstance(switch_at, bool) or not isinstance(switch_at, int)
                                  or not 0 < switch_at < episodes):
        raise OptionsError(f"switch_at must be an episode in 1..{episodes - 1}, not {switch_at!r}")
    rng = np.random.default_rng(seed)
    states = ["before", "after"] if switch_at is not None else ["nominal"]
    S = len(states)
    good = rng.integers(0, pool, layers)
    prims: list[dict[str, Any]] = []
    truth_r: list[float] = []
    for layer in range(layers):
        for k in range(pool):
            n_act = actions if (k == good[layer] and layer < multi) else 1
            lucky = int(rng.integers(0, n_act))
            acts = []
            runner_up = switch_at is not None and layer == 0 and k == (good[0] + 1) % pool
            for j in range(n_act):
                fine = k == good[layer] and j == lucky
                band = best if fine else second if runner_up and j == 0 else other
                truth_r.append(round(float(rng.uniform(*band)), 4))
                acts.append({"name": f"a{layer}_{k}_{j}",
                             "cost": round(float(rng.uniform(*cost)), 4),
                             "prior": [0.5] * S, "confidence": [0.0] * S,
                             "probability": [1.0 / n_act] * S})
            prims.append({"name": f"e{layer}_{k}", "actions": acts})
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
    rel[:] = truth_r
    if switch_at is not None:
        truth = GroundTruth.compute(lay, rel.copy())
        hit: set[int] = set()
        for criterion in ("production", "task"):
            opt = truth.optimum(0, criterion)
            assert opt is not None             # a chain always ends
            hit.add(opt[0][0])
        for e in sorted(hit):
            for a in lay.primitive_actions[e]:
                rel[1, a] = round(max(0.0, rel[0, a] - drop), 4)
        after = GroundTruth.compute(lay, rel.copy())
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
