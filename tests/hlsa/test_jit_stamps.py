"""The kernels' cache follows every kernel file (`hlsa.engines._jit_stamps`)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hlsa.engines._jit_stamps import align


def _touch(path: Path, ns: int) -> None:
    path.write_text("# a kernel module\n", encoding="utf-8")
    os.utime(path, ns=(ns, ns))


def test_every_kernel_file_takes_the_newest_time(tmp_path: Path) -> None:
    base = 1_700_000_000 * 10**9
    _touch(tmp_path / "_jit.py", base)
    _touch(tmp_path / "_jit_hulls.py", base + 5 * 10**9)      # edited after the kernel
    _touch(tmp_path / "_jit_rng.py", base + 10**9)
    _touch(tmp_path / "other.py", base)                        # not a kernel file
    align(tmp_path)
    times = {p.name: p.stat().st_mtime_ns for p in tmp_path.iterdir()}
    assert times["_jit.py"] == times["_jit_rng.py"] == times["_jit_hulls.py"] == base + 5 * 10**9
    assert times["other.py"] == base


def test_nothing_to_do_and_no_files(tmp_path: Path) -> None:
    align(tmp_path)                                            # no kernel files: nothing
    _touch(tmp_path / "_jit.py", 10**18)
    _touch(tmp_path / "_jit_trees.py", 10**18)
    align(tmp_path)
    assert {p.stat().st_mtime_ns for p in tmp_path.iterdir()} == {10**18}


def test_a_file_it_may_not_touch_is_left(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _touch(tmp_path / "_jit.py", 10**18)
    _touch(tmp_path / "_jit_hulls.py", 2 * 10**18)

    def refuse(*args: object, **kwargs: object) -> None:
        raise PermissionError("read-only install")

    monkeypatch.setattr(os, "utime", refuse)
    align(tmp_path)                                            # no error
    assert (tmp_path / "_jit.py").stat().st_mtime_ns == 10**18
