"""`grammarc run --db` survives kill -9 at any moment and resumes bit for bit.

A real subprocess is killed (SIGKILL) after random delays (a fixed test seed),
many times, and resumed until done; the final database must equal that of an
uninterrupted run with the same seed, bit for bit (snapshot blob, generator
states, the environment's snapshot, every log row but its times), and no kill
may ever lose an episode that was committed before it.
"""

from __future__ import annotations

import json
import random
import sqlite3
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
SPEC = ROOT / "specs" / "grab_strut.hgd"
SCENARIO = ROOT / "specs" / "grab_strut_lights_off.toml"
EPISODES = 1500
SEED = 11
KILLS = 12


def _command(db: Path) -> list[str]:
    return [sys.executable, "-m", "grammarc", "run", str(SPEC), "--scenario", str(SCENARIO),
            "--db", str(db), "--episodes", str(EPISODES), "--seed", str(SEED),
            "--forgetting", "0.95", "--format", "json"]


def _run(db: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(_command(db), cwd=ROOT, capture_output=True, text=True, timeout=120)


def _count(db: Path) -> int:
    """Episodes the database holds now (0 before it has any)."""
    if not db.exists():
        return 0
    for _ in range(50):
        try:
            conn = sqlite3.connect(db, timeout=5.0)
            try:
                tables = {r[0] for r in conn.execute(
                    "SELECT name FROM sqlite_master WHERE type = 'table'")}
                if "snapshot" not in tables:
                    return 0
                row = conn.execute("SELECT episodes FROM snapshot WHERE id = 1").fetchone()
                return 0 if row is None else int(row[0])
            finally:
                conn.close()
        except sqlite3.DatabaseError:  # being created right now
            time.sleep(0.01)
    raise AssertionError(f"cannot read {db}")


def _content(db: Path) -> dict[str, Any]:
    """Everything a run determines: metadata but its creation time, the snapshot, the log
    without its times."""
    conn = sqlite3.connect(db)
    try:
        meta = {k: v for k, v in conn.execute("SELECT key, value FROM meta") if k != "created"}
        snap = conn.execute("SELECT episodes, state, rng, environment FROM snapshot").fetchall()
        log = conn.execute("SELECT idx, believed, reported, true_state, task, derivation, "
                           "actions, outcomes, aborted, action_costs, production_costs "
                           "FROM episodes ORDER BY idx").fetchall()
        runs = conn.execute("SELECT count(*) FROM runs").fetchone()[0]
    finally:
        conn.close()
    return {"meta": meta, "snapshot": snap, "log": log, "runs": runs}


@pytest.mark.slow
def test_kill_9_at_random_moments_then_resume_ends_bit_for_bit(tmp_path: Path) -> None:
    ref_db = tmp_path / "reference.db"
    t0 = time.monotonic()
    ref = _run(ref_db)
    duration = time.monotonic() - t0
    assert ref.returncode == 0, ref.stderr
    reference = _content(ref_db)
    assert reference["snapshot"][0][0] == EPISODES and len(reference["log"]) == EPISODES
    t0 = time.monotonic()
    again = _run(ref_db)  # nothing left to run: about the start-up time
    startup = time.monotonic() - t0
    assert again.returncode == 0 and "nothing to run" in again.stderr
    assert {**_content(ref_db), "runs": 0} == {**reference, "runs": 0}
    # Odd kills wait until the run has committed a random number of new episodes, then a
    # random few milliseconds (in the middle of a run, often in a commit); even kills come
    # after a random delay from the start (start-up, creating the database, early episodes).
    high = startup + 0.05 * max(duration - startup, 0.1)

    db = tmp_path / "killed.db"
    rnd = random.Random(20240611)
    seen = 0
    interrupted_mid_run = 0
    for i in range(KILLS):
        proc = subprocess.Popen(_command(db), cwd=ROOT, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        try:
            if i % 2:
                target = seen + rnd.randint(1, 100)
                deadline = time.monotonic() + 60
                while _count(db) < target and proc.poll() is None and \
                        time.monotonic() < deadline:
                    time.sleep(0.002)
                time.sleep(rnd.uniform(0.0, 0.02))
            else:
                time.sleep(rnd.uniform(0.0, high))
            before = _count(db)
            proc.kill()  # SIGKILL: no cleanup of any kind
            proc.wait(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        after = _count(db)
        # committed episodes are never lost, and the count never goes down
        assert seen <= before <= after, (seen, before, after)
        if after > seen and after < EPISODES and proc.returncode != 0:
            interrupted_mid_run += 1
        seen = after
        if seen == EPISODES:
            break
    assert interrupted_mid_run >= KILLS // 2, "the kills should land in the middle of runs"
    final = None
    for _ in range(5):  # resume until done
        final = _run(db)
        assert final.returncode == 0, final.stderr
        if _count(db) == EPISODES:
            break
    assert final is not None
    got = _content(db)
    assert got["runs"] > 1  # it really was resumed
    assert got["meta"] == reference["meta"]
    assert got["snapshot"] == reference["snapshot"]
    assert got["log"] == reference["log"]
    # and the resumed run reports exactly what the uninterrupted one did
    assert json.loads(final.stdout) == json.loads(ref.stdout)
