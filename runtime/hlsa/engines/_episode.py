"""What one group of replicas did in an episode: written by the kernel, learned from by `_learn`.

Its own module so that the kernel (`_kernel`, which fills it) and the
closed-form learning (`_learn`, which reads it) both import it and neither
the other.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._group import Group
from ._sampled import Sample

__all__ = ["Episode"]


@dataclass
class Episode:
    """What one group of replicas (one believed state) did in an episode, for learning.

    Steps where every replica of the group is at the same nonterminal are run on whole
    rows and counted in rows (`rows_e`, `rows_x`: per primitive executed / conflicting
    nonterminal used, how often each replica of the group did); the other steps are
    run on gathered replicas and listed as pairs (`ex_*`, `use_*`).
    """

    group: Group
    #: with the engine measuring: per replica of the group, the true reliability and cost
    #: of what it ran, and whether its task had any primitive
    run_R: np.ndarray | None = None
    #: with the engine measuring: the true state of every replica of the group
    true: np.ndarray | None = None
    run_C: np.ndarray | None = None
    run_any: np.ndarray | None = None
    rows_e: dict[int, np.ndarray] = field(default_factory=dict)
    rows_x: dict[int, np.ndarray] = field(default_factory=dict)
    #: a sampling scheme's sample for this episode (None for the other schemes)
    sample: Sample | None = None
    #: dependent outcomes: the last outcome of every primitive a rule refers to, per
    #: replica of the group, as it happened (`status`) and as if all had succeeded (for
    #: the true J of what was run)
    status: np.ndarray | None = None
    status_ok: np.ndarray | None = None
    #: with a scheme that learns use by use (or valuing whole tasks): per step, the
    #: positions in the group of the active replicas and their productions; per
    #: execution slot, the step, the positions, primitives, actions and outcomes
    steps_log: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)
    exec_log: list[tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = \
        field(default_factory=list)
    #: with conditioned estimates: every replica's node of the context graph, whether every
    #: action it executed so far succeeded, and per entry of `steps_log` the nodes the
    #: replicas were at, per entry of `exec_log` the sites of the executions
    node: np.ndarray | None = None
    clean: np.ndarray | None = None
    nodes_log: list[np.ndarray] = field(default_factory=list)
    sites_log: list[np.ndarray] = field(default_factory=list)
    #: (actions, positions) for which the change detector fired
    fired: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)
    #: flat indices of the gathered uses, executions and successes, for the counters
    used: list[np.ndarray] = field(default_factory=list)
    executed: list[np.ndarray] = field(default_factory=list)
    succeeded: list[np.ndarray] = field(default_factory=list)
    #: executions in gathered steps: replica (global id), primitive
    ex_r: list[np.ndarray] = field(default_factory=list)
    ex_e: list[np.ndarray] = field(default_factory=list)
    #: uses of conflicting nonterminals in gathered steps: replica (global id), nonterminal
    use_r: list[np.ndarray] = field(default_factory=list)
    use_x: list[np.ndarray] = field(default_factory=list)
    #: derivation steps the longest derivation took
    steps: int = 0

    @property
    def s(self) -> int:
        return self.group.s

    @property
    def rid(self) -> np.ndarray:
        return self.group.rid
