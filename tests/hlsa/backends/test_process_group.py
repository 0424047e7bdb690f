"""A process peer's own children never outlive it, however the peer ends."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import hlsa
import pytest
from hlsa import BackendError
from hlsa.backends import create

PEER = """
import json, os, subprocess, sys
child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"],
                         stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
with open({pids!r}, "a") as f:
    f.write(f"{{child.pid}}\\n")
mode = {mode!r}
for line in sys.stdin:
    r = json.loads(line)
    if r["op"] == "state" and mode == "exit":
        sys.exit(4)                       # the peer goes away by itself
    reply = {{"id": r["id"], "ok": True, "protocol": "hlsa-env", "version": 1,
             "state": "lights_on", "success": True}}
    sys.stdout.write(json.dumps(reply) + "\\n"); sys.stdout.flush()
    if r["op"] == "bye":
        break
"""


def alive(pid: int) -> bool:
    """Running (a zombie waiting for init to reap it counts as gone)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def grandchildren(pids: Path) -> list[int]:
    return [int(x) for x in pids.read_text().split()] if pids.exists() else []


def gone(pids: list[int], within: float = 5.0) -> bool:
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        if not any(alive(p) for p in pids):
            return True
        time.sleep(0.02)
    return False


def peer(tmp_path: Path, mode: str) -> tuple[str, Path]:
    pids = tmp_path / "pids"
    script = tmp_path / f"peer_{mode}.py"
    script.write_text(PEER.format(pids=str(pids), mode=mode), encoding="utf-8")
    return f"{sys.executable} {script}", pids


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc")
def test_a_peer_that_exits_by_itself_takes_its_children(paper: hlsa.Machine, no_leaks,
                                                        tmp_path: Path) -> None:
    command, pids = peer(tmp_path, "exit")
    env = create("process", paper, {"command": command, "timeout": "5"})
    try:
        with pytest.raises(BackendError, match="exited with status 4"):
            env.observe()
    finally:
        env.close()
    assert len(grandchildren(pids)) == 1 and gone(grandchildren(pids))


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc")
def test_a_peer_that_says_bye_takes_its_children(paper: hlsa.Machine, no_leaks,
                                                 tmp_path: Path) -> None:
    command, pids = peer(tmp_path, "stay")
    with create("process", paper, {"command": command, "timeout": "5"}) as env:
        assert env.observe() == "lights_on"
    assert len(grandchildren(pids)) == 1 and gone(grandchildren(pids))


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc")
def test_reconnect_takes_the_old_peers_children(paper: hlsa.Machine, no_leaks,
                                                tmp_path: Path) -> None:
    command, pids = peer(tmp_path, "exit")
    env = create("process", paper, {"command": command, "timeout": "5"})
    try:
        with pytest.raises(BackendError):
            env.observe()
        env.reconnect()
        first = grandchildren(pids)[0]
        assert gone([first])
    finally:
        env.close()
    assert len(grandchildren(pids)) == 2 and gone(grandchildren(pids))
