"""Throughput of the vectorised HLSA runtime against a plain pure-Python one.

Runs the paper's machine (specs/grab_strut.hgd, compiled if the compiler is
installed, else the compiled fixture) on the lights scenario (400 episodes,
lights off unobserved at episode 150, bottom-stage forgetting 0.95) for 50,
1,000, 10,000 and 100,000 replicas with `hlsa.simulate` (trajectories
recorded, as `grammarc run` does), and with a straightforward pure-Python
implementation of the semantics of docs/runtime.md written below. Pure Python runs replicas one
after the other, so its rate does not depend on the replica count: it runs a
few hundred replicas and the table extrapolates its episodes per second (and
marks it so). Each configuration runs in its own subprocess, which reports
its time and its peak resident memory (ru_maxrss) above the interpreter with
numpy and hlsa imported.

    python benchmarks/runtime_throughput.py [--out FILE] [--replicas 50,1000,...]

Prints a table and writes JSON (default benchmarks/results/runtime_throughput.json).
"""

from __future__ import annotations

import argparse
import json
import platform
import random
import resource
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
MACHINE_JSON = ROOT / "tests" / "hlsa" / "data" / "grab_strut.machine.json"
MACHINE_HGD = ROOT / "specs" / "grab_strut.hgd"
SCENARIO = ROOT / "specs" / "grab_strut_lights_off.toml"
DEFAULT_OUT = ROOT / "benchmarks" / "results" / "runtime_throughput.json"
EPISODES = 400
FORGETTING = 0.95
PY_REPLICAS = 200


def load_machine() -> tuple[Any, str]:
    """The paper's machine: compiled from the .hgd if grammarc can, else the JSON fixture."""
    import hlsa

    try:
        from grammarc import compile_file  # type: ignore[attr-defined]
    except ImportError:
        compile_file = None
    if compile_file is not None and MACHINE_HGD.exists():
        try:
            m = compile_file(MACHINE_HGD)
            if isinstance(m, hlsa.Machine):
                return m, "compiled from specs/grab_strut.hgd"
        except Exception:  # a compiler still in progress: fall back to the fixture
            pass
    return hlsa.Machine.load(MACHINE_JSON), "tests/hlsa/data/grab_strut.machine.json"


# -- the pure-Python reference ------------------------------------------------------


class PurePython:
    """docs/runtime.md in plain Python: one replica at a time, lists and `random.Random`."""

    def __init__(self, machine: Any, scenario: Any, f_R: float, f_q: float, f_p: float) -> None:
        import hlsa

        lay = hlsa.Layout.of(machine)
        self.S = lay.n_states
        self.rho = lay.rho
        self.cost = lay.cost.tolist()
        self.acts = [list(r) for r in lay.primitive_actions]
        self.prods = [list(r) for r in lay.nonterminal_productions]
        self.terms = [list(t) for t in lay.production_terminals]
        self.next = lay.production_next.tolist()
        self.nt_of = lay.production_nonterminal.tolist()
        self.start = lay.command_start[0]
        self.null_R, self.null_C = lay.null_reliability, lay.null_cost
        self.prior = lay.prior.tolist()
        self.conf = lay.confidence.tolist()
        self.q0 = lay.q0.tolist()
        self.p0 = lay.p0.tolist()
        self.E, self.X = lay.n_primitives, lay.n_nonterminals
        self.r = scenario.reliability.tolist()
        self.switch = {s.at: (lay.state_index(s.to), s.observed) for s in scenario.switches}
        self.initial = lay.state_index(scenario.initial_state)
        self.f_R, self.f_q, self.f_p = f_R, f_q, f_p

    def new_state(self) -> dict[str, Any]:
        S = self.S
        return {"R": [list(self.prior[s]) for s in range(S)],
                "W_R": [list(self.conf[s]) for s in range(S)],
                "q": [list(self.q0[s]) for s in range(S)], "W_q": [[1.0] * self.E] * S,
                "p": [list(self.p0[s]) for s in range(S)], "W_p": [[1.0] * self.X] * S,
                "belief": 0}

    def run(self, episodes: int, rng: random.Random, st: dict[str, Any]) -> dict[str, Any]:
        st["W_q"] = [list(w) for w in st["W_q"]]
        st["W_p"] = [list(w) for w in st["W_p"]]
        rnd = rng.random
        acts, prods, terms, nxt, cost, rho = (self.acts, self.prods, self.terms, self.next,
                                              self.cost, self.rho)
        nt_of = self.nt_of
        f_R, f_q, f_p = self.f_R, self.f_q, self.f_p
        true = self.initial
        for t in range(episodes):
            reported = true if t == 0 else None
            if t in self.switch:
                true, observed = self.switch[t]
                reported = true if observed else None
            if reported is not None:
                st["belief"] = reported
            s = st["belief"]
            R, W_R, q, W_q = st["R"][s], st["W_R"][s], st["q"][s], st["W_q"][s]
            p, W_p = st["p"][s], st["W_p"][s]
            r = self.r[true]
            # derive, then apply the task
            derivation = []
            x = self.start
            while x >= 0:
                ps = prods[x]
                i = ps[-1]
                if len(ps) > 1:
                    u, c = rnd(), 0.0
                    for j in ps[:-1]:
                        c += p[j]
                        if u < c:
                            i = j
                            break
                derivation.append(i)
                x = nxt[i]
            executions = []
            for i in derivation:
                for e in terms[i]:
                    a_ = acts[e]
                    a = a_[-1]
                    if len(a_) > 1:
                        u, c = rnd(), 0.0
                        for b in a_[:-1]:
                            c += q[b]
                            if u < c:
                                a = b
                                break
                    executions.append((e, a, 1.0 if rnd() < r[a] else 0.0))
            # a. reliabilities, in execution order
            for _e, a, o in executions:
                w = f_R * W_R[a] + 1.0
                W_R[a] = w
                R[a] += (o - R[a]) / w
            # b. bottom stage
            for e, _a, _o in executions:
                a_ = acts[e]
                if len(a_) == 1:
                    continue
                J = [1.0 - R[a] + rho * cost[a] for a in a_]
                lo = min(J)
                hits = [j == lo for j in J]
                share = 1.0 / sum(hits)
                w = f_q * W_q[e] + 1.0
                W_q[e] = w
                tot = 0.0
                for a, h in zip(a_, hits, strict=True):
                    q[a] += ((share if h else 0.0) - q[a]) / w
                    tot += q[a]
                for a in a_:
                    q[a] /= tot
            # c. top stage, J from the productions' own terminals (fixed during c)
            lambdas: dict[int, list[float]] = {}
            for i in derivation:
                xi = nt_of[i]
                x_ = prods[xi]
                if len(x_) == 1:
                    continue
                if xi in lambdas:
                    lam = lambdas[xi]
                    w = f_p * W_p[xi] + 1.0
                    W_p[xi] = w
                    tot = 0.0
                    for j, lj in zip(x_, lam, strict=True):
                        p[j] += (lj - p[j]) / w
                        tot += p[j]
                    for j in x_:
                        p[j] /= tot
                    continue
                J = []
                for j in x_:
                    Rj, Cj = 1.0, 0.0
                    if not terms[j]:
                        Rj, Cj = self.null_R, self.null_C
                    for e in terms[j]:
                        Re = Ce = 0.0
                        for a in acts[e]:
                            Re += q[a] * R[a]
                            Ce += q[a] * cost[a]
                        Rj *= Re
                        Cj += Ce
                    J.append(1.0 - Rj + rho * Cj)
                lo = min(J)
                hits = [j == lo for j in J]
                share = 1.0 / sum(hits)
                lam = lambdas[xi] = [share if h else 0.0 for h in hits]
                w = f_p * W_p[xi] + 1.0
                W_p[xi] = w
                tot = 0.0
                for j, lj in zip(x_, lam, strict=True):
                    p[j] += (lj - p[j]) / w
                    tot += p[j]
                for j in x_:
                    p[j] /= tot
        return st


# -- workers (one configuration per subprocess) --------------------------------------


def worker(kind: str, replicas: int, episodes: int) -> dict[str, Any]:
    import hlsa
    import numpy as np

    machine, source = load_machine()
    scenario = hlsa.Scenario.load(SCENARIO, machine)
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    if kind == "vectorized":
        opts = hlsa.Options(f_R=FORGETTING, f_q=FORGETTING)
        t0 = time.perf_counter()
        run = hlsa.simulate(machine, scenario, replicas=replicas, episodes=episodes, seed=0,
                            options=opts)
        seconds = time.perf_counter() - t0
        p_final = run.state.p[0].mean(axis=1).tolist()
    else:
        sim = PurePython(machine, scenario, FORGETTING, FORGETTING, 1.0)
        rng = random.Random(0)
        states = [sim.new_state() for _ in range(replicas)]   # N replicas kept, as in a run
        t0 = time.perf_counter()
        for st in states:
            sim.run(episodes, rng, st)
        seconds = time.perf_counter() - t0
        p_final = np.mean([st["p"][0] for st in states], axis=0).tolist()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {"kind": kind, "replicas": replicas, "episodes": episodes, "seconds": seconds,
            "episodes_per_second": replicas * episodes / seconds,
            "peak_rss_mib": peak / 1024, "rss_above_imports_mib": (peak - base) / 1024,
            "machine": source, "mean_final_p_lights_on": p_final}


def run_worker(kind: str, replicas: int, episodes: int) -> dict[str, Any]:
    out = subprocess.run([sys.executable, __file__, "--worker", kind, "--replicas",
                          str(replicas), "--episodes", str(episodes)],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--replicas", default="50,1000,10000,100000")
    ap.add_argument("--episodes", type=int, default=EPISODES)
    ap.add_argument("--py-replicas", type=int, default=PY_REPLICAS,
                    help="replicas actually run by pure Python (its rate is extrapolated)")
    ap.add_argument("--worker", choices=["vectorized", "python"], help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(worker(args.worker, int(args.replicas), args.episodes)))
        return

    sizes = [int(x) for x in args.replicas.split(",")]
    print(f"HLSA runtime throughput: paper machine, {SCENARIO.name}, {args.episodes} episodes, "
          f"f_R = f_q = {FORGETTING}; {platform.python_version()}, {platform.machine()}")
    py = run_worker("python", args.py_replicas, args.episodes)
    rows = []
    for n in sizes:
        vec = run_worker("vectorized", n, args.episodes)
        rows.append({"replicas": n, "vectorized": vec, "speedup":
                     vec["episodes_per_second"] / py["episodes_per_second"]})
    head = (f"{'replicas':>9} | {'vectorised eps/s':>16} {'peak MiB':>9} {'+MiB':>8} "
            f"{'KiB/replica':>11} | {'pure Python eps/s':>18} | {'speedup':>8}")
    print(f"machine: {py['machine']}")
    print(head)
    print("-" * len(head))
    for row in rows:
        v = row["vectorized"]
        per = 1024 * v["rss_above_imports_mib"] / row["replicas"]
        print(f"{row['replicas']:>9,} | {v['episodes_per_second']:>16,.0f} "
              f"{v['peak_rss_mib']:>9.1f} {v['rss_above_imports_mib']:>8.1f} {per:>11.2f} | "
              f"{py['episodes_per_second']:>17,.0f}* | {row['speedup']:>7.1f}x")
    print(f"* pure Python ran {py['replicas']} replicas x {py['episodes']} episodes "
          f"({py['seconds']:.1f} s, peak {py['peak_rss_mib']:.1f} MiB); one replica after "
          f"another, so its rate is the same at every size (extrapolated).")
    print("sanity, mean final p in lights_on (vectorised at the largest size / pure Python): "
          + ", ".join(f"{a:.3f}/{b:.3f}" for a, b in zip(
              rows[-1]["vectorized"]["mean_final_p_lights_on"],
              py["mean_final_p_lights_on"], strict=True)))
    at_10k = next((r for r in rows if r["replicas"] == 10000), None)
    if at_10k is not None:
        eps = at_10k["vectorized"]["episodes_per_second"]
        print(f"goal at 10,000 replicas: >= 2,000,000 episodes/s: {eps:,.0f} "
              f"({'met' if eps >= 2e6 else 'NOT met'}); >= 40x pure Python: "
              f"{at_10k['speedup']:.0f}x ({'met' if at_10k['speedup'] >= 40 else 'NOT met'})")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({
        "benchmark": "runtime_throughput", "episodes": args.episodes,
        "scenario": SCENARIO.name, "forgetting": FORGETTING,
        "python": platform.python_version(), "platform": platform.platform(),
        "pure_python": py, "rows": rows}, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {args.out.relative_to(ROOT) if args.out.is_relative_to(ROOT) else args.out}")


if __name__ == "__main__":
    main()
