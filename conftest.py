"""Settings of the whole test session, and of the doctests of runtime/hlsa and grammarc
(the tests have tests/conftest.py).

`-n auto` (pyproject.toml) starts one pytest-xdist worker per CPU this process may
use, at most 8: the tests are CPU-bound, and each worker holds numpy, numba and Ray.

An example that makes files does it in a `tempfile` directory, as a reader would; run
as a test, that directory is the test's own `tmp_path`, so the files go where pytest
keeps (and removes) a test's files instead of staying in the system's temporary
directory.
"""

from __future__ import annotations

import os
import tempfile

import pytest
from _pytest.doctest import DoctestItem

#: The most workers `-n auto` starts.
MAX_WORKERS = 8


def pytest_xdist_auto_num_workers(config: pytest.Config) -> int:
    """CPUs this process may run on (not the machine's physical cores), at most MAX_WORKERS."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(cpus, MAX_WORKERS))


@pytest.fixture(autouse=True)
def _doctest_files_in_tmp_path(request: pytest.FixtureRequest,
                               monkeypatch: pytest.MonkeyPatch) -> None:
    if isinstance(request.node, DoctestItem):
        monkeypatch.setattr(tempfile, "tempdir", str(request.getfixturevalue("tmp_path")))
