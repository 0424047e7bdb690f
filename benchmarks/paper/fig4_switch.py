"""Fig. 4 of Lima & Saridis: an unacknowledged switch, learned with bottom-stage forgetting.

One sample (one replica) of 400 task runs of Grab-Strut (specs/grab_strut.hgd)
in specs/grab_strut_lights_off.toml: the lights go off before run 151 and the
machine is not told, so it keeps learning in its lights_on automata. The
bottom stage uses a recursive sample mean with forgetting factor
f_R = f_q = 0.95 (memory about 1/(1 - f) = 20 executions of an action); the
top stage is the plain Nikolic & Fu scheme (f_p = 1), as in the paper. The
figure shows the sample's probabilities and J estimates of S -> e3 A and
S -> A, its reliability estimates of the two stereo algorithms (recomputed
from the run's trace and checked against the run's final state), and, over
STATS replicas, the fraction whose most probable S production is S -> A, with
and without forgetting, in this scenario and in the milder
specs/grab_strut_lights_off_mild.toml.

"Learned the change" (per replica): S -> e3 A most probable after run 150
(the lights-on optimum was learned) and S -> A most probable after run 400.
Fractions at intermediate runs come from runs of that many episodes with the
same seed, whose replicas are the first runs of the 400-run ones.

    python benchmarks/paper/fig4_switch.py [--seed S] [--out PNG] [--json FILE]

Writes docs/images/paper_fig4_switch.png and benchmarks/results/paper_fig4_switch.json.
"""

from __future__ import annotations

import io
import json
from typing import Any

import hlsa
import numpy as np
import paperlib as pl
from hlsa.learning.estimates import production_cost

EPISODES = 400
SWITCH = 150
FORGETTING = 0.95
STATS = 200
BELIEVED = "lights_on"
TRUE_AFTER = "lights_off"
STEREO = ("a31", "a32")
GRID = tuple(range(SWITCH, EPISODES + 1, 25))
SCENARIOS = {"lights_off": "grab_strut_lights_off", "lights_off_mild": "grab_strut_lights_off_mild"}
#: (label, f_R = f_q, f_p); the first two are plotted on the GRID.
VARIANTS: tuple[tuple[str, float, float], ...] = (
    ("no forgetting", 1.0, 1.0),
    ("bottom stage f = 0.95", FORGETTING, 1.0),
    ("bottom stage f = 0.98", 0.98, 1.0),
    ("bottom stage f = 0.90", 0.90, 1.0),
    ("bottom f = 0.95, top f_p = 0.95 (not the paper's)", FORGETTING, FORGETTING),
)


def sample(m: hlsa.Machine, sc: hlsa.Scenario, seed: int) -> dict[str, Any]:
    """The single sample: p, J of S's productions and R of the stereo actions against x."""
    opt = hlsa.Options(f_R=FORGETTING, f_q=FORGETTING)
    buf = io.StringIO()
    result = hlsa.simulate(m, sc, pl.COMMAND, episodes=EPISODES, replicas=1, seed=seed,
                           options=opt, trace=buf)
    lay = result.layout
    s = lay.state_index(BELIEVED)
    initial = pl.initial_estimates(m, BELIEVED)
    curves = {t: pl.series(result, BELIEVED, t, initial) for t in (pl.S_E3A, pl.S_A)}
    # R of the stereo actions after each run: docs/runtime.md step 4a on the traced outcomes
    ids = {a: pl.action_index(lay, a) for a in STEREO}
    cur = {a: float(lay.prior[s, i]) for a, i in ids.items()}
    W = {a: float(lay.confidence[s, i]) for a, i in ids.items()}
    R = {a: [v] for a, v in cur.items()}
    for line in buf.getvalue().splitlines():
        row = json.loads(line)
        for a, ok in zip(row["actions"], row["outcomes"], strict=True):
            if a in cur:
                W[a] = FORGETTING * W[a] + 1.0
                cur[a] += (float(ok) - cur[a]) / W[a]
        for a, v in cur.items():
            R[a].append(v)
    for a, i in ids.items():
        assert len(R[a]) == EPISODES + 1
        assert R[a][-1] == float(result.state.R[s, i, 0]), "trace replay != run"
    p_A, J_e3A = curves[pl.S_A]["p_mean"], curves[pl.S_E3A]["J_mean"]
    return {
        "options": opt.to_dict(),
        "p": {t: pl.to_list(c["p_mean"]) for t, c in curves.items()},
        "J": {t: pl.to_list(c["J_mean"]) for t, c in curves.items()},
        "R": {a: pl.to_list(np.array(v)) for a, v in R.items()},
        "p_S_e3A_at_150": float(curves[pl.S_E3A]["p_mean"][SWITCH]),
        "p_S_A_at_400": float(p_A[EPISODES]),
        "first_run_J_S_e3A_above_J_S_A_after_switch":
            pl.first_reaching(J_e3A, 0.5 + 1e-12, SWITCH + 1),
        "first_run_p_S_A_above_0.5_after_switch": pl.first_reaching(p_A, 0.5 + 1e-12,
                                                                     SWITCH + 1),
        "learned_the_change": bool(curves[pl.S_E3A]["p_mean"][SWITCH] > 0.5
                                   and p_A[EPISODES] > 0.5),
        "pre_switch_runs_with_J_S_e3A_above_0.5": int((J_e3A[1:SWITCH + 1] > 0.5).sum()),
    }


def prefers(result: hlsa.RunResult, text: str) -> np.ndarray:
    """[N] True where `text` is the most probable production of its subset (believed state)."""
    lay, st = result.layout, result.state
    s, i = lay.state_index(BELIEVED), pl.production_id(result, text)
    rows = lay.nonterminal_productions[int(lay.production_nonterminal[i])]
    return np.all([st.p[s, i] > st.p[s, r] for r in rows if r != i], axis=0)


def statistics(m: hlsa.Machine, sc: hlsa.Scenario, seed: int, replicas: int, f: float,
               f_p: float, grid: tuple[int, ...]) -> dict[str, Any]:
    """Over `replicas` replicas: who had learned the lights-on optimum, who learned the change."""
    opt = hlsa.Options(f_R=f, f_q=f, f_p=f_p)
    runs = {k: hlsa.simulate(m, sc, pl.COMMAND, episodes=k, replicas=replicas, seed=seed,
                             options=opt, record=False) for k in sorted({SWITCH, *grid})}
    pre = prefers(runs[SWITCH], pl.S_E3A)
    post = {k: prefers(r, pl.S_A) for k, r in runs.items()}
    end = runs[EPISODES]
    lay = end.layout
    s = lay.state_index(BELIEVED)
    J = {t: production_cost(lay, end.state.R[s], end.state.q[s], pl.production_id(end, t),
                            opt.propagation) for t in (pl.S_E3A, pl.S_A)}
    learned = pre & post[EPISODES]
    i_A = pl.production_id(end, pl.S_A)
    before = runs[SWITCH]
    q = before.state.q[s]
    a31, a32 = (pl.action_index(lay, a) for a in STEREO)
    return {
        "f_R": f, "f_q": f, "f_p": f_p,
        "S_e3A_most_probable_at_150": float(pre.mean()),
        "a31_most_probable_at_150": float((q[a31] > q[a32]).mean()),
        "at_optimum_at_150": before.at_optimum[BELIEVED],
        "S_A_most_probable_at": {str(k): float(v.mean()) for k, v in post.items()},
        "learned_the_change": float(learned.mean()),
        "learned_given_lights_on_learned": float(learned.sum() / max(1, pre.sum())),
        "J_S_A_below_J_S_e3A_at_400": float((J[pl.S_A] < J[pl.S_E3A]).mean()),
        "mean_p_S_A_at_400": float(end.state.p[s, i_A].mean()),
    }


def run(seed: int, replicas: int = STATS) -> dict[str, Any]:
    """The sample and the statistics of every scenario and variant."""
    m = pl.machine("grab_strut")
    scenarios = {k: pl.scenario(v, m) for k, v in SCENARIOS.items()}
    sc = scenarios["lights_off"]
    lay = hlsa.Layout.of(m)
    on, off = lay.state_index(BELIEVED), lay.state_index(TRUE_AFTER)
    truth = hlsa.GroundTruth.compute(lay, sc.reliability, lay.command_index(pl.COMMAND))
    prod = {t: next(i for i in range(lay.n_productions) if lay.production_text[i] == t)
            for t in (pl.S_E3A, pl.S_A)}
    data: dict[str, Any] = {
        "figure": "Fig. 4: unacknowledged switch lights_on -> lights_off before run 151",
        "machine": "specs/grab_strut.hgd", "machine_sha256": m.sha256(),
        "scenarios": {k: f"specs/{v}.toml" for k, v in SCENARIOS.items()},
        "episodes": EPISODES, "switch_after_run": SWITCH, "seed": seed,
        "x": "run: task runs done (0 = before any run)",
        "true_J": {t: {"before": float(truth.production_cost[on, i]),
                       "after": float(truth.production_cost[off, i])} for t, i in prod.items()},
        "true_R": {a: {"before": float(sc.reliability[on, lay.actions.index(a)]),
                       "after": float(sc.reliability[off, lay.actions.index(a)])}
                   for a in STEREO},
        "sample": sample(m, sc, seed),
        "stats_replicas": replicas, "grid": list(GRID), "statistics": {},
    }
    for name, scen in scenarios.items():
        data["statistics"][name] = [
            {"variant": label, **statistics(m, scen, seed, replicas, f, f_p,
                                            GRID if k < 2 else (250, EPISODES))}
            for k, (label, f, f_p) in enumerate(VARIANTS)]
    return data


def _step(ax: Any, before: float, after: float, color: str) -> None:
    ax.plot([0, SWITCH, SWITCH, EPISODES], [before, before, after, after], color=color,
            ls=":", lw=1.0)


def draw(data: dict[str, Any], path: Any) -> None:
    """Four stacked panels sharing the run axis; the switch is the dashed line."""
    fig, axes = pl.figure(4, 1, (9.0, 9.6))
    ax_p, ax_j, ax_r, ax_f = axes[:, 0]
    x = np.arange(EPISODES + 1)
    smp = data["sample"]
    labels = ((pl.S_E3A, "production 0: S -> e3 A"), (pl.S_A, "production 1: S -> A"))
    for k, (text, label) in enumerate(labels):
        ax_p.plot(x, smp["p"][text], color=f"C{k}", lw=1.4, label=label)
        ax_j.plot(x, smp["J"][text], color=f"C{k}", lw=1.2, label=label)
        t = data["true_J"][text]
        _step(ax_j, t["before"], t["after"], f"C{k}")
    for k, a in enumerate(STEREO):
        ax_r.plot(x, smp["R"][a], color=f"C{k + 2}", lw=1.2, label=f"R estimate of {a}")
        t = data["true_R"][a]
        _step(ax_r, t["before"], t["after"], f"C{k + 2}")
    ax_r.axhline(0.85, color="k", lw=0.7, ls="-.", label="0.85: J(S -> e3 A) = 0.5")
    cross = smp["first_run_p_S_A_above_0.5_after_switch"]
    if cross is not None:
        ax_p.axvline(cross, color="C1", ls="--", lw=0.8)
        ax_p.annotate(f"S -> A most probable from run {cross}", (cross, 0.5),
                      xytext=(5, 18), textcoords="offset points", fontsize="small")
    ax_p.set_title(f"one sample (seed {data['seed']}), bottom-stage forgetting f_R = f_q = "
                   f"{FORGETTING}; lights off, unobserved, after run {SWITCH}",
                   fontsize="medium")
    ax_p.set_ylabel("probability (S)")
    ax_p.set_ylim(-0.02, 1.02)
    ax_j.set_ylabel("J estimate (S)")
    ax_j.set_title("dotted: true J before / after the switch", fontsize="small")
    ax_r.set_ylabel("reliability")
    ax_r.set_title("bottom stage, stereo vision (e3): estimates in the lights_on automaton",
                   fontsize="small")
    styles = {"lights_off": "-", "lights_off_mild": "--"}
    for name, rows in data["statistics"].items():
        for k, row in enumerate(rows[:2]):
            xs = [int(g) for g in row["S_A_most_probable_at"]]
            ax_f.plot(xs, list(row["S_A_most_probable_at"].values()), marker="o", ms=3,
                      color=f"C{k + 4}", ls=styles[name], label=f"{name}: {row['variant']}")
    ax_f.set_ylim(-0.02, 1.02)
    ax_f.set_ylabel("fraction")
    ax_f.set_title(f"{data['stats_replicas']} replicas: fraction with S -> A most probable "
                   f"(same seed)", fontsize="small")
    ax_f.set_xlabel("run (task runs)")
    for ax in axes[:, 0]:
        ax.axvline(SWITCH, color="k", ls="--", lw=0.9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize="x-small", loc="center left" if ax is ax_f else "best")
    ax_f.set_xlim(ax_p.get_xlim())
    pl.save(fig, path)


def main(argv: list[str] | None = None) -> int:
    """Run, draw, write the JSON, print the key numbers."""
    ap = pl.parser(__doc__, "fig4_switch")
    ap.add_argument("--replicas", type=int, default=STATS,
                    help=f"replicas of the statistics (default {STATS})")
    args = ap.parse_args(argv)
    data = run(args.seed, args.replicas)
    draw(data, args.out)
    pl.write_json(args.json, data)
    smp = data["sample"]
    print(f"one sample, seed {data['seed']}, f_R = f_q = {FORGETTING}, lights off unobserved "
          f"after run {SWITCH}:")
    pl.print_table(["", "value"], [
        ["p(S -> e3 A) after run 150", smp["p_S_e3A_at_150"]],
        ["runs 1-150 with J(S -> e3 A) > 0.5", smp["pre_switch_runs_with_J_S_e3A_above_0.5"]],
        ["first run after the switch with J(S -> e3 A) > J(S -> A)",
         smp["first_run_J_S_e3A_above_J_S_A_after_switch"]],
        ["first run after the switch with p(S -> A) > 0.5",
         smp["first_run_p_S_A_above_0.5_after_switch"]],
        ["p(S -> A) after run 400", smp["p_S_A_at_400"]],
        ["learned the change", smp["learned_the_change"]],
    ])
    for name, rows in data["statistics"].items():
        print(f"\n{data['stats_replicas']} replicas, {data['scenarios'][name]}, seed "
              f"{data['seed']}:")
        pl.print_table(
            ["variant", "e3A best @150", "a31 best @150", "optimum @150", "A best @250",
             "A best @400", "learned change", "learned | e3A@150", "J(A)<J(e3A) @400",
             "mean p(A) @400"],
            [[r["variant"], r["S_e3A_most_probable_at_150"], r["a31_most_probable_at_150"],
              r["at_optimum_at_150"], r["S_A_most_probable_at"]["250"],
              r["S_A_most_probable_at"][str(EPISODES)],
              r["learned_the_change"], r["learned_given_lights_on_learned"],
              r["J_S_A_below_J_S_e3A_at_400"], r["mean_p_S_A_at_400"]] for r in rows])
    print(f"\nwrote {pl.rel(args.out)} and {pl.rel(args.json)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
