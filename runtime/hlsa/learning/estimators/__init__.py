"""How an action's reliability is estimated (`Options.estimates`): one module each, in
`ESTIMATORS`.

The import below loads the built-in ones in the order the command line and
the messages list them, the default (`action`, the paper's) first.
"""

# isort: off
from . import action, context  # noqa: F401  (each registers itself)
# isort: on
from .base import ESTIMATORS, Estimator

__all__ = ["ESTIMATORS", "Estimator"]
