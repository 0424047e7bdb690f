"""A long fuzzing campaign on every core: the figures the hardening goal asks for.

    python tests/fuzz/campaign.py [--minutes 60] [--jobs N] [--kinds hgd machine ...]
                                  [--share hgd=4,machine=2,...] [--keep DIR] [--out FILE]

Runs the kinds of tests/fuzz/harness.py in parallel worker processes, each
with its own seed, for the given wall-clock time in all; then prints one row
per kind (inputs, accepted, refused, distinct crashes, inputs over one second,
the slowest) and writes them as JSON. Every crash and slow input is written to
`--keep` with its traceback, to be kept as a regression case in
tests/fuzz/fixtures. Exits 1 if there was any.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from harness import KINDS, Tally, describe, fuzz, save_findings

#: Default share of the time per kind (the cheap kinds get many more inputs per second).
SHARE = {"hgd": 3, "machine": 2, "scenario": 2, "database": 3, "generated": 1}


def _work(job: tuple[str, int, float]) -> Tally:
    kind, seed, seconds = job
    return fuzz(kind, seed, seconds=seconds)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=60.0, help="wall-clock time in all")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--kinds", nargs="+", choices=KINDS, default=list(KINDS))
    ap.add_argument("--share", default="", help="kind=weight,... (default: "
                    + ",".join(f"{k}={v}" for k, v in SHARE.items()) + ")")
    ap.add_argument("--slice", type=float, default=120.0,
                    help="seconds one worker runs one kind before the next seed")
    ap.add_argument("--seed", type=int, default=1, help="first seed (CI uses 0)")
    ap.add_argument("--keep", default="fuzz-findings")
    ap.add_argument("--out", default="fuzz-campaign.json")
    args = ap.parse_args()

    share = dict(SHARE)
    for item in filter(None, args.share.split(",")):
        k, _, v = item.partition("=")
        share[k] = float(v)
    total = args.minutes * 60 * args.jobs  # worker-seconds
    weights = sum(share[k] for k in args.kinds)
    jobs = []
    seed = args.seed
    for kind in args.kinds:
        left = total * share[kind] / weights
        while left > 0:
            jobs.append((kind, seed, min(args.slice, left)))
            seed += 1
            left -= args.slice
    tallies = {k: Tally(k) for k in args.kinds}
    started = time.time()
    with ProcessPoolExecutor(args.jobs) as pool:
        futures = {pool.submit(_work, job): job for job in jobs}
        for future in as_completed(futures):
            job = futures[future]
            try:
                tally = future.result()
            except Exception as exc:  # a worker's failure loses its job, not the campaign
                print(f"  {job[0]} seed {job[1]}: the worker failed: {exc!r}", file=sys.stderr)
                continue
            tallies[job[0]].merge(tally)
            print(f"  {job[0]} seed {job[1]}: {tally.inputs:,} inputs, "
                  f"{len(tally.crashes)} crashes, {tally.slow} slow", file=sys.stderr)
    rows = [tallies[k] for k in args.kinds]
    print(describe(rows))
    kept = [p for t in rows for p in save_findings(t, Path(args.keep))
            if t.crashes or t.slow_inputs]
    Path(args.out).write_text(json.dumps({
        "benchmark": "fuzz_campaign", "python": platform.python_version(),
        "cpus": os.cpu_count(), "jobs": args.jobs, "minutes": args.minutes,
        "wall_seconds": round(time.time() - started), "kinds": [t.to_dict() for t in rows],
        "inputs": sum(t.inputs for t in rows), "kept": [str(p) for p in kept],
    }, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {args.out}" + (f"; findings in {args.keep}" if kept else ""))
    return 1 if any(t.crashes or t.slow for t in rows) else 0


if __name__ == "__main__":
    raise SystemExit(main())
