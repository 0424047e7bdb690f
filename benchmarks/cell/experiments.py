"""The paper's experiments on the simulated cell, beside its calibrated table-driven twin.

For every experiment, 50 replicas of 400 episodes learn against the cell
(MuJoCo, `hlsa.cell.batch.simulate_cell`, `--jobs` worker processes) and
against the built-in simulator running the calibration of the same cell
(specs/grab_strut_cell.toml), with the same seed and options:

* `lights_on`: the lights stay on (the cell reports it);
* `lights_off`: they stay off (reported), to find the learned lights-off optimum;
* `switch`: they go off before episode 150, unannounced, so the machine keeps
  learning in its lights_on automata (the paper's Fig. 4).

Each with the paper's scheme (for the switch with bottom-stage forgetting,
f_R = f_q = 0.95, as the paper) and with the best schemes of docs/learning.md
(`thompson` valued per production and per whole task). Measured per episode:
the mean p(S -> e3 A) of the automata in use, and the fraction of replicas that
prefer the calibrated whole-task optimum of the state the cell is really in;
at the end the task most replicas prefer; after the switch, the episodes until
95 % of replicas prefer S -> A and the calibrated lights-off optimum.

    python benchmarks/cell/experiments.py   # every experiment and scheme: 7 min of CPU each
    python benchmarks/cell/experiments.py --only switch --schemes thompson/production
    python benchmarks/cell/experiments.py --report --figures   # tables and figures from the JSON

Writes benchmarks/results/cell_experiments.json and docs/images/cell_<experiment>.png.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import resource
import sys
import time
from pathlib import Path
from typing import Any

import hlsa
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from celllib import (
    CALIBRATION,
    IMAGES,
    RESULTS,
    S_A,
    S_E3A,
    SCENARIO,
    first,
    machine,
    optima,
    preferred,
    prefers_production,
    production_share,
    rel,
    save_json,
)

SWITCH_AT = 150
#: scheme label -> options, per experiment family ("switch" gets the paper's forgetting)
SCHEMES: dict[str, dict[str, Any]] = {
    "paper": {},
    "thompson/production": {"scheme": "thompson"},
    "thompson/task": {"scheme": "thompson", "valuation": "task"},
}
EXPERIMENTS = ("lights_on", "lights_off", "switch")


def options_for(experiment: str, scheme: str) -> hlsa.Options:
    opts = dict(SCHEMES[scheme])
    if experiment == "switch" and scheme == "paper":
        opts.update(f_R=0.95, f_q=0.95)
    return hlsa.Options(**opts)


def lights_for(experiment: str) -> Any:
    from hlsa.cell.schedule import Lights

    if experiment == "lights_on":
        return Lights("on")
    if experiment == "lights_off":
        return Lights("off")
    return Lights("on", SWITCH_AT, announce=False)


def twin(scenario: hlsa.Scenario, experiment: str) -> hlsa.Scenario:
    """The calibrated scenario with the experiment's lights."""
    if experiment == "lights_on":
        return dataclasses.replace(scenario, initial_state="lights_on", switches=())
    if experiment == "lights_off":
        return dataclasses.replace(scenario, initial_state="lights_off", switches=())
    return dataclasses.replace(scenario, initial_state="lights_on", switches=(
        hlsa.Switch(SWITCH_AT, "lights_off", observed=False),))


def measure(lay: hlsa.Layout, run: hlsa.RunResult, experiment: str, best: dict[str, str],
            episodes: int) -> dict[str, Any]:
    """Per-episode series and final numbers of one run."""
    p_mean, p_sd, at_best, prefer_a = [], [], [], []
    for k in range(1, episodes + 1):
        st = run.snapshots[k]
        true = "lights_off" if experiment == "lights_off" or (
            experiment == "switch" and k - 1 >= SWITCH_AT) else "lights_on"
        believed = lay.state_index("lights_off" if experiment == "lights_off"
                                   else "lights_on")
        share = production_share(lay, st, believed, S_E3A)
        p_mean.append(float(share.mean()))
        p_sd.append(float(share.std()))
        prefs = preferred(lay, st, believed)
        at_best.append(float(np.mean([p == best[true] for p in prefs])))
        prefer_a.append(float(prefers_production(lay, st, believed, S_A).mean()))
    final_state = run.snapshots[episodes]
    believed = lay.state_index("lights_off" if experiment == "lights_off" else "lights_on")
    prefs = preferred(lay, final_state, believed)
    names, counts = np.unique(prefs, return_counts=True)
    order = np.argsort(-counts)
    out: dict[str, Any] = {
        "p_S_e3A_mean": p_mean, "p_S_e3A_sd": p_sd, "prefers_optimum": at_best,
        "prefers_S_A": prefer_a,
        "final": {"most_preferred": str(names[order[0]]),
                  "fraction": float(counts[order[0]] / len(prefs)),
                  "prefers_optimum": at_best[-1],
                  "tasks": {str(names[i]): int(counts[i]) for i in order}},
    }
    if experiment == "switch":
        a = np.array(prefer_a)
        opt = np.array(at_best)
        out["after_switch"] = {
            "S_A_95": _after(first(a, 0.95, SWITCH_AT)),
            "S_A_50": _after(first(a, 0.50, SWITCH_AT)),
            "optimum_95": _after(first(opt, 0.95, SWITCH_AT)),
            "optimum_50": _after(first(opt, 0.50, SWITCH_AT)),
            "prefers_S_A_at_250": float(a[SWITCH_AT + 99]) if episodes >= SWITCH_AT + 100
            else None}
    return out


def _cpu() -> float:
    """CPU seconds of this process and of its finished children (the cell's workers)."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(
        resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _after(k: int | None) -> int | None:
    return None if k is None else k - SWITCH_AT


def figure(path: Path, experiment: str, rows: dict[str, dict[str, Any]], best: dict[str, str],
           episodes: int) -> None:
    """Cell (left) and calibrated table (right): p(S -> e3 A) and the fraction at the optimum."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 6.5), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2, sharex=True, sharey=True)
    x = np.arange(1, episodes + 1)
    for col, env in enumerate(("cell", "table")):
        for scheme in [s for s in SCHEMES if s in rows]:   # one colour per scheme in every figure
            d = rows[scheme][env]
            m, sd = np.array(d["p_S_e3A_mean"]), np.array(d["p_S_e3A_sd"])
            line, = axes[0, col].plot(x, m, label=scheme)
            axes[0, col].fill_between(x, m - sd, m + sd, color=line.get_color(), alpha=0.12)
            axes[1, col].plot(x, d["prefers_optimum"], label=scheme)
        axes[0, col].set_title(f"{'the cell (MuJoCo)' if env == 'cell' else 'its calibrated table'}"
                               f": mean p(S -> e3 A) ± sd")
        axes[1, col].set_title("fraction preferring the calibrated optimum")
        axes[1, col].set_xlabel("task runs")
        for ax in axes[:, col]:
            ax.set_ylim(-0.02, 1.02)
            ax.grid(alpha=0.3)
            if experiment == "switch":
                ax.axvline(SWITCH_AT, color="grey", ls=":")
    axes[0, 0].legend(loc="lower right", fontsize=8)
    opt = " / ".join(f"{s}: {t}" for s, t in best.items())
    fig.suptitle(f"{experiment}: {len(next(iter(rows.values()))['cell']['p_S_e3A_mean'])} runs, "
                 f"optimum {opt}", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)


def _but_e2(tasks: dict[str, int], best: str) -> float:
    """The fraction of replicas preferring `best` but for the action of e2 (a near-tie)."""
    def key(task: str) -> str:
        return " ".join("e2:*" if p.startswith("e2:") else p for p in task.split())

    return sum(n for t, n in tasks.items() if key(t) == key(best)) / sum(tasks.values())


def markdown(results: dict[str, Any]) -> str:
    """The tables of docs/cell.md, from the results."""
    lines = []
    for exp, rows in results["experiments"].items():
        lines += [f"#### {exp}", "",
                  "| scheme | environment | prefers the calibrated optimum at 400 | the same up to "
                  "the e2 action | most preferred task at 400 (fraction) | mean p(S -> e3 A) at "
                  "150 / 400 |"
                  + (" S -> A: 50 % / 95 % of replicas within | optimum: 50 % / 95 % within |"
                     if exp == "switch" else ""),
                  "| --- | --- | --- | --- | --- | --- |" + (" --- | --- |" if exp == "switch"
                                                            else "")]
        for scheme, r in rows.items():
            for env in ("cell", "table"):
                d = r[env]
                f = d["final"]
                p = d["p_S_e3A_mean"]
                true = "lights_on" if exp == "lights_on" else "lights_off"
                row = (f"| {scheme} | {env} | {f['prefers_optimum']:.2f} | "
                       f"{_but_e2(f['tasks'], results['optima'][true]):.2f} | "
                       f"`{f['most_preferred']}` ({f['fraction']:.2f}) | "
                       f"{p[min(149, len(p) - 1)]:.2f} / {p[-1]:.2f} |")
                if exp == "switch":
                    a = d["after_switch"]

                    def fmt(k: int | None) -> str:
                        return "-" if k is None else str(k)

                    row += (f" {fmt(a['S_A_50'])} / {fmt(a['S_A_95'])} | "
                            f"{fmt(a['optimum_50'])} / {fmt(a['optimum_95'])} |")
                lines.append(row)
        lines.append("")
        times = [(scheme, r["cell_seconds"], r.get("cell_cpu_seconds"), r.get("load"))
                 for scheme, r in rows.items()]
        lines.append("cell runs (50 x 400 episodes, " + str(results["jobs"]) + " processes): " +
                     "; ".join(f"{s} {w / 60:.1f} min" + (f" ({c:.0f} s of CPU, load {ld:.1f})"
                                                          if c is not None else "")
                               for s, w, c, ld in times))
        lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--replicas", type=int, default=50)
    ap.add_argument("--episodes", type=int, default=400)
    ap.add_argument("--jobs", type=int, default=2, help="cell worker processes (default 2)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", choices=EXPERIMENTS, action="append",
                    help="run only these experiments (repeatable)")
    ap.add_argument("--schemes", action="append", choices=list(SCHEMES),
                    help="run only these schemes (repeatable)")
    ap.add_argument("--scenario", type=Path, default=SCENARIO)
    ap.add_argument("--calibration", type=Path, default=CALIBRATION)
    ap.add_argument("--json", type=Path, default=RESULTS / "cell_experiments.json")
    ap.add_argument("--images", type=Path, default=IMAGES)
    ap.add_argument("--markdown", type=Path, help="write the tables of docs/cell.md here")
    ap.add_argument("--report", action="store_true",
                    help="run nothing: print the tables of the results already in --json")
    ap.add_argument("--figures", action="store_true",
                    help="with --report: draw the figures again from --json")
    args = ap.parse_args(argv)
    if args.report:
        import json

        results = json.loads(args.json.read_text("utf-8"))
        text = markdown(results)
        print(text)
        if args.figures:
            for exp, rows in results["experiments"].items():
                figure(args.images / f"cell_{exp}.png", exp, rows, results["optima"],
                       results["episodes"])
        if args.markdown:
            args.markdown.write_text(text + "\n", encoding="utf-8")
        return 0
    from hlsa.cell.batch import simulate_cell

    m = machine()
    lay = hlsa.Layout.of(m)
    sc = hlsa.Scenario.load(args.scenario, m)
    best = optima(m, args.calibration, sc)
    print(f"calibrated whole-task optima: {best}")
    T, R = args.episodes, args.replicas
    keep = list(range(1, T + 1))
    results: dict[str, Any] = {"replicas": R, "episodes": T, "seed": args.seed,
                               "jobs": args.jobs, "scenario": rel(args.scenario),
                               "optima": best, "experiments": {}}
    if args.json.exists():   # runs of other experiments or schemes are kept
        import json

        old = json.loads(args.json.read_text("utf-8"))
        if old.get("replicas") == R and old.get("episodes") == T:
            results["experiments"] = old.get("experiments", {})
    for exp in args.only or EXPERIMENTS:
        rows = results["experiments"].setdefault(exp, {})
        for scheme in args.schemes or list(SCHEMES):
            opts = options_for(exp, scheme)
            t0, cpu0 = time.perf_counter(), _cpu()
            cell = simulate_cell(m, T, R, jobs=args.jobs, seed=args.seed, options=opts,
                                 lights=lights_for(exp), record=False, snapshots=keep)
            wall, cpu = time.perf_counter() - t0, _cpu() - cpu0
            table = hlsa.simulate(m, twin(sc, exp), episodes=T, replicas=R, seed=args.seed,
                                  options=opts, record=False, snapshots=keep)
            rows[scheme] = {"options": opts.to_dict(), "cell_seconds": wall,
                            "cell_cpu_seconds": cpu, "load": os.getloadavg()[0],
                            "cell": measure(lay, cell, exp, best, T),
                            "table": measure(lay, table, exp, best, T)}
            c, t = rows[scheme]["cell"]["final"], rows[scheme]["table"]["final"]
            print(f"{exp:<10} {scheme:<20} cell {wall:6.0f} s ({R * T / wall:5.1f} episodes/s, "
                  f"{cpu:.0f} s of CPU): "
                  f"prefers optimum {c['prefers_optimum']:.2f}, most preferred "
                  f"{c['most_preferred']} ({c['fraction']:.2f}); table: "
                  f"{t['prefers_optimum']:.2f}, {t['most_preferred']} ({t['fraction']:.2f})",
                  flush=True)
            if exp == "switch":
                print(f"{'':<31} after the switch, cell {rows[scheme]['cell']['after_switch']}"
                      f"; table {rows[scheme]['table']['after_switch']}", flush=True)
            save_json(args.json, results)
        figure(args.images / f"cell_{exp}.png", exp, rows, best, T)
    if args.markdown:
        args.markdown.write_text(markdown(results) + "\n", encoding="utf-8")
    print(f"wrote {rel(args.json)} and the figures in {rel(args.images)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
