"""Fixtures of the cell's tests: one strut cell (MuJoCo), made once."""

from __future__ import annotations

from typing import Any

import pytest


@pytest.fixture(scope="module")
def cell() -> Any:
    """A `StrutCell` without the per-episode perturbation of its dynamics."""
    pytest.importorskip("mujoco")
    from hlsa.cell.cell import StrutCell

    return StrutCell(perturb=False)
