"""The kernels' cache, kept true to all their sources.

Numba keys a cached kernel on the file that defines it alone (its modification
time and size), not on the files of the functions it inlines: after a change
to `_jit_hulls.py` alone (a `git pull` on an editable install changes only the
files that changed), `_jit.py`'s cached kernel would still load, with the old
hulls in its machine code. `align` gives every kernel module's file the newest
modification time among them before a kernel is loaded, so a change to any one
invalidates the cache of all (the next run compiles them again, and says so).
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

__all__ = ["align"]


def align(folder: Path | None = None) -> None:
    """Set the modification time of every `_jit*.py` in `folder` (this package's by
    default) that is older than the newest of them to the newest's. Files it may not
    touch (a read-only install, whose files an upgrade rewrites together) are left."""
    files = sorted((folder or Path(__file__).parent).glob("_jit*.py"))
    try:
        stats = {f: f.stat() for f in files}
    except OSError:
        return
    newest = max((s.st_mtime_ns for s in stats.values()), default=0)
    for f, s in stats.items():
        if s.st_mtime_ns < newest:
            with contextlib.suppress(OSError):
                os.utime(f, ns=(s.st_atime_ns, newest))
