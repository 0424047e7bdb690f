"""`task`: a production is valued by the best whole task through it.

A use of nonterminal X comes after a prefix of estimated reliability R_pre
and cost C_pre; production `X -> b Y` is valued by the least J of the whole
tasks `prefix b w`, w a task Y derives (over the hull of Y's tasks,
`hlsa.learning.valuation.Hulls`).
"""

from __future__ import annotations

from .base import VALUATIONS, Valuation

__all__ = ["WholeTask"]


@VALUATIONS.register
class WholeTask(Valuation):
    """Valuing whole tasks: uses are learned one by one in derivation order."""

    name = "task"
    help = "a production by the best whole task it leads to"
    whole_task = True
    compiled = True
