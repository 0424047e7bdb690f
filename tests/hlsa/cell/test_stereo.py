"""The camera model and the two stereo algorithms."""

from __future__ import annotations

import numpy as np
import pytest
from hlsa.cell.camera import (
    BAND,
    CAP,
    DETECTORS,
    LIGHTING,
    Detections,
    StereoRig,
    detect,
    marker_points,
)
from hlsa.cell.scene import NOMINAL, TABLE_Z, StrutPose
from hlsa.cell.stereo import least_squares, meets_spec, robust, triangulate

RIG = StereoRig.default()
TRUTH = StrutPose(NOMINAL.x + 0.03, NOMINAL.y - 0.02, NOMINAL.yaw + 0.1)


def _exact() -> Detections:
    pts, kinds = marker_points(TRUTH)
    return Detections(RIG.left.project(pts), kinds, RIG.right.project(pts), kinds)


def test_the_rig_is_the_papers() -> None:
    assert RIG.baseline == 0.5
    assert RIG.left.position[2] - TABLE_Z == pytest.approx(2.0)   # 2 m above the table
    assert RIG.right.position[2] == RIG.left.position[2]


def test_triangulation_of_exact_pixels_gives_the_points_back() -> None:
    pts, _ = marker_points(TRUTH)
    got = triangulate(RIG, RIG.left.project(pts), RIG.right.project(pts))
    assert np.allclose(got, pts, atol=1e-9)


def test_both_algorithms_are_exact_on_exact_detections() -> None:
    for alg in (least_squares, robust):
        est = alg(RIG, _exact(), NOMINAL, np.random.default_rng(0))
        assert est is not None
        e = est.error(TRUTH)
        assert e.perpendicular < 1e-6 and abs(e.height) < 1e-6 and e.yaw < 1e-6


def test_a_missed_cap_leaves_least_squares_without_a_pose_but_not_the_robust_one() -> None:
    seen = _exact()
    keep = np.arange(len(seen.left_kind)) != 0            # the first cap, left image
    miss = Detections(seen.left[keep], seen.left_kind[keep], seen.right, seen.right_kind)
    assert least_squares(RIG, miss, NOMINAL) is None
    assert meets_spec(robust(RIG, miss, NOMINAL, np.random.default_rng(0)), TRUTH)


def test_a_spot_taken_for_a_cap_ruins_least_squares_and_not_the_robust_one() -> None:
    seen = _exact()
    caps = np.flatnonzero(seen.left_kind == CAP)
    keep = np.arange(len(seen.left_kind)) != caps[0]      # a cap missed in the left image,
    spot = seen.left[caps[0]] + np.array([30.0, 1.0])     # and a spot 30 px from it
    bad = Detections(np.vstack([seen.left[keep], spot]), np.append(seen.left_kind[keep], CAP),
                     seen.right, seen.right_kind)
    est = least_squares(RIG, bad, NOMINAL)
    assert est is not None and not meets_spec(est, TRUTH)
    assert meets_spec(robust(RIG, bad, NOMINAL, np.random.default_rng(0)), TRUTH)
    assert BAND in bad.left_kind


def test_the_dark_hurts_the_plain_algorithm_more_than_the_robust_one() -> None:
    rng = np.random.default_rng(11)
    rates = {}
    for state in ("lights_on", "lights_off"):
        for name, alg, det in (("a31", least_squares, "caps"), ("a32", robust,
                                                              "markers_reduced")):
            ok = sum(meets_spec(alg(RIG, detect(RIG, TRUTH, LIGHTING[state], DETECTORS[det],
                                                rng), NOMINAL, rng), TRUTH)
                     for _ in range(300))
            rates[state, name] = ok / 300
    assert rates["lights_on", "a31"] > rates["lights_on", "a32"] > 0.8
    assert rates["lights_off", "a32"] > rates["lights_off", "a31"] + 0.1
    assert rates["lights_off", "a31"] < 0.5
