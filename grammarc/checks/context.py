"""What every check receives: the resolved machine, where to report, and what is known."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..diagnostics import Sink
from ..ir import IrCommand, IrMachine
from ..source import Source
from .graph import CommandGraph

__all__ = ["DEFAULT_AMBIGUITY_BUDGET", "Context"]

#: Product-automaton states the ambiguity check may visit before it gives up.
DEFAULT_AMBIGUITY_BUDGET = 1_000_000


@dataclass
class Context:
    """Shared by the passes of one check run."""

    source: Source
    sink: Sink
    machine: IrMachine
    ambiguity_budget: int = DEFAULT_AMBIGUITY_BUDGET
    #: Per command name: facts for the summary (filled in by the passes).
    facts: dict[str, dict[str, Any]] = field(default_factory=dict)
    _graphs: dict[str, CommandGraph] = field(default_factory=dict)

    def sound_commands(self) -> list[IrCommand]:
        """Commands whose declarations and probabilities are all valid (no error so far)."""
        return [c for c in self.machine.commands if not c.broken and c.start >= 0
                and len(c.valid_subsets) == len(c.nonterminals)]

    def graph(self, cmd: IrCommand) -> CommandGraph:
        """The command's graph, built once."""
        g = self._graphs.get(cmd.name)
        if g is None:
            g = self._graphs[cmd.name] = CommandGraph(cmd)
        return g

    def state_list(self, states: list[int]) -> str:
        """`state `a`` / `states `a`, `b``, for messages."""
        names = ", ".join(f"`{self.machine.states[s]}`" for s in states)
        return f"state{'s' if len(states) > 1 else ''} {names}"
