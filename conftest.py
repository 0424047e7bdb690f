"""Settings for the doctests of runtime/hlsa and grammarc (the tests have tests/conftest.py).

An example that makes files does it in a `tempfile` directory, as a reader would; run
as a test, that directory is the test's own `tmp_path`, so the files go where pytest
keeps (and removes) a test's files instead of staying in the system's temporary
directory.
"""

from __future__ import annotations

import tempfile

import pytest
from _pytest.doctest import DoctestItem


@pytest.fixture(autouse=True)
def _doctest_files_in_tmp_path(request: pytest.FixtureRequest,
                               monkeypatch: pytest.MonkeyPatch) -> None:
    if isinstance(request.node, DoctestItem):
        monkeypatch.setattr(tempfile, "tempdir", str(request.getfixturevalue("tmp_path")))
