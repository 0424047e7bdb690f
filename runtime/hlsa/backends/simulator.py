"""The `simulator` backend: one `hlsa.Simulator` for a scenario file.

`--backend simulator --backend-arg scenario=FILE [--backend-arg seed=N]`. The
scenario is read and validated against the machine (problems are reported as
`file:line: message`, all at once, as `hlsa.ScenarioError`).

>>> from hlsa.model.machine import EXAMPLE, Machine
>>> from hlsa.simulation.scenario import Scenario
>>> m = Machine.model_validate(EXAMPLE)
>>> sc = Scenario.parse('[scenario]\\nepisodes = 3\\n[reliability]\\n'
...                     'a1 = 1.0\\na2 = 0.0\\na3 = 1.0\\n', m)
>>> env = make(m, scenario=sc, seed="4")
>>> env.observe(), env.execute("e2", "a3")
('nominal', True)
"""

from __future__ import annotations

from pathlib import Path

from ..errors import BackendError
from ..model.layout import Layout
from ..model.machine import Machine
from ..simulation.scenario import Scenario
from ..simulation.simulator import Simulator
from ._options import as_int

__all__ = ["make"]


def make(machine: Machine, scenario: str | Path | Scenario, seed: int | str = 0) -> Simulator:
    """A simulator of `scenario` (a TOML file, or an `hlsa.Scenario`) seeded with `seed`."""
    if isinstance(scenario, Scenario):
        if not scenario.fits(Layout.of(machine)):
            raise BackendError(f"simulator backend: scenario {scenario.name} was validated for "
                               f"another machine (states or actions differ from machine "
                               f"{machine.name})")
        sc = scenario
    elif isinstance(scenario, str | Path) and str(scenario):
        sc = Scenario.load(scenario, machine)
    else:
        raise BackendError(f"simulator backend: option scenario must be a scenario file "
                           f"(TOML) or an hlsa.Scenario, not {scenario!r}")
    return Simulator(sc, seed=as_int("simulator", "seed", seed, minimum=0))
