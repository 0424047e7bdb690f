"""The PUMA 560's kinematics from its standard Denavit-Hartenberg parameters (numpy only).

The parameters are Corke's (Robotics Toolbox, `mdl_puma560`, after Armstrong et
al.): link i is `Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`. `forward` gives the
pose of frame 6 (the wrist flange) in frame 0, `jacobian` the geometric
Jacobian there, and `inverse` solves for joint angles numerically (damped least
squares from a seed), which is all the cell needs: its targets lie near one
configuration family, where the closed form's branches would only add cases.

>>> q = np.zeros(6)
>>> np.round(forward(q)[:3, 3], 4).tolist()        # upper arm along x0, forearm up
[0.4521, -0.15, 0.4318]
>>> T = forward(np.array([0.1, 0.7, -2.2, 0.2, 1.0, 0.3]))
>>> q, ok = inverse(T, np.array([0.0, 0.6, -2.0, 0.0, 0.9, 0.0]))
>>> ok, bool(np.allclose(forward(q), T, atol=1e-9))
(True, True)
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "ALPHA",
    "JOINT_LIMITS",
    "A",
    "D",
    "forward",
    "frames",
    "inverse",
    "jacobian",
    "within_limits",
]

#: Standard DH parameters of the PUMA 560 (metres, radians), links 1..6.
A = np.array([0.0, 0.4318, 0.0203, 0.0, 0.0, 0.0])
D = np.array([0.0, 0.0, 0.15005, 0.4318, 0.0, 0.0])
ALPHA = np.array([np.pi / 2, 0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, 0.0])
#: Joint limits (radians), Corke's `qlim`.
JOINT_LIMITS = np.deg2rad(np.array([[-160.0, 160.0], [-45.0, 225.0], [-225.0, 45.0],
                                    [-110.0, 170.0], [-100.0, 100.0], [-266.0, 266.0]]))


_CA, _SA = np.cos(ALPHA), np.sin(ALPHA)


def _links(q: np.ndarray) -> np.ndarray:
    """[6, 4, 4]: the six link transforms Rz(theta) Tz(d) Tx(a) Rx(alpha), at once."""
    ct, st = np.cos(q), np.sin(q)
    L = np.zeros((6, 4, 4))
    L[:, 0, 0], L[:, 0, 1], L[:, 0, 2], L[:, 0, 3] = ct, -st * _CA, st * _SA, A * ct
    L[:, 1, 0], L[:, 1, 1], L[:, 1, 2], L[:, 1, 3] = st, ct * _CA, -ct * _SA, A * st
    L[:, 2, 1], L[:, 2, 2], L[:, 2, 3] = _SA, _CA, D
    L[:, 3, 3] = 1.0
    return L


def frames(q: np.ndarray) -> list[np.ndarray]:
    """The poses of frames 0..6 in frame 0 (seven 4x4 matrices)."""
    L = _links(np.asarray(q, dtype=np.float64))
    out = [np.eye(4)]
    for i in range(6):
        out.append(out[-1] @ L[i])
    return out


def forward(q: np.ndarray, tool: np.ndarray | None = None) -> np.ndarray:
    """The pose of frame 6 (times `tool`, a 4x4 transform, when given) in frame 0."""
    T = frames(q)[-1]
    return T if tool is None else T @ tool


def jacobian(q: np.ndarray, tool: np.ndarray | None = None) -> np.ndarray:
    """The 6x6 geometric Jacobian (linear rows first) of the frame `forward` gives."""
    fs = frames(q)
    p = (fs[-1] if tool is None else fs[-1] @ tool)[:3, 3]
    Z = np.array([f[:3, 2] for f in fs[:6]])          # [6, 3] joint axes
    R = p - np.array([f[:3, 3] for f in fs[:6]])      # [6, 3] from each axis to the point
    J = np.empty((6, 6))
    # z x r, written out: np.cross costs more than the rest of the Jacobian
    J[0] = Z[:, 1] * R[:, 2] - Z[:, 2] * R[:, 1]
    J[1] = Z[:, 2] * R[:, 0] - Z[:, 0] * R[:, 2]
    J[2] = Z[:, 0] * R[:, 1] - Z[:, 1] * R[:, 0]
    J[3:] = Z.T
    return J


def _pose_error(T: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Position and orientation (axis times angle, small-angle form) from T to target."""
    dp = target[:3, 3] - T[:3, 3]
    R = target[:3, :3] @ T[:3, :3].T
    dw = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return np.concatenate([dp, dw])


def within_limits(q: np.ndarray) -> bool:
    """True when every joint angle is inside the PUMA's limits."""
    return bool(np.all(q >= JOINT_LIMITS[:, 0]) and np.all(q <= JOINT_LIMITS[:, 1]))


def inverse(target: np.ndarray, seed: np.ndarray, tool: np.ndarray | None = None, *,
            iterations: int = 100, tolerance: float = 1e-10) -> tuple[np.ndarray, bool]:
    """Joint angles putting `forward(q, tool)` at `target`, from `seed` (damped least
    squares); (q, True) when the pose error fell below `tolerance` within the limits."""
    q = np.array(seed, dtype=np.float64)
    lam = 1e-6
    for _ in range(iterations):
        err = _pose_error(forward(q, tool), target)
        if float(err @ err) < tolerance**2:
            return q, within_limits(q)
        J = jacobian(q, tool)
        step = J.T @ np.linalg.solve(J @ J.T + lam * np.eye(6), err)
        q = q + step
    err = _pose_error(forward(q, tool), target)
    return q, bool(float(err @ err) < tolerance**2) and within_limits(q)
