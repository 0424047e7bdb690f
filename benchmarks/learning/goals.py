"""The goals of issue 8, measured: for each, the numbers and whether it is met.

`evaluate(results, throughput)` reads the metrics of every machine (`results[machine]
[contender] = metrics`, see `measures`) and the throughput table, and returns
one entry per goal: its text, `met` (True, False, or None when the run cannot
tell, e.g. a machine that is not there yet or a horizon too short to decide)
and the numbers behind the verdict, in words.
"""

from __future__ import annotations

from typing import Any

from measures import AT, CRITERIA

INF = float("inf")


def _steps(v: int | None) -> float:
    return INF if v is None else float(v)


def _fmt(v: int | None, horizon: int) -> str:
    return f"not within {horizon}" if v is None else str(v)


def _hlsa(metrics: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    return {k: v for k, v in metrics.items() if v.get("kind") == "hlsa"}


def _bandits(metrics: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    return {k: v for k, v in metrics.items() if v.get("kind") == "bandit"}


def _best(metrics: dict[str, dict[str, Any]], criterion: str) -> tuple[str, dict[str, Any]]:
    """The contender that gets to 95 % first (then: fewer wrong after AT, less regret)."""
    def key(item: tuple[str, dict[str, Any]]) -> tuple[float, float, float]:
        m = item[1]
        wrong = m["wrong_at"][criterion]
        return (_steps(m["to95"][criterion]), INF if wrong is None else wrong, m["regret"])
    return min(metrics.items(), key=key)


def goal_cell(results: dict[str, dict[str, dict[str, Any]]]) -> list[dict[str, Any]]:
    """Paper cell, lights on: the best scheme at 95 % within a fifth of the paper scheme's
    episodes (within 1000 if the paper scheme never gets there in its horizon), and no
    replica wrong after 1000 episodes; by each criterion."""
    cell = results.get("cell")
    text = ("paper cell, lights on: the best scheme gets 95 % of replicas to the optimum in at "
            "most a fifth of the paper scheme's episodes (within 1000 if the paper scheme "
            "never gets there), and no replica is still wrong after 1000 episodes")
    if not cell:
        return [{"goal": text, "met": None, "detail": "the cell was not run"}]
    out = []
    hl = {k: v for k, v in _hlsa(cell).items() if v["variant"] == "plain"}
    paper = next((m for m in hl.values() if m["scheme"] == "paper" and m["variant"] == "plain"
                  and m["valuation"] == "production"), None)
    for crit in reversed(CRITERIA):
        name, best = _best(hl, crit)
        wrong = best["wrong_at"][crit]
        if paper is None:
            out.append({"goal": f"{text} (by the {crit} criterion)", "met": None,
                        "detail": "the paper scheme was not run"})
            continue
        p95 = paper["to95"][crit]
        limit = AT if p95 is None else p95 / 5
        reached = best["to95"][crit]
        met = reached is not None and reached <= limit and wrong == 0.0
        detail = (f"paper scheme: {_fmt(p95, paper['episodes'])} episodes; best, {name}: "
                  f"{_fmt(reached, best['episodes'])} (needed <= {limit:g}); still wrong after "
                  f"{AT}: {'n/a' if wrong is None else f'{100 * wrong:.1f} %'}")
        out.append({"goal": f"{text} (by the {crit} criterion)", "met": met, "detail": detail,
                    "numbers": {"paper": p95, "best": name, "best_to95": reached,
                                "limit": limit, "best_wrong_at_1000": wrong}})
    return out


def goal_large(results: dict[str, dict[str, dict[str, Any]]]) -> list[dict[str, Any]]:
    """Large language: the best hierarchical scheme needs at most a tenth of the episodes of
    the best flat bandit to reach 95 % at the whole-task optimum, with at most a fifth of
    its regret."""
    text = ("large-language machine: the best hierarchical scheme needs at most a tenth of the "
            "episodes of the best flat bandit to reach 95 % at the whole-task optimum, with at "
            "most a fifth of its regret")
    large = results.get("large")
    if not large:
        return [{"goal": text, "met": None, "detail": "the large machine was not run"}]
    hl, bd = _hlsa(large), _bandits(large)
    h_name, h = _best(hl, "task")
    b_name, b = _best(bd, "task")
    r_name, r = min(bd.items(), key=lambda kv: kv[1]["regret"])
    h95, b95 = h["to95"]["task"], b["to95"]["task"]
    regret_ok = h["regret"] <= r["regret"] / 5
    if h95 is None:
        steps_ok: bool | None = False
    elif b95 is None:
        steps_ok = True if 10 * h95 <= b["episodes"] else None
    else:
        steps_ok = 10 * h95 <= b95
    met = None if steps_ok is None else (steps_ok and regret_ok)
    detail = (f"best hierarchical, {h_name}: {_fmt(h95, h['episodes'])} episodes, regret "
              f"{h['regret']:.1f} over {h['regret_episodes']}; best bandit, {b_name}: "
              f"{_fmt(b95, b['episodes'])} episodes; least bandit regret, {r_name}: "
              f"{r['regret']:.1f} (ratio {h['regret'] / r['regret']:.3f}, needed <= 0.2)")
    if steps_ok is None:
        detail += (f"; undecided: the bandits ran {b['episodes']} episodes, not the "
                   f"{10 * h95} the ratio needs (--large-bandit-episodes)")
    return [{"goal": text, "met": met, "detail": detail,
             "numbers": {"hlsa": h_name, "hlsa_to95": h95, "hlsa_regret": h["regret"],
                         "bandit": b_name, "bandit_to95": b95,
                         "bandit_episodes": b["episodes"], "least_bandit_regret": r["regret"]}}]


def goal_switch(results: dict[str, dict[str, dict[str, Any]]]) -> list[dict[str, Any]]:
    """Unannounced switch on the cell: 95 % prefer the new optimal production of every
    subset whose optimum changed within 100 episodes; the detector's false alarms on a
    stationary run of 1000 episodes under 5 % of replicas."""
    text_a = ("unannounced switch on the cell: 95 % of replicas prefer the new optimal "
              "production of every subset whose optimum changed within 100 episodes")
    text_b = ("the change detector's false alarms on a stationary run of 1000 episodes stay "
              "under 5 % of replicas")
    out: list[dict[str, Any]] = []
    sw = results.get("cell_switch")
    if not sw:
        out.append({"goal": text_a, "met": None, "detail": "the switch was not run"})
    else:
        hl = _hlsa(sw)
        rows = []
        for name, m in hl.items():
            within = m.get("subsets95", {})
            if not within:
                continue
            worst = max(_steps(v) for v in within.values())
            had = all(v >= 0.95 for v in m.get("subsets_before", {}).values())
            rows.append((worst, name, m, had))
        rows.sort(key=lambda r: (r[0], r[1]))
        if not rows:
            out.append({"goal": text_a, "met": None, "detail": "no subset changed"})
        else:
            meet = [r for r in rows if r[0] <= 100 and not r[3]]
            trivial = [r[1] for r in rows if r[0] <= 100 and r[3]]
            worst, name, m, _ = meet[0] if meet else rows[0]
            subsets = ", ".join(m["subsets95"])
            detail = (f"subsets whose optimum changed: {subsets}; best, {name}: "
                      f"{'not within ' + str(m['window']) if worst == INF else int(worst)} "
                      f"episodes (fraction at +{m['window']}: "
                      f"{', '.join(f'{v:.3f}' for v in m['subsets_at_window'].values())}); "
                      f"meeting it by learning the change: "
                      f"{', '.join(r[1] for r in meet) or 'none'}")
            if trivial:
                detail += (f"; preferring the new production before the switch already: "
                           f"{', '.join(trivial)}")
            out.append({"goal": text_a, "met": bool(meet), "detail": detail,
                        "numbers": {"best": name,
                                    "episodes": None if worst == INF else int(worst),
                                    "meeting": [r[1] for r in meet], "trivially": trivial}})
    cell = results.get("cell")
    alarms = {k: v["false_alarms"] for k, v in (cell or {}).items() if "false_alarms" in v}
    if not alarms:
        out.append({"goal": text_b, "met": None, "detail": "no detector ran on the cell"})
    else:
        worst_name = max(alarms, key=lambda k: alarms[k])
        eps = {cell[k]["episodes"] for k in alarms}  # type: ignore[index]
        detail = (f"over {', '.join(map(str, sorted(eps)))} episodes, worst {worst_name}: "
                  f"{100 * alarms[worst_name]:.1f} % of replicas; "
                  + ", ".join(f"{k}: {100 * v:.1f} %" for k, v in alarms.items()))
        out.append({"goal": text_b, "met": max(alarms.values()) < 0.05, "detail": detail,
                    "numbers": alarms})
    return out


def goal_speed(throughput: dict[str, Any] | None) -> list[dict[str, Any]]:
    """Every new scheme at no less than half the paper scheme's episodes per second."""
    text = ("every new scheme runs in the vectorised engine at no less than half the paper "
            "scheme's episodes per second on the same machine")
    if not throughput:
        return [{"goal": text, "met": None, "detail": "throughput not measured"}]
    out = []
    for machine, rows in throughput.items():
        base = rows.get("paper/production")
        if not base:
            continue
        ratios = {k: v["episodes_per_second"] / base["episodes_per_second"]
                  for k, v in rows.items() if k.endswith("/production") and k != "paper/production"}
        task = {k: v["episodes_per_second"] / base["episodes_per_second"]
                for k, v in rows.items() if k.endswith("/task")}
        detail = (f"{machine}: paper {base['episodes_per_second']:,.0f} episodes/s; "
                  + ", ".join(f"{k} {r:.2f}x" for k, r in ratios.items())
                  + "; with whole-task valuation: "
                  + ", ".join(f"{k} {r:.2f}x" for k, r in task.items()))
        out.append({"goal": f"{text} ({machine})",
                    "met": all(r >= 0.5 for r in ratios.values()), "detail": detail,
                    "numbers": {"schemes": ratios, "task_valuation": task}})
    return out


def evaluate(results: dict[str, dict[str, dict[str, Any]]],
             throughput: dict[str, Any] | None) -> list[dict[str, Any]]:
    """Every goal, in the issue's order."""
    return goal_cell(results) + goal_large(results) + goal_switch(results) + \
        goal_speed(throughput)
