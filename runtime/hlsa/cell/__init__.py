"""The paper's strut cell, simulated with MuJoCo: reliabilities that come from physics.

A PUMA 560 (standard DH kinematics, Armstrong's dynamics) with a gripper and a
compliance device, a table, a strut in its cradle, a stereo pair 2 m above the
table with a 0.5 m baseline, and the lights (the states `lights_on` and
`lights_off`). Its algorithms are the paper's primitive actions a11 ... a51:
two stereo algorithms (e3), a trajectory planner (e4), two moves (e1), four
compliant grasps (e2) and a hard one (e5); whether each succeeds is decided by
the geometry, the noise and the physics (see `hlsa.cell.cell`).

* `--backend cell` (`hlsa.cell.backend`): one cell as an environment;
* `CellBatch`, `simulate_cell` (`hlsa.cell.batch`): many cells in worker
  processes for `hlsa.simulate`;
* `hlsa.cell.gym_env`: the same cell as a Gymnasium environment
  (`hlsa/StrutCell-v0`);
* `calibrate` (`hlsa.cell.calibration`, any backend): measured reliabilities
  with confidence intervals, written as a scenario file.

Importing this package needs numpy only; MuJoCo (`pip install 'grammarc[cell]'`)
is imported when a cell is made.
"""

from .calibration import Calibration, calibrate

__all__ = ["Calibration", "calibrate"]
