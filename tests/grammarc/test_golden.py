"""Golden files: every diagnostic code, as `grammarc check` prints it.

Each `golden/NAME.hgd` is checked with `grammarc check --color never` (plus the
arguments of a first line `# args: ...`); the output must equal `NAME.out`.
Regenerate after an intended change with GRAMMARC_UPDATE_GOLDEN=1 and review
the diff.
"""

from __future__ import annotations

import io
import os
import re
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest

from grammarc.cli import main
from grammarc.diagnostics import CODES

GOLDEN = Path(__file__).parent / "golden"
CASES = sorted(GOLDEN.glob("*.hgd"))


def run_check(path: Path) -> tuple[int, str]:
    head = path.read_bytes().split(b"\n", 1)[0].decode("utf-8", "replace")
    m = re.match(r"# args: (.*)", head)
    extra = m.group(1).split() if m else []
    out, err = io.StringIO(), io.StringIO()
    cwd = os.getcwd()
    os.chdir(GOLDEN)
    try:
        with redirect_stdout(out), redirect_stderr(err):
            status = main(["check", "--color", "never", *extra, path.name])
    finally:
        os.chdir(cwd)
    return status, out.getvalue() + err.getvalue() + f"[exit {status}]\n"


@pytest.mark.parametrize("case", CASES, ids=[c.stem for c in CASES])
def test_golden(case: Path) -> None:
    _, got = run_check(case)
    expected = case.with_suffix(".out")
    if os.environ.get("GRAMMARC_UPDATE_GOLDEN"):
        expected.write_text(got, encoding="utf-8")
    assert expected.exists(), f"no golden output for {case.name}; run with GRAMMARC_UPDATE_GOLDEN=1"
    assert got == expected.read_text(encoding="utf-8")


def test_every_code_has_a_golden_file() -> None:
    seen = set()
    for out in GOLDEN.glob("*.out"):
        seen.update(re.findall(r"(?:error|warning|note)\[([EWN]\d{3})\]", out.read_text("utf-8")))
    assert set(CODES) - seen == set()


def test_exit_status_follows_severity() -> None:
    for case in CASES:
        status, out = run_check(case)
        has_error = "error[" in out
        strict = "--strict" in case.read_bytes().split(b"\n", 1)[0].decode("utf-8", "replace")
        has_warning = "warning[" in out
        assert status == (1 if has_error or (strict and has_warning) else 0), case.name
