#!/usr/bin/env python3
"""An example robot peer for the `hlsa-env` protocol, version 1 (docs/backends/protocol.md).

It simulates the strut cell of Lima & Saridis: each primitive action
succeeds with its own probability, and stereo vision (a31, a32) gets much
worse when the lights are off. It speaks one JSON object per line, over its
standard input and output (the `process` backend starts it), or as a TCP
server on 127.0.0.1 (the `tcp` backend connects to it). It needs nothing but
Python's standard library: copy it and replace `Cell` with your robot.

    python examples/robot_peer.py                        # over stdin/stdout
    python examples/robot_peer.py --tcp 7070             # a server on 127.0.0.1:7070
    python examples/robot_peer.py --lights-off-at 150 --unobserved

For testing a runtime, it can misbehave on purpose, on the N-th request of a
session (1 is `hello`, 2 the first `state`, 3 the first `execute`):

    --fault garbage        reply with a line that is not JSON
    --fault not-object     reply with a JSON array
    --fault bad-id         reply with the wrong id
    --fault missing-field  leave out the field the request asks for (state, success)
    --fault bad-type       give that field a value of the wrong type
    --fault bad-state      report a state the machine does not have
    --fault error          reply ok = false with a "hardware" error
    --fault long-line      reply with a line of more than 1 MiB
    --fault timeout        reply only after --fault-delay seconds
    --fault exit           write a last word on stderr and exit with status 3
    --fault disconnect     close the connection (or standard output) without a word
    --fault bad-version    answer hello with protocol version 2 (whatever --fault-at says)

With `--fault-once FILE` the fault happens only if FILE does not exist yet
(the peer creates it), so that a reconnected session behaves.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import random
import socket
import socketserver
import sys
import time
from collections.abc import Iterable
from typing import Any

PROTOCOL, VERSION = "hlsa-env", 1
FAULTS = ("garbage", "not-object", "bad-id", "missing-field", "bad-type", "bad-state", "error",
          "long-line", "timeout", "exit", "disconnect", "bad-version")

#: Success probability of each primitive action: one number, or (lights on, lights off).
RELIABILITY: dict[str, float | tuple[float, float]] = {
    "a11": 0.99, "a12": 0.95,                            # move manipulator
    "a21": 0.90, "a22": 0.80, "a23": 0.95, "a24": 0.85,  # grasp with compliance
    "a31": (0.97, 0.40), "a32": (0.90, 0.55),            # locate object by stereo vision
    "a41": 0.99,                                          # plan trajectory
    "a51": 0.75,                                          # grasp hard
}


def log(text: str) -> None:
    """A line on stderr: the runtime passes it through and keeps the last ones."""
    print(f"robot_peer: {text}", file=sys.stderr, flush=True)


class Cell:
    """The simulated cell: lights, and a random outcome for every action."""

    def __init__(self, seed: int, lights_off_at: int | None, observed: bool) -> None:
        self.rng = random.Random(seed)
        self.lights_off_at = lights_off_at
        self.observed = observed
        self.episode = 0

    @property
    def lights_on(self) -> bool:
        return self.lights_off_at is None or self.episode < self.lights_off_at

    def state(self, episode: int) -> str | None:
        self.episode = episode
        if not self.observed:
            return None
        return "lights_on" if self.lights_on else "lights_off"

    def execute(self, action: str) -> bool:
        r = RELIABILITY[action]
        if isinstance(r, tuple):
            r = r[0] if self.lights_on else r[1]
        return self.rng.random() < r


class Fault:
    """Which fault to inject, and when."""

    def __init__(self, kind: str | None, at: int, delay: float, once: str | None) -> None:
        self.kind, self.at, self.delay, self.once = kind, at, delay, once

    def due(self, count: int, op: str) -> bool:
        hit = op == "hello" if self.kind == "bad-version" else count == self.at
        if self.kind is None or not hit:
            return False
        if self.once is not None:
            if os.path.exists(self.once):
                return False
            with open(self.once, "w") as f:
                f.write("fault injected\n")
        return True


class Disconnect(Exception):
    """End the session without a word."""


def session(reader: Iterable[bytes], write: Any, cell: Cell, fault: Fault) -> None:
    """Answer requests, one line each, until `bye` or the end of the input."""
    count = 0
    for raw in reader:
        count += 1
        try:
            request = json.loads(raw)
        except ValueError:
            log(f"ignoring a request that is not JSON: {raw[:60]!r}")
            continue
        op = request.get("op")
        correct = answer(request, cell)
        reply = misbehave(fault, correct, op) if fault.due(count, op) else correct
        if reply is None:
            continue
        write(reply if isinstance(reply, bytes) else (json.dumps(reply) + "\n").encode())
        if op == "bye":
            log("bye")
            return


def answer(request: dict[str, Any], cell: Cell) -> dict[str, Any]:
    """The correct reply to one request."""
    op, rid = request.get("op"), request.get("id")
    if op == "hello":
        unknown = [a for acts in request.get("primitives", {}).values() for a in acts
                   if a not in RELIABILITY]
        if unknown:
            return {"id": rid, "ok": False, "error": {
                "code": "unsupported", "message": f"this cell cannot do {', '.join(unknown)}"}}
        log(f"hello from a runtime with machine {request.get('machine')}")
        return {"id": rid, "ok": True, "protocol": PROTOCOL, "version": VERSION,
                "name": "strut-cell"}
    if op == "state":
        return {"id": rid, "ok": True, "state": cell.state(int(request.get("episode", 0)))}
    if op == "execute":
        action = request.get("action")
        if action not in RELIABILITY:
            return {"id": rid, "ok": False, "error": {"code": "bad_request",
                                                      "message": f"no action {action!r}"}}
        return {"id": rid, "ok": True, "success": cell.execute(action)}
    if op in ("end", "bye"):
        return {"id": rid, "ok": True}
    return {"id": rid, "ok": False, "error": {"code": "bad_request",
                                              "message": f"unknown op {op!r}"}}


def misbehave(fault: Fault, reply: dict[str, Any], op: str) -> dict[str, Any] | bytes | None:
    """The faulty version of `reply` (None: nothing is sent)."""
    kind = fault.kind
    field = {"state": "state", "execute": "success", "hello": "protocol"}.get(op, "ok")
    log(f"injecting fault {kind!r} into the reply to {op}")
    if kind == "garbage":
        return b"this is not JSON\n"
    if kind == "not-object":
        return b"[1, 2, 3]\n"
    if kind == "bad-id":
        return {**reply, "id": reply["id"] + 100}
    if kind == "missing-field":
        return {k: v for k, v in reply.items() if k != field}
    if kind == "bad-type":
        return {**reply, field: "yes"}
    if kind == "bad-state":
        return {**reply, "state": "lights_dim"}
    if kind == "error":
        return {"id": reply["id"], "ok": False,
                "error": {"code": "hardware", "message": "gripper not homed"}}
    if kind == "long-line":
        return b'"' + b"x" * (1 << 20) + b'"\n'
    if kind == "timeout":
        time.sleep(fault.delay)
        return reply
    if kind == "exit":
        log("emergency stop: exiting with status 3")
        sys.stderr.flush()
        os._exit(3)
    if kind == "disconnect":
        raise Disconnect
    if kind == "bad-version":
        return {**reply, "version": 2}
    raise AssertionError(kind)


def serve_stdio(cell: Cell, fault: Fault) -> None:
    """One session over stdin/stdout."""
    out = sys.stdout.buffer

    def write(data: bytes) -> None:
        out.write(data)
        out.flush()

    try:
        session(sys.stdin.buffer, write, cell, fault)
    except Disconnect:
        os.close(1)               # the runtime sees the end of our output
        for _ in sys.stdin.buffer:   # and we stay until it closes our input
            pass
    except BrokenPipeError:
        pass


def serve_tcp(port: int, args: argparse.Namespace, fault: Fault) -> None:
    """Sessions over TCP connections to 127.0.0.1:port, each in its own thread."""
    sessions = [0]

    class Handler(socketserver.StreamRequestHandler):
        def handle(self) -> None:
            sessions[0] += 1
            cell = Cell(args.seed + sessions[0], args.lights_off_at, not args.unobserved)

            def write(data: bytes) -> None:
                self.wfile.write(data)
                self.wfile.flush()

            try:
                session(self.rfile, write, cell, fault)
            except Disconnect:
                self.request.shutdown(socket.SHUT_RDWR)
            except (BrokenPipeError, ConnectionResetError):
                log("the runtime went away")

    class Server(socketserver.ThreadingTCPServer):
        daemon_threads = True
        allow_reuse_address = True

    with Server(("127.0.0.1", port), Handler) as server:
        print(f"robot_peer: listening on 127.0.0.1:{server.server_address[1]}", flush=True)
        server.serve_forever()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tcp", type=int, metavar="PORT",
                    help="serve on 127.0.0.1:PORT (0: any free port, printed) instead of stdio")
    ap.add_argument("--seed", type=int, default=0, help="seed of the cell's outcomes")
    ap.add_argument("--lights-off-at", type=int, metavar="K",
                    help="the lights go off before episode K (default: never)")
    ap.add_argument("--unobserved", action="store_true",
                    help="never report the state (the machine is not told about the lights)")
    ap.add_argument("--fault", choices=FAULTS, help="misbehave on purpose (see above)")
    ap.add_argument("--fault-at", type=int, default=3, metavar="N",
                    help="the request of the session that gets the fault (default 3)")
    ap.add_argument("--fault-delay", type=float, default=30.0, metavar="S",
                    help="seconds the timeout fault waits (default 30)")
    ap.add_argument("--fault-once", metavar="FILE",
                    help="inject the fault only if FILE does not exist, and create it")
    args = ap.parse_args()
    fault = Fault(args.fault, args.fault_at, args.fault_delay, args.fault_once)
    if args.tcp is not None:
        with contextlib.suppress(KeyboardInterrupt):
            serve_tcp(args.tcp, args, fault)
    else:
        serve_stdio(Cell(args.seed, args.lights_off_at, not args.unobserved), fault)


if __name__ == "__main__":
    main()
