"""One figure per machine: the learning curves of every scheme and baseline.

Columns are the option variants run on the machine (plain, forgetting, each
detector), rows the fraction of replicas preferring the whole-task optimum,
the fraction preferring the per-production optimum (both against the episode,
on a log scale for runs of 2000 episodes or more), and the cumulative regret in
true whole-task J over the first 1000 episodes. A scheme has one colour, solid with per-production
valuation and dashed with whole-task valuation; the flat bandits are grey,
the same in every column. With `by_name`, every HLSA configuration has its
own colour, solid, named in the legend (for configurations that share a scheme
and a valuation). Drawn on matplotlib's Agg canvas without version
metadata, so the same numbers give the same PNG bytes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from contenders import Contender, Outcome

DPI = 90
#: the regret row's horizon (the metric's)
REGRET_EPISODES = 1000
COLOURS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
           "tab:pink", "tab:olive", "tab:cyan"]
GREYS = ["0.15", "0.45", "0.65", "0.8"]
BANDIT_STYLES = [(0, (1, 1)), (0, (4, 1, 1, 1)), (0, (6, 2)), (0, (2, 2))]


def draw(path: Path, title: str, outcomes: list[Outcome], switch: int | None,
         by_name: bool = False) -> None:
    """Write the figure of one machine to `path` (PNG); `by_name`: a colour per configuration."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    hlsa_out = [o for o in outcomes if o.contender.kind == "hlsa"]
    bandits = [o for o in outcomes if o.contender.kind == "bandit"]
    variants = list(dict.fromkeys(o.contender.variant for o in hlsa_out)) or ["plain"]

    def key(c: Contender) -> str | None:
        return c.name if by_name else c.scheme

    keys = list(dict.fromkeys(key(o.contender) for o in hlsa_out))
    colour = {k: COLOURS[i % len(COLOURS)] for i, k in enumerate(keys)}
    valuations = list(dict.fromkeys(o.contender.valuation for o in hlsa_out))
    dash = {v: ("-" if i == 0 else "--" if i == 1 else ":") for i, v in enumerate(valuations)}
    T = max(o.episodes for o in outcomes)
    fig = Figure(figsize=(max(8.0, 4.6 * len(variants)), 8.6))
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, len(variants), squeeze=False)
    rows = [("prefer the whole-task optimum", lambda o: o.prefers[:, 1]),
            ("prefer the per-production optimum", lambda o: o.prefers[:, 0]),
            (f"cumulative regret (true J), first {REGRET_EPISODES}",
             lambda o: np.cumsum(o.regret[:REGRET_EPISODES]))]
    handles: dict[str, Any] = {}
    for col, variant in enumerate(variants):
        mine = [o for o in hlsa_out if o.contender.variant == variant]
        for row, (label, value) in enumerate(rows):
            ax = axes[row, col]
            for o in mine:
                c = o.contender
                y = value(o)
                (h,) = ax.plot(np.arange(1, y.size + 1), y, color=colour[key(c)],
                               linestyle="-" if by_name else dash[c.valuation],
                               linewidth=1.3)
                handles.setdefault(c.name if by_name else f"{c.scheme}/{c.valuation}", h)
            for i, o in enumerate(bandits):
                y = value(o)
                (h,) = ax.plot(np.arange(1, y.size + 1), y, color=GREYS[i % len(GREYS)],
                               linestyle=BANDIT_STYLES[i % len(BANDIT_STYLES)], linewidth=1.3)
                handles.setdefault(o.contender.name, h)
            end = T if row < 2 else min(T, REGRET_EPISODES)
            if switch is not None and switch < end:
                ax.axvline(switch, color="0.3", linewidth=0.8)
            if row < 2:
                ax.set_ylim(-0.02, 1.02)
                ax.axhline(0.95, color="0.7", linewidth=0.6, linestyle=":")
                if T >= 2000:
                    ax.set_xscale("log")
            ax.set_xlim(1, end)
            ax.grid(alpha=0.3, linewidth=0.5)
            if col == 0:
                ax.set_ylabel(label, fontsize=8)
            if row == 0:
                ax.set_title(variant, fontsize=9)
            if row == 2:
                ax.set_xlabel("episode", fontsize=8)
            ax.tick_params(labelsize=7)
    fig.suptitle(title, fontsize=10)
    fig.legend(list(handles.values()), list(handles), loc="lower center",
               ncol=2 if by_name else min(len(handles), 2 + 2 * len(variants)), fontsize=7,
               frameon=False)
    fig.subplots_adjust(left=0.08, right=0.98, top=0.93, bottom=0.13, hspace=0.12,
                        wspace=0.18)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, metadata={"Software": None})
