"""The cell's physics in MuJoCo: the arm's servos, its moves and its grasps.

`CellPhysics` holds one MuJoCo model of `assets/cell.xml` (the true cell,
whose link masses, inertias, joint friction and damping are perturbed each
episode: the dynamics the controllers do not model) and a second, nominal
copy for the controllers' feed-forward (inverse dynamics of the nominal
model, contacts and friction loss off).

The joint servos are MuJoCo actuators `kp (ctrl - q) - kv qdot`; with
`ctrl = q_d + (kv/kp) qdot_d + ff/kp` that is a PD law on the tracking error
plus the feed-forward torque ff, which MuJoCo integrates implicitly, within
the actuators' force ranges (the motors' limits).
Moves run with a 5 ms step and contacts off (the arm moves through free
space above the table; a strut lying on the table is put back where it lay
afterwards, as it would have lain still), grasps with a 2 ms step and
contacts on.

A grasp (e2, e5) approaches the grasp pose over the estimated strut from
wherever the arm is, closes the fingers, lifts the TCP 10 cm and holds it:
it succeeds when the strut is then at least 7 cm above its resting height,
within 15 degrees of level, touched by both fingers. The compliance device
between flange and gripper (three spring-loaded slides) has the stiffness
and damping of the grasping algorithm; it is locked (very stiff) otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources

import numpy as np

from . import kinematics
from .scene import BASE, STRUT_RADIUS, TABLE_Z, TOOL, StrutPose, tcp_frame, tool_yaw

__all__ = [
    "CellPhysics",
    "GraspResult",
    "GraspSetting",
    "MoveResult",
    "MoveSetting",
    "min_jerk",
    "model_path",
]

_ARM = slice(0, 6)
#: How much the true cell differs from the nominal model, per episode: relative standard
#: deviation of the link masses and inertias, range of the friction and damping factors.
MASS_SPREAD = 0.10
FRICTION_RANGE = (0.7, 1.3)
DAMPING_RANGE = (0.8, 1.2)
_LOCKED = (20000.0, 20000.0, 200.0, 200.0)    # stiffness xy, z; damping xy, z
_LIFT = 0.10
_FINGER_CLOSED = 0.05


def model_path() -> str:
    """The path of the cell's MJCF file (package data)."""
    return str(resources.files("hlsa.cell").joinpath("assets/cell.xml"))


def min_jerk(q0: np.ndarray, q1: np.ndarray, duration: float,
             dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions, velocities and accelerations ([n, 6], n = duration/dt) of the
    minimum-jerk path from q0 to q1, at the ends of the n steps."""
    n = max(1, round(duration / dt))
    s = np.minimum(np.arange(1, n + 1) * dt / duration, 1.0)
    p = 10 * s**3 - 15 * s**4 + 6 * s**5
    v = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    a = (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    dq = q1 - q0
    return q0 + p[:, None] * dq, v[:, None] * dq, a[:, None] * dq


@dataclass(frozen=True)
class MoveSetting:
    """How e1 follows a planned path: its duration, servo gains and feed-forward
    (`computed_torque`: the nominal model's inverse dynamics and friction; `gravity`:
    the nominal gravity torques only)."""

    duration: float
    kp: tuple[float, ...]
    feedforward: str


@dataclass(frozen=True)
class GraspSetting:
    """A grasping algorithm: the compliance device's stiffness (N/m) and damping (N s/m)
    across and along the tool axis, and how long the approach takes (s)."""

    stiffness_xy: float
    stiffness_z: float
    damping_xy: float
    damping_z: float
    approach: float
    close: float = 0.3
    lift: float = 0.4
    hold: float = 0.3

    @property
    def duration(self) -> float:
        return self.approach + self.close + self.lift + self.hold


@dataclass(frozen=True)
class MoveResult:
    """Where a move ended: TCP position and orientation errors from the planned end."""

    position_error: float
    angle_error: float
    seconds: float
    energy: float


@dataclass(frozen=True)
class GraspResult:
    """How a grasp ended."""

    lifted: float          # height of the strut's axis above its resting height (m)
    tilt: float            # angle of its axis from level (rad)
    held: bool             # both fingers touch it
    seconds: float
    energy: float
    reached: bool = True   # False: no joint solution for the grasp pose


#: The arm servos' damping ratio, against the joints' effective inertia (kg m^2).
_INERTIA = np.array([3.0, 6.0, 1.5, 0.2, 0.2, 0.2])
_GRASP_KP = (6000.0, 12000.0, 5000.0, 400.0, 400.0, 300.0)
#: Physics steps (s): moves (in free space), grasps (in contact, servo targets updated every
#: _GRASP_SUBSTEPS steps).
_MOVE_DT = 0.01
_GRASP_DT = 0.004
_GRASP_SUBSTEPS = 1


class CellPhysics:
    """One simulated cell: a MuJoCo model and data, reset for every episode."""

    def __init__(self) -> None:
        import mujoco

        self._mj = mujoco
        path = model_path()
        self.model = mujoco.MjModel.from_xml_path(path)
        self.data = mujoco.MjData(self.model)
        self.nominal = mujoco.MjModel.from_xml_path(path)
        self.nominal.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        self.nominal.dof_frictionloss[:] = 0.0
        self.nominal_data = mujoco.MjData(self.nominal)
        m = self.model
        obj = mujoco.mjtObj
        self._mass0 = m.body_mass.copy()
        self._inertia0 = m.body_inertia.copy()
        self._friction0 = m.dof_frictionloss.copy()
        self._damping0 = m.dof_damping.copy()
        self._links = [mujoco.mj_name2id(m, obj.mjOBJ_BODY, f"link{i}") for i in range(1, 7)]
        self._tcp = mujoco.mj_name2id(m, obj.mjOBJ_SITE, "tcp")
        self._strut_body = mujoco.mj_name2id(m, obj.mjOBJ_BODY, "strut")
        self._strut_geom = mujoco.mj_name2id(m, obj.mjOBJ_GEOM, "strut")
        self._fingers = (mujoco.mj_name2id(m, obj.mjOBJ_GEOM, "finger_l"),
                         mujoco.mj_name2id(m, obj.mjOBJ_GEOM, "finger_r"))
        joint = [mujoco.mj_name2id(m, obj.mjOBJ_JOINT, n) for n in ("cx", "cy", "cz")]
        self._device_joints = joint
        self._device_dofs = [int(m.jnt_dofadr[j]) for j in joint]
        self._device_qpos = [int(m.jnt_qposadr[j]) for j in joint]
        self._strut_qpos = int(m.jnt_qposadr[mujoco.mj_name2id(m, obj.mjOBJ_JOINT, "strut")])
        self._strut_dof = int(m.jnt_dofadr[mujoco.mj_name2id(m, obj.mjOBJ_JOINT, "strut")])
        palm = mujoco.mj_name2id(m, obj.mjOBJ_BODY, "palm")
        # the gripper's weight, which the device's springs carry (their rest length offsets it)
        subtree = [b for b in range(m.nbody) if self._ancestor(palm, b)]
        self._gripper_weight = float(sum(m.body_mass[b] for b in subtree)) * 9.81
        self.clock = 0.0

    def _ancestor(self, root: int, body: int) -> bool:
        while body > 0:
            if body == root:
                return True
            body = int(self.model.body_parentid[body])
        return False

    # -- episode ----------------------------------------------------------

    def reset(self, rng: np.random.Generator, q: np.ndarray, strut: StrutPose,
              perturb: bool = True) -> None:
        """Arm at q, gripper open, device locked, the strut resting at `strut` in its cradle; with
        `perturb`, the true cell's masses, inertias, friction and damping drawn anew."""
        mj, m, d = self._mj, self.model, self.data
        mj.mj_resetData(m, d)
        links = self._links
        if perturb:
            f = np.maximum(0.5, 1.0 + MASS_SPREAD * rng.standard_normal(6))
            m.body_mass[links] = self._mass0[links] * f
            m.body_inertia[links] = self._inertia0[links] * f[:, None]
            m.dof_frictionloss[_ARM] = self._friction0[_ARM] * rng.uniform(*FRICTION_RANGE, 6)
            m.dof_damping[_ARM] = self._damping0[_ARM] * rng.uniform(*DAMPING_RANGE, 6)
        else:
            m.body_mass[:] = self._mass0
            m.body_inertia[:] = self._inertia0
            m.dof_frictionloss[:] = self._friction0
            m.dof_damping[:] = self._damping0
        self._set_device(*_LOCKED)
        d.qpos[_ARM] = q
        d.ctrl[_ARM] = q
        a = strut.yaw - np.pi / 2
        d.mocap_pos[0] = [strut.x, strut.y, TABLE_Z]
        d.mocap_quat[0] = [np.cos(a / 2), 0.0, 0.0, np.sin(a / 2)]
        self.place_strut(strut)
        self.clock = 0.0

    def place_strut(self, pose: StrutPose, height: float | None = None) -> None:
        """Put the strut at `pose` (its axis at `height`, default resting on the table), at
        rest."""
        mj, d = self._mj, self.data
        a = pose.yaw - np.pi / 2
        qz = np.array([np.cos(a / 2), 0.0, 0.0, np.sin(a / 2)])
        qx = np.array([np.cos(-np.pi / 4), np.sin(-np.pi / 4), 0.0, 0.0])
        quat = np.empty(4)
        mj.mju_mulQuat(quat, qz, qx)
        j = self._strut_qpos
        z = TABLE_Z + STRUT_RADIUS if height is None else height
        d.qpos[j:j + 3] = [pose.x, pose.y, z]
        d.qpos[j + 3:j + 7] = quat
        d.qvel[self._strut_dof:self._strut_dof + 6] = 0.0
        mj.mj_forward(self.model, d)

    # -- what the cell can be asked ---------------------------------------

    @property
    def q(self) -> np.ndarray:
        """The arm's joint angles."""
        return self.data.qpos[_ARM].copy()

    def tcp(self) -> np.ndarray:
        """The TCP's pose in the world (4x4)."""
        T = np.eye(4)
        T[:3, :3] = self.data.site_xmat[self._tcp].reshape(3, 3)
        T[:3, 3] = self.data.site_xpos[self._tcp]
        return T

    def strut(self) -> tuple[np.ndarray, np.ndarray]:
        """The strut's centre and axis (unit vector) in the world."""
        d, j = self.data, self._strut_qpos
        R = np.empty(9)
        self._mj.mju_quat2Mat(R, d.qpos[j + 3:j + 7])
        return d.qpos[j:j + 3].copy(), R.reshape(3, 3)[:, 2].copy()

    def strut_resting(self) -> bool:
        """True when the strut lies on the table, still."""
        centre, axis = self.strut()
        v = self.data.qvel[self._strut_dof:self._strut_dof + 6]
        return bool(centre[2] < TABLE_Z + STRUT_RADIUS + 0.005 and abs(axis[2]) < 0.05
                    and np.abs(v).max() < 0.05)

    def fingers_touch_strut(self) -> bool:
        """True when both fingers are in contact with the strut."""
        d = self.data
        seen = set()
        for i in range(d.ncon):
            c = d.contact[i]
            pair = {int(c.geom1), int(c.geom2)}
            if self._strut_geom in pair:
                seen |= pair & set(self._fingers)
        return len(seen) == 2

    # -- control ----------------------------------------------------------

    def _set_device(self, kxy: float, kz: float, cxy: float, cz: float) -> None:
        m = self.model
        cx, cy, cz_ = self._device_joints
        for j, k in ((cx, kxy), (cy, kxy), (cz_, kz)):
            m.jnt_stiffness[j] = k
        for dof, c in zip(self._device_dofs, (cxy, cxy, cz), strict=True):
            m.dof_damping[dof] = c
        # the rest length that carries the gripper's weight when the tool points down
        m.qpos_spring[self._device_qpos[2]] = -self._gripper_weight / kz

    def _gains(self, kp: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
        kp_ = np.asarray(kp, dtype=np.float64)
        kv = 2.0 * np.sqrt(kp_ * _INERTIA)
        m = self.model
        m.actuator_gainprm[_ARM, 0] = kp_
        m.actuator_biasprm[_ARM, 1] = -kp_
        m.actuator_biasprm[_ARM, 2] = -kv
        return kp_, kv

    def _feedforward(self, qd: np.ndarray, vd: np.ndarray, ad: np.ndarray, kind: str,
                     every: int = 10) -> np.ndarray:
        """Feed-forward torques along a path, from the nominal model every `every` steps
        (interpolated in between)."""
        mj, nm, nd = self._mj, self.nominal, self.nominal_data
        n = len(qd)
        idx = np.arange(0, n, every)
        if idx[-1] != n - 1:
            idx = np.append(idx, n - 1)
        out = np.empty((len(idx), 6))
        full = kind == "computed_torque"
        nd.qpos[:] = self.data.qpos
        for r, i in enumerate(idx):
            nd.qpos[_ARM] = qd[i]
            nd.qvel[:] = 0.0
            nd.qacc[:] = 0.0
            if full:
                nd.qvel[_ARM] = vd[i]
                nd.qacc[_ARM] = ad[i]
            mj.mj_inverse(nm, nd)
            out[r] = nd.qfrc_inverse[_ARM]
        steps = np.arange(n)
        ff = np.column_stack([np.interp(steps, idx, out[:, j]) for j in range(6)])
        if full:
            ff += self._friction0[_ARM] * np.tanh(vd / 0.02)
        return ff

    def _track(self, qd: np.ndarray, vd: np.ndarray, ff: np.ndarray, kp: tuple[float, ...],
               dt: float, fingers: np.ndarray | None = None, substeps: int = 1) -> float:
        """Follow the path: the servo targets of row i hold for `substeps` physics steps of
        `dt / substeps`; the energy spent by the arm's joints (J, sampled once per row)."""
        mj, m, d = self._mj, self.model, self.data
        m.opt.timestep = dt / substeps
        kp_, kv = self._gains(kp)
        # the feed-forward rides in the servo's target: kp (ctrl - q) - kv qdot is then
        # kp (q_d - q) + kv (qdot_d - qdot) + ff, limited by the actuator's force range
        ctrl = qd + (kv / kp_) * vd + ff / kp_
        if fingers is not None:
            ctrl = np.hstack([ctrl, fingers])
        n = ctrl.shape[1]
        power = 0.0
        for i in range(len(qd)):
            d.ctrl[:n] = ctrl[i]
            mj.mj_step(m, d, substeps)
            if i % 8 == 0:
                power += float(np.abs(d.qfrc_actuator[_ARM] @ d.qvel[_ARM]))
        self.clock += len(qd) * dt
        return power * 8 * dt

    def move(self, target: np.ndarray, setting: MoveSetting) -> MoveResult:
        """Follow the minimum-jerk path from here to joint angles `target`."""
        mj, m = self._mj, self.model
        dt = _MOVE_DT
        q0 = self.q
        qd, vd, ad = min_jerk(q0, target, setting.duration, dt)
        ff = self._feedforward(qd, vd, ad, setting.feedforward)
        resting = self.strut_resting()
        j = self._strut_qpos
        kept = self.data.qpos[j:j + 7].copy()
        if resting:   # nothing touches anything while the arm moves above the table
            m.opt.disableflags |= int(mj.mjtDisableBit.mjDSBL_CONTACT)
        try:
            energy = self._track(qd, vd, ff, setting.kp, dt)
        finally:
            m.opt.disableflags &= ~int(mj.mjtDisableBit.mjDSBL_CONTACT)
            if resting:   # the strut lay still meanwhile
                self.data.qpos[j:j + 7] = kept
                self._settle_strut()
        mj.mj_forward(m, self.data)
        goal = kinematics.forward(target, TOOL)
        here = np.linalg.inv(BASE) @ self.tcp()
        dp = float(np.linalg.norm(here[:3, 3] - goal[:3, 3]))
        R = goal[:3, :3].T @ here[:3, :3]
        angle = float(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))
        return MoveResult(dp, angle, setting.duration, energy)

    def _settle_strut(self) -> None:
        d, j = self.data, self._strut_dof
        d.qvel[j:j + 6] = 0.0

    def grasp(self, estimate: StrutPose, setting: GraspSetting) -> GraspResult:
        """Approach the grasp pose over `estimate`, close, lift and hold."""
        mj = self._mj
        dt = _GRASP_DT * _GRASP_SUBSTEPS
        self._set_device(setting.stiffness_xy, setting.stiffness_z, setting.damping_xy,
                         setting.damping_z)
        q0 = self.q
        here_yaw = tool_yaw(kinematics.forward(q0, TOOL))
        qg, ok = kinematics.inverse(tcp_frame(estimate, 0.0, here_yaw), q0, TOOL)
        ql, ok2 = kinematics.inverse(tcp_frame(estimate, _LIFT, here_yaw), qg, TOOL)
        if not (ok and ok2):
            self._set_device(*_LOCKED)
            return GraspResult(0.0, 0.0, False, 0.0, 0.0, reached=False)
        energy = 0.0
        self.data.ctrl[6:8] = 0.0
        qd, vd, ad = min_jerk(q0, qg, setting.approach, dt)
        energy += self._track(qd, vd, self._feedforward(qd, vd, ad, "computed_torque"),
                              _GRASP_KP, dt, substeps=_GRASP_SUBSTEPS)
        n = max(1, round(setting.close / dt))
        still = np.repeat(qg[None], n, axis=0)
        zero = np.zeros_like(still)
        fingers = np.minimum(1.0, np.arange(1, n + 1) / (0.6 * n))[:, None] \
            * np.array([_FINGER_CLOSED, _FINGER_CLOSED])
        energy += self._track(still, zero, self._feedforward(still, zero, zero, "gravity"),
                              _GRASP_KP, dt, fingers, substeps=_GRASP_SUBSTEPS)
        qd, vd, ad = min_jerk(qg, ql, setting.lift, dt)
        energy += self._track(qd, vd, self._feedforward(qd, vd, ad, "computed_torque"),
                              _GRASP_KP, dt, substeps=_GRASP_SUBSTEPS)
        n = max(1, round(setting.hold / dt))
        still = np.repeat(ql[None], n, axis=0)
        zero = np.zeros_like(still)
        energy += self._track(still, zero, self._feedforward(still, zero, zero, "gravity"),
                              _GRASP_KP, dt, substeps=_GRASP_SUBSTEPS)
        mj.mj_forward(self.model, self.data)
        centre, axis = self.strut()
        held = self.fingers_touch_strut()
        self._set_device(*_LOCKED)
        return GraspResult(float(centre[2] - TABLE_Z - STRUT_RADIUS),
                           float(np.arcsin(min(1.0, abs(float(axis[2]))))), held,
                           setting.duration, energy)

    def release(self) -> None:
        """Open the gripper (a new grasp starts open)."""
        self.data.ctrl[6:8] = 0.0
