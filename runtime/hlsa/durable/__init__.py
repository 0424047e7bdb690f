"""Durable learning: the single-learner session loop and the SQLite learning store."""

from .session import EpisodeFailed, SessionResult, run_session
from .store import LogEntry, Store, StoreInfo

__all__ = ["EpisodeFailed", "LogEntry", "SessionResult", "Store", "StoreInfo", "run_session"]
