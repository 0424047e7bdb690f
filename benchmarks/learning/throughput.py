"""Episodes per second of every scheme and valuation in the vectorised engine.

Each configuration runs `repeats` times on the same machine and scenario,
without recording trajectories (the engine alone), and keeps its fastest run:
replicas times episodes over the seconds. Timings are the only numbers of the
benchmark that depend on the computer and its load; they are not in the tests.
"""

from __future__ import annotations

import time
from typing import Any

import hlsa
from contenders import allowed, default
from machines import Bench


def measure(bench: Bench, replicas: int, episodes: int, repeats: int,
            seed: int) -> dict[str, dict[str, Any]]:
    """`{"scheme/valuation": {"episodes_per_second", "seconds"}}` on one machine."""
    assert bench.machine is not None and bench.scenario is not None
    out: dict[str, dict[str, Any]] = {}
    for scheme in allowed("scheme") or (default("scheme"),):
        for valuation in allowed("valuation") or (default("valuation"),):
            opt = hlsa.Options(scheme=scheme, valuation=valuation)
            best = float("inf")
            for _ in range(repeats):
                t0 = time.perf_counter()
                hlsa.simulate(bench.machine, bench.scenario, episodes=episodes,
                              replicas=replicas, seed=seed, options=opt, record=False)
                best = min(best, time.perf_counter() - t0)
            out[f"{scheme}/{valuation}"] = {"episodes_per_second": replicas * episodes / best,
                                            "seconds": round(best, 4), "replicas": replicas,
                                            "episodes": episodes}
    return out
