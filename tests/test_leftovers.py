"""No command and no doctest leaves anything behind.

A sample of commands (check, compile, tasks, run with --db, --plot and --trace,
sweep with a results database, export, log, fmt, graph, schema) and the doctests
of runtime/hlsa and grammarc run in a fresh directory, with TMPDIR and HOME
pointed at two other fresh directories (matplotlib's cache at a third); then
TMPDIR stays empty, HOME holds only grammarc's cache of the parser's tables,
and the working directory holds the inputs and the files the commands were
told to write, nothing else.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

#: On one worker: the sample (the module's fixture) runs once, not once per worker.
pytestmark = pytest.mark.xdist_group("leftovers")

ROOT = Path(__file__).resolve().parents[1]
SPEC, SCENARIO = "grab_strut.hgd", "lights_on.toml"
#: Copied in (the commands' inputs), and linked in for the doctests' relative paths.
INPUTS = {SPEC, SCENARIO, "messy.hgd", "specs", "examples"}
HAS_DOT = shutil.which("dot") is not None

#: What each command is told to write (run in order; later ones read earlier outputs).
COMMANDS: list[tuple[list[str], set[str]]] = [
    (["check", SPEC], set()),
    (["compile", SPEC, "-o", "machine.json"], {"machine.json"}),
    (["tasks", SPEC], set()),
    (["run", SPEC, "--scenario", SCENARIO, "--episodes", "30", "--db", "run.sqlite"],
     {"run.sqlite"}),
    (["run", SPEC, "--scenario", SCENARIO, "--replicas", "5", "--episodes", "20",
      "--plot", "run.png", "--trace", "trace.jsonl"], {"run.png", "trace.jsonl"}),
    (["sweep", SPEC, "--scenario", SCENARIO, "--grid", "f_q=0.9,1", "--replicas", "4",
      "--episodes", "6", "--workers", "2", "--db", "study.db", "--csv", "study.csv"],
     {"study.db", "study.csv"}),
    (["export", "--db", "run.sqlite", "-o", "learned.hgd"], {"learned.hgd"}),
    (["log", "--db", "run.sqlite"], set()),
    (["fmt", "messy.hgd"], set()),
    (["graph", SPEC, "-o", "graph.dot"], {"graph.dot"}),
    (["schema", "machine", "-o", "machine.schema.json"], {"machine.schema.json"}),
]
if HAS_DOT:
    COMMANDS.append((["graph", "--db", "run.sqlite", SPEC, "-o", "learned.svg"],
                     {"learned.svg"}))

#: The doctests, with pytest's own files where it is told to put them.
DOCTESTS = ([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-n", "0",
             "--basetemp", "basetemp", str(ROOT / "runtime" / "hlsa"), str(ROOT / "grammarc")],
            {"basetemp"})

#: Lock files beside the databases of finished runs and studies.
LOCKS = {"run.sqlite.lock", "study.db.lock"}


@dataclass(frozen=True)
class Aftermath:
    """What the sample left: in the working directory, TMPDIR and HOME."""

    cwd: set[str]
    tmp: list[str]
    home: list[str]
    failures: list[str]


#: What a command may keep in HOME: the parser's tables, cached (grammarc/parser.py).
HOME_CACHE = Path(".cache") / "grammarc"


def _everything(folder: Path, keep: Path | None = None) -> list[str]:
    """Every path under `folder` (relative), but `keep`, what is under it, and its parents."""
    found = [p.relative_to(folder) for p in folder.rglob("*")]
    if keep is not None:
        found = [p for p in found if p != keep and keep not in p.parents
                 and p not in keep.parents]
    return sorted(map(str, found))


@pytest.fixture(scope="module")
def aftermath(tmp_path_factory: pytest.TempPathFactory) -> Aftermath:
    base = tmp_path_factory.mktemp("leftovers")
    cwd, tmp, home, mpl = (base / name for name in ("cwd", "tmp", "home", "mpl"))
    for folder in (cwd, tmp, home, mpl, cwd / "basetemp"):   # pytest's, made even if unused
        folder.mkdir()
    shutil.copy(ROOT / "specs" / "grab_strut.hgd", cwd / SPEC)
    shutil.copy(ROOT / "specs" / "grab_strut_lights_on.toml", cwd / SCENARIO)
    for name in ("specs", "examples"):
        (cwd / name).symlink_to(ROOT / name)
    (cwd / "messy.hgd").write_text((cwd / SPEC).read_text("utf-8").replace("\n", "  \n"),
                                   encoding="utf-8")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("XDG_", "PYTEST_"))}
    env.update(TMPDIR=str(tmp), HOME=str(home), MPLCONFIGDIR=str(mpl), MPLBACKEND="Agg",
               RAY_USAGE_STATS_ENABLED="0")
    env.pop("TMP", None)
    env.pop("TEMP", None)
    failures = []
    runs = [([sys.executable, "-m", "grammarc", *args], outputs) for args, outputs in COMMANDS]
    for argv, _ in [*runs, DOCTESTS]:
        proc = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True,
                              timeout=600)
        if proc.returncode != 0 or "Traceback" in proc.stderr:
            failures.append(f"{' '.join(argv[1:])}: exit {proc.returncode}\n"
                            f"{proc.stdout[-2000:]}{proc.stderr[-2000:]}")
    return Aftermath({p.name for p in cwd.iterdir()}, _everything(tmp),
                     _everything(home, HOME_CACHE), failures)


def test_the_sample_runs(aftermath: Aftermath) -> None:
    assert not aftermath.failures, "\n".join(aftermath.failures)


def test_nothing_is_left_in_the_temporary_directory_or_home(aftermath: Aftermath) -> None:
    assert aftermath.tmp == [], "left in TMPDIR"
    assert aftermath.home == [], f"left in HOME (besides {HOME_CACHE})"


def test_the_working_directory_holds_only_what_the_commands_were_told_to_write(
        aftermath: Aftermath) -> None:
    expected = INPUTS | DOCTESTS[1] | {name for _, outputs in COMMANDS for name in outputs}
    assert aftermath.cwd - LOCKS == expected


def test_finished_runs_and_studies_leave_no_lock_file(aftermath: Aftermath) -> None:
    assert not aftermath.cwd & LOCKS
