"""The PUMA 560 of the MJCF model is the DH arm; the IK and the Jacobian are right."""

from __future__ import annotations

import numpy as np
import pytest
from hlsa.cell import kinematics
from hlsa.cell.scene import BASE, NOMINAL, SEED, TOOL, StrutPose, tcp_frame


def test_the_mjcf_arm_has_the_dh_kinematics_at_random_joint_angles() -> None:
    mujoco = pytest.importorskip("mujoco")
    from hlsa.cell.physics import model_path

    m = mujoco.MjModel.from_xml_path(model_path())
    d = mujoco.MjData(m)
    flange = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "flange")
    tcp = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tcp")
    rng = np.random.default_rng(7)
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, 6)
        d.qpos[:6] = q
        mujoco.mj_kinematics(m, d)
        for site, tool in ((flange, None), (tcp, TOOL)):
            T = BASE @ kinematics.forward(q, tool)
            assert np.allclose(d.site_xpos[site], T[:3, 3], atol=1e-9)
            assert np.allclose(d.site_xmat[site].reshape(3, 3), T[:3, :3], atol=1e-9)


def test_forward_is_the_product_of_the_dh_link_transforms() -> None:
    q = np.array([0.3, -0.2, 0.5, 1.0, -0.7, 2.0])
    T = np.eye(4)
    for i in range(6):
        ct, st = np.cos(q[i]), np.sin(q[i])
        ca, sa = np.cos(kinematics.ALPHA[i]), np.sin(kinematics.ALPHA[i])
        rz = np.array([[ct, -st, 0, 0], [st, ct, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
        tz = np.eye(4)
        tz[2, 3] = kinematics.D[i]
        tx = np.eye(4)
        tx[0, 3] = kinematics.A[i]
        rx = np.array([[1, 0, 0, 0], [0, ca, -sa, 0], [0, sa, ca, 0], [0, 0, 0, 1]])
        T = T @ rz @ tz @ tx @ rx
    assert np.allclose(kinematics.forward(q), T, atol=1e-12)


def test_the_jacobian_is_the_derivative_of_forward() -> None:
    q = np.array([0.2, 0.6, -2.5, 0.3, -0.6, 0.4])
    J = kinematics.jacobian(q, TOOL)
    h = 1e-6
    p0 = kinematics.forward(q, TOOL)[:3, 3]
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = h
        assert np.allclose((kinematics.forward(q + dq, TOOL)[:3, 3] - p0) / h, J[:3, i],
                           atol=1e-5)


def test_inverse_reaches_every_grasp_of_the_placement_range() -> None:
    for dx in (-0.18, 0.0, 0.18):
        for dyaw in (-0.4, 0.0, 0.4):
            pose = StrutPose(NOMINAL.x + dx, NOMINAL.y + 0.08, NOMINAL.yaw + dyaw)
            target = tcp_frame(pose)
            q, ok = kinematics.inverse(target, SEED, TOOL)
            assert ok, (dx, dyaw)
            assert np.allclose(kinematics.forward(q, TOOL), target, atol=1e-8)


def test_inverse_says_when_it_cannot() -> None:
    far = tcp_frame(StrutPose(NOMINAL.x + 1.5, NOMINAL.y, NOMINAL.yaw))
    assert kinematics.inverse(far, SEED, TOOL)[1] is False
