"""The whole-task optimum against brute force: every task of the language, enumerated."""

from __future__ import annotations

import hlsa
import numpy as np
import pytest
from hlsa import Layout
from hlsa.learning.valuation import best_task, enumerate_tasks, task_value

from .conftest import act, machine, prod


def random_machine(rng: np.random.Generator, cyclic: bool) -> hlsa.Machine:
    """A random right-linear grammar over 4 primitives, 2 to 4 nonterminals."""
    n_nt = int(rng.integers(2, 5))
    names = [f"X{i}" for i in range(n_nt)]
    prims = {f"e{k}": [act(f"a{k}", float(rng.uniform(0, 0.5)))] for k in range(4)}
    nts = {}
    for i, x in enumerate(names):
        alts = []
        for _ in range(int(rng.integers(1, 4))):
            terms = [f"e{int(v)}" for v in rng.integers(0, 4, int(rng.integers(0, 3)))]
            later = names[i + 1:] if not cyclic else names
            if later and rng.random() < 0.6:
                terms.append(later[int(rng.integers(0, len(later)))])
            alts.append(prod(*terms))
        if all(a["symbols"] and a["symbols"][-1] in names for a in alts):
            alts.append(prod(f"e{int(rng.integers(0, 4))}"))        # a way out
        # distinct alternatives only
        seen, unique = set(), []
        for a in alts:
            if tuple(a["symbols"]) not in seen:
                seen.add(tuple(a["symbols"]))
                unique.append(a)
        nts[x] = unique
    return machine(prims, {"go": nts}, rho=float(rng.uniform(0.2, 2.0)))


@pytest.mark.parametrize("cyclic", [False, True])
def test_least_J_task_is_the_brute_force_minimum(cyclic: bool) -> None:
    rng = np.random.default_rng(17 + cyclic)
    checked = 0
    for _ in range(150):
        m = random_machine(rng, cyclic)
        lay = Layout.of(m)
        values = {e: (float(rng.uniform(0.3, 1.0)), float(rng.uniform(0.0, 0.5)))
                  for e in range(lay.n_primitives)}
        best = best_task(lay, 0, values)
        # with cycles, a bound on the derivation length: the optimum needs no nonterminal
        # twice, so it is among derivations of at most as many productions as nonterminals
        depth = lay.n_nonterminals + (3 if cyclic else 0)
        tasks = list(enumerate_tasks(lay, 0, depth))
        if not tasks:
            assert best is None
            continue
        want = min(task_value(lay, t, values) for t, _ in tasks)
        assert best is not None
        assert pytest.approx(want, abs=1e-12) == best.J
        assert task_value(lay, best.task, values) == pytest.approx(best.J, abs=1e-12)
        assert (best.task, best.derivation) in tasks
        checked += 1
    assert checked > 100


def test_the_paper_cell_prefers_the_rough_pose_as_a_whole_task(paper, lights_on) -> None:
    lay = Layout.of(paper)
    truth = hlsa.GroundTruth.compute(lay, lights_on.reliability)
    on = lay.state_index("lights_on")
    task, _, J = truth.optimum(on, "task")
    assert [lay.primitives[e] for e in task] == ["e4", "e1", "e2"]
    assert round(J, 3) == 0.707
    task, _, J = truth.optimum(on, "production")
    assert [lay.primitives[e] for e in task] == ["e3", "e4", "e1", "e2"]
    assert round(J, 3) == 1.083


def test_the_empty_task_gets_the_null_values() -> None:
    m = machine({"e1": [act("a1", 0.9)]}, {"go": {"S": [prod("e1"), prod()]}},
                null_reliability=0.5, null_cost=0.0)
    lay = Layout.of(m)
    best = best_task(lay, 0, {0: (0.9, 0.9)})           # J(e1) = 1 - 0.9 + 0.9 = 1.0
    assert best is not None and best.task == () and pytest.approx(0.5) == best.J
    best = best_task(lay, 0, {0: (0.99, 0.1)})          # J(e1) = 0.11
    assert best is not None and best.task == (0,)
