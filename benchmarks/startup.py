"""Process start-up of every grammarc subcommand, against `python -c "import lark"` and `pass`.

Each subcommand's `--help`, and a real small invocation of check, compile,
tasks, fmt, graph and schema on the paper's machine, as a process; the
baselines `python -c pass` and `python -c "import lark"` of the same
interpreter in the same run. Best of N, the runs interleaved round robin so
that the machine's load weighs on every command alike. With `--before
GRAMMARC` (another installation's `grammarc` script, such as an older
checkout's), its invocations run side by side, each against its own
interpreter's baselines.

By default every process runs with compiled bytecode, as an installed
package does (`PYTHONPYCACHEPREFIX` into a temporary folder, filled by a
first run that is not counted); `--no-bytecode` sets
`PYTHONDONTWRITEBYTECODE=1` instead, where a package installed without its
`__pycache__` (an editable install in such an environment) is compiled from
source at every start while the installed lark keeps its bytecode.

    python benchmarks/startup.py [--runs 10] [--before PATH/bin/grammarc] [--no-bytecode]
                                 [--out benchmarks/results/startup.json]

Goal: `grammarc check specs/grab_strut.hgd` within 1.2 times `python -c "import lark"`.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "specs" / "grab_strut.hgd"
GOAL = 1.2
SUBCOMMANDS = ("check", "compile", "tasks", "run", "sweep", "export", "log", "fmt", "graph",
               "schema", "lsp", "calibrate")


def invocations(out_dir: Path) -> dict[str, list[str]]:
    """What is timed: grammarc's arguments by label (baselines are added per interpreter)."""
    spec = str(SPEC)
    runs = {"--help": ["--help"]}
    runs.update({f"{sub} --help": [sub, "--help"] for sub in SUBCOMMANDS})
    runs.update({
        "check SPEC": ["check", spec],
        "compile SPEC -o FILE": ["compile", spec, "-o", str(out_dir / "machine.json")],
        "tasks SPEC": ["tasks", spec],
        "fmt --check SPEC": ["fmt", "--check", spec],
        "graph SPEC": ["graph", spec],
        "schema machine": ["schema", "machine"],
    })
    return runs


def interpreter(script: Path) -> str:
    """The Python a console script runs with (its #! line)."""
    first = script.read_text(encoding="utf-8", errors="replace").splitlines()[0]
    if not first.startswith("#!"):
        raise SystemExit(f"{script} is not a console script (no #! line)")
    return first[2:].strip().split()[0]


def commands(script: Path, out_dir: Path) -> dict[str, list[str]]:
    python = interpreter(script)
    cmds = {"python -c pass": [python, "-c", "pass"],
            "python -c 'import lark'": [python, "-c", "import lark"]}
    cmds.update({label: [str(script), *args] for label, args in invocations(out_dir).items()})
    return cmds


def best_of(table: dict[str, dict[str, list[str]]], runs: int,
            env: dict[str, str]) -> dict[str, dict[str, float]]:
    """Best wall time (seconds) of each command, the runs interleaved round robin (after a
    first, uncounted run of each, which fills the bytecode cache)."""
    every = [(side, label, cmd) for side, cmds in table.items() for label, cmd in cmds.items()]
    best = {side: {label: float("inf") for label in cmds} for side, cmds in table.items()}
    for k in range(runs + 1):
        for side, label, cmd in every:
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                  env=env, cwd=ROOT, check=False)
            took = time.perf_counter() - t0
            if proc.returncode != 0:
                raise SystemExit(f"{side}: {' '.join(cmd)} exited {proc.returncode}: "
                                 f"{proc.stderr.decode(errors='replace')[-500:]}")
            if k:
                best[side][label] = min(best[side][label], took)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10, help="timed runs of each (best of)")
    parser.add_argument("--before", type=Path, metavar="GRAMMARC",
                        help="another installation's grammarc script, timed side by side")
    parser.add_argument("--no-bytecode", action="store_true",
                        help="PYTHONDONTWRITEBYTECODE=1: compile what has no __pycache__")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" /
                                             "startup.json"))
    args = parser.parse_args()
    here = Path(sys.executable).with_name("grammarc")
    if not here.exists():
        raise SystemExit(f"no grammarc script beside {sys.executable}: pip install -e .")
    env = dict(os.environ)
    with tempfile.TemporaryDirectory() as tmp:
        if args.no_bytecode:
            env["PYTHONDONTWRITEBYTECODE"] = "1"
            env.pop("PYTHONPYCACHEPREFIX", None)
        else:
            env.pop("PYTHONDONTWRITEBYTECODE", None)
            env["PYTHONPYCACHEPREFIX"] = str(Path(tmp) / "pycache")
        out_dir = Path(tmp) / "out"
        out_dir.mkdir()
        table = {"after": commands(here, out_dir)}
        if args.before is not None:
            table = {"before": commands(args.before, out_dir), **table}
        best = best_of(table, args.runs, env)
    sides = list(table)
    lark = {side: best[side]["python -c 'import lark'"] for side in sides}
    mode = "no bytecode for what has none" if args.no_bytecode else "with bytecode"
    print(f"process start-up, best of {args.runs} ({mode}); ratio: to `python -c "
          f"\"import lark\"` of the same interpreter")
    head = f"{'command':<28}" + "".join(f" {side + ' ms':>10} {'/ lark':>7}" for side in sides)
    print(head)
    print("-" * len(head))
    for label in table["after"]:
        row = f"{label:<28}"
        for side in sides:
            ms = 1000 * best[side][label]
            row += f" {ms:>10.1f} {best[side][label] / lark[side]:>7.2f}"
        print(row)
    ratios = {side: best[side]["check SPEC"] / lark[side] for side in sides}
    for side in sides:
        verdict = "met" if ratios[side] <= GOAL else "MISSED"
        print(f"goal ({side}): check within {GOAL} times import lark: {verdict} "
              f"({ratios[side]:.2f})")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({
        "runs": args.runs, "bytecode": not args.no_bytecode, "goal": GOAL,
        "python": platform.python_version(), "machine": platform.machine(),
        "scripts": {side: str(args.before if side == "before" else here) for side in sides},
        "seconds": best, "check_over_lark": ratios}, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
