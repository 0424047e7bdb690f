"""What a run produced and how it is shown: `RunResult` and its JSON, the text report, plots."""

from .plot import plot_run
from .report import format_report
from .run_result import RunResult, TaskSummary, Trajectories

__all__ = ["RunResult", "TaskSummary", "Trajectories", "format_report", "plot_run"]
