"""The benchmark's machines: the paper's cell, its variants, and two generated machines.

Each `Bench` is a machine, a scenario, the horizon every contender runs for
and what the goals need to know (the first switch, the paper scheme's longer
horizon on the cell). The generated machines are drawn from fixed seeds (the
machine does not change with the run's seed), with the parameters below.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import hlsa
from hlsa.simulation.generate_language import chain_language

import grammarc

ROOT = Path(__file__).resolve().parents[2]
SPECS = ROOT / "specs"

#: The dependent-outcome variant of the cell (the lead's item 2): machine and scenario files.
#: Without them in specs/ the benchmark reports the slot as pending.
DEPENDENT = ("grab_strut.hgd", "grab_strut_refined_pose.toml")

#: The generated machines' parameters (`hlsa.simulation.generate_language.chain_language`).
LARGE = {"layers": 6, "pool": 5, "multi": 2, "actions": 2, "seed": 0}
NONSTATIONARY = {"layers": 3, "pool": 4, "multi": 1, "actions": 3, "other": (0.55, 0.8),
                 "seed": 0}


@dataclass
class Sizes:
    """Horizons and replicas (the command line's size options)."""

    replicas: int = 1000
    cell_episodes: int = 1000
    paper_episodes: int = 5000
    switch_episodes: int = 1000
    large_episodes: int = 1000
    large_bandit_episodes: int = 3000
    nonstationary_episodes: int = 1200
    nonstationary_switch: int = 400
    large_layers: int = LARGE["layers"]
    large_pool: int = LARGE["pool"]
    window: int = 100
    alarm_episodes: int = 1000


@dataclass
class Bench:
    """One machine of the benchmark and how it is run."""

    key: str
    title: str
    machine: hlsa.Machine | None
    scenario: hlsa.Scenario | None
    episodes: int
    #: where it comes from (a spec file, or the generator and its parameters)
    source: str
    #: episodes for the flat bandits when they differ (the large machine)
    bandit_episodes: int | None = None
    #: a longer horizon for the paper scheme with its default options (the cell)
    paper_episodes: int | None = None
    #: stationary: run the change detector too, to count its false alarms
    alarms: bool = False
    #: why the machine is not there (a pending slot)
    pending: str | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def switch(self) -> int | None:
        """The first switch before the horizon, if any."""
        if self.scenario is None:
            return None
        ats = [s.at for s in self.scenario.switches if 0 < s.at < self.episodes]
        return min(ats) if ats else None


def _spec(hgd: str, toml: str) -> tuple[hlsa.Machine, hlsa.Scenario]:
    m = grammarc.compile_file(SPECS / hgd)
    return m, hlsa.Scenario.load(SPECS / toml, m)


def benches(sizes: Sizes, only: set[str] | None = None) -> list[Bench]:
    """The machines, in the order of the report (`only`: keys to keep)."""
    out: list[Bench] = []

    def want(key: str) -> bool:
        return only is None or key in only

    if want("cell"):
        m, sc = _spec("grab_strut.hgd", "grab_strut_lights_on.toml")
        out.append(Bench("cell", "the paper's cell, lights on", m, sc, sizes.cell_episodes,
                         "specs/grab_strut.hgd, specs/grab_strut_lights_on.toml",
                         paper_episodes=max(sizes.paper_episodes, sizes.cell_episodes),
                         alarms=True))
    if want("cell_switch"):
        m, sc = _spec("grab_strut.hgd", "grab_strut_lights_off.toml")
        out.append(Bench("cell_switch", "the paper's cell, lights off unannounced at 150", m,
                         sc, sizes.switch_episodes,
                         "specs/grab_strut.hgd, specs/grab_strut_lights_off.toml"))
    if want("cell_dependent"):
        hgd, toml = DEPENDENT
        if (SPECS / hgd).exists() and (SPECS / toml).exists():
            m, sc = _spec(hgd, toml)
            out.append(Bench("cell_dependent", "the paper's cell with dependent outcomes", m,
                             sc, sizes.cell_episodes, f"specs/{hgd}, specs/{toml}",
                             alarms=not sc.switches))
        else:
            out.append(Bench("cell_dependent", "the paper's cell with dependent outcomes",
                             None, None, sizes.cell_episodes, f"specs/{hgd}, specs/{toml}",
                             pending=f"specs/{toml} is not there yet (dependent outcomes, "
                                     f"issue 8 item 2)"))
    if want("large"):
        params = dict(LARGE, layers=sizes.large_layers, pool=sizes.large_pool)
        m, sc = chain_language(**params, episodes=sizes.large_episodes)  # type: ignore[arg-type]
        out.append(Bench("large", "a generated machine with a large language", m, sc,
                         sizes.large_episodes, f"chain_language({_args(params)})",
                         bandit_episodes=max(sizes.large_bandit_episodes,
                                             sizes.large_episodes)))
    if want("nonstationary"):
        params = dict(NONSTATIONARY, switch_at=sizes.nonstationary_switch)
        m, sc = chain_language(**params,  # type: ignore[arg-type]
                               episodes=sizes.nonstationary_episodes)
        out.append(Bench("nonstationary", "a generated machine with an unannounced switch", m,
                         sc, sizes.nonstationary_episodes, f"chain_language({_args(params)})"))
    return out


def _args(params: dict[str, object]) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in params.items())
