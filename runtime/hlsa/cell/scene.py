"""The cell's fixed geometry and the poses it is built from (numpy only).

Where things are (world frame, metres, z up): frame 0 of the PUMA 0.66 m
above the floor at the origin; the table's top at z = 0.30; the strut (a
cylinder of radius 2 cm and length 30 cm) lies on it around its nominal place
(0.62, -0.15), its axis along y; the stereo pair looks straight down from
2 m above the table (see `camera`). The tool centre point (TCP) is 0.175 m
out along z of frame 6: where the strut's axis is when the gripper holds it.

A strut pose here is `(x, y, yaw)`: the centre of its axis in the table
plane and the angle of its axis from the world x axis (the strut is
symmetric, so yaw and yaw + pi are the same pose).

>>> p = StrutPose(0.62, -0.15, np.pi / 2)
>>> np.round(p.axis, 6).tolist(), round(p.z, 3)
([0.0, 1.0, 0.0], 0.32)
>>> round(p.error(StrutPose(0.63, -0.12, np.pi / 2 + np.pi)).perpendicular, 6)
0.01
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BASE", "HOME", "NOMINAL", "PREGRASP_HEIGHT", "SEED", "STRUT_LENGTH", "STRUT_RADIUS",
           "TABLE_Z", "TOOL", "PoseError", "StrutPose", "tcp_frame", "tool_yaw", "wrap_half_turn"]

#: Frame 0 of the arm in the world.
BASE = np.eye(4)
BASE[2, 3] = 0.66
#: The tool centre point in frame 6.
TOOL = np.eye(4)
TOOL[2, 3] = 0.175
TABLE_Z = 0.30
STRUT_RADIUS = 0.02
STRUT_LENGTH = 0.30
#: How high above the grasp the TCP waits before a grasp (where e1 moves to).
PREGRASP_HEIGHT = 0.08
#: The stand-by configuration: arm up and turned away from the cameras' view.
HOME = np.array([-1.5, 1.2, -2.4, 0.0, -0.6, 0.0])
#: A configuration near every grasp (elbow up, wrist not flipped): the IK's seed.
SEED = np.deg2rad(np.array([0.0, 30.0, -176.0, 0.0, -34.0, 0.0]))


def tool_yaw(T: np.ndarray) -> float:
    """The yaw of a tool pose's y axis (the direction its fingers do not close along)."""
    return float(np.arctan2(T[1, 1], T[0, 1]))


def wrap_half_turn(angle: float) -> float:
    """An axis angle brought into [-pi/2, pi/2) (a strut's yaw is defined modulo pi)."""
    return float((angle + np.pi / 2) % np.pi - np.pi / 2)


@dataclass(frozen=True)
class PoseError:
    """How far an estimated strut pose is from the true one."""

    perpendicular: float   # distance across the true axis, in the table plane (m)
    axial: float           # distance along the true axis (m)
    height: float          # error of the axis height (m), signed
    yaw: float             # angle between the axes (rad), in [0, pi/2]


@dataclass(frozen=True)
class StrutPose:
    """A strut lying on the table: the centre of its axis and the axis's yaw; `z` is the
    height of the axis (the table's plus the radius unless estimated otherwise)."""

    x: float
    y: float
    yaw: float
    z: float = TABLE_Z + STRUT_RADIUS

    @property
    def axis(self) -> np.ndarray:
        return np.array([np.cos(self.yaw), np.sin(self.yaw), 0.0])

    @property
    def centre(self) -> np.ndarray:
        return np.array([self.x, self.y, self.z])

    def points(self, offsets: np.ndarray, height: float = 0.0) -> np.ndarray:
        """World points at signed distances `offsets` along the axis, `height` above it."""
        return self.centre + offsets[:, None] * self.axis + np.array([0.0, 0.0, height])

    def error(self, truth: StrutPose) -> PoseError:
        """This pose as an estimate of `truth`."""
        d = self.centre - truth.centre
        a = truth.axis
        across = np.array([-a[1], a[0], 0.0])
        dyaw = abs(wrap_half_turn(self.yaw - truth.yaw))
        return PoseError(perpendicular=abs(float(d @ across)), axial=abs(float(d @ a)),
                         height=float(d[2]), yaw=dyaw)


def tcp_frame(pose: StrutPose, lift: float = 0.0, yaw_near: float | None = None) -> np.ndarray:
    """The TCP pose (4x4, in frame 0 of the arm) that grasps `pose` from above, `lift` metres
    higher: tool z pointing down, the fingers closing across the axis. Of the two tool yaws
    that do (the strut is symmetric) the one nearest `yaw_near` (default: the nominal pi/2)."""
    near = np.pi / 2 if yaw_near is None else yaw_near
    yaw = near + wrap_half_turn(pose.yaw - near)
    T = np.eye(4)
    z = np.array([0.0, 0.0, -1.0])
    y = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    T[:3, 0] = np.cross(y, z)
    T[:3, 1] = y
    T[:3, 2] = z
    T[:3, 3] = [pose.x, pose.y, pose.z + lift]
    return np.linalg.inv(BASE) @ T


#: The nominal place of the strut: what the cell knows of its pose without looking.
NOMINAL = StrutPose(0.62, -0.15, np.pi / 2)

