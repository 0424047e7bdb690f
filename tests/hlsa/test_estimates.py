"""Estimates: one code path for arrays (vectorised) and floats (ask/tell), same numbers."""

from __future__ import annotations

import numpy as np
from hlsa import Layout
from hlsa.learning.estimates import (
    action_cost,
    primitive_estimate,
    production_cost,
    string_cost,
    tie_lambda,
)

from .conftest import act, machine, prod


def test_ties_share_lambda_for_arrays_and_floats() -> None:
    rng = np.random.default_rng(0)
    for K in (2, 3, 4, 6):
        costs = [np.round(rng.random(500) * 3) / 3 for _ in range(K)]
        lam = np.array(tie_lambda(costs))
        ref = np.array([tie_lambda([float(c[i]) for c in costs]) for i in range(500)]).T
        assert np.array_equal(lam, ref)
        assert np.abs(lam.sum(axis=0) - 1).max() < 1e-15
        low = np.min(costs, axis=0)
        assert ((lam > 0) == (np.array(costs) == low)).all()


def test_estimates_by_hand_and_identical_for_both_kinds() -> None:
    m = machine({"e1": [act("a1", 0.25), act("a2", 0.5)], "e2": [act("a3", 0.125)]},
                {"go": {"S": [prod("e1", "e2", "e1"), prod()]}},
                rho=0.5, null_reliability=0.25, null_cost=0.5)
    lay = Layout.of(m)
    R = [0.5, 1.0, 0.75]
    q = [0.25, 0.75, 1.0]
    assert action_cost(lay, R, 0) == 1 - 0.5 + 0.5 * 0.25
    Re, Ce = primitive_estimate(lay, R, q, 0, "expected")
    assert (Re, Ce) == (0.25 * 0.5 + 0.75 * 1.0, 0.25 * 0.25 + 0.75 * 0.5)
    # greedy: J(a1) = 0.625 > J(a2) = 0.25: a2's R and C
    assert primitive_estimate(lay, R, q, 0, "greedy") == (1.0, 0.5)
    # e1 occurs twice: R = Re^2 * 0.75, C = 2 Ce + 0.125
    J = production_cost(lay, R, q, 0, "expected")
    assert (1 - Re * 0.75 * Re) + 0.5 * (Ce + 0.125 + Ce) == J
    assert production_cost(lay, R, q, 1, "expected") == (1 - 0.25) + 0.5 * 0.5
    # the same function on [A, n] arrays gives the same bits
    RA, qA = np.array(R)[:, None].repeat(3, 1), np.array(q)[:, None].repeat(3, 1)
    for prop in ("expected", "greedy"):
        for i in (0, 1):
            a = production_cost(lay, RA, qA, i, prop)
            assert np.array_equal(a, np.full(3, production_cost(lay, R, q, i, prop)))
    assert string_cost(lay, R, q, (), "expected") == 0.75 + 0.25
