"""The simulator backend: a scenario file (or Scenario) and a seed make an hlsa.Simulator."""

from __future__ import annotations

from pathlib import Path

import hlsa
import pytest
from hlsa import BackendError, ScenarioError
from hlsa.backends import check_environment, create

from ..conftest import SPECS, act, machine, prod, scenario


def test_a_scenario_file_and_a_seed(paper) -> None:
    env = create("simulator", paper, {"scenario": str(SPECS / "grab_strut_lights_on.toml"),
                                      "seed": "3"})
    assert isinstance(env, hlsa.Simulator)
    assert env.observe() == "lights_on"
    again = create("simulator", paper, {"scenario": SPECS / "grab_strut_lights_on.toml",
                                        "seed": 3})
    again.observe()
    assert [env.execute("e3", "a32") for _ in range(50)] == \
        [again.execute("e3", "a32") for _ in range(50)]


def test_the_simulator_conforms(paper, lights_off) -> None:
    check_environment(create("simulator", paper, {"scenario": lights_off}), paper, episodes=20)


def test_clear_errors(paper, tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"nope\.toml: cannot read the scenario file"):
        create("simulator", paper, {"scenario": str(tmp_path / "nope.toml")})
    bad = tmp_path / "bad.toml"
    bad.write_text("[scenario]\nepisodes = 3\n[reliability]\na11 = 2\n", encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"bad.toml:4: reliability.a11"):
        create("simulator", paper, {"scenario": str(bad)})
    with pytest.raises(BackendError, match="needs the option scenario"):
        create("simulator", paper, {})
    with pytest.raises(BackendError, match="option seed='x' is not a whole number"):
        create("simulator", paper, {"scenario": str(SPECS / "grab_strut_lights_on.toml"),
                                    "seed": "x"})
    with pytest.raises(BackendError, match="must be a scenario file"):
        create("simulator", paper, {"scenario": 3})
    other = machine({"e1": [act("a1", 0.1)]}, {"go": {"S": [prod("e1")]}})
    with pytest.raises(BackendError, match="validated for another machine"):
        create("simulator", paper, {"scenario": scenario(other, {"a1": 0.5})})
