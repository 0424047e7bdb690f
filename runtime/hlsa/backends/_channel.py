"""A JSON-lines conversation with a deadline on every read and write (Linux `selectors`).

One `Channel` reads replies from one file descriptor and writes requests to
another (a child's stdout and stdin) or to the same one (a socket). Every
operation waits with `selectors` up to a deadline and never blocks forever;
the descriptors are non-blocking. Extra descriptors (a child's stderr) can be
drained by callbacks whenever the channel waits, so that a chatty peer never
blocks on a full pipe while the runtime waits for its reply.
"""

from __future__ import annotations

import errno
import json
import os
import selectors
import socket
import time
from collections.abc import Callable
from typing import Any

__all__ = ["MAX_LINE", "Channel", "ChannelError"]

#: The longest line (reply) accepted, in bytes (the protocol's limit).
MAX_LINE = 1 << 20


class ChannelError(Exception):
    """The conversation broke: `kind` is timeout, eof, too_long or write."""

    def __init__(self, kind: str, detail: str = "", partial: bytes = b"") -> None:
        super().__init__(detail or kind)
        self.kind = kind
        self.detail = detail
        self.partial = partial


def _pipe_io(fd: int) -> tuple[Callable[[int], bytes], Callable[[memoryview], int]]:
    return (lambda n: os.read(fd, n)), (lambda b: os.write(fd, b))


class Channel:
    """Requests out, reply lines in, each with a deadline; `drain` callbacks for extra fds."""

    def __init__(self, read_fd: int, write_fd: int, sock: socket.socket | None = None) -> None:
        self.read_fd = read_fd
        self.write_fd = write_fd
        self._sock = sock
        if sock is not None:
            sock.setblocking(False)
            self._read: Callable[[int], bytes] = sock.recv
            self._write: Callable[[memoryview], int] = sock.send
        else:
            os.set_blocking(read_fd, False)
            os.set_blocking(write_fd, False)
            self._read = _pipe_io(read_fd)[0]
            self._write = _pipe_io(write_fd)[1]
        self._buffer = bytearray()
        self._extra: dict[int, Callable[[bytes], None]] = {}

    def watch(self, fd: int, callback: Callable[[bytes], None]) -> None:
        """Call `callback(data)` with what `fd` gives whenever the channel waits (b"" at EOF)."""
        os.set_blocking(fd, False)
        self._extra[fd] = callback

    def _drain(self, fd: int) -> None:
        try:
            data = os.read(fd, 65536)
        except BlockingIOError:
            return
        except OSError:
            data = b""
        callback = self._extra.get(fd)
        if not data:
            del self._extra[fd]
        if callback is not None:
            callback(data)

    def _wait(self, fd: int, event: int, deadline: float) -> bool:
        """Wait until `fd` is ready for `event` (draining extras meanwhile); False on timeout."""
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            with selectors.DefaultSelector() as sel:
                sel.register(fd, event)
                for extra in self._extra:
                    if extra != fd:
                        sel.register(extra, selectors.EVENT_READ)
                ready = sel.select(remaining)
            hit = False
            for key, _ in ready:
                if key.fd == fd:
                    hit = True
                else:
                    self._drain(key.fd)
            if hit:
                return True

    def send(self, message: dict[str, Any], deadline: float) -> None:
        """Write one message as a JSON line before `deadline`."""
        data = memoryview((json.dumps(message, separators=(",", ":")) + "\n").encode("utf-8"))
        while data:
            if not self._wait(self.write_fd, selectors.EVENT_WRITE, deadline):
                raise ChannelError("timeout", "could not send the request in time (the peer "
                                              "does not read)")
            try:
                n = self._write(data)
            except (BlockingIOError, InterruptedError):
                continue
            except OSError as exc:
                raise ChannelError("write", _os_text(exc)) from None
            data = data[n:]

    def receive(self, deadline: float) -> bytes:
        """The next line (without its newline) read before `deadline`."""
        while True:
            i = self._buffer.find(b"\n")
            if i >= 0:
                if i > MAX_LINE:
                    raise ChannelError("too_long", f"a reply line of {i} bytes (more than "
                                                   f"{MAX_LINE})")
                line = bytes(self._buffer[:i])
                del self._buffer[:i + 1]
                return line
            if len(self._buffer) > MAX_LINE:
                raise ChannelError("too_long", f"a reply line longer than {MAX_LINE} bytes")
            if not self._wait(self.read_fd, selectors.EVENT_READ, deadline):
                raise ChannelError("timeout", partial=bytes(self._buffer))
            try:
                data = self._read(65536)
            except (BlockingIOError, InterruptedError):
                continue
            except OSError as exc:
                if exc.errno not in (errno.ECONNRESET, errno.EPIPE):
                    raise ChannelError("eof", _os_text(exc), bytes(self._buffer)) from None
                data = b""
            if not data:
                raise ChannelError("eof", partial=bytes(self._buffer))
            self._buffer += data

    def drain_extras(self, deadline: float) -> None:
        """Read the extra descriptors until they reach EOF or `deadline` passes."""
        while self._extra:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return
            with selectors.DefaultSelector() as sel:
                for fd in self._extra:
                    sel.register(fd, selectors.EVENT_READ)
                ready = sel.select(remaining)
            for key, _ in ready:
                self._drain(key.fd)


def _os_text(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__
