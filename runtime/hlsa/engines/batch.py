"""What `simulate` needs of a batch engine (all replicas at once), and the table of them.

A batch engine runs episodes for every replica of a `LearningState` against
an environment; `simulate` drives it through `BatchEngine` alone, whichever
it is: the numpy engine (`_kernel.Engine`) or the compiled one
(`compiled.CompiledEngine`). `ENGINES` names them, the default first:
`simulate(engine=name)` and `grammarc run --engine` take those names.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from ..errors import OptionsError
from ..learning.options import Options
from ..learning.state import LearningState
from ..model.layout import Layout
from . import compiled
from ._kernel import Engine, TraceRow
from ._learn import Learning
from ._tables import Tables

if TYPE_CHECKING:
    from ..backends.base import BatchEnvironment
    from ..simulation.simulator import BatchSimulator
    from ._metrics import Metrics
    from ._record import Recorder

__all__ = ["ENGINES", "BatchEngine", "EngineKind", "engine_kind"]


class BatchEngine(Protocol):
    """A batch engine, as `simulate` uses it."""

    #: the machine's tables and the estimate cache (what the recorder and metrics start from)
    tab: Tables
    learn: Learning
    #: replicas to trace in the current episode (global id -> what it did), set by the caller
    trace: dict[int, TraceRow]
    #: the [S, A] true reliabilities, when the truth is known (for the regret); set by the
    #: caller before the first episode
    measure: np.ndarray | None

    def attach(self, recorder: Recorder | None, metrics: Metrics | None) -> None:
        """Keep the recorder's sums and the metrics' masks up to date from now on."""

    def episode(self, t: int) -> list[int]:
        """Run episode t for every replica; the believed states that learned."""

    def record_metrics(self, t: int, metrics: Metrics) -> None:
        """Write episode t's row of the metrics (at the optimum, preference, regret)."""

    def snapshot(self) -> LearningState:
        """What the state would be if the run ended now (replica order)."""

    def beliefs(self) -> np.ndarray:
        """[N] every replica's believed state, in replica order."""

    def finish(self) -> None:
        """Complete the learning state at the end of the run (replica order)."""


Make = Callable[[Layout, int, Options, LearningState, np.random.SeedSequence,
                 "BatchSimulator | BatchEnvironment"], BatchEngine]


@dataclass(frozen=True)
class EngineKind:
    """A batch engine `simulate` can run: how to make it, and which options it refuses."""

    name: str
    make: Make
    #: why it cannot run these options on this command of the machine (None: it can),
    #: known before the run starts
    refuses: Callable[[Options, Layout, int], str | None]


def _numpy(lay: Layout, command: int, opt: Options, st: LearningState,
           seq: np.random.SeedSequence, env: BatchSimulator | BatchEnvironment) -> BatchEngine:
    return Engine(lay, command, opt, st, np.random.Generator(np.random.PCG64(seq)), env)


def _compiled(lay: Layout, command: int, opt: Options, st: LearningState,
              seq: np.random.SeedSequence, env: BatchSimulator | BatchEnvironment
              ) -> BatchEngine:
    return compiled.CompiledEngine(lay, command, opt, st, seq, env)  # type: ignore[arg-type]


def _numpy_refuses(opt: Options, lay: Layout | None = None, command: int | None = None
                   ) -> str | None:
    if opt.precision != "full":
        return (f"the numpy engine keeps the learning state in full precision; run precision "
                f"{opt.precision!r} with engine 'compiled'")
    return None


#: The batch engines by name, the default first.
ENGINES: dict[str, EngineKind] = {k.name: k for k in (
    EngineKind("numpy", _numpy, _numpy_refuses),
    EngineKind("compiled", _compiled, compiled.covers),
)}


def engine_kind(name: object) -> EngineKind:
    """The engine called `name`; OptionsError for another name."""
    kind = ENGINES.get(name) if isinstance(name, str) else None
    if kind is None:
        raise OptionsError(f"engine must be one of {', '.join(ENGINES)}, not {name!r}")
    return kind
