"""How `grammarc lsp` ends, driven by a raw JSON-RPC client over pipes (no pygls client).

The protocol: after `exit`, the server ends with status 0 when a `shutdown` request came
before, otherwise with status 1; an editor that goes away (the end of the server's input)
ends it with 0. An editor logs anything on standard error as a crash.
"""

from __future__ import annotations

import json
import subprocess
import sys
from typing import IO, Any

import pytest

pytest.importorskip("pygls")

TIMEOUT = 30.0


def _frame(message: dict[str, Any]) -> bytes:
    body = json.dumps({"jsonrpc": "2.0", **message}).encode("utf-8")
    return b"Content-Length: %d\r\n\r\n" % len(body) + body


def _read(stream: IO[bytes]) -> dict[str, Any]:
    """One Content-Length framed message."""
    length = None
    while True:
        line = stream.readline()
        assert line, "the server closed its output before answering"
        if line in (b"\r\n", b"\n"):
            break
        name, _, value = line.decode("ascii").partition(":")
        if name.strip().lower() == "content-length":
            length = int(value)
    assert length is not None, "a message without Content-Length"
    message: dict[str, Any] = json.loads(stream.read(length))
    return message


def _answer(stream: IO[bytes], request_id: int) -> dict[str, Any]:
    """The response to `request_id` (notifications before it are skipped)."""
    while True:
        message = _read(stream)
        if message.get("id") == request_id and "method" not in message:
            return message


def _session(shutdown: bool, exit_: bool = True) -> tuple[int, bytes, dict[str, Any] | None]:
    """Initialize, optionally shut down, then exit with standard input still open (the
    server must end on `exit`, not on end of input), or without `exit` close standard
    input (the editor went away); the status, stderr and the answer to `shutdown`."""
    proc = subprocess.Popen([sys.executable, "-m", "grammarc", "lsp"], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdin is not None and proc.stdout is not None and proc.stderr is not None
    try:
        proc.stdin.write(_frame({"id": 1, "method": "initialize", "params": {
            "processId": None, "rootUri": None, "capabilities": {}}}))
        proc.stdin.flush()
        assert _answer(proc.stdout, 1)["result"]["serverInfo"]["name"] == "grammarc"
        proc.stdin.write(_frame({"method": "initialized", "params": {}}))
        answer = None
        if shutdown:
            proc.stdin.write(_frame({"id": 2, "method": "shutdown"}))
            proc.stdin.flush()
            answer = _answer(proc.stdout, 2)
        if exit_:
            proc.stdin.write(_frame({"method": "exit"}))
            proc.stdin.flush()
        else:
            proc.stdin.close()
        status = proc.wait(TIMEOUT)
        rest = proc.stdout.read()
        assert rest == b"", f"output after exit: {rest!r}"
        return status, proc.stderr.read(), answer
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for stream in (proc.stdin, proc.stdout, proc.stderr):
            stream.close()


def test_exit_after_shutdown_is_status_0_and_silent() -> None:
    status, err, answer = _session(shutdown=True)
    assert answer == {"jsonrpc": "2.0", "id": 2, "result": None}
    assert err == b""
    assert status == 0


def test_exit_without_shutdown_is_status_1_and_silent() -> None:
    status, err, answer = _session(shutdown=False)
    assert answer is None
    assert err == b""
    assert status == 1


def test_an_editor_that_goes_away_ends_it_with_0_silently() -> None:
    status, err, _ = _session(shutdown=False, exit_=False)
    assert err == b""
    assert status == 0
