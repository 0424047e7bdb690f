"""hlsa: the 2-stage Hierarchical Learning Stochastic Automaton runtime.

Loads compiled machines (JSON written by `grammarc compile`) and learns, per
environment state, which productions and primitive actions minimise
J = 1 - R + rho*C, from success and failure signals alone. Needs numpy and
pydantic only: no compiler, no parser.

Two ways to drive one semantics: `simulate` runs many replicas at once
against a scenario's built-in simulator; `Learner` is the ask/tell API for a
loop you own, and `run_session` its loop against any environment backend.
`Store` keeps a learner and its episode log in a database, durably.
"""

from .errors import (
    BackendError,
    DerivationLimitError,
    HlsaError,
    MachineError,
    OptionsError,
    ScenarioError,
    StoreError,
    StoreRefusedError,
)
from .layout import Layout
from .learner import Episode, EpisodeRecord, Execution, Learner, Step
from .machine import Machine
from .options import Options
from .plot import plot_run
from .report import format_report
from .results import RunResult, TaskSummary, Trajectories
from .scenario import Scenario, Switch
from .session import EpisodeFailed, SessionResult, run_session, seed_streams
from .simulator import BatchSimulator, Environment, Simulator
from .state import LearningState
from .store import LogEntry, Store, StoreInfo
from .truth import GroundTruth
from .vectorized import simulate

__all__ = [
    "BackendError",
    "BatchSimulator",
    "DerivationLimitError",
    "Environment",
    "Episode",
    "EpisodeFailed",
    "EpisodeRecord",
    "Execution",
    "GroundTruth",
    "HlsaError",
    "Layout",
    "Learner",
    "LearningState",
    "LogEntry",
    "Machine",
    "MachineError",
    "Options",
    "OptionsError",
    "RunResult",
    "Scenario",
    "ScenarioError",
    "SessionResult",
    "Simulator",
    "Step",
    "Store",
    "StoreError",
    "StoreInfo",
    "StoreRefusedError",
    "Switch",
    "TaskSummary",
    "Trajectories",
    "format_report",
    "plot_run",
    "run_session",
    "seed_streams",
    "simulate",
]

__version__ = "0.1.0"
