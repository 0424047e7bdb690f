"""Environment backends: the contract, the registry, and the built-in backends.

Built-in: `simulator` (a scenario's simulator), `python` (any object or pair of
callables), `gymnasium` (a Gymnasium environment, optional extra), `process`
and `tcp` (an external program speaking the `hlsa-env` JSON-lines protocol).
`check_environment` is the conformance checker for backend authors.
"""

from .base import BatchEnvironment, Environment, hook
from .check import ConformanceError, check_environment
from .registry import BUILTIN, ENTRY_POINT_GROUP, available, create, find

__all__ = [
    "BUILTIN",
    "ENTRY_POINT_GROUP",
    "BatchEnvironment",
    "ConformanceError",
    "Environment",
    "available",
    "check_environment",
    "create",
    "find",
    "hook",
]
