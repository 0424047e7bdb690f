"""E501 and E502: derivations that cannot end, and the probability that they do.

Per state, only productions of positive probability count. A derivation is a
walk of an absorbing Markov chain over the nonterminals (a production without
a nonterminal absorbs). Whether it terminates with probability 1 is decided
exactly on the graph: it does iff no nonterminal reachable from the start is
unproductive. The probability itself is computed per strongly connected
component, sinks first, so no matrix over the whole grammar is ever formed.
"""

from __future__ import annotations

from ..diagnostics import Related
from ..ir import IrCommand
from .context import Context
from .graph import positive, strongly_connected

__all__ = ["check_termination", "termination_probabilities"]

_DENSE_LIMIT = 60  # solve an SCC of up to this many nonterminals exactly by elimination


def check_termination(ctx: Context) -> None:
    """Report unproductive reachable nonterminals (E501) and inconsistent states (E502)."""
    n_states = len(ctx.machine.states)
    for cmd in ctx.sound_commands():
        g = ctx.graph(cmd)
        bad_states: dict[int, list[int]] = {}  # nonterminal -> states where it traps
        traps_by_state: dict[int, list[int]] = {}
        for s in range(n_states):
            usable = positive(cmd.productions, s)
            reach, good = g.reachable(usable), g.productive(usable)
            traps = [x for x in range(g.n) if reach[x] and not good[x]]
            for x in traps:
                bad_states.setdefault(x, []).append(s)
            if traps:
                traps_by_state[s] = traps
        for x, states in bad_states.items():
            nt = cmd.nonterminals[x]
            where = "" if len(states) == n_states else f" in {ctx.state_list(states)}"
            zero = [cmd.productions[p] for p in nt.productions
                    if cmd.productions[p].next < 0 and any(
                        cmd.productions[p].probability[s] == 0 for s in states)]
            related = [Related(p.alt.span, "would end derivations, but has probability 0")
                       for p in zero]
            if zero:
                hint = (f"its production `{cmd.text(zero[0], ctx.machine.primitives)}` would end "
                        "derivations, but has probability 0")
            else:
                hint = (f"give `{nt.name}` a production without a nonterminal (`{nt.name} -> e1`), "
                        "or one that leads to a nonterminal whose derivations end")
            ctx.sink.add("E501", f"nonterminal `{nt.name}` cannot derive any terminal string"
                         f"{where}: every derivation from it goes on forever", nt.decl.span, hint,
                         related)
        groups: dict[tuple[str, tuple[int, ...]], list[int]] = {}
        for s, traps in traps_by_state.items():
            t = termination_probabilities(cmd, s)[cmd.start]
            groups.setdefault((_show(t), tuple(traps)), []).append(s)
        start = cmd.nonterminals[cmd.start].name
        for (shown, traps), states in groups.items():
            where = f" in {ctx.state_list(states)}" if n_states > 1 else ""
            names = ", ".join(f"`{cmd.nonterminals[x].name}`" for x in traps)
            ctx.sink.add("E502", f"command `{cmd.name}` is not consistent{where}: a derivation "
                         f"from `{start}` terminates with probability {shown}, not 1",
                         cmd.start_span, f"derivations are trapped in {names}, from where no "
                         "derivation ends",
                         [Related(cmd.nonterminals[x].decl.span, "derivations are trapped here")
                          for x in traps])


def _show(t: float) -> str:
    if t == 0:
        return "0"
    return f"{t:.6g}"


def termination_probabilities(cmd: IrCommand, state: int) -> list[float]:
    """t[X]: probability that a derivation from X ends, in `state` (floats)."""
    n = len(cmd.nonterminals)
    prods = cmd.productions
    succ: list[list[int]] = [[] for _ in range(n)]
    for x, nt in enumerate(cmd.nonterminals):
        for p in nt.productions:
            y = prods[p].next
            if y >= 0 and prods[p].probability[state] > 0:
                succ[x].append(y)
    t = [0.0] * n
    comp_of = [-1] * n
    for ci, comp in enumerate(strongly_connected(n, succ)):
        for x in comp:
            comp_of[x] = ci
        inside = {x: i for i, x in enumerate(comp)}
        # t[x] = b[x] + sum_{y in comp} a[x][y] t[y]
        b = [0.0] * len(comp)
        a: list[dict[int, float]] = [{} for _ in comp]
        for i, x in enumerate(comp):
            for p in cmd.nonterminals[x].productions:
                prob = float(prods[p].probability[state])
                if prob == 0:
                    continue
                y = prods[p].next
                if y < 0:
                    b[i] += prob
                elif y in inside:
                    j = inside[y]
                    a[i][j] = a[i].get(j, 0.0) + prob
                else:
                    b[i] += prob * t[y]
        for i, v in enumerate(_solve(a, b)):
            t[comp[i]] = min(1.0, max(0.0, v))
    return t


def _solve(a: list[dict[int, float]], b: list[float]) -> list[float]:
    """Least solution of t = b + A t with A substochastic (one SCC)."""
    k = len(b)
    if k == 1:
        self_loop = a[0].get(0, 0.0)
        return [b[0] / (1.0 - self_loop)] if self_loop < 1.0 else [0.0]
    if k <= _DENSE_LIMIT:
        # (I - A) t = b by Gaussian elimination with partial pivoting.
        m = [[(1.0 if i == j else 0.0) - a[i].get(j, 0.0) for j in range(k)] + [b[i]]
             for i in range(k)]
        for col in range(k):
            piv = max(range(col, k), key=lambda r: abs(m[r][col]))
            if abs(m[piv][col]) < 1e-300:
                break
            m[col], m[piv] = m[piv], m[col]
            for r in range(k):
                if r != col and m[r][col] != 0.0:
                    f = m[r][col] / m[col][col]
                    row, prow = m[r], m[col]
                    for c in range(col, k + 1):
                        row[c] -= f * prow[c]
        else:
            return [m[i][k] / m[i][i] for i in range(k)]
    # Large or singular: value iteration from 0 converges to the least solution.
    t = [0.0] * k
    for _ in range(100_000):
        delta = 0.0
        for i in range(k):
            v = b[i] + sum(w * t[j] for j, w in a[i].items())
            delta = max(delta, abs(v - t[i]))
            t[i] = v
        if delta < 1e-15:
            break
    return t

