"""The learning schemes' update rules, for one automaton (a group of probabilities).

Every automaton is a group `rows` of a probability list (the actions of a
primitive task, or the productions of a conflicting subset) that an update
moves and then renormalises. The schemes (`Options.scheme`):

- `paper`: Nikolic & Fu's implicit scheme: `W <- f*W + 1`,
  `p <- p + (lambda - p)/W`, lambda the one-hot of the least estimated J
  (exact ties share) (Lima & Saridis; Nikolic & Fu 1966);
- `pursuit`: the pursuit algorithm of Thathachar & Sastry (1985): towards the
  same lambda by a constant step, `p <- p + a*(lambda - p)`; discretised
  (Oommen & Lanctot 1990) with resolution N > 0: every choice that is not
  best loses min(p, 1/(K*N)), the best ones share what was freed;
- `lri`: linear reward-inaction in its S-model form (Narendra & Thathachar
  1989): after choice i with reward beta in [0, 1],
  `p_i <- p_i + a*beta*(1 - p_i)`, `p_j <- p_j - a*beta*p_j`; no change when
  beta = 0;
- `thompson`: choices are made by sampling the posteriors of the
  reliabilities (see the learners); after each update a group is the
  lambda itself (a pursuit step of 1), so that it says which choice the
  current estimates favour.

Rewards of `lri` are affine in J (so the choice of greatest expected reward is
the choice of least expected J): for an action, `(o - rho*C + m)/(1 + m)`
with m the largest `rho*C` among its primitive task's actions; for a
production, `1 - J/B` with J the realized J (see `realized_J`) and B a bound
on it for that subset (`reward_bounds`), floored at 0.

>>> p = [0.5, 0.5]
>>> lri(p, range(2), 0, beta=1.0, step=0.1); [round(x, 6) for x in p]
[0.55, 0.45]
>>> pursuit(p, range(2), [0.0, 1.0], step=0.5, resolution=0); [round(x, 6) for x in p]
[0.275, 0.725]
>>> pursuit(p, range(2), [0.0, 1.0], step=0.5, resolution=4); [round(x, 6) for x in p]
[0.15, 0.85]
"""

from __future__ import annotations

from collections.abc import Sequence

from ..model.layout import Layout

__all__ = ["action_reward", "lri", "nikolic_fu", "pursuit", "renormalise",
           "reward_bounds"]


def renormalise(prob: list[float], rows: range) -> None:
    """Divide a group by its sum (added in order)."""
    total = prob[rows.start]
    for r in rows[1:]:
        total += prob[r]
    for r in rows:
        prob[r] /= total


def nikolic_fu(prob: list[float], rows: range, lam: Sequence[float], w: float) -> None:
    """One update `p <- p + (lambda - p)/W` of a group, then renormalise it."""
    for lk, r in zip(lam, rows, strict=True):
        prob[r] += (lk - prob[r]) / w
    renormalise(prob, rows)


def pursuit(prob: list[float], rows: range, lam: Sequence[float], step: float,
            resolution: int) -> None:
    """One pursuit update towards lambda: continuous (resolution 0) or discretised."""
    if resolution == 0:
        for lk, r in zip(lam, rows, strict=True):
            prob[r] += step * (lk - prob[r])
    else:
        delta = 1.0 / (len(rows) * resolution)
        freed = 0.0
        for lk, r in zip(lam, rows, strict=True):
            if lk == 0.0:
                cut = min(prob[r], delta)
                prob[r] -= cut
                freed += cut
        for lk, r in zip(lam, rows, strict=True):
            if lk > 0.0:
                prob[r] += freed * lk
    renormalise(prob, rows)


def lri(prob: list[float], rows: range, chosen: int, beta: float, step: float) -> None:
    """One linear reward-inaction update after choosing row `chosen` (an index in rows)."""
    if beta <= 0.0:
        return
    g = step * beta
    for k, r in enumerate(rows):
        if k == chosen:
            prob[r] += g * (1.0 - prob[r])
        else:
            prob[r] -= g * prob[r]
    renormalise(prob, rows)


def action_reward(lay: Layout, a: int, outcome: bool) -> float:
    """`lri`'s reward for an execution of action a: affine in 1 - J, in [0, 1]."""
    acts = lay.primitive_actions[int(lay.action_primitive[a])]
    top = max(lay.rho * lay.cost_list[b] for b in acts)
    return (float(outcome) - lay.rho * lay.cost_list[a] + top) / (1.0 + top)


def reward_bounds(lay: Layout, command: int, whole_task: bool) -> dict[int, float]:
    """Per conflicting nonterminal, the bound B of the realized J in `lri`'s production
    reward `1 - J/B`: one plus the largest cost (times rho) its productions' terminals can
    have, or, valuing whole tasks, one plus the largest cost of a production times the
    number of nonterminals a task passes without repeating one."""
    most = {e: max(lay.rho * lay.cost_list[a] for a in lay.primitive_actions[e])
            for e in range(lay.n_primitives)}
    null = (1.0 - lay.null_reliability) + lay.rho * lay.null_cost
    nts = lay.reachable(command)
    per_prod = {i: sum(most[e] for e in lay.production_terminals[i])
                for x in nts for i in lay.nonterminal_productions[x]}
    out: dict[int, float] = {}
    for x in lay.learning_nonterminals(command):
        if whole_task:
            out[x] = max(1.0 + max(per_prod.values()) * len(nts), null)
        else:
            out[x] = max(max(1.0 + per_prod[i] for i in lay.nonterminal_productions[x]), null)
    return out
