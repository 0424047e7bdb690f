"""The text report: aligned tables, the optimum marked, the at-optimum fraction, the task."""

from __future__ import annotations

import re

from hlsa import Options, format_report, simulate


def test_report_of_the_unobserved_switch(paper, lights_off) -> None:
    run = simulate(paper, lights_off, replicas=40, seed=0, options=Options(f_R=0.95, f_q=0.95))
    text = format_report(run)
    lines = text.splitlines()
    assert lines[0] == ("grab_strut_cell / grab_strut: 40 replicas x 400 episodes, seed 0, "
                        f"scenario {lights_off.name}")
    assert "f_R=0.95 f_q=0.95 f_p=1" in lines[1]
    assert lines[2] == "switches: before episode 150 -> lights_off (unobserved)"
    at = run.at_optimum
    assert f"state lights_on: {100 * at['lights_on']:.1f}% of replicas at the optimum" in text
    assert "state lights_off: 0.0% of replicas at the optimum (never believed: initial values)" \
        in text
    # the optimum is marked in each state's own ground truth
    on = text.split("state lights_off")[0]
    off = text.split("state lights_off")[1]
    assert re.search(r"S -> e3 A\s+\*", on) and re.search(r"S -> A\s+\*", off)
    assert re.search(r"a23\s+\*", on)
    # numbers line up: every row of a table has its ± at the same column
    rows = [ln for ln in on.splitlines() if "±" in ln and ln.startswith("  ") and "task" not in ln]
    assert len(rows) == 4 + 10 and len({ln.index("±") for ln in rows[:4]}) == 1
    assert len({ln.index("±") for ln in rows[4:]}) == 1
    mean_s = run.state.p[0, 0].mean()
    assert f"{mean_s:.3f} ± {run.state.p[0, 0].std():.3f}" in on
    assert "most probable task:" in on and "optimal task: e3 e4 e1 e2" in on
    assert not text.endswith("\n")   # print() adds it
