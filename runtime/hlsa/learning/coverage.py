"""What the learning options do not cover yet: context-free commands with conditioned
estimates or top-two sampling.

Both walk a regular command's chain of nonterminals: the contexts of conditioned
estimates are the states of that chain, and top-two sampling compares the tasks two
samples make best by following it. A context-free command derives with a stack, so both
refuse it, from here, in the ask/tell learner and the numpy engine alike.
"""

from __future__ import annotations

from ..errors import OptionsError
from ..model.layout import Layout
from .estimators import ESTIMATORS
from .options import Options
from .schemes import SCHEMES

__all__ = ["check_context_free"]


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
