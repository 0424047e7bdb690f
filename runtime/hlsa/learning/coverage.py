"""What the learning options do not cover yet: context-free commands with conditioned
estimates or top-two sampling; why a sampling scheme's
derivation can go round a cycle without end.

Both walk a regular command's chain of nonterminals: the contexts of conditioned
estimates are the states of that chain, and top-two sampling compares the tasks two
samples make best by following it. A context-free command derives with a stack, so both
refuse it, from here, in the ask/tell learner and both batch engines alike.

A command whose derivation can come back to a nonterminal (a cycle: `X -> e X`, or a
recursive context-free rule) can derive without end under a scheme that samples once per
episode while it values productions by their own terminals (Thompson): under one sample
the choice at a nonterminal is the same every time the derivation returns there, so a
cycle it prefers never ends. Forced exploration, which counts the choices as the episode
began, forces the same production on every return. Whether that happens depends on the
estimates (on the rack of specs/, a cycle's own terminals never beat the production with
none), so it is not refused: `cycle_note` says it in the derivation limit's error.
Whole-task valuation without forced exploration ends: it follows the best whole task,
which is finite.
"""

from __future__ import annotations

from collections.abc import Iterator

from ..errors import OptionsError
from ..model.layout import Layout
from .estimators import ESTIMATORS
from .options import Options
from .schemes import SCHEMES
from .valuations import VALUATIONS

__all__ = ["check_context_free", "cycle", "cycle_note"]


def check_context_free(options: Options, layout: Layout) -> None:
    """OptionsError when `layout` has a context-free command these options cannot learn."""
    cf = [name for name, is_cf in zip(layout.commands, layout.command_context_free,
                                      strict=True) if is_cf]
    if not cf:
        return
    if ESTIMATORS.of(options).conditioned:
        raise OptionsError(f"command {cf[0]} is context-free: conditioned estimates "
                           f"(estimates {options.estimates!r}) cover regular commands only; "
                           f"use estimates 'action'")
    if SCHEMES.of(options).challenges:
        raise OptionsError(f"command {cf[0]} is context-free: scheme {options.scheme!r} "
                           f"covers regular commands only; use scheme 'thompson'")


def cycle(layout: Layout, command: int) -> int | None:
    """A nonterminal of the command's that its derivation can come back to (the first met
    by a depth-first walk from the start symbol), or None when it has no cycle."""
    children = layout.production_nonterminals
    prods = layout.nonterminal_productions

    def below(x: int) -> Iterator[int]:
        return (y for i in prods[x] for y in children[i])

    start = layout.command_start[command]
    on_path, done = {start}, set()
    todo = [(start, below(start))]
    while todo:
        x, rest = todo[-1]
        y = next(rest, None)
        if y is None:
            on_path.discard(x)
            done.add(x)
            todo.pop()
        elif y in on_path:
            return y
        elif y not in done:
            on_path.add(y)
            todo.append((y, below(y)))
    return None


def cycle_note(options: Options, layout: Layout, command: int) -> str | None:
    """Why a derivation of the command may have gone round a cycle until the derivation
    limit under these options (the module docstring), as the end of that error's message;
    None when it cannot have."""
    if not SCHEMES.of(options).samples:
        return None
    whole = VALUATIONS.of(options).whole_task
    explore = float(getattr(options, "explore", 0.0))
    if whole and not explore:
        return None
    x = cycle(layout, command)
    if x is None:
        return None
    where = (f"command {layout.commands[command]} can come back to nonterminal "
             f"{layout.nonterminals[x]}")
    if not whole:
        return (f"; {where}, and scheme {options.scheme!r} draws one sample per episode and "
                f"values each production by its own terminals, so it takes the same "
                f"production every time the derivation returns there: a cycle it prefers "
                f"never ends (use valuation 'task', the best whole task through each "
                f"production)")
    return (f"; {where}, and forced exploration (explore {explore:g}) counts the choices as "
            f"the episode began, so it forces the same production every time the derivation "
            f"returns there (use explore 0)")
