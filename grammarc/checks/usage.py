"""W701 and W702: primitive tasks no command uses; productions whose rho*C exceeds 1."""

from __future__ import annotations

from collections import Counter
from fractions import Fraction

from ..numbers import format_exact
from .context import Context

__all__ = ["check_usage"]


def check_usage(ctx: Context) -> None:
    """Warn about unused primitive tasks and about productions that are too costly for J."""
    m = ctx.machine
    used = bytearray(len(m.primitives))
    for cmd in m.commands:
        for p in cmd.productions:
            for t in p.terminals:
                used[t] = 1
    for prim in m.primitives:
        if not used[prim.id] and m.commands:
            ctx.sink.add("W701", f"primitive task `{prim.name}` is not used by any command",
                         prim.decl.name.span, "use it in a production, or remove it")
    rho = m.settings.rho
    classes = ctx.action_classes()  # states with the same action probabilities cost the same
    reps = [c[0] for c in classes]
    costs: list[list[Fraction] | None] = []  # per primitive, per class
    for prim in m.primitives:
        if not prim.probabilities_valid or not all(a.valid for a in prim.actions):
            costs.append(None)
            continue
        costs.append([sum((q * a.cost for q, a in zip(prim.probabilities(s), prim.actions,
                                                      strict=True)), Fraction(0))
                      for s in reps])
    # Screen in floats with each primitive's worst state (fast), then decide exactly.
    screen = [float("nan") if c is None else max(float(v) for v in c) * float(rho)
              for c in costs]
    for cmd in ctx.sound_commands():
        for p in cmd.productions:
            if not p.terminals:
                continue
            bound = sum(screen[t] for t in p.terminals)
            if not bound > 1 - 1e-9:  # also skips NaN: a primitive with invalid values
                continue
            worst, worst_class = Fraction(0), 0
            uses = Counter(p.terminals)
            for k in range(len(reps)):
                c = rho * sum((n * costs[t][k] for t, n in uses.items()), Fraction(0))  # type: ignore[index]
                if c > worst:
                    worst, worst_class = c, k
            if worst > 1:
                where = (f" in state `{m.states[reps[worst_class]]}`" if len(m.states) > 1
                         else "")
                parts = ", ".join(f"{m.primitives[t].name} {format_exact(costs[t][worst_class])}"  # type: ignore[index]
                                  for t in p.terminals)
                ctx.sink.add("W702", f"rho*C of production `{cmd.text(p, m.primitives)}` is "
                             f"{format_exact(worst)}{where}, above 1: its J can exceed 1",
                             p.alt.span, f"rho = {format_exact(rho)}; expected costs of its "
                             f"primitive tasks (initial action probabilities): {parts}")
