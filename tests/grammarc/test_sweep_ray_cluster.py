"""`grammarc sweep --engine ray --address`: a real Ray head node on 127.0.0.1, joined.

The head node is started with `ray start --head --block` (its own process
group and temporary folder, and an authentication token that the sweeps get too)
once for the module and stopped at the end: its
`ray start` process is sent SIGTERM, which stops the node's processes, and
the group is killed should anything outlive it.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("ray", reason="the ray extra is not installed")

#: One Ray at a time on the machine (each takes two CPUs): with test_study_ray's.
pytestmark = pytest.mark.xdist_group("ray")

ROOT = Path(__file__).resolve().parents[2]
ARGS = [str(ROOT / "specs" / "grab_strut.hgd"), "--scenario",
        str(ROOT / "specs" / "grab_strut_lights_on.toml"), "--replicas", "30",
        "--episodes", "40", "--task-replicas", "20", "--grid", "f_q=0.9,1",
        "--grid", "confidence=0,5", "--seeds", "0,1", "--metric", "at_optimum", "--metric",
        "p(S -> e3 A)@20", "--metric", "reach(p(S -> e3 A, lights_on), 0.7)", "--format",
        "json"]


#: Ray's token authentication (on by default in recent versions): the head node and every
#: process joining it share this token; older versions ignore it
ENV = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_TOKEN": secrets.token_hex(32)}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
        return True
    except ProcessLookupError:
        return False


@pytest.fixture(scope="module")
def head() -> Iterator[str]:
    ray_cli = shutil.which("ray", path=str(Path(sys.executable).parent)) or shutil.which("ray")
    assert ray_cli, "the ray command is not installed"
    port = _free_port()
    temp = tempfile.mkdtemp(prefix="ray-head-")   # short: Ray's sockets live under it
    env = ENV
    proc = subprocess.Popen([ray_cli, "start", "--head", "--block", "--node-ip-address",
                             "127.0.0.1", "--port", str(port), "--num-cpus", "2",
                             "--include-dashboard", "false", "--disable-usage-stats",
                             "--temp-dir", temp],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
                            start_new_session=True)
    address = f"127.0.0.1:{port}"
    try:
        probe = ("import ray, sys\nray.init(address=sys.argv[1], log_to_driver=False)\n"
                 "assert ray.cluster_resources().get('CPU') == 2\n")
        deadline = time.monotonic() + 90
        while True:
            assert proc.poll() is None, "ray start --head exited"
            ok = subprocess.run([sys.executable, "-c", probe, address], capture_output=True,
                                timeout=60, env=env).returncode == 0
            if ok:
                break
            assert time.monotonic() < deadline, "the Ray head node did not come up"
            time.sleep(0.5)
        yield address
    finally:
        proc.send_signal(signal.SIGTERM)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=30)
        if _group_alive(proc.pid):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        shutil.rmtree(temp, ignore_errors=True)


def _sweep(*extra: str) -> dict[str, Any]:
    out = subprocess.run([sys.executable, "-m", "grammarc", "sweep", *ARGS, *extra], cwd=ROOT,
                         capture_output=True, text=True, timeout=240,
                         env=ENV)
    assert out.returncode == 0, out.stderr
    assert "Traceback" not in out.stderr
    data = json.loads(out.stdout)
    for row in data["rows"]:
        for p in row["points"]:
            p.pop("seconds")
    return data


def test_a_sweep_joins_a_head_node_and_gives_the_local_numbers(head: str,
                                                               tmp_path: Path) -> None:
    on_cluster = _sweep("--engine", "ray", "--address", head, "--db", str(tmp_path / "c.db"))
    assert on_cluster["points"]["done"] == 8
    assert all(p["tasks"] == 2 for row in on_cluster["rows"] for p in row["points"])
    local = _sweep("--engine", "local", "--workers", "2")
    assert on_cluster["rows"] == local["rows"]
