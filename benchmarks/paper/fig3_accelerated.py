"""Fig. 3, top and bottom, of Lima & Saridis: plain learning against accelerated learning.

The plain machine (specs/grab_strut.hgd: R(0) = 0.5, no confidence) and the
accelerated one (specs/grab_strut_accelerated.hgd: the designer's R(0)
weighted by `confidence 10`), each 50 replicas of 150 task runs with the
lights on, the same seed. Top row plain, bottom row accelerated: p and J
estimate of S's productions 0 (S -> e3 A, optimal) and 1 (S -> A).

How much faster, measured on the mean over replicas of p(S -> e3 A): the
first iteration at which it reaches 0.9 (and 0.95), from longer runs
(from a LONG-run run when 150 runs do not reach it; its first 150 are the
plotted ones); and at iteration
150 the fraction of replicas whose most probable S production is the optimal
one. The same numbers over 1000 replicas, and a sweep of the confidence
factor and two variants, say how much rests on the 50-replica sample.

    python benchmarks/paper/fig3_accelerated.py [--seed S] [--out PNG] [--json FILE]

Writes docs/images/paper_fig3_accelerated.png and
benchmarks/results/paper_fig3_accelerated.json.
"""

from __future__ import annotations

from typing import Any

import hlsa
import numpy as np
import paperlib as pl

EPISODES = 150
LONG = 1000
REPLICAS = 50
BIG = 1000
STATE = "lights_on"
CONFIDENCES = (0, 1, 2, 5, 10, 20, 50)


def with_priors(m: hlsa.Machine, confidence: float | None = None,
                e3_prior: float | None = None) -> hlsa.Machine:
    """A copy of `m` with every action's confidence replaced, or e3's lights_on priors."""
    data = m.model_dump()
    on = m.states.index(STATE)
    for prim in data["primitives"]:
        for act in prim["actions"]:
            if confidence is not None:
                act["confidence"] = [float(confidence)] * len(act["confidence"])
            if e3_prior is not None and prim["name"] == "e3":
                act["prior"][on] = e3_prior
    return hlsa.Machine.model_validate(data)


def measure(m: hlsa.Machine, sc: hlsa.Scenario, seed: int, replicas: int,
            options: hlsa.Options | None = None,
            short: hlsa.RunResult | None = None) -> dict[str, Any]:
    """Convergence numbers of one machine: crossings of the mean p, state at 150.

    `short` is the 150-run run when already done. The recorded trajectories of a
    longer run with the same seed begin with exactly those of the 150-run run, so
    the LONG-run run is needed only when a threshold is not reached by 150.
    """
    if short is None:
        short = hlsa.simulate(m, sc, pl.COMMAND, episodes=EPISODES, replicas=replicas,
                              seed=seed, options=options)
    initial = pl.initial_estimates(m, STATE)
    p = pl.series(short, STATE, pl.S_E3A, initial)["p_mean"]
    if pl.first_reaching(p, 0.95) is None:
        long = hlsa.simulate(m, sc, pl.COMMAND, episodes=LONG, replicas=replicas, seed=seed,
                             options=options)
        p_long = pl.series(long, STATE, pl.S_E3A, initial)["p_mean"]
        assert np.array_equal(p_long[:EPISODES + 1], p), "runs of one seed share a prefix"
        p = p_long
    final = short.state.p[short.layout.state_index(STATE), pl.production_id(short, pl.S_E3A)]
    return {
        "first_iteration_mean_p_ge_0.9": pl.first_reaching(p, 0.9),
        "first_iteration_mean_p_ge_0.95": pl.first_reaching(p, 0.95),
        "mean_p_at_150": float(p[EPISODES]),
        "fraction_most_probable_at_150": pl.fraction_most_probable(short, STATE, pl.S_E3A),
        "fraction_p_ge_0.9_at_150": float((final >= 0.9).mean()),
        "at_optimum_at_150": short.at_optimum[STATE],
    }


def run(seed: int, replicas: int = REPLICAS) -> dict[str, Any]:
    """Both machines' plotted curves and the numbers that compare them."""
    plain = pl.machine("grab_strut")
    acc = pl.machine("grab_strut_accelerated")
    sc = pl.scenario("grab_strut_lights_on", plain)
    out: dict[str, Any] = {
        "figure": "Fig. 3: plain (top) and accelerated (bottom), lights on",
        "machines": {"plain": "specs/grab_strut.hgd",
                     "accelerated": "specs/grab_strut_accelerated.hgd"},
        "machine_sha256": {"plain": plain.sha256(), "accelerated": acc.sha256()},
        "scenario": "specs/grab_strut_lights_on.toml", "state": STATE,
        "episodes": EPISODES, "long_episodes": LONG, "replicas": replicas, "seed": seed,
        "x": "iteration: task runs done (0 = before any run)",
        "curves": {}, "measures": {}, "measures_1000": {}, "sweep": [],
    }
    for name, m in (("plain", plain), ("accelerated", acc)):
        result = hlsa.simulate(m, sc, pl.COMMAND, episodes=EPISODES, replicas=replicas,
                               seed=seed)
        initial = pl.initial_estimates(m, STATE)
        out["curves"][name] = {t: {k: pl.to_list(v)
                                   for k, v in pl.series(result, STATE, t, initial).items()}
                               for t in (pl.S_E3A, pl.S_A)}
        s = result.layout.state_index(STATE)
        out["true_J"] = {t: float(result.truth.production_cost[s, pl.production_id(result, t)])
                         for t in (pl.S_E3A, pl.S_A)}
        out["measures"][name] = measure(m, sc, seed, replicas, short=result)
        out["measures_1000"][name] = measure(m, sc, seed, BIG)
    variants: list[tuple[str, hlsa.Machine, hlsa.Options | None]] = [
        ("plain (R(0) = 0.5, confidence 0)", plain, None)]
    variants += [(f"designer's priors, confidence {c}", with_priors(acc, confidence=c), None)
                 for c in CONFIDENCES]
    variants += [("confidence 10, e3 priors 0.6 (pessimistic designer)",
                  with_priors(acc, e3_prior=0.6), None),
                 ("confidence 10 + top-stage forgetting f_p = 0.9 (not the paper's)", acc,
                  hlsa.Options(f_p=0.9))]
    for label, m, opt in variants:
        out["sweep"].append({"variant": label, **measure(m, sc, seed, BIG, opt)})
    return out


def draw(data: dict[str, Any], path: Any) -> None:
    """Plain (top row) and accelerated (bottom row): p left, J estimate right."""
    fig, axes = pl.figure(2, 2, (10.0, 6.2))
    x = np.arange(data["episodes"] + 1)
    labels = ((pl.S_E3A, "production 0: S -> e3 A *"), (pl.S_A, "production 1: S -> A"))
    for r, name in enumerate(("plain", "accelerated")):
        ax_p, ax_j = axes[r, 0], axes[r, 1]
        for k, (text, label) in enumerate(labels):
            c, color = data["curves"][name][text], f"C{k}"
            pl.band(ax_p, x, np.array(c["p_mean"]), np.array(c["p_std"]), color, label,
                    clip=True)
            pl.band(ax_j, x, np.array(c["J_mean"]), np.array(c["J_std"]), color, label)
            ax_j.axhline(data["true_J"][text], color=color, ls=":", lw=1.0)
        m = data["measures"][name]
        hit = m["first_iteration_mean_p_ge_0.9"]
        if hit is not None and hit <= data["episodes"]:
            ax_p.axvline(hit, color="k", ls="--", lw=0.8)
        when = (f"only after {LONG}" if hit is None else f"at iteration {hit}"
                + (" (beyond the plot)" if hit is not None and hit > data["episodes"] else ""))
        ax_p.axhline(0.9, color="k", ls=":", lw=0.7)
        ax_p.set_title(f"{name}: mean p(S -> e3 A) reaches 0.9 {when}", fontsize="medium")
        ax_j.set_title(f"{name}: J estimates (dotted: true J)", fontsize="medium")
        ax_p.set_ylim(-0.02, 1.02)
        ax_p.set_ylabel("probability (S)")
        ax_j.set_ylabel("J estimate (S)")
        ax_p.legend(fontsize="small", loc="center right")
        ax_j.set_ylim(0.28, 0.88)
        ax_j.legend(fontsize="small", loc="upper right")
        for ax in (ax_p, ax_j):
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("iteration (task runs)")
    fig.suptitle(f"Lights on, mean ± std over {data['replicas']} replicas (seed "
                 f"{data['seed']}); bottom: R(0) weighted by confidence 10", fontsize="medium")
    pl.save(fig, path)


def main(argv: list[str] | None = None) -> int:
    """Run, draw, write the JSON, print the key numbers."""
    ap = pl.parser(__doc__, "fig3_accelerated")
    ap.add_argument("--replicas", type=int, default=REPLICAS,
                    help=f"replicas (sample functions) plotted, default {REPLICAS}")
    args = ap.parse_args(argv)
    data = run(args.seed, args.replicas)
    draw(data, args.out)
    pl.write_json(args.json, data)
    print(f"lights on, seed {data['seed']}; mean p = mean over replicas of p(S -> e3 A); "
          f"'-': not within {LONG} runs")
    head = ["", "mean p>=0.9 at", "mean p>=0.95 at", "mean p @150", "most prob. @150",
            "p>=0.9 @150", "at optimum @150"]
    keys = ["first_iteration_mean_p_ge_0.9", "first_iteration_mean_p_ge_0.95", "mean_p_at_150",
            "fraction_most_probable_at_150", "fraction_p_ge_0.9_at_150", "at_optimum_at_150"]
    rows = [[f"{name}, {n} replicas", *[data[block][name][k] for k in keys]]
            for block, n in (("measures", data["replicas"]), ("measures_1000", BIG))
            for name in ("plain", "accelerated")]
    pl.print_table(head, rows)
    print(f"\nsweep ({BIG} replicas):")
    pl.print_table(["variant", *head[1:]], [[v["variant"], *[v[k] for k in keys]]
                                            for v in data["sweep"]])
    print(f"\nwrote {pl.rel(args.out)} and {pl.rel(args.json)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
