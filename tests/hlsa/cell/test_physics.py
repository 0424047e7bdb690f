"""Physics checks that can fail: falling, slipping, tracking."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hlsa.cell import kinematics
from hlsa.cell.cell import GRASPS, MOVE_TOLERANCE, MOVES
from hlsa.cell.scene import (
    HOME,
    NOMINAL,
    PREGRASP_HEIGHT,
    SEED,
    STRUT_RADIUS,
    TABLE_Z,
    TOOL,
    StrutPose,
    tcp_frame,
)

pytest.importorskip("mujoco")


def test_a_strut_released_mid_air_falls_onto_the_table(cell: Any) -> None:
    import mujoco

    P = cell.physics
    P.reset(np.random.default_rng(0), HOME, NOMINAL, perturb=False)
    drop = 0.30
    P.place_strut(NOMINAL, TABLE_Z + STRUT_RADIUS + drop)
    P.model.opt.timestep = 0.002
    for _ in range(50):                      # 0.1 s of free fall: 4.9 cm
        mujoco.mj_step(P.model, P.data)
    fallen = TABLE_Z + STRUT_RADIUS + drop - P.strut()[0][2]
    assert fallen == pytest.approx(0.5 * 9.81 * 0.1**2, rel=0.05)
    for _ in range(500):
        mujoco.mj_step(P.model, P.data)
    centre, axis = P.strut()
    assert centre[2] == pytest.approx(TABLE_Z + STRUT_RADIUS, abs=0.003)   # on the table
    assert abs(axis[2]) < 0.05


def _grasp_from(cell: Any, estimate: StrutPose, action: str) -> Any:
    P = cell.physics
    q, ok = kinematics.inverse(tcp_frame(estimate, PREGRASP_HEIGHT), SEED, TOOL)
    assert ok
    P.reset(np.random.default_rng(0), q, NOMINAL, perturb=False)
    return P.grasp(estimate, GRASPS[action])


@pytest.mark.parametrize("action", sorted(GRASPS))
def test_a_grasp_at_the_true_pose_lifts_the_strut_and_one_5_cm_off_slips(cell: Any,
                                                                           action: str) -> None:
    held = _grasp_from(cell, NOMINAL, action)
    assert held.held and held.lifted > 0.07 and held.tilt < np.deg2rad(15)
    off = StrutPose(NOMINAL.x + 0.05, NOMINAL.y, NOMINAL.yaw)    # 5 cm across the strut
    slipped = _grasp_from(cell, off, action)
    assert not slipped.held
    assert slipped.lifted < 0.02


def test_compliance_widens_the_capture_range(cell: Any) -> None:
    off = StrutPose(NOMINAL.x - 0.045, NOMINAL.y, NOMINAL.yaw)
    assert _grasp_from(cell, off, "a22").held          # the compliant device yields
    assert not _grasp_from(cell, off, "a51").held      # the locked one jams on the strut


def test_the_fast_move_tracks_worse_than_the_computed_torque_one(cell: Any) -> None:
    P = cell.physics
    target, ok = kinematics.inverse(tcp_frame(NOMINAL, PREGRASP_HEIGHT), SEED, TOOL)
    assert ok
    errors = {}
    for name in ("a11", "a12"):
        P.reset(np.random.default_rng(3), HOME, NOMINAL, perturb=True)
        errors[name] = P.move(target, MOVES[name]).position_error
    assert errors["a11"] < MOVE_TOLERANCE[0] / 2
    assert errors["a12"] > 2 * errors["a11"]
    # contacts were off during the move, and the strut lay still
    assert P.strut()[0] == pytest.approx(np.array([NOMINAL.x, NOMINAL.y, NOMINAL.z]), abs=1e-6)
