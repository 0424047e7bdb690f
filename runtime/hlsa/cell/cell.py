"""The strut cell's episodes: what each primitive action does, and when it succeeds.

An episode is one attempt at Grab-Strut. It starts (`StrutCell.start`) with
the arm at its stand-by configuration, the gripper open and the strut lying
somewhere near its nominal place: its true position is the nominal one plus
a Gaussian deviation (`PLACEMENT`), which is all the cell knows without
looking (the *rough prior* estimate is the nominal pose). The true cell's
dynamics are drawn anew (see `physics`). Then every primitive action the
machine asks for acts on the cell, in whatever order it asks:

* a31, a32 (e3, locate): one stereo exposure and its algorithm (`stereo`);
  success: the returned pose meets `stereo.SPEC`.
* a41 (e4, plan): a minimum-jerk joint path from here to above the estimated
  strut; success: that pose is reachable within the joint limits and the
  path stays clear of the table.
* a11, a12 (e1, move): follow the planned path, in 5.5 s with computed torque
  or in 4.4 s with PD and gravity feed-forward; success: the TCP ends within
  `MOVE_TOLERANCE` of the planned end.
* a21..a24 (e2, grasp with compliance): approach, close, lift and hold with
  one compliance setting; success: the strut is lifted and held (`physics`).
* a51 (e5, grasp hard): the same with the compliance device locked, slowly.

Outcomes depend on what came before by themselves: a grasp aims at the
current estimate, so after a locate that met its specification it starts
from a pose a few millimetres off, from the rough prior centimetres off, and
after a locate that returned a wrong pose from that. A move without a plan, or
a grasp with the arm far from the estimated strut, fails at once.

Costs: every action takes a fixed time of the cell's clock (the move's
duration, the grasp's approach, close, lift and hold, the stereo exposure and
processing), chosen so that the time divided by `COST_UNIT` (10 s) is the
cost of the paper's Table 1; `Outcome.cost` is that quotient, `Outcome.energy`
the work of the arm's joints.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import kinematics
from .camera import DETECTORS, LIGHTING, StereoRig, detect
from .physics import CellPhysics, GraspSetting, MoveSetting, min_jerk
from .scene import (
    BASE,
    HOME,
    NOMINAL,
    PREGRASP_HEIGHT,
    SEED,
    TABLE_Z,
    TOOL,
    StrutPose,
    tcp_frame,
    tool_yaw,
)
from .stereo import ALGORITHMS, meets_spec

__all__ = ["ACTIONS", "COST_UNIT", "GRASPS", "LOCATE_SECONDS", "MOVES", "MOVE_TOLERANCE",
           "PLACEMENT", "PRIMITIVE", "STATES", "Outcome", "StrutCell"]

#: Seconds of the cell's clock per unit of cost.
COST_UNIT = 10.0
#: The lights: the cell's two states.
STATES = ("lights_on", "lights_off")
#: Standard deviations of the strut's true place around the nominal one: across its axis
#: (world x), along it (world y), and of its yaw (m, m, rad).
PLACEMENT = (0.075, 0.04, np.deg2rad(6.0))
#: A move succeeds when the TCP ends this close to the planned end (m, rad).
MOVE_TOLERANCE = (0.005, np.deg2rad(1.0))
#: How long a stereo exposure and its processing take (s).
LOCATE_SECONDS = 3.5

MOVES: dict[str, MoveSetting] = {
    "a11": MoveSetting(duration=5.5, kp=(6000.0, 12000.0, 5000.0, 400.0, 400.0, 300.0),
                       feedforward="computed_torque"),
    "a12": MoveSetting(duration=4.4, kp=(3000.0, 6000.0, 2500.0, 200.0, 200.0, 150.0),
                       feedforward="gravity"),
}
#: The compliance settings (device stiffness across / along the tool axis in N/m, damping
#: in N s/m) and approach times. Only a22 is soft across and stiff along the tool, as a
#: remote centre compliance is: a finger landing on the strut then slides off its side;
#: the others let the finger ride up onto the strut (soft along) or do not yield (stiff
#: across), so they catch the strut from a shorter distance (see docs/cell.md).
GRASPS: dict[str, GraspSetting] = {
    "a21": GraspSetting(1500.0, 500.0, 10.0, 12.0, approach=0.8),
    "a22": GraspSetting(500.0, 20000.0, 10.0, 12.0, approach=0.4),
    "a23": GraspSetting(500.0, 500.0, 60.0, 72.0, approach=0.6),
    "a24": GraspSetting(5000.0, 500.0, 10.0, 12.0, approach=1.2),
    "a51": GraspSetting(20000.0, 20000.0, 200.0, 200.0, approach=2.0),
}
#: The primitive task of every action the cell implements.
PRIMITIVE: dict[str, str] = {"a11": "e1", "a12": "e1", "a21": "e2", "a22": "e2", "a23": "e2",
                             "a24": "e2", "a31": "e3", "a32": "e3", "a41": "e4", "a51": "e5"}
ACTIONS: tuple[str, ...] = tuple(PRIMITIVE)
#: Tolerances of "the arm is at the object" before a grasp (m, across and along z).
_NEAR = (0.03, 0.04)
_LIFTED = 0.07
_LEVEL = np.deg2rad(15.0)


@dataclass(frozen=True)
class Outcome:
    """What one primitive action did."""

    success: bool
    seconds: float
    energy: float = 0.0
    detail: dict[str, Any] = field(default_factory=dict)

    @property
    def cost(self) -> float:
        """The action's cost: its time in units of `COST_UNIT`."""
        return self.seconds / COST_UNIT


class StrutCell:
    """One simulated cell, episode after episode (the episode's randomness is given)."""

    def __init__(self, camera: str = "geometric", perturb: bool = True) -> None:
        if camera not in ("geometric", "rendered"):
            raise ValueError(f"camera must be 'geometric' or 'rendered', not {camera!r}")
        self.physics = CellPhysics()
        self.rig = StereoRig.default()
        self.camera = camera
        self.perturb = perturb
        self._renderer: Any = None
        self.lights = STATES[0]
        self.truth = NOMINAL
        self.estimate = NOMINAL
        self.plan: np.ndarray | None = None
        self.clock = 0.0
        self.rng = np.random.default_rng(0)

    def start(self, rng: np.random.Generator, lights: str) -> None:
        """A new episode: the strut placed anew, the arm at home, the prior estimate."""
        if lights not in STATES:
            raise ValueError(f"lights must be one of {STATES}, not {lights!r}")
        self.rng = rng
        self.lights = lights
        sx, sy, syaw = PLACEMENT
        dev = rng.standard_normal(3)
        dev = np.clip(dev, -2.5, 2.5)       # keep the strut on the table and in reach
        self.truth = StrutPose(NOMINAL.x + sx * dev[0], NOMINAL.y + sy * dev[1],
                               NOMINAL.yaw + syaw * dev[2])
        self.estimate = NOMINAL
        self.plan = None
        self.clock = 0.0
        self.physics.reset(rng, HOME, self.truth, self.perturb)

    def execute(self, action: str) -> Outcome:
        """Run one primitive action of the cell."""
        kind = PRIMITIVE.get(action)
        if kind is None:
            raise KeyError(action)
        if kind == "e3":
            out = self._locate(action)
        elif kind == "e4":
            out = self._plan()
        elif kind == "e1":
            out = self._move(action)
        else:
            out = self._grasp(action)
        self.clock += out.seconds
        return out

    # -- the primitive tasks ----------------------------------------------

    def _locate(self, action: str) -> Outcome:
        algorithm, detector = ALGORITHMS[action]
        if self.camera == "rendered":
            from .render import rendered_detections

            seen = rendered_detections(self, DETECTORS[detector])
        else:
            seen = detect(self.rig, self.true_pose(), LIGHTING[self.lights], DETECTORS[detector],
                          self.rng)
        estimate = algorithm(self.rig, seen, self.estimate, self.rng)
        ok = meets_spec(estimate, self.true_pose())
        if estimate is not None:
            self.estimate = estimate
        detail: dict[str, Any] = {"pose": None if estimate is None else
                                  [estimate.x, estimate.y, estimate.yaw, estimate.z]}
        return Outcome(ok, LOCATE_SECONDS, 0.0, detail)

    def true_pose(self) -> StrutPose:
        """Where the strut really is now (it may have been pushed or dropped)."""
        centre, axis = self.physics.strut()
        return StrutPose(float(centre[0]), float(centre[1]), float(np.arctan2(axis[1], axis[0])),
                         float(centre[2]))

    def _plan(self) -> Outcome:
        q0 = self.physics.q
        here_yaw = tool_yaw(kinematics.forward(q0, TOOL))
        target = tcp_frame(self.estimate, PREGRASP_HEIGHT, here_yaw)
        q1, ok = kinematics.inverse(target, SEED, TOOL)
        if ok:
            # the path's TCP must stay above the table (sampled along the path)
            path = min_jerk(q0, q1, 1.0, 0.125)[0]
            lowest = min(float((BASE @ kinematics.forward(q, TOOL))[2, 3]) for q in path)
            ok = lowest > TABLE_Z + 0.05
        self.plan = q1 if ok else None
        return Outcome(ok, 0.0)

    def _move(self, action: str) -> Outcome:
        if self.plan is None:
            return Outcome(False, 0.0, detail={"why": "no plan"})
        res = self.physics.move(self.plan, MOVES[action])
        pos, ang = MOVE_TOLERANCE
        ok = res.position_error <= pos and res.angle_error <= ang
        return Outcome(ok, res.seconds, res.energy,
                       {"position_error": res.position_error, "angle_error": res.angle_error})

    def _grasp(self, action: str) -> Outcome:
        setting = GRASPS[action]
        here = self.physics.tcp()
        want = np.array([self.estimate.x, self.estimate.y, self.estimate.z + PREGRASP_HEIGHT])
        across = float(np.linalg.norm(here[:2, 3] - want[:2]))
        if across > _NEAR[0] or abs(float(here[2, 3] - want[2])) > _NEAR[1]:
            return Outcome(False, 0.0, detail={"why": "the arm is not at the object"})
        self.physics.release()
        res = self.physics.grasp(self.estimate, setting)
        if not res.reached:
            return Outcome(False, 0.0, detail={"why": "no joint solution for the grasp"})
        ok = res.lifted >= _LIFTED and res.tilt <= _LEVEL and res.held
        # the next plan starts from where the arm is now
        self.plan = None
        return Outcome(ok, res.seconds, res.energy,
                       {"lifted": res.lifted, "tilt": res.tilt, "held": res.held})
