"""Every example of docs/backends/ runs: its Python blocks and its `grammarc run` lines.

In a temporary directory with `specs/` and `examples/` linked in: a Python
block whose first line is `# NAME.py` is saved as that file, every other one
runs as a script; in a `sh` block every line runs, `grammarc` as
`python -m grammarc`, a line ending in `&` in the background (a server: its
"listening" line is awaited). The TCP page's port 7070 is replaced by a free
one.
"""

from __future__ import annotations

import os
import re
import selectors
import shlex
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from .conftest import ROOT

DOCS = ROOT / "docs" / "backends"
PAGES = ["README.md", "simulator.md", "python.md", "gymnasium.md", "process.md", "tcp.md"]
BLOCK = re.compile(r"^```(\w+)\n(.*?)^```", re.S | re.M)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _env(tmp: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(tmp), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    return env


def _argv(line: str) -> list[str]:
    words = shlex.split(line)
    while words and re.fullmatch(r"[A-Z_]+=.*", words[0]):   # PYTHONPATH=. (set by _env)
        words.pop(0)
    if words[0] == "grammarc":
        return [sys.executable, "-m", "grammarc", *words[1:]]
    if words[0] == "python":
        return [sys.executable, *words[1:]]
    return words


@pytest.mark.parametrize("page", PAGES)
def test_the_examples_of_the_page_run(page: str, tmp_path: Path) -> None:
    text = (DOCS / page).read_text(encoding="utf-8")
    if page == "gymnasium.md":
        pytest.importorskip("gymnasium")
    if page == "tcp.md":
        text = text.replace("7070", str(_free_port()))
    for name in ("specs", "examples"):
        (tmp_path / name).symlink_to(ROOT / name)
    env = _env(tmp_path)
    servers: list[subprocess.Popen[str]] = []
    ran = 0
    try:
        for lang, body in BLOCK.findall(text):
            first = body.splitlines()[0] if body.strip() else ""
            if lang == "python" and re.fullmatch(r"# [\w/]+\.py", first):
                path = tmp_path / first[2:]
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text(body, encoding="utf-8")
            elif lang == "python":
                proc = subprocess.run([sys.executable, "-c", body], cwd=tmp_path, env=env,
                                      capture_output=True, text=True, timeout=120)
                assert proc.returncode == 0, f"{page}: a Python block failed:\n{proc.stderr}"
                ran += 1
            elif lang == "sh":
                for line in body.replace("\\\n", " ").splitlines():
                    if not line.strip() or line.lstrip().startswith("#") or "[" in line:
                        continue   # a synopsis such as `grammarc run SPEC [--db FILE]`
                    background = line.rstrip().endswith("&")
                    argv = _argv(line.rstrip().rstrip("&"))
                    if background:
                        servers.append(_start(argv, tmp_path, env))
                        continue
                    proc = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True,
                                          text=True, timeout=120)
                    assert proc.returncode == 0, f"{page}: `{line}` failed:\n{proc.stderr}"
                    ran += 1
    finally:
        for server in servers:
            server.terminate()
            server.wait(timeout=10)
            assert server.stdout is not None
            server.stdout.close()
    assert ran > 0, f"{page} has no example that runs"


def _start(argv: list[str], cwd: Path, env: dict[str, str]) -> subprocess.Popen[str]:
    proc = subprocess.Popen(argv, cwd=cwd, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    assert proc.stdout is not None
    with selectors.DefaultSelector() as sel:
        sel.register(proc.stdout, selectors.EVENT_READ)
        assert sel.select(10.0), f"`{shlex.join(argv)}` did not start listening within 10 s"
    assert "listening" in proc.stdout.readline()
    return proc
