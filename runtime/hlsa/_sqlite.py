"""What an sqlite3 error is about: the file system, a busy file, or the file's contents.

Both stores (learning databases and study results) say different things for
each: a disk that is full is not a damaged database. SQLite's own error code
decides (`sqlite_errorname`); the words of the message only where there is
none.
"""

from __future__ import annotations

import sqlite3

__all__ = ["problem_of"]

_BUSY = ("SQLITE_BUSY", "SQLITE_LOCKED")
_FILE_SYSTEM = ("SQLITE_CANTOPEN", "SQLITE_READONLY", "SQLITE_IOERR", "SQLITE_FULL",
                "SQLITE_NOMEM", "SQLITE_PERM", "SQLITE_AUTH", "SQLITE_NOLFS")
#: Words of messages about the file system, for errors without a code.
_FILE_SYSTEM_WORDS = ("unable to open", "readonly", "read-only", "disk I/O", "out of memory",
                      "disk is full", "permission denied")


def problem_of(exc: sqlite3.Error) -> str:
    """"busy", "file system", "not a database" or "contents" (damage, or a schema that is
    not the one expected).

    >>> try:
    ...     sqlite3.connect(":memory:").execute("CREATE TABLE t (x) access")
    ... except sqlite3.Error as exc:
    ...     print(problem_of(exc))      # a word of the file system, but SQLITE_ERROR
    contents
    >>> problem_of(sqlite3.OperationalError("disk I/O error"))  # no code: by its words
    'file system'
    """
    name = getattr(exc, "sqlite_errorname", None) or ""
    msg = str(exc)
    if name.startswith(_BUSY) or (not name and ("locked" in msg or "busy" in msg)):
        return "busy"
    if name.startswith(_FILE_SYSTEM) or (not name and any(w in msg for w in _FILE_SYSTEM_WORDS)):
        return "file system"
    if name == "SQLITE_NOTADB" or (not name and "not a database" in msg):
        return "not a database"
    return "contents"
