"""The rendered camera mode: MuJoCo images of the stereo pair and a small vision pipeline.

With `camera="rendered"` a locate renders the left and right cameras
(320 x 240, offscreen), and finds the markers in the images instead of
drawing them from the geometric model: the picture is exposed for the light
(with the lights off only a dim emergency light is on, and the camera's gain
amplifies its noise), sensor noise and salt noise (isolated bright pixels,
the paper's spot noise) are added, and the red caps and blue bands are
segmented by colour (a channel standing out of the other two by more than
four times the image's noise, within the table's region); every connected
blob of at least `MIN_BLOB` pixels is a detection at its centroid (scaled to
the 640 x 480 pixels of `camera`'s model). The reduced detector of a32 works
on the image averaged 2 x 2 first.
What the stereo algorithms do with the detections is the same in both modes.

Needs an OpenGL platform: on a headless machine OSMesa (Debian's
`libosmesa6`) with `MUJOCO_GL=osmesa` set before MuJoCo is imported; about
0.17 s per frame on a 2-core machine. Nothing else in the cell needs it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .camera import BAND, CAP, Detections, Detector

__all__ = ["MIN_BLOB", "NOISE", "blobs", "overview", "rendered_detections", "stereo_images"]

#: Smallest blob (pixels) taken for a marker.
MIN_BLOB = 2
#: Per state: Gaussian sensor noise (grey levels) and the fraction of salt pixels.
NOISE = {"lights_on": (3.0, 0.0002), "lights_off": (18.0, 0.004)}
_SIZE = (240, 320)
_CONTRAST = 45.0        # grey levels by which a marker's colour channel stands out
_SCALE = 2.0            # rendered pixels to the geometric model's 640 x 480


def _renderer(physics: Any, height: int, width: int) -> Any:
    """One renderer per physics object and size (they are dear to make)."""
    import mujoco

    cache = physics.__dict__.setdefault("_renderers", {})
    key = (height, width)
    if key not in cache:
        try:
            cache[key] = mujoco.Renderer(physics.model, height, width)
        except Exception as exc:
            raise RuntimeError(f"the rendered camera needs an OpenGL platform (on a headless "
                               f"machine: the OSMesa library and MUJOCO_GL=osmesa): "
                               f"{type(exc).__name__}: {exc}") from exc
    return cache[key]


def _lights(physics: Any, on: bool) -> None:
    """Switch the ceiling light (the emergency light stays on)."""
    import mujoco

    i = mujoco.mj_name2id(physics.model, mujoco.mjtObj.mjOBJ_LIGHT, "ceiling")
    physics.model.light_active[i] = on


def stereo_images(physics: Any, lights: str, rng: np.random.Generator | None = None,
                  noise: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The left and right images (uint8, 240 x 320 x 3) under `lights`, exposed and noisy."""
    r = _renderer(physics, *_SIZE)
    _lights(physics, lights == "lights_on")
    out = []
    for cam in ("left", "right"):
        r.update_scene(physics.data, camera=cam)
        img = r.render().astype(np.float64)
        if noise:
            rng = np.random.default_rng(0) if rng is None else rng
            sigma, salt = NOISE.get(lights, NOISE["lights_on"])
            # automatic exposure: the picture's mean brought towards a fixed level, with at
            # most 3 times the gain (which amplifies the sensor's noise as well)
            gain = min(3.0, 70.0 / max(1.0, float(img.mean())))
            img *= gain
            sigma *= gain
            img += rng.normal(0.0, sigma, img.shape)
            hit = rng.random(img.shape[:2]) < salt
            img[hit] = rng.integers(0, 256, (int(hit.sum()), 3))
        out.append(np.clip(img, 0, 255).astype(np.uint8))
    _lights(physics, True)
    return out[0], out[1]


def blobs(mask: np.ndarray, min_size: int = MIN_BLOB) -> np.ndarray:
    """[n, 2] centroids (column, row) of the 4-connected blobs of a boolean image."""
    rows, cols = np.nonzero(mask)
    if rows.size == 0:
        return np.zeros((0, 2))
    index = {(int(r), int(c)): i for i, (r, c) in enumerate(zip(rows, cols, strict=True))}
    label = np.full(rows.size, -1)
    out = []
    for start in range(rows.size):
        if label[start] >= 0:
            continue
        stack, members = [start], []
        label[start] = start
        while stack:
            i = stack.pop()
            members.append(i)
            r, c = int(rows[i]), int(cols[i])
            for nb in ((r + 1, c), (r - 1, c), (r, c + 1), (r, c - 1)):
                j = index.get(nb)
                if j is not None and label[j] < 0:
                    label[j] = start
                    stack.append(j)
        if len(members) >= min_size:
            m = np.array(members)
            out.append((cols[m].mean(), rows[m].mean()))
    return np.array(out, dtype=np.float64).reshape(-1, 2)


def _noise(x: np.ndarray) -> float:
    """The image's noise (grey levels), from the differences of neighbouring pixels."""
    d = np.abs(np.diff(x[..., 1], axis=1))
    return float(np.median(d)) / (0.6745 * np.sqrt(2.0))


def _markers(img: np.ndarray, detector: Detector, window: tuple[np.ndarray, np.ndarray]
             ) -> tuple[np.ndarray, np.ndarray]:
    x = img.astype(np.float64)
    scale = _SCALE
    if detector.scale > 1.0:     # the reduced detector: a 2 x 2 average first
        h, w = x.shape[0] // 2 * 2, x.shape[1] // 2 * 2
        x = x[:h, :w].reshape(h // 2, 2, w // 2, 2, 3).mean(axis=(1, 3))
        scale *= 2.0
    R, G, B = x[..., 0], x[..., 1], x[..., 2]
    # colour contrast (how much one channel stands out of the other two) above the noise
    level = max(_CONTRAST / (2.0 if detector.scale > 1.0 else 1.0), 4.0 * _noise(x))
    red = R - np.maximum(G, B)
    blue = B - np.maximum(R, G)
    # only where the strut can be: the table's region around its nominal place
    rows, cols = np.indices(R.shape)
    u, v = (cols + 0.5) * scale, (rows + 0.5) * scale
    lo, hi = window
    inside = (u >= lo[0]) & (u <= hi[0]) & (v >= lo[1]) & (v <= hi[1])
    least = 1 if detector.scale > 1 else MIN_BLOB
    found, kinds = [], []
    for kind, contrast in ((CAP, red), (BAND, blue)):
        if kind in detector.kinds:
            c = blobs((contrast > level) & inside, least)
            found.append(c)
            kinds.append(np.full(len(c), kind))
    uv = np.vstack(found) if found else np.zeros((0, 2))
    # pixel centres, (i + 0.5) * scale, in the model's 640 x 480 pixels
    return (uv + 0.5) * scale, np.concatenate(kinds) if kinds else np.zeros(0, dtype=int)


def _window(cam: Any) -> tuple[np.ndarray, np.ndarray]:
    """Where the strut's markers can appear: around its nominal place, +-0.25 m, +-0.2 m."""
    from .scene import NOMINAL, STRUT_RADIUS

    corners = np.array([[NOMINAL.x + dx, NOMINAL.y + dy, NOMINAL.z + STRUT_RADIUS]
                        for dx in (-0.25, 0.25) for dy in (-0.25, 0.25)])
    uv = cam.project(corners)
    return uv.min(axis=0), uv.max(axis=0)


def rendered_detections(cell: Any, detector: Detector) -> Detections:
    """What `detector` finds in the rendered stereo pair of `cell` (a `StrutCell`)."""
    left, right = stereo_images(cell.physics, cell.lights, cell.rng)
    luv, lk = _markers(left, detector, _window(cell.rig.left))
    ruv, rk = _markers(right, detector, _window(cell.rig.right))
    return Detections(luv, lk, ruv, rk)


def overview(physics: Any, height: int = 480, width: int = 640) -> np.ndarray:
    """An image of the whole cell from the overview camera."""
    r = _renderer(physics, height, width)
    r.update_scene(physics.data, camera="overview")
    return np.asarray(r.render())
