"""The engine's vectorised hulls against the reference learner's, replica by replica."""

from __future__ import annotations

import hlsa
import numpy as np
import pytest
from hlsa.engines._hulls import GroupHulls, _components
from hlsa.engines._tables import Tables
from hlsa.learning.valuation import Hulls
from hlsa.model.layout import Layout
from hlsa.simulation.generate import layered

import grammarc

from .conftest import ROOT


def test_components_come_after_those_they_lead_to() -> None:
    succ = {0: [1], 1: [2], 2: [0, 3], 3: [], 4: [4, 0]}
    assert _components(succ) == [[3], [0, 1, 2], [4]]
    assert _components({0: [1, 2], 1: [3], 2: [3], 3: []}) == [[3], [1], [2], [0]]


MUTUAL = """machine loops
primitive e1 "one" { action a1 cost 0.1 }
primitive e2 "two" { action a2 cost 0.5 }
primitive e3 "three" { action a3 cost 0.05 }
primitive e4 "four" { action a4 cost 0.3 }
command go "go round" {
    A -> e1 B [0.5] | e2 [0.5]
    B -> e3 A [0.5] | e4 [0.5]
}
"""


def _machines() -> list[hlsa.Machine]:
    retry = grammarc.compile_file(ROOT / "specs" / "inspection_retry.hgd")
    m, _ = layered(primitives=10, actions=3, layers=4, width=3, alternatives=3, states=1, seed=2)
    return [retry, m, grammarc.compile_text(MUTUAL)]


@pytest.mark.parametrize("k", [0, 1, 2])
def test_group_hulls_equal_the_reference(k: int) -> None:
    m = _machines()[k]
    lay = Layout.of(m)
    tab = Tables(lay)
    rng = np.random.default_rng(k)
    E, n = lay.n_primitives, 40
    R = np.ones((E + 1, n))
    C = np.zeros((E + 1, n))
    R[:E] = rng.uniform(0.2, 1.0, (E, n))
    R[:E, :5] = 0.5                        # ties between primitives
    C[:E] = rng.uniform(0.0, 0.6, (E, n))
    for command in range(len(lay.command_start)):
        group = GroupHulls(lay, tab, command, R, C)
        for j in range(n):
            ref = Hulls(lay, command, {e: (R[e, j], C[e, j]) for e in range(E)})
            for x, pts in ref.hulls.items():
                size = int(group.size[x][j])
                got = list(zip(group.hR[x][:size, j].tolist(), group.hC[x][:size, j].tolist(),
                               strict=True))
                assert got == [(p.R, p.C) for p in pts], (command, x, j)
