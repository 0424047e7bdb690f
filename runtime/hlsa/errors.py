"""The runtime's exceptions: one root, one subclass per kind of problem.

Every exception carries a message written for the user (what went wrong and
where); the CLI prints it as it is, never a traceback.
"""

from __future__ import annotations

__all__ = [
    "BackendError",
    "DerivationLimitError",
    "HlsaError",
    "MachineError",
    "OptionsError",
    "ScenarioError",
    "StoreError",
    "StoreRefusedError",
    "StudyError",
    "StudyRefusedError",
]


class HlsaError(Exception):
    """Root of every error the runtime raises on purpose."""


class MachineError(HlsaError):
    """A compiled machine file (JSON) that is malformed or inconsistent."""


class OptionsError(HlsaError):
    """Learning options (or a request of the ask/tell API) that make no sense."""


class ScenarioError(HlsaError):
    """A scenario file for the built-in simulator that is malformed or does not fit the machine."""


class DerivationLimitError(HlsaError):
    """A task derivation that used more productions than the limit allows."""


class BackendError(HlsaError):
    """An environment backend that failed: timeout, malformed reply, peer gone, bad answer."""


class StoreError(HlsaError):
    """A learning database that cannot be used (other machine, other options, corrupt)."""


class StoreRefusedError(StoreError):
    """A learning database or saved learner that this run must not use (another run's, not
    one at all, corrupt, or of a newer format); it is left unchanged."""


class StudyError(HlsaError):
    """A study (a sweep of runs) that cannot be run as given: an unknown key, a bad value, a
    malformed study file, an output that cannot be written."""


class StudyRefusedError(StudyError):
    """A results database of another study (or not one at all); it is left unchanged."""
