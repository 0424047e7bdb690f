"""Fixtures for the backend tests: the example robot peer, and a check that nothing leaks."""

from __future__ import annotations

import os
import selectors
import shlex
import subprocess
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
PEER = ROOT / "examples" / "robot_peer.py"
#: Short timeouts keep the fault tests fast; a healthy peer answers in milliseconds.
TIMEOUT = 1.0


def peer_command(*args: str) -> str:
    """The command line of the example peer with `args`."""
    return shlex.join([sys.executable, str(PEER), *args])


def _children() -> list[int]:
    """Processes (zombies included) whose parent is this test process."""
    me, out = os.getpid(), []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == me:
            out.append(int(entry))
    return out


@pytest.fixture
def no_leaks() -> Iterator[None]:
    """Fail when a test leaves a child process, a zombie, a descriptor or a thread behind."""
    fds = set(os.listdir("/proc/self/fd"))
    threads = threading.active_count()
    children = set(_children())
    yield
    assert set(_children()) == children, "a child process (or zombie) was left behind"
    assert threading.active_count() == threads, "a thread was left behind"
    leaked = set(os.listdir("/proc/self/fd")) - fds
    assert not leaked, f"descriptors left open: {sorted(leaked)}"


@pytest.fixture
def tcp_peer(no_leaks: None) -> Iterator[Callable[..., int]]:
    """Start the example peer as a TCP server on 127.0.0.1 (any free port); its port."""
    procs: list[subprocess.Popen[str]] = []

    def start(*args: str) -> int:
        proc = subprocess.Popen([sys.executable, str(PEER), "--tcp", "0", *args],
                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        procs.append(proc)
        assert proc.stdout is not None
        with selectors.DefaultSelector() as sel:
            sel.register(proc.stdout, selectors.EVENT_READ)
            assert sel.select(10.0), "the peer did not start listening within 10 s"
        line = proc.stdout.readline()
        assert "listening on 127.0.0.1:" in line, line
        return int(line.rsplit(":", 1)[1])

    yield start
    for proc in procs:
        proc.terminate()
        proc.wait(timeout=10)
        assert proc.stdout is not None
        proc.stdout.close()
