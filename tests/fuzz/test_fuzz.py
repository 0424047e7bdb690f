"""Fuzzing in the suite: every kind of input, a bounded budget in CI, longer on demand.

In CI each kind runs a fixed number of generated inputs, capped by a few
seconds. `GRAMMARC_FUZZ_BUDGET=SECONDS` runs each kind for that long instead
(`GRAMMARC_FUZZ_SEED=N` for other inputs); `tests/fuzz/campaign.py` runs a
long campaign on every core and prints the figures. A failure shows the
crash's traceback and keeps its input under `GRAMMARC_FUZZ_KEEP` (default: a
folder in the test's temporary directory) to make a regression case of it.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from .harness import PER_BYTE, TIME_LIMIT, budget, describe, fuzz, save_findings

#: kind -> (inputs, at most seconds) in CI.
CI = {"hgd": (4000, 7.0), "machine": (2500, 4.0), "scenario": (3000, 3.0),
      "database": (500, 8.0), "generated": (120, 6.0)}


@pytest.mark.slow
@pytest.mark.parametrize("kind", list(CI))
def test_no_input_crashes_or_hangs(kind: str, tmp_path: Path) -> None:
    seed = int(os.environ.get("GRAMMARC_FUZZ_SEED", "0"))
    seconds = budget()
    count, cap = CI[kind]
    tally = (fuzz(kind, seed, seconds=seconds) if seconds is not None
             else fuzz(kind, seed, count=count, seconds=cap))
    print("\n" + describe([tally]))
    if tally.crashes or tally.slow:
        kept = save_findings(tally, Path(os.environ.get("GRAMMARC_FUZZ_KEEP", tmp_path)))
        details = "\n\n".join(f"{sig}\n{tb}" for sig, (_, tb) in tally.crashes.items())
        pytest.fail(f"{len(tally.crashes)} distinct crashes and {tally.slow} inputs over "
                    f"{TIME_LIMIT:g} s (or {PER_BYTE * 1e6:g} us per byte) among "
                    f"{tally.inputs:,} {kind} inputs (seed {seed}); "
                    f"kept in {sorted(map(str, kept))}\n{details}")
    assert tally.inputs > 0
