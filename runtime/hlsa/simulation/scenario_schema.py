"""The shape of a scenario file, as pydantic models: the source of its JSON Schema.

`Scenario.parse` (hlsa.simulation.scenario) validates a scenario against a
machine and reports every problem with its line; these models only describe
the file format, machine-independently, so that editors and CI can check a
scenario TOML file against `ScenarioFile.json_schema()` (what `grammarc
schema scenario` prints). Names of states and actions depend on the machine
and are plain strings here.

When the scenario format gains a key, add it here as well (a field on the
model of its table) and regenerate the shipped schema
(`grammarc schema scenario -o docs/schemas/scenario.schema.json`); the tests
check that every scenario in specs/ validates and that the shipped file is
up to date.

>>> import tomllib
>>> data = tomllib.loads('[scenario]\\nepisodes = 10\\n[reliability]\\na1 = 0.9\\n')
>>> ScenarioFile.model_validate(data).scenario.episodes
10
>>> sorted(ScenarioFile.json_schema()["properties"])
['reliability', 'scenario', 'transitions', 'when']
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["ScenarioFile", "ScenarioTable", "SwitchEntry", "TransitionsTable", "WhenRule"]

#: A probability: a number in [0, 1].
Probability = Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]
#: A state's or an action's name, as in the machine.
Name = Annotated[str, Field(pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")]


class _Table(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SwitchEntry(_Table):
    """`{ at = K, to = "state", observed = false }`: before episode K the state changes."""

    at: Annotated[int, Field(ge=0, description="the episode before which the switch happens "
                                               "(episodes count from 0)")]
    to: Annotated[Name, Field(description="the state the environment switches to")]
    observed: Annotated[bool, Field(description="whether the environment reports the new "
                                                "state")] = True


class ScenarioTable(_Table):
    """`[scenario]`: how long to run, where to start, and planned switches."""

    episodes: Annotated[int, Field(ge=1, description="how many episodes to run")]
    initial_state: Annotated[Name | None, Field(
        description="the state at episode 0 (default: the machine's first state)")] = None
    switches: Annotated[list[SwitchEntry], Field(
        description="state changes at given episodes, at most one per episode")] = []


class TransitionsTable(BaseModel):
    """`[transitions]`: per-episode Markov switch probabilities, one table per state.

    Every key other than `observed` is a state, mapped to the probabilities of
    switching from it to other states before each episode (staying gets what
    remains).
    """

    model_config = ConfigDict(extra="allow")
    __pydantic_extra__: dict[Name, dict[Name, Probability]]  # type: ignore[assignment]

    observed: Annotated[bool, Field(description="whether the environment reports a state that "
                                                "a transition changed")] = True


class WhenRule(_Table):
    """`[[when]]`: while a primitive task had an outcome earlier in the episode, some actions
    succeed with other reliabilities (the rules are tried in file order)."""

    after: Annotated[Name, Field(description="the primitive task whose outcome counts")]
    outcome: Annotated[Literal["success", "failure", "none"], Field(
        description="its last execution earlier in the episode succeeded, failed, or it was "
                    "not executed")] = "success"
    reliability: Annotated[dict[Name, Probability | dict[Name, Probability]], Field(
        description="the actions' reliabilities while the rule holds: one number, or one per "
                    "state")]


class ScenarioFile(_Table):
    """A scenario file of the built-in simulator (TOML)."""

    model_config = ConfigDict(extra="forbid", title="HLSA scenario file")

    scenario: ScenarioTable
    reliability: Annotated[dict[Name, Probability | dict[Name, Probability]], Field(
        description="the true success probability of every action of the machine: one number "
                    "for every state, or a table with one per state")]
    transitions: TransitionsTable | None = None
    when: Annotated[list[WhenRule], Field(
        description="outcomes that depend on earlier outcomes of the episode")] = []

    @classmethod
    def json_schema(cls) -> dict[str, Any]:
        """The JSON Schema (draft 2020-12) of the file format."""
        schema = cls.model_json_schema()
        return {"$schema": "https://json-schema.org/draft/2020-12/schema",
                "$comment": "generated from hlsa.simulation.scenario_schema; the names of "
                            "states and actions are checked against the machine by "
                            "hlsa.Scenario.load",
                **schema}
