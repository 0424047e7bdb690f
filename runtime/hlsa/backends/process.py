"""The `process` and `tcp` backends: a peer program speaking `hlsa-env` v1 (JSON lines).

The protocol is docs/backends/protocol.md: `hello` (versioned) opens a
session, `state` starts each episode, `execute` runs one primitive action,
`end` closes an episode (from the `end_episode` hook), `bye` the session.
`process` starts the peer as a child (its own process group) and speaks over
its stdin/stdout, passing its stderr through while keeping the last lines for
messages; `tcp` connects to a peer that listens.

Every request waits at most `timeout` seconds for its reply (`connect_timeout`
for starting, connecting and `hello`), with `selectors` on non-blocking
descriptors: nothing ever blocks forever. A malformed reply, an error reply,
a timeout, a peer that exits or disconnects raise `hlsa.BackendError` naming
the episode, the step's primitive and action, and what went wrong; the
backend is then unusable until `reconnect()`, which kills and reaps the old
child (or drops the connection) and opens a new session with `hello`.
`close()` says `bye` when the session is healthy, then ends it; it is
idempotent and leaves no child, zombie, descriptor or thread behind.
"""

from __future__ import annotations

import collections
import contextlib
import json
import os
import shlex
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, NoReturn

from ..errors import BackendError
from ..model.machine import Machine
from ._channel import Channel, ChannelError
from ._common import EpisodeCounter, MachineNames, describe
from ._options import as_float, as_int, as_str

__all__ = ["PROTOCOL", "VERSION", "ProcessEnvironment", "TcpEnvironment", "make_process",
           "make_tcp"]

PROTOCOL = "hlsa-env"
VERSION = 1
#: Lines of the peer's stderr kept for messages.
STDERR_LINES = 10
#: Longest wait for a peer to exit after `bye` (or after its stdout closed), in seconds.
EXIT_GRACE = 2.0


class _PeerEnvironment:
    """The protocol's client side; subclasses open and close the transport."""

    kind = "peer"

    def __init__(self, machine: Machine, timeout: float, connect_timeout: float) -> None:
        self.names = MachineNames(machine)
        self.timeout = timeout
        self.connect_timeout = connect_timeout
        self.peer_name: str | None = None
        self._hello_fields = {
            "protocol": PROTOCOL, "version": VERSION, "machine": machine.name,
            "sha256": machine.sha256(), "commands": [c.name for c in machine.commands],
            "states": list(machine.states),
            "primitives": {p.name: [a.name for a in p.actions] for p in machine.primitives},
        }
        self._count = EpisodeCounter()
        self._channel: Channel | None = None
        self._broken: str | None = None
        self._closed = False
        self._id = 0

    # -- what subclasses provide ---------------------------------------------------

    def _where(self) -> str:
        """The peer, for messages."""
        raise NotImplementedError

    def _start(self) -> Channel:
        """Open the transport (BackendError when it cannot be)."""
        raise NotImplementedError

    def _stop(self, graceful: bool) -> None:
        """End the transport: politely (after bye) or at once; always completely."""
        raise NotImplementedError

    def _gone(self, op: str) -> str:
        """Why the peer stopped answering (its exit status, its last words)."""
        raise NotImplementedError

    # -- sessions ----------------------------------------------------------------------

    @property
    def label(self) -> str:
        """`process peer 'cell-3' (python robot.py)`, for messages."""
        name = f" {self.peer_name!r}" if self.peer_name else ""
        return f"{self.kind} peer{name} ({self._where()})"

    def _open(self) -> None:
        """Start a session: the transport, then `hello` (BackendError when either fails)."""
        self._id = 0
        self.peer_name = None
        try:
            self._channel = self._start()
            reply = self._request("hello", self._hello_fields, self.connect_timeout,
                                  "starting the session")
            protocol, version = reply.get("protocol"), reply.get("version")
            name = reply.get("name")
            if isinstance(name, str) and name:
                self.peer_name = name
            if protocol != PROTOCOL or version != VERSION or isinstance(version, bool):
                self._fail("starting the session",
                           f"the peer speaks {protocol!r} version {version!r}; this runtime "
                           f"speaks {PROTOCOL!r} version {VERSION}")
        except BaseException as exc:    # BackendError, or e.g. Ctrl-C during hello
            if self._broken is None:
                self._broken = str(exc) or type(exc).__name__
            self._stop(graceful=False)   # a half-open session holds nothing
            self._channel = None
            raise

    def _fail(self, where: str, problem: str) -> NoReturn:
        self._broken = f"{where}: {problem}"
        raise BackendError(f"{self.label}: {where}: {problem}")

    def _request(self, op: str, fields: dict[str, Any], timeout: float,
                 where: str) -> dict[str, Any]:
        """Send one request and return its checked reply (ok true)."""
        if self._closed:
            raise BackendError(f"{self.label}: {op} after close()")
        if self._broken is not None or self._channel is None:
            raise BackendError(f"{self.label}: {op} refused: the session broke earlier "
                               f"({self._broken}); call reconnect() to start a new one")
        self._id += 1
        rid = self._id
        deadline = time.monotonic() + timeout
        try:
            self._channel.send({"op": op, "id": rid, **fields}, deadline)
            line = self._channel.receive(deadline)
        except ChannelError as exc:
            self._fail(where, self._explain(op, exc, timeout))
        except BaseException:   # e.g. Ctrl-C: a reply may still be on its way
            self._broken = f"{where}: interrupted while waiting for the reply to {op}"
            raise
        return self._check_reply(op, rid, line, where)

    def _explain(self, op: str, exc: ChannelError, timeout: float) -> str:
        if exc.kind == "timeout":
            got = f" (it sent {exc.partial[:80]!r} without a newline)" if exc.partial else ""
            return exc.detail if exc.detail else f"no reply to {op} within {timeout:g} s{got}"
        if exc.kind == "too_long":
            return f"the reply to {op} is too long: {exc.detail}"
        return self._gone(op)

    def _check_reply(self, op: str, rid: int, line: bytes, where: str) -> dict[str, Any]:
        what = f"the reply to {op}"
        try:
            reply = json.loads(line.decode("utf-8"))
        except UnicodeDecodeError:
            self._fail(where, f"{what} is not UTF-8 text: {line[:80]!r}")
        except json.JSONDecodeError as exc:
            self._fail(where, f"{what} is not JSON ({exc.msg}): {line[:80]!r}")
        if not isinstance(reply, dict):
            self._fail(where, f"{what} is {describe(reply)}, not a JSON object")
        got = reply.get("id")
        if "id" not in reply:
            self._fail(where, f"{what} has no id (expected {rid})")
        if got != rid or isinstance(got, bool) or not isinstance(got, int):
            self._fail(where, f"{what} has id {got!r}, expected {rid}")
        ok = reply.get("ok")
        if not isinstance(ok, bool):
            found = "no ok field" if "ok" not in reply else f"ok = {json.dumps(ok)[:40]}"
            self._fail(where, f"{what} has {found}, expected ok = true or false")
        if not ok:
            err = reply.get("error")
            if isinstance(err, dict) and isinstance(err.get("code"), str) \
                    and isinstance(err.get("message", ""), str):
                detail = f"{err['code']}: {err.get('message', '')}".rstrip(": ")
                self._fail(where, f"the peer refused {op}: {detail}")
            self._fail(where, f"the peer refused {op} with a malformed error "
                              f"{json.dumps(err)[:80]} (expected an object with a code and a "
                              f"message)")
        return reply

    def _field(self, reply: dict[str, Any], key: str, op: str, where: str) -> Any:
        if key not in reply:
            self._fail(where, f"the reply to {op} has no {key!r} field")
        return reply[key]

    # -- the contract ------------------------------------------------------------------

    def set_episode(self, index: int) -> None:
        """The index of the next episode (sent with `state`, `execute` and `end`)."""
        self._count.set(index)

    def observe(self) -> str | None:
        """Ask the peer for its state (`state`)."""
        episode = self._count.start()
        where = self._count.where()
        reply = self._request("state", {"episode": episode}, self.timeout, where)
        value = self._field(reply, "state", "state", where)
        if value is not None and not (isinstance(value, str) and value in self.names.states):
            self._fail(where, f"the reply to state names {describe(value)}, not None or a "
                              f"state of machine {self.names.machine} "
                              f"({', '.join(self.names.states)})")
        return value  # type: ignore[no-any-return]

    def execute(self, primitive: str, action: str) -> bool:
        """Have the peer execute `action` for `primitive` (`execute`); its success."""
        self.names.check_step(self.label, primitive, action)
        where = self._count.where(primitive, action)
        reply = self._request("execute", {"episode": max(self._count.episode, 0),
                                          "step": self._count.step, "primitive": primitive,
                                          "action": action}, self.timeout, where)
        success = self._field(reply, "success", "execute", where)
        if not isinstance(success, bool):
            self._fail(where, f"the reply to execute has success = {json.dumps(success)[:80]}, "
                              f"not true or false")
        self._count.step += 1
        return success  # type: ignore[no-any-return]

    def end_episode(self, aborted: bool) -> None:
        """Tell the peer the episode is over (`end`)."""
        where = self._count.where()
        self._request("end", {"episode": max(self._count.episode, 0), "aborted": bool(aborted)},
                      self.timeout, f"{where}, ending it")

    def reconnect(self) -> None:
        """End the current session at once and start a new one (a new `hello`)."""
        if self._closed:
            raise BackendError(f"{self.label}: reconnect() after close()")
        self._stop(graceful=False)
        self._channel = None
        self._broken = None
        self._open()

    def close(self) -> None:
        """Say `bye` if the session is healthy, then end it (idempotent)."""
        if self._closed:
            return
        try:
            if self._broken is None and self._channel is not None:
                with contextlib.suppress(BackendError):
                    self._request("bye", {}, min(self.timeout, EXIT_GRACE), "closing")
        finally:
            self._closed = True
            self._stop(graceful=self._broken is None)
            self._channel = None

    def __enter__(self) -> _PeerEnvironment:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class ProcessEnvironment(_PeerEnvironment):
    """A peer program started as a child, spoken to over its stdin and stdout."""

    kind = "process"

    def __init__(self, machine: Machine, command: str | list[str], cwd: str | None = None,
                 timeout: float = 30.0, connect_timeout: float = 10.0) -> None:
        super().__init__(machine, timeout, connect_timeout)
        self.argv = shlex.split(command) if isinstance(command, str) else list(command)
        if not self.argv:
            raise BackendError("process backend: option command is empty")
        self.cwd = cwd
        self._proc: subprocess.Popen[bytes] | None = None
        self._stderr_tail: collections.deque[str] = collections.deque(maxlen=STDERR_LINES)
        self._stderr_partial = b""
        self._open()

    def _where(self) -> str:
        return shlex.join(self.argv)

    def _start(self) -> Channel:
        if self.cwd is not None and not Path(self.cwd).is_dir():
            raise BackendError(f"process backend: cwd {self.cwd!r} is not a directory")
        self._stderr_tail.clear()
        self._stderr_partial = b""
        try:
            proc = subprocess.Popen(self.argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, cwd=self.cwd, bufsize=0,
                                    start_new_session=True)
        except FileNotFoundError:
            raise BackendError(f"process backend: cannot start `{self._where()}`: no such "
                               f"program {self.argv[0]!r}") from None
        except OSError as exc:
            raise BackendError(f"process backend: cannot start `{self._where()}`: "
                               f"{exc.strerror or exc}") from None
        self._proc = proc
        assert proc.stdin is not None and proc.stdout is not None and proc.stderr is not None
        channel = Channel(proc.stdout.fileno(), proc.stdin.fileno())
        channel.watch(proc.stderr.fileno(), self._on_stderr)
        return channel

    def _on_stderr(self, data: bytes) -> None:
        """Pass the peer's stderr through and keep its last lines (b"": end of file)."""
        if data and sys.stderr is not None:
            sys.stderr.write(data.decode("utf-8", errors="replace"))
            sys.stderr.flush()
        text = self._stderr_partial + data
        lines = text.split(b"\n")
        self._stderr_partial = lines.pop() if data else b""
        if not data and lines and lines[-1] == b"":
            lines.pop()
        for line in lines:
            self._stderr_tail.append(line.decode("utf-8", errors="replace").rstrip("\r"))

    def _gone(self, op: str) -> str:
        proc = self._proc
        if proc is None or self._channel is None:
            return f"the peer is gone before replying to {op}"
        # a peer that exits closes stderr too: wait for that, then for its status (without
        # reaping it: until _stop kills its process group, the group must keep its id)
        deadline = time.monotonic() + min(EXIT_GRACE, self.timeout)
        self._channel.drain_extras(deadline)
        status = _exit_status(proc, deadline)
        if status is None:
            text = f"the peer closed its standard output before replying to {op}"
        else:
            if status < 0:
                try:
                    sig = signal.Signals(-status).name
                except ValueError:
                    sig = f"signal {-status}"
                text = f"the peer was killed by {sig} before replying to {op}"
            else:
                text = f"the peer exited with status {status} before replying to {op}"
        tail = [line for line in self._stderr_tail if line.strip()]
        if tail:
            text += "; its last lines on stderr:\n" + "\n".join(f"    {x}" for x in tail)
        else:
            text += " (nothing on its stderr)"
        return text

    def _stop(self, graceful: bool) -> None:
        proc, channel = self._proc, self._channel
        if proc is None:
            return
        self._proc = None
        assert proc.stdin is not None and proc.stdout is not None and proc.stderr is not None
        with contextlib.suppress(OSError):
            proc.stdin.close()
        if graceful and _exit_status(proc, time.monotonic()) is None:
            deadline = time.monotonic() + EXIT_GRACE
            if channel is not None:
                channel.drain_extras(deadline)
            _exit_status(proc, deadline)
        # The whole group, whether the peer is still running or exited by itself: its own
        # children must not outlive it. The peer is not reaped yet, so the group id is ours.
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            if proc.returncode is None:
                with contextlib.suppress(ProcessLookupError):
                    proc.kill()
        proc.wait()
        if channel is not None:   # what the peer wrote last, up to EOF (bounded)
            channel.drain_extras(time.monotonic() + 0.5)
        proc.stdout.close()
        proc.stderr.close()


def _exit_status(proc: subprocess.Popen[bytes], deadline: float) -> int | None:
    """The child's exit status (negative: the signal that killed it) once it exits, by
    `deadline`; None if it is still running. The child is left unreaped (a zombie), so that
    its process group cannot be reused before it is killed."""
    if proc.returncode is not None:
        return proc.returncode
    waitid = getattr(os, "waitid", None)
    if waitid is None:  # pragma: no cover - platforms without waitid: reap, as before
        try:
            return proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            return None
    while True:
        try:
            info = waitid(os.P_PID, proc.pid, os.WEXITED | os.WNOHANG | os.WNOWAIT)
        except ChildProcessError:  # reaped elsewhere
            return proc.poll()
        if info is not None and info.si_pid:
            if info.si_code == os.CLD_EXITED:
                return int(info.si_status)
            return -int(info.si_status)
        if time.monotonic() >= deadline:
            return None
        time.sleep(0.005)


class TcpEnvironment(_PeerEnvironment):
    """A peer that listens on a TCP port; one connection is one session."""

    kind = "tcp"

    def __init__(self, machine: Machine, port: int, host: str = "127.0.0.1",
                 timeout: float = 30.0, connect_timeout: float = 10.0) -> None:
        super().__init__(machine, timeout, connect_timeout)
        self.host = host
        self.port = port
        self._sock: socket.socket | None = None
        self._open()

    def _where(self) -> str:
        return f"{self.host}:{self.port}"

    def _start(self) -> Channel:
        try:
            sock = socket.create_connection((self.host, self.port),
                                            timeout=self.connect_timeout)
        except TimeoutError:
            raise BackendError(f"tcp backend: cannot connect to {self._where()}: no answer "
                               f"within {self.connect_timeout:g} s") from None
        except OSError as exc:
            raise BackendError(f"tcp backend: cannot connect to {self._where()}: "
                               f"{exc.strerror or exc}") from None
        self._sock = sock
        return Channel(sock.fileno(), sock.fileno(), sock=sock)

    def _gone(self, op: str) -> str:
        return f"the peer closed the connection before replying to {op}"

    def _stop(self, graceful: bool) -> None:
        sock = self._sock
        if sock is None:
            return
        self._sock = None
        with contextlib.suppress(OSError):
            sock.shutdown(socket.SHUT_RDWR)
        sock.close()


def make_process(machine: Machine, command: str | list[str], cwd: str | None = None,
                 timeout: float | str = 30.0,
                 connect_timeout: float | str = 10.0) -> ProcessEnvironment:
    """Start `command` (split like a shell would) and open a session with it."""
    if isinstance(command, str):
        as_str("process", "command", command)
    return ProcessEnvironment(machine, command,
                              cwd=None if cwd is None else as_str("process", "cwd", cwd),
                              timeout=as_float("process", "timeout", timeout, positive=True),
                              connect_timeout=as_float("process", "connect_timeout",
                                                       connect_timeout, positive=True))


def make_tcp(machine: Machine, port: int | str, host: str = "127.0.0.1",
             timeout: float | str = 30.0, connect_timeout: float | str = 10.0) -> TcpEnvironment:
    """Connect to a peer listening on `host:port` and open a session with it."""
    p = as_int("tcp", "port", port, minimum=1)
    if p > 65535:
        raise BackendError(f"tcp backend: option port={port!r} is not a port (1..65535)")
    return TcpEnvironment(machine, p, host=as_str("tcp", "host", host),
                          timeout=as_float("tcp", "timeout", timeout, positive=True),
                          connect_timeout=as_float("tcp", "connect_timeout", connect_timeout,
                                                   positive=True))
