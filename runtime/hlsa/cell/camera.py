"""The stereo pair and what its feature detectors see: the geometric camera model.

Two pinhole cameras 2 m above the table (the paper's H) and 0.5 m apart along
world x (its B), both looking straight down, 640 x 480 pixels, focal length
1200 pixels: a rectified pair, so a point has the same row in both images and
its depth is `f * B / disparity` (one pixel of disparity is about 7 mm of
depth at the table).

The strut carries two kinds of markers, small patches on its top: red *caps*, one near each
end, and four blue *bands* along its length. A feature detector reports, per
image, the pixel positions of the markers it found with their kind. What it
reports depends on the light (`LIGHTING`) and on the detector itself
(`Detector`): each true marker is found with some probability and with
Gaussian pixel noise; besides, *spot noise* (sensor noise, glints) produces
false detections, a Poisson number of them near the strut, of either kind.
With the lights off every one of these gets worse, as the paper says: more
spot noise, more misses, noisier positions.

>>> rig = StereoRig.default()
>>> from hlsa.cell.scene import NOMINAL
>>> uv = rig.left.project(NOMINAL.points(np.array([0.0]), 0.02))
>>> np.round(uv, 1).tolist()                      # 0.25 m right of the left camera
[[473.1, 240.0]]
>>> round(rig.disparity_depth(300.0), 3)          # 300 px of disparity: 2 m away
2.0
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .scene import NOMINAL, STRUT_LENGTH, STRUT_RADIUS, TABLE_Z, StrutPose

__all__ = [
    "BAND",
    "BAND_OFFSETS",
    "CAP",
    "CAP_OFFSETS",
    "DETECTORS",
    "LIGHTING",
    "Camera",
    "Detections",
    "Detector",
    "Lighting",
    "StereoRig",
    "detect",
    "marker_points",
]

#: The paper's stereo geometry: height above the table and baseline (m).
HEIGHT = 2.0
BASELINE = 0.5
CAP, BAND = 0, 1
#: Where the markers are along the strut's axis (m from its centre); seen on its top.
CAP_OFFSETS = np.array([-(STRUT_LENGTH / 2 - 0.008), STRUT_LENGTH / 2 - 0.008])
BAND_OFFSETS = np.array([-0.10, -0.05, 0.05, 0.10])


@dataclass(frozen=True)
class Camera:
    """A pinhole camera at `position` looking straight down (image right = world +x,
    image down = world -y)."""

    position: np.ndarray
    focal: float = 1200.0
    width: int = 640
    height: int = 480

    @property
    def centre(self) -> tuple[float, float]:
        return (self.width / 2.0, self.height / 2.0)

    def matrix(self) -> np.ndarray:
        """The 3x4 projection matrix K [R | t] (world to homogeneous pixels)."""
        K = np.array([[self.focal, 0.0, self.width / 2.0], [0.0, self.focal, self.height / 2.0],
                      [0.0, 0.0, 1.0]])
        R = np.diag([1.0, -1.0, -1.0])
        return K @ np.hstack([R, (-R @ self.position)[:, None]])

    def project(self, points: np.ndarray) -> np.ndarray:
        """[n, 3] world points to [n, 2] pixels (u, v)."""
        rel = points - self.position
        depth = -rel[:, 2]
        cx, cy = self.centre
        return np.stack([cx + self.focal * rel[:, 0] / depth,
                         cy - self.focal * rel[:, 1] / depth], axis=1)

    def inside(self, uv: np.ndarray) -> np.ndarray:
        """Which pixels fall inside the image."""
        return (uv[:, 0] >= 0) & (uv[:, 0] < self.width) & (uv[:, 1] >= 0) \
            & (uv[:, 1] < self.height)


@dataclass(frozen=True)
class StereoRig:
    """The two cameras."""

    left: Camera
    right: Camera

    @classmethod
    def default(cls, focal: float = 1200.0, width: int = 640, height: int = 480) -> StereoRig:
        """The paper's pair, centred above the strut's nominal place."""
        z = TABLE_Z + HEIGHT
        x, y = NOMINAL.x, NOMINAL.y
        return cls(Camera(np.array([x - BASELINE / 2, y, z]), focal, width, height),
                   Camera(np.array([x + BASELINE / 2, y, z]), focal, width, height))

    @property
    def baseline(self) -> float:
        return float(self.right.position[0] - self.left.position[0])

    def disparity_depth(self, disparity: float) -> float:
        """The depth (m below the cameras) of a point with this disparity (pixels)."""
        return self.left.focal * self.baseline / disparity


@dataclass(frozen=True)
class Lighting:
    """How the light affects a detector: miss rates, pixel noise and spot noise."""

    miss: tuple[float, float]          # probability a true cap / band is not found
    sigma: tuple[float, float]         # pixel noise (px) of a cap / band position
    spots: float                       # mean number of false detections per image


#: The two states of the room.
LIGHTING: dict[str, Lighting] = {
    "lights_on": Lighting(miss=(0.004, 0.02), sigma=(0.35, 0.7), spots=0.05),
    "lights_off": Lighting(miss=(0.25, 0.20), sigma=(0.6, 1.1), spots=2.5),
}


@dataclass(frozen=True)
class Detector:
    """A feature detector: which markers it looks for, at what image scale.

    Working on an image reduced by `scale` suppresses spot noise (a spot
    survives with probability `spot_keep`) and makes misses rarer, at the
    price of `scale` times coarser positions."""

    kinds: tuple[int, ...]
    scale: float = 1.0
    spot_keep: float = 1.0
    miss_factor: float = 1.0


#: The detectors of the two stereo algorithms (see `stereo`).
DETECTORS: dict[str, Detector] = {
    "caps": Detector(kinds=(CAP,)),
    "markers_reduced": Detector(kinds=(CAP, BAND), scale=2.2, spot_keep=0.3, miss_factor=0.6),
}


@dataclass(frozen=True)
class Detections:
    """What a detector found in each image: [n, 2] pixels and [n] kinds, left and right."""

    left: np.ndarray
    left_kind: np.ndarray
    right: np.ndarray
    right_kind: np.ndarray


def marker_points(pose: StrutPose) -> tuple[np.ndarray, np.ndarray]:
    """The markers' world points (on the strut's top) and their kinds."""
    pts = np.vstack([pose.points(CAP_OFFSETS, STRUT_RADIUS), pose.points(BAND_OFFSETS,
                                                                          STRUT_RADIUS)])
    kinds = np.array([CAP] * len(CAP_OFFSETS) + [BAND] * len(BAND_OFFSETS))
    return pts, kinds


def _one_image(cam: Camera, pts: np.ndarray, kinds: np.ndarray, light: Lighting,
               det: Detector, near: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray,
                                                                                   np.ndarray]:
    uv = cam.project(pts)
    want = np.isin(kinds, det.kinds)
    miss = np.array([light.miss[k] for k in kinds]) * det.miss_factor
    found = want & (rng.random(len(kinds)) >= miss) & cam.inside(uv)
    sigma = np.array([light.sigma[k] for k in kinds]) * det.scale
    noisy = uv + rng.standard_normal(uv.shape) * sigma[:, None]
    out_uv, out_kind = noisy[found], kinds[found]
    n_spots = int(rng.poisson(light.spots * det.spot_keep))
    if n_spots:
        lo, hi = near.min(axis=0) - 60.0, near.max(axis=0) + 60.0
        spots = lo + rng.random((n_spots, 2)) * (hi - lo)
        spot_kind = np.array(det.kinds)[rng.integers(0, len(det.kinds), n_spots)]
        out_uv = np.vstack([out_uv, spots])
        out_kind = np.concatenate([out_kind, spot_kind])
    order = rng.permutation(len(out_kind))   # a detector reports in no particular order
    return out_uv[order], out_kind[order]


def detect(rig: StereoRig, truth: StrutPose, lighting: Lighting, detector: Detector,
           rng: np.random.Generator) -> Detections:
    """One stereo exposure of the strut at `truth` under `lighting`, seen by `detector`."""
    pts, kinds = marker_points(truth)
    out = []
    for cam in (rig.left, rig.right):
        near = cam.project(pts)
        out.append(_one_image(cam, pts, kinds, lighting, detector, near, rng))
    return Detections(out[0][0], out[0][1], out[1][0], out[1][1])
