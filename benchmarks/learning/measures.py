"""The benchmark's metrics, from one contender's per-episode curves.

Episodes count from 1: "k episodes" is the state after the k-th episode
(trajectory row k - 1). Every threshold is the first crossing.

- `to95[c]`: episodes until 95 % of replicas prefer the optimal task by
  criterion c ("production" or "task"), looking only before the first switch;
  None if it does not happen within the horizon (or before the switch);
- `wrong_at[c]`: the fraction not preferring it after `AT` episodes (after the
  switch: the new optimum), None when the run is shorter;
- `regret`: cumulative regret in true whole-task J over the first `AT`
  episodes (or the whole run when shorter: `regret_episodes` says which);
- `after_switch95[c]`: episodes after the switch until 95 % prefer the new
  optimum (None: not within the run);
- `subsets95[X]`: episodes after the switch until 95 % of replicas' automata
  have the new optimal production of subset X as most probable (None: not
  within the window), and the fraction at the window's end.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from contenders import Outcome

CRITERIA = ("production", "task")
THRESHOLD = 0.95
#: The episode count of "after 1000 episodes" and "over 1000 episodes".
AT = 1000


def first_reaching(values: np.ndarray, threshold: float = THRESHOLD) -> int | None:
    """1 + the first index where values >= threshold, or None."""
    hits = np.flatnonzero(values >= threshold)
    return int(hits[0]) + 1 if hits.size else None


def measure(out: Outcome, switch: int | None) -> dict[str, Any]:
    """Every metric of an outcome (see the module docstring)."""
    T = out.episodes
    sw = switch if switch is not None and switch < T else None
    pre = out.prefers[:sw] if sw is not None else out.prefers
    m: dict[str, Any] = {
        "episodes": T,
        "seconds": round(out.seconds, 3),
        "to95": {c: first_reaching(pre[:, i]) for i, c in enumerate(CRITERIA)},
        "wrong_at": {c: (None if T < AT else round(1.0 - float(out.prefers[AT - 1, i]), 4))
                     for i, c in enumerate(CRITERIA)},
        "final": {c: round(float(out.prefers[-1, i]), 4) for i, c in enumerate(CRITERIA)},
        "regret": round(float(out.regret[:AT].sum()), 3),
        "regret_episodes": min(AT, T),
    }
    if sw is not None:
        m["after_switch95"] = {c: first_reaching(out.prefers[sw:, i])
                               for i, c in enumerate(CRITERIA)}
        m["before_switch"] = {c: round(float(out.prefers[sw - 1, i]), 4)
                              for i, c in enumerate(CRITERIA)}
    if out.subsets:
        m["subsets95"] = {x: first_reaching(v) for x, v in out.subsets.items()}
        m["subsets_at_window"] = {x: round(float(v[-1]), 4) for x, v in out.subsets.items()}
        m["subsets_before"] = {x: round(v, 4) for x, v in out.subsets_before.items()}
        m["window"] = int(next(iter(out.subsets.values())).size)
    if out.false_alarms is not None:
        m["false_alarms"] = round(out.false_alarms, 4)
    if out.detection is not None:
        m["detection"] = out.detection
    m.update(out.extra)
    return m


def curves(out: Outcome) -> dict[str, list[float]]:
    """The curves for the JSON (4 decimals)."""
    return {
        "prefers_production": np.round(out.prefers[:, 0], 4).tolist(),
        "prefers_task": np.round(out.prefers[:, 1], 4).tolist(),
        "regret": np.round(out.regret, 5).tolist(),
    }


def table_cell(v: Any, horizon: int | None = None) -> str:
    """A table cell: a measured value, or `>horizon` (`-`) where it was not reached."""
    if v is None:
        return f">{horizon}" if horizon else "-"
    return f"{v:.3f}" if isinstance(v, float) else str(v)


def render(rows: list[list[str]], markdown: bool = False) -> str:
    """Rows of cells (the first the header) as aligned text, or as a Markdown table."""
    if markdown:
        out = ["| " + " | ".join(r) + " |" for r in rows]
        out.insert(1, "|" + "|".join(" --- " for _ in rows[0]) + "|")
        return "\n".join(out)
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in
                       enumerate(zip(r, widths, strict=True))) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
