"""Fig. 3, top, of Lima & Saridis: the plain learning scheme with the lights on.

50 replicas (the paper's "sample functions") of 150 task runs of Grab-Strut
(specs/grab_strut.hgd) in state lights_on (specs/grab_strut_lights_on.toml),
with the default semantics: Nikolic & Fu's scheme with gamma(n) = 1/(n+1) at
both stages, R(0) = 0.5 with no confidence, no forgetting. Plots, against
the iteration, the probabilities and J estimates of S's conflicting
productions 0 (S -> e3 A) and 1 (S -> A), and of B's (B -> e2, B -> e5):
mean over replicas with a ±1 standard deviation band, the true J dotted.

    python benchmarks/paper/fig3_plain.py [--seed S] [--out PNG] [--json FILE]

Writes docs/images/paper_fig3_plain.png and benchmarks/results/paper_fig3_plain.json.
"""

from __future__ import annotations

from typing import Any

import hlsa
import numpy as np
import paperlib as pl

EPISODES = 150
REPLICAS = 50
STATE = "lights_on"
CHECKPOINTS = (10, 25, 50, 100, 150)


def run(seed: int, replicas: int = REPLICAS) -> tuple[hlsa.RunResult, dict[str, Any]]:
    """The plain run and the numbers it plots."""
    m = pl.machine("grab_strut")
    sc = pl.scenario("grab_strut_lights_on", m)
    result = hlsa.simulate(m, sc, pl.COMMAND, episodes=EPISODES, replicas=replicas, seed=seed)
    initial = pl.initial_estimates(m, STATE)
    s = result.layout.state_index(STATE)
    true_J = {t: float(result.truth.production_cost[s, pl.production_id(result, t)])
              for t in (pl.S_E3A, pl.S_A, pl.B_E2, pl.B_E5)}
    curves = {t: pl.series(result, STATE, t, initial) for t in true_J}
    final_p = result.state.p[s, pl.production_id(result, pl.S_E3A)]
    data: dict[str, Any] = {
        "figure": "Fig. 3 top: plain scheme, lights on",
        "machine": "specs/grab_strut.hgd", "machine_sha256": m.sha256(),
        "scenario": "specs/grab_strut_lights_on.toml", "state": STATE,
        "episodes": EPISODES, "replicas": replicas, "seed": seed,
        "options": result.options.to_dict(),
        "x": "iteration: task runs done (0 = before any run)",
        "true_J": true_J,
        "curves": {t: {k: pl.to_list(v) for k, v in c.items()} for t, c in curves.items()},
        "summary": {
            "mean_p_S_e3A_at": {str(k): float(curves[pl.S_E3A]["p_mean"][k])
                                for k in CHECKPOINTS},
            "mean_p_B_e2_at": {str(k): float(curves[pl.B_E2]["p_mean"][k])
                               for k in CHECKPOINTS},
            "first_iteration_mean_p_S_e3A_ge_0.9":
                pl.first_reaching(curves[pl.S_E3A]["p_mean"], 0.9),
            "fraction_S_e3A_most_probable_at_150":
                pl.fraction_most_probable(result, STATE, pl.S_E3A),
            "fraction_p_S_e3A_ge_0.9_at_150": float((final_p >= 0.9).mean()),
            "fraction_p_S_e3A_le_0.1_at_150": float((final_p <= 0.1).mean()),
            "at_optimum_at_150": result.at_optimum[STATE],
        },
    }
    return result, data


def draw(data: dict[str, Any], path: Any) -> None:
    """S's subset (top row) and B's (bottom row): p left, J estimate right."""
    fig, axes = pl.figure(2, 2, (10.0, 6.2))
    x = np.arange(data["episodes"] + 1)
    curves, true_J = data["curves"], data["true_J"]
    subsets = (("S", ((pl.S_E3A, "production 0: S -> e3 A *"),
                      (pl.S_A, "production 1: S -> A"))),
               ("B", ((pl.B_E2, "B -> e2 *"), (pl.B_E5, "B -> e5"))))
    for r, (name, prods) in enumerate(subsets):
        ax_p, ax_j = axes[r, 0], axes[r, 1]
        for k, (text, label) in enumerate(prods):
            c, color = curves[text], f"C{k}"
            pl.band(ax_p, x, np.array(c["p_mean"]), np.array(c["p_std"]), color, label,
                    clip=True)
            pl.band(ax_j, x, np.array(c["J_mean"]), np.array(c["J_std"]), color, label)
            ax_j.axhline(true_J[text], color=color, ls=":", lw=1.0)
        ax_p.set_ylim(-0.02, 1.02)
        ax_p.set_ylabel(f"probability ({name})")
        ax_j.set_ylabel(f"J estimate ({name})")
        ax_p.legend(fontsize="small", loc="center right")
        ax_j.legend(fontsize="small", loc="upper right", title="dotted: true J",
                    title_fontsize="x-small")
        for ax in (ax_p, ax_j):
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("iteration (task runs)")
    fig.suptitle(f"Plain scheme, lights on: mean ± std over {data['replicas']} replicas "
                 f"(seed {data['seed']}); * = optimal", fontsize="medium")
    pl.save(fig, path)


def main(argv: list[str] | None = None) -> int:
    """Run, draw, write the JSON, print the key numbers."""
    ap = pl.parser(__doc__, "fig3_plain")
    ap.add_argument("--replicas", type=int, default=REPLICAS,
                    help=f"replicas (sample functions), default {REPLICAS}")
    args = ap.parse_args(argv)
    _, data = run(args.seed, args.replicas)
    draw(data, args.out)
    pl.write_json(args.json, data)
    sm = data["summary"]
    print(f"plain scheme, lights on: {data['replicas']} replicas x {data['episodes']} runs, "
          f"seed {data['seed']}")
    pl.print_table(["iteration", *[str(k) for k in CHECKPOINTS]],
                   [["mean p(S -> e3 A)", *sm["mean_p_S_e3A_at"].values()],
                    ["mean p(B -> e2)", *sm["mean_p_B_e2_at"].values()]])
    print()
    pl.print_table(["at iteration 150", "value"], [
        ["replicas with S -> e3 A most probable", sm["fraction_S_e3A_most_probable_at_150"]],
        ["replicas with p(S -> e3 A) >= 0.9", sm["fraction_p_S_e3A_ge_0.9_at_150"]],
        ["replicas with p(S -> e3 A) <= 0.1", sm["fraction_p_S_e3A_le_0.1_at_150"]],
        ["replicas at the optimum (runtime's definition)", sm["at_optimum_at_150"]],
        ["first iteration with mean p(S -> e3 A) >= 0.9",
         sm["first_iteration_mean_p_S_e3A_ge_0.9"]],
    ])
    print(f"\nwrote {pl.rel(args.out)} and {pl.rel(args.json)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
