"""W503: cycles of nonterminals (an infinite language); the number of tasks otherwise."""

from __future__ import annotations

from collections import deque

from ..diagnostics import Related
from ..ir import IrCommand
from .context import Context
from .graph import strongly_connected

__all__ = ["check_cycles", "find_cycle"]


def check_cycles(ctx: Context) -> None:
    """Warn about each cycle among useful nonterminals; count the tasks of acyclic grammars."""
    for cmd in ctx.sound_commands():
        g = ctx.graph(cmd)
        reach, good = g.reachable(), g.productive()
        useful = bytearray(r & p for r, p in zip(reach, good, strict=True))
        succ = g.successors(useful)
        comps = strongly_connected(g.n, succ)
        cyclic = [c for c in comps if useful[c[0]] and (len(c) > 1 or c[0] in succ[c[0]])]
        facts = ctx.facts.setdefault(cmd.name, {})
        for comp in cyclic:
            members = set(comp)
            first = min(comp)
            path = find_cycle(cmd, first, members)
            shown = ", ".join(cmd.text(cmd.productions[p], ctx.machine.primitives) for p in path)
            emits = any(cmd.productions[p].terminals
                        for x in comp for p in cmd.nonterminals[x].productions
                        if cmd.productions[p].next in members)
            name = cmd.nonterminals[first].name
            if emits:
                msg = (f"the language of command `{cmd.name}` is infinite: `{name}` can derive "
                       f"itself ({shown})")
            else:
                msg = (f"derivations of command `{cmd.name}` can cycle through `{name}` without "
                       f"producing a primitive task ({shown})")
            # the caret under the alternative that starts the loop; the rest of it related
            at = cmd.productions[path[0]].alt.span if path else cmd.nonterminals[first].decl.span
            related = [Related(cmd.productions[p].alt.span,
                               f"closes the cycle back to `{name}`" if k == len(path) - 1
                               else "in the cycle") for k, p in enumerate(path) if k > 0]
            ctx.sink.add("W503", msg, at,
                         "learning values a production by its own terminals only, so the loop "
                         "can look better than ending and be pushed towards derivations that "
                         "never end; the runtime stops one after 10,000 productions "
                         "(--max-derivation)", related)
        if cyclic:
            facts["tasks"] = "infinite"
            continue
        count = [0] * g.n
        for comp in comps:  # sinks first
            x = comp[0]
            if not useful[x]:
                continue
            total = 0
            for p in cmd.nonterminals[x].productions:
                y = cmd.productions[p].next
                if y < 0:
                    total += 1
                elif useful[y]:
                    total += count[y]
            count[x] = total
        facts["tasks"] = count[cmd.start]


def find_cycle(cmd: IrCommand, x: int, members: set[int]) -> list[int]:
    """Productions of a shortest cycle from `x` back to `x` inside `members`."""
    parent: dict[int, tuple[int, int]] = {}
    queue = deque([x])
    seen = {x}
    while queue:
        u = queue.popleft()
        for p in cmd.nonterminals[u].productions:
            v = cmd.productions[p].next
            if v not in members:
                continue
            if v == x:
                path = [p]
                while u != x:
                    u, q = parent[u]
                    path.append(q)
                return path[::-1]
            if v not in seen:
                seen.add(v)
                parent[v] = (u, p)
                queue.append(v)
    return []
