"""`import hlsa` must work on a robot with numpy and pydantic alone."""

from __future__ import annotations

import subprocess
import sys

import hlsa


def test_hlsa_imports_neither_the_compiler_nor_lark() -> None:
    code = ("import sys, hlsa\n"
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('grammarc', 'lark'))\n"
            "print(','.join(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_public_api_is_explicit() -> None:
    for name in hlsa.__all__:
        assert hasattr(hlsa, name), name
    for name in ("simulate", "Learner", "Options", "Scenario", "RunResult", "LearningState",
                 "Layout", "Simulator", "BatchSimulator", "GroundTruth", "format_report",
                 "plot_run"):
        assert name in hlsa.__all__
