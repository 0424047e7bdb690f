"""W501 and W502: nonterminals never reached, productions never chosen."""

from __future__ import annotations

from ..ir import distinct
from .context import Context
from .graph import positive

__all__ = ["check_reachability"]


def check_reachability(ctx: Context) -> None:
    """Warn about nonterminals no positive-probability derivation reaches, and dead productions."""
    n_states = len(ctx.machine.states)
    for cmd in ctx.sound_commands():
        g = ctx.graph(cmd)
        prods = cmd.productions
        reach_any = bytearray(g.n)
        for states in ctx.classes(cmd):  # alike states reach alike
            r = g.reachable(positive(prods, states[0]))
            reach_any = bytearray(a | b for a, b in zip(reach_any, r, strict=True))
        structural = g.reachable()
        start = cmd.nonterminals[cmd.start].name
        for nt in cmd.nonterminals:
            if reach_any[nt.id]:
                continue
            if structural[nt.id]:
                why = "only through productions of probability 0"
                hint = "raise the probability of a production that leads to it, or remove it"
            else:
                why = "no derivation leads to it"
                hint = f"use it in a production reachable from `{start}`, or remove it"
            ctx.sink.add("W501", f"nonterminal `{nt.name}` is not reachable from the start symbol "
                         f"`{start}`: {why}", nt.decl.span, hint)
        for p in prods:
            if all(v == 0 for v in distinct(p.probability)):
                where = "in every state" if n_states > 1 else ""
                ctx.sink.add("W502", f"production `{cmd.text(p, ctx.machine.primitives)}` has "
                             f"probability 0{' ' + where if where else ''}: it is never chosen at "
                             "first", p.alt.span,
                             "learning can still raise it if it becomes the best of its subset")
