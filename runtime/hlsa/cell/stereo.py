"""The two stereo algorithms of primitive task e3 (locate object), and their specification.

* `a31`, **end-point stereo by least squares**: the two caps in each image,
  matched left to right by their order along the rows, each pair
  triangulated by linear least squares (DLT); the strut's axis joins the two
  points. Precise when it sees what it expects; nothing guards it against a
  spot taken for a cap (with more than two candidates it keeps the pair whose
  image length is nearest the strut's) or against a missed cap (then it
  gives no pose at all).
* `a32`, **robust line stereo**: every marker (caps and bands) on images
  reduced 2.2 times (which removes most spot noise), candidate matches of
  the same kind on the same row (the rectified pair's epipolar constraint)
  within the table's disparity range, all triangulated; a RANSAC line
  through the 3-D points rejects the outliers, a least-squares fit through
  its inliers gives the axis. It needs three inliers, copes with misses and
  spots, and is less precise.

A located pose *meets the specification* (the action succeeds) when it is
within `SPEC` of the true pose across the axis, in height and in yaw. What
follows in the episode uses the pose the algorithm returned, whether it met
the specification or not; an algorithm that returns nothing leaves the
earlier estimate (the rough prior) in place.

>>> from hlsa.cell.camera import DETECTORS, LIGHTING, StereoRig, detect
>>> from hlsa.cell.scene import NOMINAL
>>> rng = np.random.default_rng(0)
>>> rig = StereoRig.default()
>>> seen = detect(rig, NOMINAL, LIGHTING["lights_on"], DETECTORS["caps"], rng)
>>> est = least_squares(rig, seen, NOMINAL)
>>> meets_spec(est, NOMINAL)
True
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .camera import CAP, Detections, StereoRig
from .scene import STRUT_LENGTH, STRUT_RADIUS, TABLE_Z, StrutPose

__all__ = ["ALGORITHMS", "SPEC", "Spec", "least_squares", "meets_spec", "robust",
           "triangulate"]


@dataclass(frozen=True)
class Spec:
    """The tolerances of a located pose."""

    perpendicular: float = 0.006   # m, across the axis
    height: float = 0.008          # m
    yaw: float = np.deg2rad(2.5)   # rad


SPEC = Spec()


def meets_spec(estimate: StrutPose | None, truth: StrutPose, spec: Spec = SPEC) -> bool:
    """True when `estimate` exists and is within `spec` of `truth`."""
    if estimate is None:
        return False
    e = estimate.error(truth)
    return bool(e.perpendicular <= spec.perpendicular and abs(e.height) <= spec.height
                and e.yaw <= spec.yaw)


def triangulate(rig: StereoRig, left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """[n, 3] world points of n left/right pixel pairs, by linear least squares (DLT)."""
    P, Q = rig.left.matrix(), rig.right.matrix()
    n = len(left)
    A = np.empty((n, 4, 4))
    A[:, 0] = left[:, :1] * P[2] - P[0]
    A[:, 1] = left[:, 1:2] * P[2] - P[1]
    A[:, 2] = right[:, :1] * Q[2] - Q[0]
    A[:, 3] = right[:, 1:2] * Q[2] - Q[1]
    X = np.linalg.svd(A)[2][:, -1, :]
    return X[:, :3] / X[:, 3:]


def _pose(a: np.ndarray, b: np.ndarray, z: float) -> StrutPose:
    mid = (a + b) / 2.0
    d = b - a
    return StrutPose(float(mid[0]), float(mid[1]), float(np.arctan2(d[1], d[0])), float(z))


def _cap_pair(uv: np.ndarray, length: float) -> np.ndarray | None:
    """The two cap candidates of one image, in row order: the pair whose distance is nearest
    `length` pixels when there are more than two."""
    if len(uv) < 2:
        return None
    if len(uv) > 2:
        i, j = np.triu_indices(len(uv), 1)
        k = int(np.argmin(np.abs(np.linalg.norm(uv[i] - uv[j], axis=1) - length)))
        uv = uv[[i[k], j[k]]]
    return uv[np.argsort(uv[:, 1])]


def least_squares(rig: StereoRig, seen: Detections, prior: StrutPose,
                  rng: np.random.Generator | None = None) -> StrutPose | None:
    """a31: the pose from the two caps, or None when either image lacks two."""
    depth = rig.left.position[2] - prior.z - STRUT_RADIUS
    length = rig.left.focal * (STRUT_LENGTH - 0.016) / depth
    pl = _cap_pair(seen.left[seen.left_kind == CAP], length)
    pr = _cap_pair(seen.right[seen.right_kind == CAP], length)
    if pl is None or pr is None:
        return None
    a, b = triangulate(rig, pl, pr)
    return _pose(a, b, (a[2] + b[2]) / 2.0 - STRUT_RADIUS)


#: The disparities (px) of points 1.9 to 2.05 m below the cameras (the table's region).
def _disparity_range(rig: StereoRig) -> tuple[float, float]:
    fb = rig.left.focal * rig.baseline
    top = rig.left.position[2] - TABLE_Z
    return fb / (top + 0.05), fb / (top - 0.10)


def robust(rig: StereoRig, seen: Detections, prior: StrutPose,
           rng: np.random.Generator | None = None, *, row_tolerance: float = 8.0,
           inlier: float = 0.04, iterations: int = 40, min_inliers: int = 3) -> StrutPose | None:
    """a32: the pose from a RANSAC line through every matched marker, or None."""
    rng = np.random.default_rng(0) if rng is None else rng
    lo, hi = _disparity_range(rig)
    dv = seen.left[:, None, 1] - seen.right[None, :, 1]
    disp = seen.left[:, None, 0] - seen.right[None, :, 0]
    same = seen.left_kind[:, None] == seen.right_kind[None, :]
    ok = same & (np.abs(dv) <= row_tolerance) & (disp >= lo) & (disp <= hi)
    i, j = np.nonzero(ok)
    if len(i) < min_inliers:
        return None
    X = triangulate(rig, seen.left[i], seen.right[j])
    # every hypothesis at once: lines through random pairs of points
    a = rng.integers(0, len(X), iterations)
    b = (a + rng.integers(1, len(X), iterations)) % len(X)
    d = X[b] - X[a]
    n = np.linalg.norm(d, axis=1)
    keep = n >= 0.04
    if not keep.any():
        return None
    a, d = a[keep], d[keep] / n[keep, None]
    rel = X[None, :, :] - X[a][:, None, :]                     # [h, n, 3]
    along = np.einsum("hnk,hk->hn", rel, d)
    dist = np.linalg.norm(rel - along[:, :, None] * d[:, None, :], axis=2)
    centre = np.median(along, axis=1, keepdims=True)
    inl = (dist <= inlier) & (np.abs(along - centre) <= STRUT_LENGTH * 0.6)
    best = inl[int(np.argmax(inl.sum(axis=1)))]
    if best.sum() < min_inliers:
        return None
    P = X[best]
    c = P.mean(axis=0)
    d = np.linalg.svd(P - c)[2][0]
    t = (P - c) @ d
    a, b = c + t.min() * d, c + t.max() * d
    return _pose(a, b, float(c[2]) - STRUT_RADIUS)


Algorithm = Callable[[StereoRig, Detections, StrutPose, "np.random.Generator | None"],
                     "StrutPose | None"]
#: The stereo algorithm of each e3 action, and the detector it works on.
ALGORITHMS: dict[str, tuple[Algorithm, str]] = {
    "a31": (least_squares, "caps"),
    "a32": (robust, "markers_reduced"),
}
