"""The scenario file's pydantic model agrees with the scenario loader on the examples."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest
from hlsa import Machine, Scenario, ScenarioError
from hlsa.simulation.scenario_schema import ScenarioFile
from pydantic import ValidationError

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / "specs").glob("*.toml"))


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_every_example_scenario_fits_the_model(path: Path) -> None:
    data = tomllib.loads(path.read_text("utf-8"))
    model = ScenarioFile.model_validate(data)
    assert model.scenario.episodes == data["scenario"]["episodes"]
    assert set(model.reliability) == set(data["reliability"])


def test_what_the_loader_refuses_for_its_shape_the_model_refuses() -> None:
    from hlsa.model.machine import EXAMPLE

    machine = Machine.model_validate(EXAMPLE)
    good = "[scenario]\nepisodes = 10\n[reliability]\na1 = 0.9\na2 = 0.5\na3 = 0.7\n"
    Scenario.parse(good, machine)
    ScenarioFile.model_validate(tomllib.loads(good))
    for bad in (good.replace("episodes = 10", "episodes = 0"),
                good.replace("episodes = 10", "episodes = 10\nreplicas = 3"),
                good.replace("a1 = 0.9", "a1 = 1.9"),
                good + "[transitions]\nobserved = 3\n",
                good + "[extra]\n",
                good.replace("episodes = 10", "episodes = 10\nswitches = [{ at = 1 }]")):
        with pytest.raises(ScenarioError):
            Scenario.parse(bad, machine)
        with pytest.raises(ValidationError):
            ScenarioFile.model_validate(tomllib.loads(bad))
