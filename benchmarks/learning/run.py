"""The learning benchmark: every scheme of the HLSA and the flat bandits, on five machines.

Runs every learning scheme and valuation `hlsa.Options` accepts (plain, and on
machines with a switch with forgetting and with each change detector) and
every flat bandit policy (`hlsa.bandit`) on: the paper's cell with the lights
on; the cell with the lights going off unannounced at episode 150; the cell
with dependent outcomes (a slot until its scenario is in specs/); a generated
machine with a large language; a generated machine with an unannounced switch.
Prints a table per machine and the issue's goals with the measured numbers,
writes the numbers and curves as JSON, and one figure per machine. The same
seed gives the same numbers (only the timings change).

    python benchmarks/learning/run.py [--replicas N] [--seed S] [--jobs J]
        [--machines cell,cell_switch,...] [--json FILE] [--figures DIR | --no-figures]
        [--no-throughput] [size options, see --help]

See docs/learning.md for what the numbers mean.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, fields
from functools import lru_cache
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import hlsa
import numpy as np
from contenders import Contender, Outcome, changed_subsets, contenders, ground_truth, run
from goals import evaluate
from machines import Bench, Sizes, benches
from measures import AT, curves, measure, render, table_cell

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_JSON = ROOT / "benchmarks" / "results" / "learning.json"
DEFAULT_FIGURES = ROOT / "docs" / "images"
KEYS = ("cell", "cell_switch", "cell_dependent", "large", "nonstationary")


def _positive(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, not {v}")
    return v


def _natural(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be at least 0, not {v}")
    return v


def _machines(text: str) -> set[str]:
    keys = {k.strip() for k in text.split(",") if k.strip()}
    bad = sorted(keys - set(KEYS))
    if bad or not keys:
        raise argparse.ArgumentTypeError(f"unknown machine {', '.join(bad) or '(none)'} "
                                         f"(known: {', '.join(KEYS)})")
    return keys


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=(__doc__ or "").strip().splitlines()[0])
    ap.add_argument("--seed", type=_natural, default=0, help="the runs' seed (default 0)")
    ap.add_argument("--jobs", type=_positive, default=1,
                    help="runs in parallel processes (default 1)")
    ap.add_argument("--machines", type=_machines, default=None,
                    help=f"comma-separated machines to run (default all: {','.join(KEYS)})")
    ap.add_argument("--json", type=Path, default=DEFAULT_JSON,
                    help="where to write the numbers (default benchmarks/results/learning.json)")
    ap.add_argument("--figures", type=Path, default=DEFAULT_FIGURES,
                    help="folder of the figures learning_<machine>.png (default docs/images)")
    ap.add_argument("--no-figures", action="store_true", help="draw no figures")
    ap.add_argument("--markdown", type=Path, default=None,
                    help="also write the tables and the goals as Markdown to this file")
    ap.add_argument("--no-throughput", action="store_true",
                    help="do not measure episodes per second")
    size = ap.add_argument_group("sizes")
    d = Sizes()
    for f in fields(Sizes):
        size.add_argument(f"--{f.name.replace('_', '-')}", type=_positive,
                          default=getattr(d, f.name), help=f"(default {getattr(d, f.name)})")
    size.add_argument("--throughput-replicas", type=_positive, default=10000,
                      help="replicas of the throughput runs on the cell (default 10000)")
    size.add_argument("--throughput-episodes", type=_positive, default=100,
                      help="episodes of each throughput run (default 100)")
    size.add_argument("--throughput-repeats", type=_positive, default=3,
                      help="repeats of each throughput run, the fastest kept (default 3)")
    return ap


@lru_cache(maxsize=8)
def _bench(key: str, sizes: tuple[tuple[str, int], ...]) -> Bench:
    return benches(Sizes(**dict(sizes)), {key})[0]


def _job(key: str, sizes: tuple[tuple[str, int], ...], c: Contender, seed: int) -> Outcome:
    return run(_bench(key, sizes), c, Sizes(**dict(sizes)), seed)


def _cost(b: Bench, c: Contender) -> float:
    """A rough guess of a run's time, to start the longest ones first."""
    weight = 8.0 if c.valuation == "task" else 1.0
    if c.kind == "bandit" and b.key == "large":
        weight = 1000.0 if c.policy == "thompson" else 20.0   # tens of thousands of arms
    return (c.episodes or b.episodes) * weight * (6.0 if b.key == "large" else 1.0)


def table(bench: Bench, metrics: dict[str, dict[str, Any]], markdown: bool = False) -> str:
    """The machine's table: one row per contender (aligned text, or Markdown)."""
    sw = bench.switch
    head = ["contender", "95% prod", "95% task", f"wrong@{AT} prod", "task",
            f"regret@{AT}"]
    if sw is not None:
        head += ["after switch 95% prod", "task"]
    subsets = sorted({x for m in metrics.values() for x in m.get("subsets95", {})})
    head += [f"{x}: 95% within" for x in subsets]
    alarms = any("false_alarms" in m for m in metrics.values())
    if alarms:
        head += ["false alarms"]
    head += ["s"]
    rows = [head]
    for name, m in metrics.items():
        T = m["episodes"] if sw is None else min(sw, m["episodes"])
        row = [name, table_cell(m["to95"]["production"], T), table_cell(m["to95"]["task"], T),
               table_cell(m["wrong_at"]["production"]), table_cell(m["wrong_at"]["task"]),
               f"{m['regret']:.1f}" + ("" if m["regret_episodes"] == AT
                                       else f" ({m['regret_episodes']})")]
        if sw is not None:
            rest = m["episodes"] - sw
            row += [table_cell(m.get("after_switch95", {}).get("production"), rest),
                    table_cell(m.get("after_switch95", {}).get("task"), rest)]
        for x in subsets:
            row.append(table_cell(m.get("subsets95", {}).get(x), m.get("window")))
        if alarms:
            fa = m.get("false_alarms")
            row.append("" if fa is None else f"{100 * fa:.1f} %")
        row.append(f"{m['seconds']:.1f}")
        rows.append(row)
    return render(rows, markdown)


def describe(bench: Bench) -> dict[str, Any]:
    """What the machine is: sizes and optimum by each criterion, per state."""
    assert bench.machine is not None and bench.scenario is not None
    from hlsa.simulation.dependence import Dependence

    lay = hlsa.Layout.of(bench.machine)
    truth = ground_truth(bench)
    arms = hlsa.Arms.of(lay)
    tasks = len(set(arms.tasks))
    sc = bench.scenario
    J = np.sort(arms.true_J(sc.reliability, Dependence(sc) if sc.dependent else None), axis=1)
    optimum = {}
    for s, name in enumerate(lay.states):
        optimum[name] = {}
        for crit in ("production", "task"):
            best = truth.optimum(s, crit)
            optimum[name][crit] = None if best is None else {
                "task": " ".join(lay.primitives[e] for e in best[0]), "J": round(best[2], 6)}
        optimum[name]["runner_up_gap"] = round(float(J[s, 1] - J[s, 0]), 6) \
            if J.shape[1] > 1 else None
        whole = truth.optimum(s, "task")
        #: an arm (a task with any actions) better than the truth's optimum, which takes each
        #: primitive task's own best action: the flat bandits may find it, the HLSA not
        optimum[name]["best_arm_below_optimum"] = None if whole is None else \
            round(max(0.0, whole[2] - float(J[s, 0])), 9)
    return {"title": bench.title, "source": bench.source, "episodes": bench.episodes,
            "switch": bench.switch, "primitives": len(lay.used_primitives(0)),
            "tasks": tasks, "arms": len(arms), "optimum": optimum,
            "changed_subsets": sorted(changed_subsets(bench))}


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    sizes = Sizes(**{f.name: getattr(args, f.name) for f in fields(Sizes)})
    if sizes.nonstationary_switch >= sizes.nonstationary_episodes:
        parser().error(f"--nonstationary-switch ({sizes.nonstationary_switch}) must come "
                       f"before --nonstationary-episodes ({sizes.nonstationary_episodes})")
    for path in (args.json, args.markdown):
        if path is not None and path.exists() and path.is_dir():
            parser().error(f"{path} is a folder, not a file")
    try:
        return _main(args, sizes)
    except hlsa.HlsaError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: {exc.filename or ''}: {exc.strerror}", file=sys.stderr)
        return 2


def _main(args: argparse.Namespace, sizes: Sizes) -> int:
    started = time.perf_counter()
    frozen = tuple(sorted(asdict(sizes).items()))
    all_benches = benches(sizes, args.machines)
    jobs: list[tuple[Bench, Contender]] = []
    for b in all_benches:
        if b.pending is None:
            jobs += [(b, c) for c in contenders(b, sizes)]
    # the longest runs first, so that parallel workers end together
    order = sorted(range(len(jobs)), key=lambda i: -_cost(*jobs[i]))
    outcomes: list[Outcome | None] = [None] * len(jobs)

    def done(i: int, o: Outcome) -> None:
        outcomes[i] = o
        n = sum(x is not None for x in outcomes)
        print(f"[{n}/{len(jobs)}] {jobs[i][0].key}: {jobs[i][1].name} ({o.seconds:.1f} s)",
              file=sys.stderr, flush=True)

    if args.jobs > 1 and len(jobs) > 1:
        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            futures = {pool.submit(_job, jobs[i][0].key, frozen, jobs[i][1], args.seed): i
                       for i in order}
            for f in as_completed(futures):
                done(futures[f], f.result())
    else:
        for i in order:
            done(i, run(jobs[i][0], jobs[i][1], sizes, args.seed))
    report: dict[str, Any] = {
        "seed": args.seed, "sizes": asdict(sizes),
        "environment": {"python": platform.python_version(), "numpy": np.__version__,
                        "machine": platform.machine(), "cpus": os.cpu_count()},
        "machines": {}}
    results: dict[str, dict[str, dict[str, Any]]] = {}
    md: list[str] = []
    for b in all_benches:
        print(f"\n== {b.key}: {b.title}")
        if b.pending is not None:
            print(f"   pending: {b.pending}")
            report["machines"][b.key] = {"title": b.title, "pending": b.pending}
            continue
        info = describe(b)
        for s, opt in info["optimum"].items():
            for crit in ("production", "task"):
                o = opt[crit]
                print(f"   {s}: optimum by {crit}: "
                      + ("none (an endless derivation)" if o is None
                         else f"{o['task']} (true J {o['J']:.4f})"))
            print(f"   {s}: the second-best arm's J is {opt['runner_up_gap']} above the best")
            if opt["best_arm_below_optimum"]:
                print(f"   {s}: an arm is {opt['best_arm_below_optimum']} below the optimum "
                      f"(other actions than each primitive task's best)")
        print(f"   {info['primitives']} primitive tasks, {info['tasks']} tasks, "
              f"{info['arms']} arms; {sizes.replicas} replicas, horizon {b.episodes}"
              + ("" if b.switch is None else f", unannounced switch at {b.switch}"))
        mine = [(c, o) for (bb, c), o in zip(jobs, outcomes, strict=True) if bb is b]
        metrics = {}
        for c, o in mine:
            assert o is not None
            m = measure(o, b.switch)
            m.update({"kind": c.kind, "scheme": c.scheme, "valuation": c.valuation,
                      "variant": c.variant, "policy": c.policy, "options": c.options})
            metrics[c.name] = m
        results[b.key] = metrics
        print(table(b, metrics))
        md += [f"### {b.key}: {b.title}", "", table(b, metrics, markdown=True), ""]
        report["machines"][b.key] = {**info, "contenders": metrics,
                                     "curves": {c.name: curves(o) for c, o in mine
                                                if o is not None}}
        if not args.no_figures:
            from figures import draw
            path = args.figures / f"learning_{b.key}.png"
            draw(path, f"{b.title} ({sizes.replicas} replicas)",
                 [o for _, o in mine if o is not None], b.switch)
            print(f"   figure: {path}")
    throughput: dict[str, Any] | None = None
    if not args.no_throughput:
        from throughput import measure as speed
        throughput = {}
        for b in all_benches:
            if b.key not in ("cell", "large") or b.pending is not None:
                continue
            reps = args.throughput_replicas if b.key == "cell" else \
                max(1, args.throughput_replicas // 10)
            throughput[b.key] = speed(b, reps, args.throughput_episodes,
                                      args.throughput_repeats, args.seed)
        print("\n== episodes per second (vectorised engine, fastest of "
              f"{args.throughput_repeats})")
        for key, rows in throughput.items():
            print(f"   {key}: " + ", ".join(f"{k} {v['episodes_per_second']:,.0f}"
                                            for k, v in rows.items()))
        report["throughput"] = throughput
    goals = evaluate(results, throughput)
    report["goals"] = goals
    print("\n== the goals of issue 8")
    for g in goals:
        verdict = {True: "MET", False: "NOT MET", None: "UNDECIDED"}[g["met"]]
        print(f"   [{verdict}] {g['goal']}\n      {g['detail']}")
    if args.markdown is not None:
        md += ["### goals", "", "| goal | met | measured |", "| --- | --- | --- |"]
        md += [f"| {g['goal']} | {g['met']} | {g['detail']} |" for g in goals]
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text("\n".join(md) + "\n", encoding="utf-8")
    report["seconds"] = round(time.perf_counter() - started, 1)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    print(f"\nJSON: {args.json} ({report['seconds']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
