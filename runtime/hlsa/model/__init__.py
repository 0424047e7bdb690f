"""The machine model: a compiled machine (validated plain data) and its integer layout.

`Machine` is what `grammarc compile` writes and a robot loads; `Layout`
numbers its states, actions, primitives, nonterminals and productions into
flat arrays that every engine shares.
"""

from .layout import Layout
from .machine import Machine

__all__ = ["Layout", "Machine"]
