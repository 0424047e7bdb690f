"""Throughput of the vectorised HLSA runtime against a plain pure-Python one, by machine size.

Machines: the paper's (specs/grab_strut.hgd, compiled if the compiler is
installed, else the compiled fixture) on the lights scenario (400 episodes,
lights off unobserved at episode 150, bottom-stage forgetting 0.95) for 50,
1,000, 10,000 and 100,000 replicas; the same machine with Markov changes of
state (replicas believing different states: the engine's grouped path); and
generated layered machines of growing size (`hlsa.simulation.generate`: about
155, 450 and 900 productions, 160, 320 and 500 actions, 3 states; a task is
about 11 productions and 15 executions whatever the size), at 10,000
replicas. Each runs `hlsa.simulate` as `grammarc run` does without a plot
(the per-episode metrics recorded), and, on the generated machines, also with
every trajectory recorded; each on the numpy engine and, when numba is
installed, on the compiled engine (`engine="compiled"`, over all the
machine's cores; its kernels are loaded, or compiled once, before the clock
starts, and the load is reported apart). Context-free machines (the four
context-free specs of specs/ on their scenarios, 100 episodes, 2,000
replicas by default on the numpy engine, 20,000 on the compiled one) run
against the reference `hlsa.Learner` (pure Python, ask/tell, a few replicas
one after the other); beside the rack and the cabinet, whose productions hold
at most one nonterminal each, run their regular twins (`twin-*`: every
production's terminals first, then its nonterminal as the next one; the same
primitives, actions, subsets, probabilities and scenario, so the same
distribution of productions and executions per episode, and the same
learning), for the goal "a context-free machine on the compiled engine at no
less than half the episodes per second of a regular machine with the same
expected productions and executions per episode"; the table gives both
measured per episode. The pure-Python
reference of the regular machines, written below, is a straightforward
implementation of the paper's semantics run one replica after the other (its
rate does not depend on the replica count: it runs a few hundred replicas and
the table extrapolates). Each configuration runs in its
own subprocess, which reports its time, its peak resident memory (ru_maxrss)
above the interpreter with numpy and hlsa imported, the learning state's and
the engine's working arrays' bytes per replica, and the cost of start-up and
summary (a run's time beyond its episodes, in episodes). The time per episode
is read inside the run, from the clock after each episode (the run's
`progress`), between the end of the first (which also sets the engine up) and
the end of the last.

    python benchmarks/runtime_throughput.py [--out FILE] [--replicas 50,1000,...] [--quick]
                                            [--repeat K] [--context-free-only]
                                            [--cf-replicas N] [--cf-compiled-replicas N]
                                            [--cf-learners N]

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
#: generated layered machines, by name: the generator's arguments
LAYERED = {
    "layered-155": dict(primitives=40, actions=4, layers=11, width=5, alternatives=3),
    "layered-450": dict(primitives=80, actions=4, layers=11, width=15, alternatives=3),
    "layered-900": dict(primitives=125, actions=4, layers=11, width=30, alternatives=3),
}
LAYERED_EPISODES = 60
#: context-free machines, by name: (spec, scenario, forgetting of the bottom stage)
CONTEXT_FREE = {
    "cf-strut_rack": ("strut_rack", "strut_rack_lights_off", FORGETTING),
    "cf-tidy": ("tidy", "tidy", 1.0),
    "cf-subassembly": ("subassembly", "subassembly", 1.0),
    "cf-cabinet": ("cabinet", "cabinet", 1.0),
}
#: regular twins of the linear context-free machines (at most one nonterminal per production)
TWINS = {"twin-strut_rack": "cf-strut_rack", "twin-cabinet": "cf-cabinet"}
CF_EPISODES = 100
CF_REPLICAS = 2000
CF_COMPILED_REPLICAS = 20000
CF_LEARNERS = 20
MARKOV = ("\n[transitions]\nobserved = true\nlights_on = { lights_off = 0.05 }\n"
          "lights_off = { lights_on = 0.05 }\n")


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


def twin(machine: Any) -> Any:
    """The regular twin of a context-free machine whose productions hold at most one
    nonterminal each: every production's terminals in order, then that nonterminal as its
    next one (the number of productions and executions of a task is the same)."""
    import hlsa

    data = machine.model_dump(mode="json")
    data["version"] = 1
    for command in data["commands"]:
        command["context_free"] = False
        for k in ("expected_productions", "expected_length", "expected_cost"):
            command.pop(k, None)
        for x in command["nonterminals"]:
            for p in x["productions"]:
                nts = [s for s in p.pop("symbols") if s not in p["terminals"]]
                if len(nts) > 1:
                    raise ValueError(f"{x['name']} has a production of {len(nts)} "
                                     f"nonterminals: it has no regular twin")
                p["next"] = nts[0] if nts else None
    return hlsa.Machine.model_validate(data)


def setup(name: str) -> tuple[Any, Any, Any, int, str]:
    """(machine, scenario, options, episodes, description) of a named configuration."""
    import hlsa
    from hlsa.simulation.generate import layered

    if name in TWINS:
        m, _, opts, T, _ = setup(TWINS[name])
        regular = twin(m)
        spec, scenario, _ = CONTEXT_FREE[TWINS[name]]
        sc = hlsa.Scenario.load(ROOT / "specs" / f"{scenario}.toml", regular)
        return (regular, sc, opts, T, f"regular twin of specs/{spec}.hgd on {scenario}.toml "
                                      f"(terminals first, then the nonterminal)")
    if name in CONTEXT_FREE:
        from grammarc import compile_file

        spec, scenario, f = CONTEXT_FREE[name]
        m = compile_file(ROOT / "specs" / f"{spec}.hgd")
        sc = hlsa.Scenario.load(ROOT / "specs" / f"{scenario}.toml", m)
        cmd = m.command()
        lengths = ", ".join(f"{x:.3g}" for x in cmd.expected_length)
        desc = (f"context-free, specs/{spec}.hgd on {scenario}.toml, expected task length "
                f"{lengths} per state (declared)")
        return m, sc, hlsa.Options(f_R=f, f_q=f), CF_EPISODES, desc
    if name in LAYERED:
        m, sc = layered(**LAYERED[name], states=3, episodes=LAYERED_EPISODES, seed=0)
        lay = hlsa.Layout.of(m)
        desc = (f"{lay.n_productions} productions, {lay.n_actions} actions, "
                f"{lay.n_nonterminals} nonterminals, 3 states")
        return m, sc, hlsa.Options(), LAYERED_EPISODES, desc
    m, source = load_machine()
    text = SCENARIO.read_text(encoding="utf-8")
    if name == "paper-markov":
        text += MARKOV
    sc = hlsa.Scenario.parse(text, m, SCENARIO.name)
    desc = source + (" + Markov changes of state (5% per episode, observed)"
                     if name == "paper-markov" else "")
    return m, sc, hlsa.Options(f_R=FORGETTING, f_q=FORGETTING), EPISODES, desc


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
        tr = scenario.transitions
        self.markov = None if tr is None else tr.cumsum(axis=1).tolist()
        self.markov_observed = scenario.transitions_observed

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
            if t > 0 and self.markov is not None:     # a Markov change of state
                u, row, new = rnd(), self.markov[true], 0
                while new < self.S - 1 and u >= row[new]:
                    new += 1
                if new != true and self.markov_observed:
                    reported = new
                true = new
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
            st["executions"] = st.get("executions", 0) + len(executions)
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


def worker(kind: str, name: str, replicas: int, episodes: int, record: str,
           engine: str = "numpy", options: str = "{}") -> dict[str, Any]:
    import hlsa
    import numpy as np
    from hlsa.engines._kernel import Engine
    from hlsa.engines.compiled import CompiledEngine

    machine, scenario, opts, default_T, desc = setup(name)
    opts = hlsa.Options.from_dict({**opts.to_dict(), **json.loads(options)})
    T = episodes or default_T
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    lay = hlsa.Layout.of(machine)
    out: dict[str, Any] = {"kind": kind, "machine": name, "description": desc,
                           "replicas": replicas, "episodes": T, "engine": engine,
                           "options": json.loads(options)}
    if kind == "vectorized":
        rec: Any = {"all": True, "metrics": ("metrics",)}.get(record, False)
        if engine != "numpy":        # the kernels' load (or first compilation), apart
            t0 = time.perf_counter()
            hlsa.simulate(machine, scenario, replicas=2, episodes=1, seed=0, options=opts,
                          record=rec, engine=engine)
            out["load_seconds"] = time.perf_counter() - t0
        # the clock after each episode (`progress`): the episodes' time is read between the
        # first episode's end and the last's, inside the run (the first episode, which
        # also moves the state into the engine, and the summary are the run's overhead)
        stamps: list[tuple[int, float]] = []
        t0 = time.perf_counter()
        run = hlsa.simulate(machine, scenario, replicas=replicas, episodes=T, seed=0,
                            options=opts, record=rec, engine=engine,
                            progress=lambda done, _: stamps.append((done, time.perf_counter())))
        seconds = time.perf_counter() - t0
        (k0, t_first), (k1, t_last) = stamps[0], stamps[-1]
        per = (t_last - t_first) / (k1 - k0) if k1 > k0 else seconds / T
        one = seconds - per * (T - 1)            # what one episode's run would take
        out["needs"] = episode_needs(lay, run.state, T)
        st = hlsa.LearningState.initial(lay, min(replicas, 1000),
                                        compact=opts.precision == "compact")
        sim = hlsa.BatchSimulator(scenario, st.n_replicas, 0)
        if opts.detect != "none":
            st = st.with_detector()
        contexts = hlsa.learning.ESTIMATORS.of(opts).contexts(lay)
        if contexts is not None:
            st = st.with_contexts(contexts.n_slots)
        eng: Any = (Engine(lay, 0, opts, st, np.random.default_rng(0), sim) if engine == "numpy"
                    else CompiledEngine(lay, 0, opts, st, np.random.SeedSequence(0), sim))
        n = st.n_replicas
        out.update(seconds=seconds, per_episode=per, overhead_episodes=(one - per) / per,
                   state_bytes_per_replica=sum(a.nbytes for a in st.arrays().values()) / n,
                   working_bytes_per_replica=eng.working_nbytes() / n,
                   executions=int(run.state.executions.sum()),
                   productions=int(run.state.uses.sum()),
                   p_final=run.state.p[0].mean(axis=1)[:5].tolist())
    elif kind == "learner":          # the reference: hlsa.Learner, one replica after another
        learners = [hlsa.Learner(machine, options=opts, seed=i) for i in range(replicas)]
        sims = [hlsa.Simulator(scenario, seed=10_000 + i) for i in range(replicas)]
        t0 = time.perf_counter()
        for learner, simulator in zip(learners, sims, strict=True):
            learner.run(simulator, T)
        seconds = time.perf_counter() - t0
        states = [learner.state for learner in learners]
        out.update(seconds=seconds, executions=int(sum(st_.executions.sum() for st_ in states)),
                   p_final=np.mean([st_.p[0, :, 0] for st_ in states], axis=0)[:5].tolist())
    else:
        sim = PurePython(machine, scenario, opts.f_R, opts.f_q, opts.f_p)
        rng = random.Random(0)
        states = [sim.new_state() for _ in range(replicas)]   # N replicas kept, as in a run
        t0 = time.perf_counter()
        executions = 0
        for st_ in states:
            sim.run(T, rng, st_)
            executions += st_["executions"]
        seconds = time.perf_counter() - t0
        out.update(seconds=seconds, executions=executions,
                   p_final=np.mean([st_["p"][0] for st_ in states], axis=0)[:5].tolist())
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    out.update(episodes_per_second=replicas * T / out["seconds"],
               executions_per_second=out["executions"] / out["seconds"],
               peak_rss_mib=peak / 1024, rss_above_imports_mib=(peak - base) / 1024)
    return out


#: each configuration runs this many times (in its own process each time), the fastest kept:
#: these machines are noisy, and a slow spell must not decide a ratio (`--repeat`)
REPEAT = {"times": 1}


def run_worker(kind: str, name: str, replicas: int, episodes: int = 0,
               record: str = "metrics", engine: str = "numpy", options: str = "{}"
               ) -> dict[str, Any]:
    runs = [_run_worker(kind, name, replicas, episodes, record, engine, options)
            for _ in range(REPEAT["times"])]
    best = max(runs, key=lambda r: r["episodes_per_second"])
    best["repeats"] = len(runs)
    return best


def _run_worker(kind: str, name: str, replicas: int, episodes: int,
                record: str, engine: str, options: str) -> dict[str, Any]:
    out = subprocess.run([sys.executable, __file__, "--worker", kind, "--machine", name,
                          "--replicas", str(replicas), "--episodes", str(episodes),
                          "--record", record, "--engine", engine, "--options", options],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--replicas", default="1000,10000",
                    help="replica counts of the paper's machine (default 1000,10000)")
    ap.add_argument("--episodes", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--py-replicas", type=int, default=PY_REPLICAS,
                    help="replicas actually run by pure Python (its rate is extrapolated)")
    ap.add_argument("--repeat", type=int, default=1, metavar="K",
                    help="run every configuration K times, keep the fastest (default 1)")
    ap.add_argument("--quick", action="store_true",
                    help="fewer configurations (paper at 10,000, the smallest layered one)")
    ap.add_argument("--context-free-only", action="store_true",
                    help="only the context-free machines and their regular twins (both engines "
                         "against hlsa.Learner)")
    ap.add_argument("--cf-replicas", type=int, default=CF_REPLICAS, metavar="N",
                    help=f"replicas of the numpy engine on context-free machines "
                         f"(default {CF_REPLICAS:,})")
    ap.add_argument("--cf-compiled-replicas", type=int, default=CF_COMPILED_REPLICAS,
                    metavar="N", help=f"replicas of the compiled engine on context-free "
                                      f"machines and their twins (default "
                                      f"{CF_COMPILED_REPLICAS:,})")
    ap.add_argument("--cf-learners", type=int, default=CF_LEARNERS, metavar="N",
                    help=f"hlsa.Learner replicas on context-free machines, run one after "
                         f"the other (default {CF_LEARNERS}; its rate is extrapolated)")
    ap.add_argument("--section", choices=["all", "sizes", "schemes"], default="all",
                    help="the replica and machine sizes, every scheme and valuation (with the "
                         "limit), or both (default)")
    ap.add_argument("--worker", choices=["vectorized", "python", "learner", "probe"],
                    help=argparse.SUPPRESS)
    ap.add_argument("--options", default="{}", help=argparse.SUPPRESS)
    ap.add_argument("--machine", default="paper", help=argparse.SUPPRESS)
    ap.add_argument("--record", default="metrics", help=argparse.SUPPRESS)
    ap.add_argument("--engine", default="numpy", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker == "probe":
        print(json.dumps(probe()))
        return
    if args.worker:
        print(json.dumps(worker(args.worker, args.machine, int(args.replicas), args.episodes,
                                args.record, args.engine, args.options)))
        return
    from hlsa.engines.compiled import available

    compiled = available()
    try:
        sizes = [int(x) for x in args.replicas.split(",")]
    except ValueError:
        ap.error(f"--replicas: not a list of whole numbers: {args.replicas!r}")
    REPEAT["times"] = max(1, args.repeat)
    if args.quick:
        sizes = [10000]
    print(f"HLSA runtime throughput; {platform.python_version()}, {platform.machine()}")
    rows = _sizes(args, sizes, compiled) if args.section != "schemes" else []
    schemes = ({} if args.section == "sizes" or args.context_free_only
               else _schemes(args.quick, compiled))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({
        "benchmark": "runtime_throughput", "python": platform.python_version(),
        "platform": platform.platform(), "rows": rows, "schemes": schemes}, indent=2) + "\n",
        encoding="utf-8")
    print(f"wrote {args.out.relative_to(ROOT) if args.out.is_relative_to(ROOT) else args.out}")


def _sizes(args: argparse.Namespace, sizes: list[int], compiled: bool) -> list[dict[str, Any]]:
    """The paper's machine by replica count and the machines by size, on both engines and
    pure Python (the first table)."""
    rows: list[dict[str, Any]] = []
    py: dict[str, dict[str, Any]] = {}
    configs = [("paper", n) for n in sizes] + [("paper-markov", 10000)]
    layered_names = list(LAYERED)[:1] if args.quick else list(LAYERED)
    configs += [(name, 10000) for name in layered_names]
    if args.context_free_only:
        configs = []
    # each context-free machine, then its regular twin (if it has one): side by side
    twin_of = {cf: t for t, cf in TWINS.items()}
    configs += [(x, args.cf_replicas) for name in CONTEXT_FREE
                for x in (name, twin_of.get(name)) if x is not None]
    for name, n in configs:
        if name in CONTEXT_FREE or name in TWINS:
            if name not in py:
                py[name] = run_worker("learner", name, args.cf_learners)
            vec = run_worker("vectorized", name, n)
            row = {"machine": name, "replicas": n, "vectorized": vec, "pure_python": py[name],
                   "speedup": vec["episodes_per_second"] / py[name]["episodes_per_second"]}
            if compiled:
                comp = run_worker("vectorized", name, args.cf_compiled_replicas,
                                  engine="compiled")
                row["compiled"] = comp
                row["compiled_speedup"] = (comp["episodes_per_second"] /
                                           py[name]["episodes_per_second"])
            if name in CONTEXT_FREE:        # whole tasks valued by the trees' hulls
                task = json.dumps({"valuation": "task"})
                row["task_valuation"] = {"numpy": run_worker("vectorized", name, n,
                                                             options=task)}
                if compiled:
                    row["task_valuation"]["compiled"] = run_worker(
                        "vectorized", name, args.cf_compiled_replicas, engine="compiled",
                        options=task)
            rows.append(row)
            continue
        if name not in py:
            py[name] = run_worker("python", name, args.py_replicas if "layered" not in name
                                  else max(20, args.py_replicas // 4))
        vec = run_worker("vectorized", name, n)
        row = {"machine": name, "replicas": n, "vectorized": vec, "pure_python": py[name],
               "speedup": vec["episodes_per_second"] / py[name]["episodes_per_second"]}
        if name in LAYERED:
            row["vectorized_all_trajectories"] = run_worker("vectorized", name, n, record="all")
        if compiled:
            comp = run_worker("vectorized", name, n, engine="compiled")
            row["compiled"] = comp
            row["compiled_speedup"] = (comp["episodes_per_second"] /
                                       py[name]["episodes_per_second"])
            if name in LAYERED:
                row["compiled_all_trajectories"] = run_worker("vectorized", name, n,
                                                              record="all", engine="compiled")
        rows.append(row)
    head = (f"{'machine':>14} {'replicas':>8} {'engine':>8} | {'eps/s':>10} {'exec/s':>11} "
            f"{'speedup':>8} | {'+MiB':>7} {'state B/r':>9} {'work B/r':>8} {'start+end':>9} | "
            f"{'all traj eps/s':>14} | {'python eps/s':>12}")
    print(head)
    print("-" * len(head))
    for row in rows:
        p = row["pure_python"]
        for v, speedup, allt in _engines(row):
            print(f"{row['machine']:>14} {v['replicas']:>8,} {v['engine']:>8} | "
                  f"{v['episodes_per_second']:>10,.0f} {v['executions_per_second']:>11,.0f} "
                  f"{speedup:>7.1f}x | {v['rss_above_imports_mib']:>7.1f} "
                  f"{v['state_bytes_per_replica']:>9,.0f} {v['working_bytes_per_replica']:>8,.0f} "
                  f"{v['overhead_episodes']:>8.1f}e | "
                  f"{(allt['episodes_per_second'] if allt else float('nan')):>14,.0f} | "
                  f"{p['episodes_per_second']:>11,.0f}*")
    print("* pure Python runs replicas one after the other: its rate is the same at every size "
          "(extrapolated); start+end: a run's cost beyond its episodes, in episodes")
    if any(r["machine"] in CONTEXT_FREE for r in rows):
        print("  cf-*, twin-*: the pure-Python reference is hlsa.Learner (ask/tell, with "
              "hlsa.Simulator)")
        for r in rows:
            if r["machine"] in CONTEXT_FREE or r["machine"] in TWINS:
                for v, _, _ in _engines(r):
                    n = v["replicas"] * v["episodes"]
                    print(f"  {r['machine']} ({v['engine']}): {v['productions'] / n:.3f} "
                          f"productions, {v['executions'] / n:.3f} executions per episode "
                          f"(measured)")
                if "task_valuation" in r:
                    rates = ", ".join(f"{e} {v['episodes_per_second']:,.0f} ({v['replicas']:,} "
                                      f"replicas)" for e, v in r["task_valuation"].items())
                    print(f"  {r['machine']}, valuation task: episodes/s {rates}")
    loads = [r["compiled"]["load_seconds"] for r in rows if "compiled" in r]
    if loads:
        print(f"  compiled engine: kernels loaded in {min(loads):.2f} to {max(loads):.2f} s per "
              f"process (before the clock; compiled once per machine, then cached)")
    for name in py:
        d = next(r["vectorized"]["description"] for r in rows if r["machine"] == name)
        print(f"  {name}: {d}")
    _goals(rows)
    return rows


# -- every scheme and valuation, and the limit ------------------------------------------

#: the schemes section's configurations: name -> options (beside the machine's own)
SCHEME_CASES: dict[str, dict[str, Any]] = {
    "paper": {},
    "pursuit": {"scheme": "pursuit", "step": 0.2},
    "lri": {"scheme": "lri", "step": 0.2},
    "thompson": {"scheme": "thompson"},
    "paper-task": {"valuation": "task"},
    "thompson-task": {"scheme": "thompson", "valuation": "task"},
    "top-two": {"scheme": "top-two"},
    "top-two-task": {"scheme": "top-two", "valuation": "task"},
    "page-hinkley": {"detect": "page-hinkley"},
    "ph-on-errors": {"detect": "page-hinkley", "ph_on": "error", "ph_scale": "estimate"},
    "context": {"estimates": "context"},
    "thompson-task-context": {"scheme": "thompson", "valuation": "task", "estimates": "context"},
}
#: machine -> (replicas, episodes) of the schemes section (small: every row is a process)
SCHEME_MACHINES = {"paper": (4000, 100), "layered-900": (500, 16)}
SCHEME_MACHINES_QUICK = {"paper": (2000, 60), "layered-155": (1000, 20)}


def episode_needs(lay: Any, st: Any, episodes: int) -> dict[str, float]:
    """What an episode must do at least, per replica, from a run's final state: its
    executions, the random numbers it draws (one per execution's outcome, one per choice
    among several actions or productions), and the bytes of the learning state it reads
    (the groups of the primitives executed and of the nonterminals used, in the compiled
    engine's block layout: 1 + 5K and 1 + 2K slots; with conditioned estimates, a context
    slot per execution too)."""
    import numpy as np

    N = st.n_replicas
    per = 1.0 / (N * episodes)
    size = st.R.dtype.itemsize
    k_act = np.array([len(r) for r in lay.primitive_actions])[lay.action_primitive]
    k_prod = np.array([len(r) for r in lay.nonterminal_productions])[lay.production_nonterminal]
    execs = st.executions.sum(axis=(0, 2)).astype(float)       # per action
    uses = st.uses.sum(axis=(0, 2)).astype(float)              # per production
    draws = execs.sum() + execs[k_act > 1].sum() + uses[k_prod > 1].sum()
    slots = 1 + (execs * (1 + 5 * k_act)).sum() * per + (uses * (1 + 2 * k_prod)).sum() * per
    block = (1 + 5 * lay.n_actions + lay.n_primitives + lay.n_nonterminals +
             2 * lay.n_productions) * size
    touched = min(slots * size, block)
    if st.R_ctx is not None:     # conditioned estimates: at least one slot per execution
        touched += execs.sum() * per * 2 * st.R_ctx.dtype.itemsize
    return {"executions": float(execs.sum() * per), "draws": float(draws * per),
            "bytes": float(2 * touched)}       # read, and written back


def probe() -> dict[str, float]:
    """This machine's rates: memory bandwidth (a large copy, bytes read and written per
    second) and random numbers (the compiled engine's SplitMix64 uniforms per second, one
    thread)."""
    import numpy as np

    a = np.ones(2 ** 25)                                     # 256 MiB
    b = np.empty_like(a)
    best = 0.0
    for _ in range(3):
        t0 = time.perf_counter()
        np.copyto(b, a)
        best = max(best, 2 * a.nbytes / (time.perf_counter() - t0))
    out = {"bandwidth": best, "draws_per_second": float("nan")}
    try:
        from hlsa.engines import _jit_rng
    except ImportError:
        return out
    z, g = _jit_rng.seed_streams(np.random.SeedSequence(0), 1)
    _jit_rng.draws(0, 10, 0.0, 0.0, z[0], g[0])
    n, rate = 2 ** 23, 0.0
    for _ in range(3):
        t0 = time.perf_counter()
        _jit_rng.draws(0, n, 0.0, 0.0, z[0], g[0])
        rate = max(rate, n / (time.perf_counter() - t0))
    out["draws_per_second"] = rate
    return out


def limit_seconds(needs: dict[str, float], rates: dict[str, float], threads: int) -> float:
    """A lower bound on the time of one replica's episode: its bytes at the machine's
    bandwidth (shared by the threads), or its random numbers at one stream's rate per
    thread, whichever takes longer."""
    mem = needs["bytes"] / rates["bandwidth"]
    rng = needs["draws"] / (rates["draws_per_second"] * threads)
    return max(mem, rng)


def _schemes(quick: bool, compiled: bool) -> dict[str, Any]:
    """Every scheme and valuation (and the detector) on both engines, the compact state
    beside the default on the compiled one; each row with its distance from the limit."""
    out = subprocess.run([sys.executable, __file__, "--worker", "probe"], capture_output=True,
                         text=True, check=True)
    rates = json.loads(out.stdout.strip().splitlines()[-1])
    threads = 1
    if compiled:
        import numba

        threads = int(numba.get_num_threads())
    rows: list[dict[str, Any]] = []
    machines = SCHEME_MACHINES_QUICK if quick else SCHEME_MACHINES
    engines = [("numpy", "full")] + ([("compiled", "full"), ("compiled", "compact")]
                                     if compiled else [])
    for name, (n, T) in machines.items():
        for case, extra in SCHEME_CASES.items():
            for engine, precision in engines:
                opts = {**extra, "precision": precision}
                v = run_worker("vectorized", name, n, T, record="none", engine=engine,
                               options=json.dumps(opts))
                bound = limit_seconds(v["needs"], rates, threads if engine == "compiled" else 1)
                per = v["per_episode"]       # a run's episodes alone (start-up and summary apart)
                rows.append({"machine": name, "case": case, "engine": engine,
                             "precision": precision, "replicas": n, "episodes": T,
                             "episodes_per_second": n / per,
                             "executions_per_second": n * v["needs"]["executions"] / per,
                             "state_bytes_per_replica": v["state_bytes_per_replica"],
                             "needs": v["needs"], "limit_episodes_per_second": 1 / bound,
                             "times_the_limit": per / n / bound})
    head = (f"{'machine':>12} {'case':>21} {'engine':>8} {'state':>7} | {'eps/s':>10} "
            f"{'/paper':>6} {'exec/s':>11} | {'B/ep':>6} {'draws':>6} {'limit eps/s':>12} "
            f"{'x limit':>7}")
    print()
    print(f"every scheme and valuation (record off, start-up apart; bandwidth "
          f"{rates['bandwidth'] / 1e9:.1f} GB/s, "
          f"{rates['draws_per_second'] / 1e6:.0f} M draws/s per thread, "
          f"{threads} compiled thread(s))")
    print(head)
    print("-" * len(head))
    for r in rows:
        base = next(b for b in rows if b["machine"] == r["machine"] and b["case"] == "paper"
                    and b["engine"] == r["engine"] and b["precision"] == r["precision"])
        print(f"{r['machine']:>12} {r['case']:>21} {r['engine']:>8} {r['precision']:>7} | "
              f"{r['episodes_per_second']:>10,.0f} "
              f"{r['episodes_per_second'] / base['episodes_per_second']:>6.2f} "
              f"{r['executions_per_second']:>11,.0f} | {r['needs']['bytes']:>6,.0f} "
              f"{r['needs']['draws']:>6.1f} {r['limit_episodes_per_second']:>12,.0f} "
              f"{r['times_the_limit']:>7.1f}")
    print("/paper: against the paper scheme on the same machine, engine and precision; "
          "x limit: the time per episode over the lower bound (bytes of state read and "
          "written at the copy bandwidth, or random numbers at the stream's rate)")
    return {"rates": rates, "threads": threads, "rows": rows}


def _engines(row: dict[str, Any]) -> list[tuple[dict[str, Any], float, dict[str, Any] | None]]:
    """(result, speedup over pure Python, all-trajectories result) per engine of a row."""
    out = [(row["vectorized"], row["speedup"], row.get("vectorized_all_trajectories"))]
    if "compiled" in row:
        out.append((row["compiled"], row["compiled_speedup"],
                    row.get("compiled_all_trajectories")))
    return out


def _goals(rows: list[dict[str, Any]]) -> None:
    """The goals of the engine, measured, per engine."""
    def find(name: str, n: int = 10000) -> dict[str, Any] | None:
        return next((r for r in rows if r["machine"] == name and r["replicas"] == n), None)

    def say(text: str, ok: bool) -> None:
        print(f"goal: {text}: {'met' if ok else 'NOT met'}")

    paper, markov, small = find("paper"), find("paper-markov"), find("layered-155")
    largest = next((r for r in reversed(rows) if r["machine"] in LAYERED), None)
    if small is not None:
        for v, speedup, _ in _engines(small):
            say(f"layered-155 at 10,000 replicas >= 40x pure Python ({v['engine']}): "
                f"{speedup:.1f}x", speedup >= 40)
            twenty = v["per_episode"] * (20 + v["overhead_episodes"] + 1)
            say(f"a 20-episode run of layered-155 < 2 x 20 episodes' time ({v['engine']}): "
                f"{twenty:.2f} s against {40 * v['per_episode']:.2f} s",
                twenty < 40 * v["per_episode"])
    if paper is not None:
        eps = paper["vectorized"]["episodes_per_second"]
        say(f"paper machine at 10,000 replicas no slower than before (about 2.7 M/s, numpy): "
            f"{eps:,.0f}/s", eps >= 2.7e6)
        if largest is not None:
            for (v, _, _), (big, _, _) in zip(_engines(paper), _engines(largest), strict=False):
                ratio = v["executions_per_second"] / big["executions_per_second"]
                say(f"executions/s on {largest['machine']} within 2x of the paper's "
                    f"({v['engine']}): the paper's is {ratio:.1f}x", ratio <= 2.0)
    if markov is not None:
        eps = markov["vectorized"]["episodes_per_second"]
        say(f"paper machine with Markov changes of state >= 2 M episodes/s (numpy): "
            f"{eps:,.0f}/s", eps >= 2e6)
    for t, cf in TWINS.items():
        a = next((r for r in rows if r["machine"] == cf and "compiled" in r), None)
        b = next((r for r in rows if r["machine"] == t and "compiled" in r), None)
        if a is None or b is None:
            continue
        ratio = a["compiled"]["episodes_per_second"] / b["compiled"]["episodes_per_second"]
        say(f"{cf} on the compiled engine >= half the episodes/s of its regular twin {t} "
            f"(the same productions and executions per episode): {ratio:.2f}x", ratio >= 0.5)
    for r in rows:
        for v, _, _ in _engines(r):
            if v["working_bytes_per_replica"] > v["state_bytes_per_replica"]:
                print(f"goal: working arrays no larger than the learning state on "
                      f"{r['machine']} ({v['engine']}): NOT met")


if __name__ == "__main__":
    main()
