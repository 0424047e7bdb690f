"""Pictures of the cell for docs/cell.md: the cell from the side, and the left camera's view
with the lights on and off (what the rendered camera mode's pipeline sees).

    MUJOCO_GL=osmesa python benchmarks/cell/pictures.py     # docs/images/cell_*.png

Needs an OpenGL platform (on a headless Debian: the libosmesa6 package).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from celllib import IMAGES, rel


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--out", type=Path, default=IMAGES)
    args = ap.parse_args(argv)
    from hlsa.cell import kinematics
    from hlsa.cell.cell import StrutCell
    from hlsa.cell.render import overview, stereo_images
    from hlsa.cell.scene import PREGRASP_HEIGHT, SEED, TOOL, tcp_frame
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    cell = StrutCell(perturb=False)
    cell.start(np.random.default_rng(3), "lights_on")
    views = {}
    for lights in ("lights_on", "lights_off"):
        views[lights] = stereo_images(cell.physics, lights, np.random.default_rng(1))
    home = overview(cell.physics)
    q, _ = kinematics.inverse(tcp_frame(cell.truth, PREGRASP_HEIGHT), SEED, TOOL)
    cell.physics.reset(np.random.default_rng(3), q, cell.truth, perturb=False)
    ready = overview(cell.physics)
    fig = Figure(figsize=(12, 6.2), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 3)
    panels = [(home, "the cell, arm at stand-by"), (ready, "above the strut, ready to grasp"),
              (views["lights_on"][0], "left camera, lights on"),
              (views["lights_on"][1], "right camera, lights on"),
              (views["lights_off"][0], "left camera, lights off (gain up, noise)"),
              (views["lights_off"][1], "right camera, lights off")]
    for ax, (img, title) in zip(axes.ravel(), panels, strict=True):
        ax.axis("off")
        ax.imshow(img)
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    args.out.mkdir(parents=True, exist_ok=True)
    out = args.out / "cell_views.png"
    fig.savefig(out)
    for r in cell.physics.__dict__.get("_renderers", {}).values():
        r.close()
    print(f"wrote {rel(out)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
