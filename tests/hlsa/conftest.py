"""Shared fixtures: the paper's machine and builders for small hand-made machines."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import hlsa
import numpy as np
import pytest
from hlsa.engines.learner import Episode

DATA = Path(__file__).parent / "data"
ROOT = Path(__file__).resolve().parents[2]
SPECS = ROOT / "specs"


def per_state(value: Any, n: int) -> list[float]:
    """A per-state list from one number or a list."""
    return list(value) if isinstance(value, list | tuple) else [float(value)] * n


def act(name: str, cost: float, prior: Any = 0.5, confidence: float = 0.0,
        p: Any = None) -> dict[str, Any]:
    return {"name": name, "cost": cost, "prior": prior, "confidence": confidence, "p": p}


def prod(*symbols: str, p: Any = None) -> dict[str, Any]:
    return {"symbols": symbols, "p": p}


def machine(primitives: dict[str, list[dict[str, Any]]],
            commands: dict[str, dict[str, list[dict[str, Any]]]],
            states: tuple[str, ...] = ("nominal",), **settings: float) -> hlsa.Machine:
    """Build a validated machine; the last symbol of a production is `next` when it is
    a nonterminal of the command; omitted probabilities are uniform."""
    n = len(states)
    prims = []
    for pname, actions in primitives.items():
        k = len(actions)
        prims.append({"name": pname, "actions": [
            {"name": a["name"], "cost": a["cost"], "prior": per_state(a["prior"], n),
             "confidence": per_state(a["confidence"], n),
             "probability": per_state(1.0 / k if a["p"] is None else a["p"], n)}
            for a in actions]})
    cmds = []
    for cname, nts in commands.items():
        nonterminals = []
        for x, prods in nts.items():
            k = len(prods)
            out = []
            for pr in prods:
                syms = list(pr["symbols"])
                nxt = syms.pop() if syms and syms[-1] in nts else None
                out.append({"terminals": syms, "next": nxt,
                            "probability": per_state(1.0 / k if pr["p"] is None else pr["p"],
                                                     n)})
            nonterminals.append({"name": x, "productions": out})
        cmds.append({"name": cname, "start": next(iter(nts)), "nonterminals": nonterminals})
    return hlsa.Machine.model_validate({"name": "test", "settings": settings,
                                        "states": list(states), "primitives": prims,
                                        "commands": cmds})


def scenario(m: hlsa.Machine, reliability: dict[str, Any], episodes: int = 10,
             extra: str = "") -> hlsa.Scenario:
    """A scenario from a dict of reliabilities (numbers or per-state dicts)."""
    lines = ["[scenario]", f"episodes = {episodes}", extra, "[reliability]"]
    for a, r in reliability.items():
        if isinstance(r, dict):
            inner = ", ".join(f"{k} = {v!r}" for k, v in r.items())
            lines.append(f"{a} = {{ {inner} }}")
        else:
            lines.append(f"{a} = {r!r}")
    return hlsa.Scenario.parse("\n".join(lines) + "\n", m, "test.toml")


def replay(learner: hlsa.Learner, command: str | None, state: str, derivation: list[str],
           executions: list[tuple[str, bool]]) -> hlsa.EpisodeRecord:
    """Make `learner` learn from an episode that happened elsewhere (a trace row),
    through the reference implementation's own `end()`."""
    lay = learner.layout
    c = lay.command_index(command)
    texts = list(lay.production_text)
    cmd_prods = lay.command_productions(c)
    ids = [next(i for i in cmd_prods if texts[i] == t) for t in derivation]
    ep = Episode(learner, c, lay.state_index(state), ids)
    learner._open = ep
    learner.state.belief[0] = lay.state_index(state)
    for a_name, ok in executions:
        step = ep._task[ep._pos]
        a = lay.actions.index(a_name)
        assert lay.action_primitive[a] == step
        ep._pending = a
        ep.report(ok)
    return ep.end()


@pytest.fixture(scope="session")
def paper() -> hlsa.Machine:
    return hlsa.Machine.load(DATA / "grab_strut.machine.json")


@pytest.fixture(scope="session")
def lights_on(paper: hlsa.Machine) -> hlsa.Scenario:
    return hlsa.Scenario.load(SPECS / "grab_strut_lights_on.toml", paper)


@pytest.fixture(scope="session")
def lights_off(paper: hlsa.Machine) -> hlsa.Scenario:
    return hlsa.Scenario.load(SPECS / "grab_strut_lights_off.toml", paper)


def assert_valid_distributions(lay: hlsa.Layout, st: hlsa.LearningState,
                               tol: float = 1e-12) -> None:
    """Every p and q group sums to 1 within tol, none negative, for every state and replica."""
    for groups, prob in ((lay.primitive_actions, st.q), (lay.nonterminal_productions, st.p)):
        assert (prob >= 0).all()
        for rows in groups:
            total = prob[:, rows.start:rows.stop].sum(axis=1)
            assert np.abs(total - 1.0).max() <= tol
