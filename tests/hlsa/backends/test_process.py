"""The process and tcp backends against the example robot peer, with every fault it injects."""

from __future__ import annotations

import json
import socket
import sys
from collections.abc import Callable
from pathlib import Path

import hlsa
import pytest
from hlsa import BackendError
from hlsa.backends import check_environment, create
from hlsa.backends.process import ProcessEnvironment, TcpEnvironment

from .conftest import TIMEOUT, peer_command

#: fault -> (request it hits, what the message must say)
FAULTS: dict[str, tuple[int, str]] = {
    "garbage": (3, r"the reply to execute is not JSON .*this is not JSON"),
    "not-object": (3, r"the reply to execute is \[1, 2, 3\] \(list\), not a JSON object"),
    "bad-id": (3, r"the reply to execute has id 103, expected 3"),
    "missing-field": (3, r"the reply to execute has no 'success' field"),
    "bad-type": (3, r'the reply to execute has success = "yes", not true or false'),
    "error": (3, r"the peer refused execute: hardware: gripper not homed"),
    "long-line": (3, r"the reply to execute is too long"),
    "timeout": (3, rf"no reply to execute within {TIMEOUT:g} s"),
}
STEP = r"episode 0, step 0 \(e3/a31\): "


def _process(paper: hlsa.Machine, *args: str, **options: str) -> ProcessEnvironment:
    opts = {"command": peer_command(*args), "timeout": str(TIMEOUT), **options}
    env = create("process", paper, opts)
    assert isinstance(env, ProcessEnvironment)
    return env


def _tcp(paper: hlsa.Machine, port: int) -> TcpEnvironment:
    env = create("tcp", paper, {"port": str(port), "timeout": str(TIMEOUT)})
    assert isinstance(env, TcpEnvironment)
    return env


def _first_step(env: ProcessEnvironment | TcpEnvironment) -> None:
    assert env.observe() == "lights_on"
    env.execute("e3", "a31")


def test_a_session_with_the_example_peer(paper, no_leaks) -> None:
    with _process(paper, "--lights-off-at", "2") as env:
        assert env.peer_name == "strut-cell"
        states = []
        for i in range(3):
            env.set_episode(i)
            states.append(env.observe())
            assert type(env.execute("e3", "a31")) is bool
            assert type(env.execute("e4", "a41")) is bool
            env.end_episode(False)
        assert states == ["lights_on", "lights_on", "lights_off"]
        env.close()
        env.close()   # idempotent


def test_the_example_peer_conforms(paper, no_leaks, tcp_peer) -> None:
    check_environment(_process(paper), paper, episodes=5)
    check_environment(_tcp(paper, tcp_peer()), paper, episodes=5)


def test_unobserved_lights_give_no_state(paper, no_leaks) -> None:
    with _process(paper, "--unobserved") as env:
        assert env.observe() is None


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_process_faults(paper, no_leaks, fault: str) -> None:
    at, message = FAULTS[fault]
    with _process(paper, "--fault", fault, "--fault-at", str(at)) as env:
        with pytest.raises(BackendError, match=r"process peer 'strut-cell' \(.*robot_peer.py"
                                               rf".*\): {STEP}{message}"):
            _first_step(env)
        with pytest.raises(BackendError, match=r"broke earlier .* call reconnect\(\)"):
            env.observe()


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_tcp_faults(paper, tcp_peer, fault: str) -> None:
    at, message = FAULTS[fault]
    port = tcp_peer("--fault", fault, "--fault-at", str(at), "--fault-delay", "5")
    with _tcp(paper, port) as env:
        with pytest.raises(BackendError, match=rf"tcp peer 'strut-cell' \(127\.0\.0\.1:{port}\): "
                                               rf"{STEP}{message}"):
            _first_step(env)
        with pytest.raises(BackendError, match="broke earlier"):
            env.execute("e3", "a31")


def test_a_bad_state_is_refused(paper, no_leaks, tcp_peer) -> None:
    with _process(paper, "--fault", "bad-state", "--fault-at", "2") as env, \
            pytest.raises(BackendError, match=r"episode 0: the reply to state names 'lights_dim' "
                                              r"\(str\), not None or a state of machine "
                                              r"grab_strut_cell \(lights_on, lights_off\)"):
        env.observe()
    with _tcp(paper, tcp_peer("--fault", "bad-type", "--fault-at", "2")) as env, \
            pytest.raises(BackendError, match="names 'yes'"):
        env.observe()


def test_process_exit_gives_status_and_last_stderr_lines(paper, no_leaks) -> None:
    with _process(paper, "--fault", "exit", "--fault-at", "4") as env:
        env.observe()
        env.execute("e3", "a31")
        with pytest.raises(BackendError) as info:
            env.execute("e4", "a41")
    text = str(info.value)
    assert "episode 0, step 1 (e4/a41): the peer exited with status 3 before replying to " \
           "execute; its last lines on stderr:" in text
    assert text.rstrip().endswith("robot_peer: emergency stop: exiting with status 3")


def test_process_that_closes_its_output(paper, no_leaks) -> None:
    with _process(paper, "--fault", "disconnect") as env, \
            pytest.raises(BackendError, match=rf"{STEP}the peer closed its standard output "
                                              r"before replying to execute"):
        _first_step(env)


def test_tcp_peer_that_disconnects_or_exits(paper, tcp_peer) -> None:
    for fault in ("disconnect", "exit"):
        port = tcp_peer("--fault", fault)
        with _tcp(paper, port) as env:
            with pytest.raises(BackendError, match=rf"{STEP}the peer closed the connection "
                                                   r"before replying to execute"):
                _first_step(env)
            if fault == "exit":   # the server is gone (or going): no new session
                with pytest.raises(BackendError, match=rf"cannot connect to 127\.0\.0\.1:{port}|"
                                                       r"closed the connection before replying "
                                                       r"to hello"):
                    env.reconnect()


@pytest.mark.parametrize("fault", ["bad-version", "error"])
def test_hello_is_checked(paper, no_leaks, tcp_peer, fault: str) -> None:
    message = {"bad-version": r"starting the session: the peer speaks 'hlsa-env' version 2; "
                              r"this runtime speaks 'hlsa-env' version 1",
               "error": r"starting the session: the peer refused hello: hardware"}[fault]
    with pytest.raises(BackendError, match=message):
        _process(paper, "--fault", fault, "--fault-at", "1")
    with pytest.raises(BackendError, match=message):
        _tcp(paper, tcp_peer("--fault", fault, "--fault-at", "1"))


def test_a_peer_refuses_a_machine_it_cannot_run(no_leaks) -> None:
    m = hlsa.Machine.model_validate({
        "name": "other", "states": ["s"], "commands": [
            {"name": "go", "start": "S", "nonterminals": [
                {"name": "S", "productions": [{"terminals": ["e1"], "probability": [1.0]}]}]}],
        "primitives": [{"name": "e1", "actions": [
            {"name": "fly", "cost": 0.1, "prior": [0.5], "confidence": [0.0],
             "probability": [1.0]}]}]})
    with pytest.raises(BackendError, match="refused hello: unsupported: this cell cannot do fly"):
        _process(m)


@pytest.mark.parametrize("kind", ["process", "tcp"])
def test_reconnect_after_a_fault_starts_a_new_session(paper, tcp_peer, tmp_path: Path,
                                                      kind: str) -> None:
    once = str(tmp_path / "fault-done")
    args = ("--fault", "timeout", "--fault-delay", "5", "--fault-once", once)
    env = _process(paper, *args) if kind == "process" else _tcp(paper, tcp_peer(*args))
    with env:
        env.set_episode(7)
        with pytest.raises(BackendError, match=r"episode 7, step 0 \(e3/a31\): no reply"):
            _first_step(env)
        env.reconnect()
        env.set_episode(7)
        _first_step(env)            # the same episode again, in a new session
        env.end_episode(False)


def test_requests_and_hooks_follow_the_protocol(paper, no_leaks, tmp_path: Path) -> None:
    """A recording peer sees hello, state, execute, end, bye, with ids from 1 per session."""
    log = tmp_path / "requests.jsonl"
    script = tmp_path / "recorder.py"
    script.write_text(
        "import json, sys\n"
        f"log = open({str(log)!r}, 'a')\n"
        "for line in sys.stdin:\n"
        "    r = json.loads(line)\n"
        "    log.write(line); log.flush()\n"
        "    reply = {'id': r['id'], 'ok': True}\n"
        "    if r['op'] == 'hello': reply.update(protocol='hlsa-env', version=1)\n"
        "    if r['op'] == 'state': reply['state'] = None\n"
        "    if r['op'] == 'execute': reply['success'] = r['action'] == 'a31'\n"
        "    sys.stdout.write(json.dumps(reply) + '\\n'); sys.stdout.flush()\n"
        "    if r['op'] == 'bye': break\n", encoding="utf-8")
    env = create("process", paper, {"command": f"{sys.executable} {script}", "timeout": "5"})
    env.set_episode(5)
    assert env.observe() is None
    assert env.execute("e3", "a31") is True
    assert env.execute("e4", "a41") is False
    env.end_episode(True)
    env.reconnect()
    env.close()
    reqs = [json.loads(x) for x in log.read_text().splitlines()]
    hello = reqs[0]
    assert hello["op"] == "hello" and hello["protocol"] == "hlsa-env" and hello["version"] == 1
    assert hello["machine"] == "grab_strut_cell" and hello["sha256"] == paper.sha256()
    assert hello["states"] == ["lights_on", "lights_off"]
    assert hello["commands"] == ["grab_strut"]
    assert hello["primitives"]["e3"] == ["a31", "a32"]
    assert [(r["op"], r["id"]) for r in reqs] == [
        ("hello", 1), ("state", 2), ("execute", 3), ("execute", 4), ("end", 5),
        ("hello", 1), ("bye", 2)]
    assert reqs[1]["episode"] == 5
    assert {k: reqs[3][k] for k in ("episode", "step", "primitive", "action")} == \
        {"episode": 5, "step": 1, "primitive": "e4", "action": "a41"}
    assert reqs[4]["aborted"] is True and reqs[4]["episode"] == 5


def test_a_chatty_peer_does_not_block_on_stderr(paper, no_leaks, tmp_path: Path,
                                               capfd: pytest.CaptureFixture[str]) -> None:
    script = tmp_path / "chatty.py"
    script.write_text(
        "import json, sys\n"
        "for line in sys.stdin:\n"
        "    r = json.loads(line)\n"
        "    sys.stderr.write('x' * 300000 + '\\nlast words\\n'); sys.stderr.flush()\n"
        "    reply = {'id': r['id'], 'ok': True, 'protocol': 'hlsa-env', 'version': 1,\n"
        "             'state': 'lights_off', 'success': True}\n"
        "    sys.stdout.write(json.dumps(reply) + '\\n'); sys.stdout.flush()\n"
        "    if r['op'] == 'bye': break\n"
        "sys.exit(5)\n", encoding="utf-8")
    with create("process", paper, {"command": f"{sys.executable} {script}",
                                   "timeout": "10"}) as env:
        assert env.observe() == "lights_off"
        assert env.execute("e3", "a32") is True
    assert "last words" in capfd.readouterr().err   # passed through


def test_local_mistakes_do_not_break_the_session(paper, no_leaks) -> None:
    with _process(paper) as env:
        env.observe()
        with pytest.raises(BackendError, match="has no action 'a99'"):
            env.execute("e3", "a99")
        with pytest.raises(BackendError, match="a41 translates primitive task e4, not 'e3'"):
            env.execute("e3", "a41")
        assert type(env.execute("e3", "a31")) is bool


def test_calls_after_close_are_refused(paper, no_leaks) -> None:
    env = _process(paper)
    env.close()
    with pytest.raises(BackendError, match="state after close"):
        env.observe()
    with pytest.raises(BackendError, match=r"reconnect\(\) after close"):
        env.reconnect()


def test_start_and_connect_failures(paper, no_leaks, tmp_path: Path) -> None:
    with pytest.raises(BackendError, match="cannot start `no-such-robot-program --x`: no such "
                                           "program 'no-such-robot-program'"):
        create("process", paper, {"command": "no-such-robot-program --x"})
    with pytest.raises(BackendError, match=r"cwd .* is not a directory"):
        create("process", paper, {"command": peer_command(), "cwd": str(tmp_path / "nope")})
    with pytest.raises(BackendError, match=r"the peer exited with status 2 before replying to "
                                           r"hello; its last lines on stderr:\n(?s:.*)"
                                           r"unrecognized"):
        create("process", paper, {"command": peer_command("--no-such-flag")})
    with socket.socket() as s:      # a port nobody listens on (bound, not listening)
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        with pytest.raises(BackendError, match=rf"cannot connect to 127\.0\.0\.1:{port}: "
                                               r"Connection refused"):
            create("tcp", paper, {"port": port, "connect_timeout": "0.5"})


def test_a_silent_peer_times_out_at_hello(paper, no_leaks) -> None:
    with pytest.raises(BackendError, match=r"starting the session: no reply to hello within "
                                           r"0\.3 s"):
        create("process", paper, {"command": f"{sys.executable} -c 'import time; "
                                             f"time.sleep(30)'", "connect_timeout": "0.3"})


@pytest.mark.parametrize(("name", "options", "message"), [
    ("process", {"command": "x", "timeout": "-1"}, "timeout='-1' is not a positive number"),
    ("process", {"command": "x", "timeout": "soon"}, "timeout='soon' is not a number"),
    ("process", {"command": ""}, "command='' is not a non-empty string"),
    ("process", {"comand": "x"}, "has no option 'comand'; did you mean 'command'"),
    ("process", {}, "needs the option command"),
    ("tcp", {"port": "http"}, "port='http' is not a whole number"),
    ("tcp", {"port": 70000}, "port=70000 is not a port"),
    ("tcp", {"host": "127.0.0.1"}, "needs the option port"),
])
def test_bad_options(paper, name: str, options: dict[str, object], message: str,
                     no_leaks: Callable[[], None]) -> None:
    with pytest.raises(BackendError, match=message):
        create(name, paper, options)
