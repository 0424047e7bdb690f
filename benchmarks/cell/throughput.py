"""Episodes per second of the simulated cell, by camera mode, and of 50 cells in parallel.

Measured in one run, side by side:

* one cell (`hlsa.cell.cell.StrutCell`), the paper's two main tasks
  (`a31 a41 a11 a22`, with stereo vision, and `a41 a11 a22`, from the rough
  pose), with the geometric camera model and, when an OpenGL platform is
  there (`MUJOCO_GL=osmesa`), with rendered images;
* `simulate_cell`: 50 replicas learning (the paper's scheme) against 50 cells
  in 1 and in `--jobs` worker processes, for `--episodes` episodes, and the
  time 400 episodes take at that rate (`--full`: run all 400);
* the table-driven simulator on the calibrated scenario (the baseline).

Besides the wall clock it counts CPU time (of this process and of the
workers): on a machine shared with other work the wall clock says how busy
the machine was, the CPU time what the cell costs; 400 episodes on idle cores
would take the CPU time over the processes.

    python benchmarks/cell/throughput.py [--episodes 20] [--jobs 2] [--full]

Writes benchmarks/results/cell_throughput.json. Timings depend on the machine
and its load: compare the rows of one run, not runs.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import sys
import time
from pathlib import Path
from typing import Any

import hlsa
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from celllib import RESULTS, SCENARIO, machine, rel, save_json

TASKS = {"a31 a41 a11 a22": ("a31", "a41", "a11", "a22"), "a41 a11 a22": ("a41", "a11", "a22")}


def _cpu() -> float:
    """CPU seconds of this process and of its finished children (the cell's workers)."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(
        resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def single(camera: str, episodes: int) -> dict[str, dict[str, float]]:
    """Episodes per second (of the wall clock and of CPU time) of one cell, per task."""
    from hlsa.cell.cell import StrutCell

    cell = StrutCell(camera=camera)
    out = {}
    for name, task in TASKS.items():
        cell.start(np.random.default_rng([0, 10**6]), "lights_on")   # warm up
        for a in task:
            cell.execute(a)
        t, c = time.perf_counter(), _cpu()
        for k in range(episodes):
            cell.start(np.random.default_rng([1, k]), "lights_on")
            for a in task:
                cell.execute(a)
        out[name] = {"wall": episodes / (time.perf_counter() - t),
                     "cpu": episodes / (_cpu() - c)}
    return out


def batch(m: hlsa.Machine, replicas: int, episodes: int, jobs: int) -> dict[str, float]:
    from hlsa.cell.batch import simulate_cell

    t, c = time.perf_counter(), _cpu()
    simulate_cell(m, episodes, replicas, jobs=jobs, seed=0, record=False)
    wall, cpu = time.perf_counter() - t, _cpu() - c
    return {"seconds": wall, "cpu_seconds": cpu,
            "episodes_per_second": replicas * episodes / wall,
            "seconds_for_400": wall * 400 / episodes,
            "idle_seconds_for_400": cpu / jobs * 400 / episodes}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--episodes", type=int, default=20,
                    help="episodes of the 50-replica runs (default 20)")
    ap.add_argument("--single", type=int, default=20, help="episodes of one cell (default 20)")
    ap.add_argument("--replicas", type=int, default=50)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--full", action="store_true", help="run the 50 x 400 episodes too")
    ap.add_argument("--json", type=Path, default=RESULTS / "cell_throughput.json")
    args = ap.parse_args(argv)
    m = machine()
    res: dict[str, Any] = {"machine": platform.machine(), "cpus": os.cpu_count(),
                           "load_before": os.getloadavg()[0], "single": {}, "batch": {}}
    rows = []
    res["single"]["geometric"] = single("geometric", args.single)
    try:
        res["single"]["rendered"] = single("rendered", max(3, args.single // 4))
    except Exception as exc:   # no OpenGL platform: said, not hidden
        res["single"]["rendered"] = {"error": f"{type(exc).__name__}: {exc}"}
    for mode, v in res["single"].items():
        for task, eps in v.items():
            if task != "error":
                rows.append((f"one cell, {mode} camera", task,
                             f"{eps['wall']:8.1f}  {eps['cpu']:8.1f}"))
        if "error" in v:
            rows.append((f"one cell, {mode} camera", "-", "not available"))
    for jobs in sorted({1, args.jobs}):
        b = batch(m, args.replicas, args.episodes, jobs)
        res["batch"][f"jobs={jobs}"] = b
        rows.append((f"{args.replicas} cells, {jobs} process{'es' if jobs > 1 else ''}",
                     f"{args.episodes} episodes: {b['seconds']:.0f} s; 400: "
                     f"{b['seconds_for_400'] / 60:.1f} min ({b['idle_seconds_for_400'] / 60:.1f} "
                     f"idle)", f"{b['episodes_per_second']:8.1f}  "
                               f"{args.replicas * args.episodes / b['cpu_seconds']:8.1f}"))
    if args.full:
        b = batch(m, args.replicas, 400, args.jobs)
        res["batch"]["full"] = b
        per_cpu = args.replicas * 400 / b["cpu_seconds"]
        rows.append((f"{args.replicas} cells x 400 episodes, {args.jobs} processes",
                     f"{b['seconds'] / 60:.1f} min", f"{b['episodes_per_second']:8.1f}  "
                                                      f"{per_cpu:8.1f}"))
    sc = hlsa.Scenario.load(SCENARIO, m)
    t = time.perf_counter()
    hlsa.simulate(m, sc, episodes=400, replicas=args.replicas, seed=0, record=False)
    wall = time.perf_counter() - t
    res["table"] = {"seconds": wall, "episodes_per_second": args.replicas * 400 / wall}
    rows.append(("table-driven twin (hlsa.simulate)", f"{args.replicas} x 400 in {wall:.2f} s",
                 f"{args.replicas * 400 / wall:8.0f}"))
    # with idle cores, a batch run would take its CPU time over its processes
    res["load_after"] = os.getloadavg()[0]
    w = max(len(r[0]) for r in rows)
    u = max(len(r[1]) for r in rows)
    print(f"{'what':<{w}}  {'task / run':<{u}}  episodes per second (wall, CPU)")
    for r in rows:
        print(f"{r[0]:<{w}}  {r[1]:<{u}}  {r[2]}")
    print(f"load average before {res['load_before']:.1f}, after {res['load_after']:.1f} "
          f"({res['cpus']} cpus)")
    save_json(args.json, res)
    print(f"wrote {rel(args.json)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
