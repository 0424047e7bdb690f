"""Environment backends: the contract, the registry, and the built-in backends.

Built-in: `simulator` (a scenario's simulator), `python` (any object or pair of
callables), `gymnasium` (a Gymnasium environment, optional extra), `process`
and `tcp` (an external program speaking the `hlsa-env` JSON-lines protocol).
"""

from .base import BatchEnvironment, Environment, hook
from .registry import BUILTIN, ENTRY_POINT_GROUP, available, create, find

__all__ = [
    "BUILTIN",
    "ENTRY_POINT_GROUP",
    "BatchEnvironment",
    "Environment",
    "available",
    "create",
    "find",
    "hook",
]
