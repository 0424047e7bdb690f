"""grammarc: a compiler for HGD machines (stochastic regular grammars of robot tasks).

>>> report = check_text("primitive e1 { action a1 cost 0.1 }  command go { S -> e1 S | e1 }")
>>> report.ok, [d.code for d in report.diagnostics]
(True, ['W503'])
"""

from .diagnostics import Diagnostic, Severity
from .driver import check_bytes, check_file, check_text, compile_file, compile_text
from .errors import CompileError, GrammarcError
from .report import Report

__all__ = [
    "CompileError",
    "Diagnostic",
    "GrammarcError",
    "Report",
    "Severity",
    "check_bytes",
    "check_file",
    "check_text",
    "compile_file",
    "compile_text",
]

__version__ = "0.1.0"
