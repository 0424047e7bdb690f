"""Learning that knows what came before: conditioned estimates, no stragglers, worn actions.

Runs a chosen set of HLSA configurations (conditioned estimates, top-two
Thompson sampling, forced exploration, the change detector on prediction
errors) and flat bandits (stationary, discounted and sliding-window) on:
the paper's cell with the lights on; the cell where refining the pose pays
for the whole task (dependent outcomes); generated chains with other
dependency patterns (`hlsa.simulation.generate_dependent`); the worn cell
(two actions degrade at once, unannounced, at episode 400); a generated
machine with an unannounced switch; and the large generated language.
Prints a table per machine and the goals with the measured numbers, and
writes them as JSON; with `--figures`, the learning curves of each machine
run (`conditioned_<machine>.png`). The same seed gives the same numbers.

    python benchmarks/learning/conditioned.py [--replicas N] [--episodes T] [--seed S]
        [--jobs J] [--machines cell,worn,...] [--only NAME,...] [--json FILE]
        [--markdown FILE] [--merge JSON] [--figures DIR]

See docs/learning.md for what the numbers mean.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import hlsa
from contenders import Contender, Outcome, run
from hlsa.simulation.generate_dependent import dependent_chain
from hlsa.simulation.generate_language import chain_language
from machines import LARGE, NONSTATIONARY, Bench, Sizes, _spec
from measures import AT, measure, render, table_cell

import grammarc

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_JSON = ROOT / "benchmarks" / "results" / "learning_conditioned.json"

#: The generated dependency patterns (`dependent_chain` parameters).
CHAINS = {
    "chain_refine": {"layers": 4, "pool": 3, "distance": 1, "kind": "refine", "seed": 1},
    "chain_refine_far": {"layers": 4, "pool": 3, "distance": 2, "kind": "refine", "seed": 2},
    "chain_clash": {"layers": 5, "pool": 3, "distance": 3, "kind": "clash", "seed": 3},
}
#: The episode at which the worn cell's actions degrade (specs/worn_cell.toml).
WORN_SWITCH = 400
STATIONARY = ("cell", "cell_dependent", *CHAINS)
SWITCHING = ("worn", "nonstationary")
KEYS = (*STATIONARY, *SWITCHING, "large")

_CTX = {"estimates": "context"}
_ERR = {"detect": "page-hinkley", "ph_on": "error"}
_TOP = {"scheme": "top-two", "valuation": "task", "explore": 1.0}
#: The one configuration measured on every machine but the large language: contexts that
#: remember as far back as the generated dependencies reach (3 choices), forced exploration
#: (the stragglers of the refined-pose cell) and the detector on prediction errors; and the
#: same with the errors scaled by the weight of the estimate that predicted them.
ONE = "thompson/task context depth=3 explore=2 detect=error"
_ONE = {"scheme": "thompson", "valuation": "task", **_CTX, "context_depth": 3,
        "explore": 2.0, **_ERR}
ONE_SCALED = f"{ONE} scaled"
_ONE_SCALED = {**_ONE, "ph_scale": "estimate"}

#: The HLSA configurations on stationary machines (the detector's for its false alarms).
STATIONARY_HLSA: dict[str, dict[str, Any]] = {
    "paper/production": {},
    "thompson/task": {"scheme": "thompson", "valuation": "task"},
    "thompson/task context": {"scheme": "thompson", "valuation": "task", **_CTX},
    "top-two/task context explore": {**_TOP, **_CTX},
    "thompson/task context detect=error": {"scheme": "thompson", "valuation": "task",
                                           **_CTX, **_ERR},
    "top-two/task context explore detect=error": {**_TOP, **_CTX, **_ERR},
    ONE: _ONE,
    ONE_SCALED: _ONE_SCALED,
}
#: Left out on the generated chains (the paper's scheme has no chance there; top-two is
#: the slowest configuration, measured on the two cells).
NOT_ON_CHAINS = ("paper/production", "top-two/task context explore",
                 "top-two/task context explore detect=error")
#: The HLSA configurations on machines with a switch.
SWITCH_HLSA: dict[str, dict[str, Any]] = {
    "thompson/task": {"scheme": "thompson", "valuation": "task"},
    "thompson/task forget": {"scheme": "thompson", "valuation": "task", "f_R": 0.95},
    "thompson/task detect=outcome": {"scheme": "thompson", "valuation": "task",
                                     "detect": "page-hinkley"},
    "thompson/task context detect=error": {"scheme": "thompson", "valuation": "task",
                                           **_CTX, **_ERR},
    "top-two/task context explore detect=error": {**_TOP, **_CTX, **_ERR},
    ONE: _ONE,
    ONE_SCALED: _ONE_SCALED,
}
#: On the large language: the issue 8 winner, with and without conditioned estimates.
LARGE_HLSA: dict[str, dict[str, Any]] = {
    "thompson/production": {"scheme": "thompson"},
    "thompson/production context": {"scheme": "thompson", **_CTX},
}
STATIONARY_BANDITS = ("thompson",)
SWITCH_BANDITS = ("thompson", "discounted_thompson", "window_thompson", "discounted_ucb",
                  "window_ucb")


@dataclass(frozen=True)
class Size:
    """The run's replicas and horizons."""

    replicas: int = 1000
    episodes: int = 1000
    nonstationary_episodes: int = 1200


def bench(key: str, size: Size) -> Bench:
    """The machine called `key`."""
    if key == "cell":
        m, sc = _spec("grab_strut.hgd", "grab_strut_lights_on.toml")
        return Bench(key, "the paper's cell, lights on", m, sc, size.episodes,
                     "specs/grab_strut_lights_on.toml", alarms=True)
    if key == "cell_dependent":
        m, sc = _spec("grab_strut.hgd", "grab_strut_refined_pose.toml")
        return Bench(key, "the cell where refining the pose pays", m, sc, size.episodes,
                     "specs/grab_strut_refined_pose.toml", alarms=True)
    if key in CHAINS:
        m, sc = dependent_chain(**CHAINS[key], episodes=size.episodes)  # type: ignore[arg-type]
        return Bench(key, f"a generated dependency ({CHAINS[key]['kind']})", m, sc,
                     size.episodes, f"dependent_chain({_args(CHAINS[key])})", alarms=True)
    if key == "worn":
        m = grammarc.compile_file(ROOT / "specs" / "worn_cell.hgd")
        sc = hlsa.Scenario.load(ROOT / "specs" / "worn_cell.toml", m)
        return Bench(key, "the worn cell: two actions degrade at 400, unannounced", m, sc,
                     size.episodes, "specs/worn_cell.hgd, specs/worn_cell.toml")
    if key == "nonstationary":
        params = dict(NONSTATIONARY, switch_at=400)
        m, sc = chain_language(**params,  # type: ignore[arg-type]
                               episodes=size.nonstationary_episodes)
        return Bench(key, "a generated machine with an unannounced switch", m, sc,
                     size.nonstationary_episodes, f"chain_language({_args(params)})")
    if key == "large":
        m, sc = chain_language(**LARGE, episodes=size.episodes)  # type: ignore[arg-type]
        return Bench(key, "a generated machine with a large language", m, sc, size.episodes,
                     f"chain_language({_args(LARGE)})")
    raise KeyError(key)


def contenders(key: str) -> list[Contender]:
    """The configurations run on machine `key`."""
    if key == "large":
        return [Contender(n, "hlsa", o) for n, o in LARGE_HLSA.items()]
    hl, bd = (SWITCH_HLSA, SWITCH_BANDITS) if key in SWITCHING else \
        (STATIONARY_HLSA, STATIONARY_BANDITS)
    out = [Contender(n, "hlsa", o, variant="detect" if "detect" in o else "plain")
           for n, o in hl.items() if not (key in CHAINS and n in NOT_ON_CHAINS)]
    if key in CHAINS and CHAINS[key]["distance"] > 1:
        # contexts that remember as far back as the dependency reaches
        depth = CHAINS[key]["distance"]
        out.append(Contender(f"thompson/task context depth={depth}", "hlsa",
                             {"scheme": "thompson", "valuation": "task", **_CTX,
                              "context_depth": depth}))
    return out + [Contender(f"bandit {p}", "bandit", policy=p) for p in bd]


def _args(params: dict[str, object]) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in params.items())


@lru_cache(maxsize=4)
def _bench(key: str, size: Size) -> Bench:
    return bench(key, size)


def _job(key: str, size: Size, c: Contender, seed: int) -> tuple[Outcome, dict[str, Any]]:
    b = _bench(key, size)
    o = run(b, c, Sizes(replicas=size.replicas, window=100), seed)
    m = measure(o, b.switch)
    m.update({"kind": c.kind, "options": c.options, "policy": c.policy,
              "replicas": size.replicas})
    return o, m


def table(b: Bench, metrics: dict[str, dict[str, Any]], markdown: bool = False) -> str:
    """One row per configuration: episodes to 95 % and wrong after 1000 (whole-task
    criterion), regret, after the switch, false alarms."""
    sw = b.switch
    head = ["configuration", "95% task", f"wrong@{AT} task", f"regret@{AT}"]
    if sw is not None:
        head += ["after switch 95% task", "at +100"]
    head += ["false alarms", "s"]
    rows = [head]
    for name, m in metrics.items():
        horizon = m["episodes"] if sw is None else min(sw, m["episodes"])
        row = [name, table_cell(m["to95"]["task"], horizon), table_cell(m["wrong_at"]["task"]),
               f"{m['regret']:.1f}"]
        if sw is not None:
            row += [table_cell(m["after_switch95"]["task"], m["episodes"] - sw),
                    table_cell(m.get("at_window"))]
        fa = m.get("false_alarms")
        row += ["" if fa is None else f"{100 * fa:.1f} %", f"{m['seconds']:.0f}"]
        rows.append(row)
    return render(rows, markdown)


def _to95(m: dict[str, Any]) -> float:
    v = m["to95"]["task"]
    return float("inf") if v is None else float(v)


def goals(res: dict[str, dict[str, dict[str, Any]]]) -> list[dict[str, Any]]:
    """The issue's goals, evaluated on what ran (met: True, False or None: not run)."""
    out: list[dict[str, Any]] = []
    # dependent outcomes: one configuration at 95 % within 1000 on every dependent machine
    dep = [k for k in ("cell_dependent", *CHAINS) if k in res]
    unseen = [k for k in ("cell_dependent", *CHAINS) if k not in res]
    text = ("dependent outcomes: one configuration gets 95 % of replicas to the whole-task "
            "optimum within 1000 episodes, on the refined-pose cell and the generated patterns")
    if dep:
        names = [n for n in res[dep[0]] if all(n in res[k] for k in dep)]
        ok = [n for n in names if res[dep[0]][n]["kind"] == "hlsa"
              and all(_to95(res[k][n]) <= 1000 for k in dep)]
        detail = "; ".join(
            f"{k}: " + ", ".join(f"{n} {table_cell(m['to95']['task'], 1000)}"
                                 for n, m in res[k].items() if m["kind"] == "hlsa")
            for k in dep)
        if unseen:
            detail += f"; not run: {', '.join(unseen)}"
        out.append({"goal": text, "met": bool(ok) and not unseen,
                    "detail": f"meeting it: {', '.join(ok) or 'none'}; {detail}"})
    else:
        out.append({"goal": text, "met": None, "detail": "not run"})
    # the cell: 95 % within 400, at most 1 in 1000 wrong after 1000
    text = ("paper cell, lights on: 95 % at the whole-task optimum within 400 episodes and at "
            "most 1 replica in 1000 wrong after 1000")
    cell = res.get("cell")
    if cell:
        rows = [(n, m) for n, m in cell.items() if m["kind"] == "hlsa"]
        # at most 1 in 1000 needs 1000 replicas to be shown
        ok = [n for n, m in rows if _to95(m) <= 400 and m["wrong_at"]["task"] is not None
              and m["replicas"] >= 1000 and m["wrong_at"]["task"] <= 1 / 1000]
        detail = ", ".join(f"{n}: {table_cell(m['to95']['task'], 1000)}, wrong after {AT}: "
                           + ("n/a" if m["wrong_at"]["task"] is None else
                              f"{round(m['wrong_at']['task'] * m['replicas'])}/"
                              f"{m['replicas']}")
                           for n, m in rows)
        out.append({"goal": text, "met": bool(ok),
                    "detail": f"meeting it: {', '.join(ok) or 'none'}; {detail}"})
    else:
        out.append({"goal": text, "met": None, "detail": "not run"})
    # the worn cell: 95 % within 100 after the change, false alarms under 5 % everywhere
    text = ("two actions change at once: 95 % at the new whole-task optimum within 100 "
            "episodes after it, false alarms under 5 % on every stationary machine")
    worn = res.get("worn")
    if worn:
        parts = []
        ok = []
        for n, m in worn.items():
            if m["kind"] != "hlsa":
                continue
            after = m["after_switch95"]["task"]
            alarms = {k: res[k][n]["false_alarms"] for k in STATIONARY
                      if k in res and n in res[k] and "false_alarms" in res[k][n]}
            worst = max(alarms.values()) if alarms else None
            # a detector's false alarms count only when measured on every stationary machine
            unseen = [k for k in STATIONARY if k not in alarms]
            fine = after is not None and after <= 100 and (
                "detect" not in n or (not unseen and worst is not None and worst < 0.05))
            if fine:
                ok.append(n)
            parts.append(f"{n}: {table_cell(after, m['episodes'] - WORN_SWITCH)}"
                         + ("" if worst is None else
                            f", false alarms at most {100 * worst:.1f} % ("
                            + ", ".join(f"{k} {100 * v:.1f} %" for k, v in alarms.items())
                            + ")")
                         + (f", not measured on {', '.join(unseen)}"
                            if "detect" in n and unseen else ""))
        out.append({"goal": text, "met": bool(ok),
                    "detail": f"meeting it: {', '.join(ok) or 'none'}; " + "; ".join(parts)})
    else:
        out.append({"goal": text, "met": None, "detail": "not run"})
    # large language, conditioned estimates on
    text = ("large language, conditioned estimates on: at most a tenth of the best flat "
            "bandit's episodes to 95 % (no bandit within 3000 in the issue 8 benchmark)")
    large = res.get("large")
    if large and "thompson/production context" in large:
        v = large["thompson/production context"]["to95"]["task"]
        out.append({"goal": text, "met": v is not None and 10 * v <= 3000,
                    "detail": "thompson/production context: "
                              f"{table_cell(v, 1000)}; without: "
                              f"{table_cell(large['thompson/production']['to95']['task'], 1000)}"})
    else:
        out.append({"goal": text, "met": None, "detail": "not run"})
    # after a switch: the hierarchy against the bandits built for switches
    for k in SWITCHING:
        if k not in res:
            continue
        hl = {n: m for n, m in res[k].items() if m["kind"] == "hlsa"}
        bd = {n: m for n, m in res[k].items() if m["kind"] == "bandit"}
        if not hl or not bd:
            continue

        def after(m: dict[str, Any]) -> float:
            v = m["after_switch95"]["task"]
            return float("inf") if v is None else float(v)

        hn = min(hl, key=lambda n: (after(hl[n]), -hl[n]["final"]["task"]))
        bn = min(bd, key=lambda n: (after(bd[n]), -bd[n]["final"]["task"]))
        h, b = hl[hn], bd[bn]
        out.append({"goal": f"after the switch ({k}): the hierarchy against the discounted "
                            "and sliding-window bandits", "met": None,
                    "detail": f"best hierarchy, {hn}: 95 % after "
                              f"{table_cell(h['after_switch95']['task'], h['episodes'])}, final "
                              f"{h['final']['task']:.3f}, regret {h['regret']:.1f}; best bandit, "
                              f"{bn}: {table_cell(b['after_switch95']['task'], b['episodes'])}, "
                              f"final {b['final']['task']:.3f}, regret {b['regret']:.1f}"})
    return out


def _earlier(ap: argparse.ArgumentParser, path: Path | None,
             seed: int) -> dict[str, dict[str, dict[str, Any]]]:
    """The machines of an earlier run to merge (`--merge`; empty without it)."""
    if path is None:
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        machines, same = data["machines"], data["seed"] == seed
        for ms in machines.values():
            for m in ms.values():
                m.setdefault("replicas", data["replicas"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as e:
        ap.error(f"--merge {path}: not a JSON of this script ({e})")
    if not same:
        ap.error(f"--merge {path}: measured with seed {data['seed']}, not {seed}")
    unknown = [k for k in machines if k not in KEYS]
    if unknown:
        ap.error(f"--merge {path}: unknown machine {', '.join(map(str, unknown))}")
    return machines  # type: ignore[no-any-return]


def _replicas(ms: dict[str, dict[str, Any]]) -> str:
    """The replicas of a machine's runs, as a table's title says them."""
    counts = sorted({int(m["replicas"]) for m in ms.values()})
    return "/".join(map(str, counts)) + " replicas"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").strip().splitlines()[0])
    ap.add_argument("--replicas", type=int, default=Size.replicas,
                    help=f"replicas of every run (default {Size.replicas})")
    ap.add_argument("--episodes", type=int, default=Size.episodes,
                    help=f"horizon of every machine but the generated switch (default "
                         f"{Size.episodes}; above {WORN_SWITCH} with the worn cell)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--machines", default=",".join(KEYS),
                    help=f"comma-separated (default all: {','.join(KEYS)})")
    ap.add_argument("--only", default=None,
                    help="comma-separated configurations to run (default: every one)")
    ap.add_argument("--json", type=Path, default=DEFAULT_JSON)
    ap.add_argument("--markdown", type=Path, default=None)
    ap.add_argument("--merge", type=Path, default=None, metavar="JSON",
                    help="an earlier JSON of this script (same seed): its "
                         "numbers join this run's (this run's replace them where both "
                         "measured a configuration) and the goals are evaluated on all")
    ap.add_argument("--figures", type=Path, default=None, metavar="DIR",
                    help="draw the learning curves of each machine run into "
                         "DIR/conditioned_<machine>.png (default: no figures)")
    args = ap.parse_args(argv)
    keys = [k.strip() for k in args.machines.split(",") if k.strip()]
    bad = [k for k in keys if k not in KEYS]
    if bad or not keys:
        ap.error(f"unknown machine {', '.join(bad) or '(none)'} (known: {', '.join(KEYS)})")
    if min(args.replicas, args.jobs, args.episodes) < 1:
        ap.error("--replicas, --jobs and --episodes must be at least 1")
    if "worn" in keys and args.episodes <= WORN_SWITCH:
        ap.error(f"the worn cell changes at {WORN_SWITCH}: --episodes must be above it")
    size = Size(replicas=args.replicas, episodes=args.episodes)
    earlier = _earlier(ap, args.merge, args.seed)
    t0 = time.perf_counter()
    # the large machine first: its runs are the longest
    only = None if args.only is None else {n.strip() for n in args.only.split(",")}
    jobs = [(k, c) for k in sorted(keys, key=lambda k: k != "large") for c in contenders(k)
            if only is None or c.name in only]
    done: dict[int, tuple[Outcome, dict[str, Any]]] = {}
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = {pool.submit(_job, k, size, c, args.seed): i
                   for i, (k, c) in enumerate(jobs)}
        for f in as_completed(futures):
            i = futures[f]
            done[i] = f.result()
            print(f"[{len(done)}/{len(jobs)}] {jobs[i][0]}: {jobs[i][1].name} "
                  f"({done[i][0].seconds:.0f} s)", file=sys.stderr, flush=True)
    res: dict[str, dict[str, dict[str, Any]]] = {}
    md: list[str] = []
    for k in keys:
        b = _bench(k, size)
        res[k] = {}
        for i, (kk, c) in enumerate(jobs):
            if kk == k:
                o, m = done[i]
                if b.switch is not None:
                    m["at_window"] = round(float(o.prefers[min(b.switch + 99,
                                                               o.episodes - 1), 1]), 4)
                res[k][c.name] = m
    for k, ms in earlier.items():
        res[k] = {**ms, **res.get(k, {})}
    res = {k: res[k] for k in sorted(res, key=KEYS.index)}
    for k in res:
        b = _bench(k, size)
        print(f"\n== {k}: {b.title} ({b.source}; {_replicas(res[k])})")
        print(table(b, res[k]))
        md += [f"#### {k}: {b.title} ({_replicas(res[k])})", "",
               table(b, res[k], markdown=True), ""]
    gs = goals(res)
    print("\n== the goals")
    for g in gs:
        verdict = {True: "MET", False: "NOT MET", None: "MEASURED"}[g["met"]]
        print(f"   [{verdict}] {g['goal']}\n      {g['detail']}")
    md += ["| goal | met | measured |", "| --- | --- | --- |"]
    md += [f"| {g['goal']} | {g['met']} | {g['detail']} |" for g in gs]
    if args.markdown is not None:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text("\n".join(md) + "\n", encoding="utf-8")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"seed": args.seed, "replicas": args.replicas,
                                     "merged": None if args.merge is None else str(args.merge),
                                     "machines": res, "goals": gs,
                                     "seconds": round(time.perf_counter() - t0, 1)},
                                    indent=1) + "\n", encoding="utf-8")
    print(f"\nJSON: {args.json}")
    if args.figures is not None:
        _figures(args.figures, keys, size, jobs, done)
    return 0


def _figures(folder: Path, keys: list[str], size: Size, jobs: list[tuple[str, Contender]],
             done: dict[int, tuple[Outcome, dict[str, Any]]]) -> None:
    """One figure per machine this run measured (not those merged from an earlier run)."""
    from figures import draw

    for k in keys:
        mine = [done[i][0] for i, (kk, _) in enumerate(jobs) if kk == k]
        if not mine:
            continue
        b = _bench(k, size)
        path = folder / f"conditioned_{k}.png"
        draw(path, f"{b.title} ({size.replicas} replicas)", mine, b.switch, by_name=True)
        print(f"figure: {path}")


if __name__ == "__main__":
    sys.exit(main())
