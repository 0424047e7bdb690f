"""The TOML key locator used for scenario error lines."""

from __future__ import annotations

import textwrap
import tomllib

from hlsa.simulation._tomlpos import key_lines, line_of

TEXT = textwrap.dedent('''\
    # a comment with [brackets] and key = value
    [scenario]   # trailing comment
    episodes = 400
    "initial_state" = "on"
    switches = [
      { at = 150, to = "off", observed = false },  # comment ]
      {at=200,to="on"}]
    note = """multi
    line ] } = "string\\""""
    lit = \'\'\'raw ] \'\'\'
    [reliability]
    a11 = 0.97
    a31 = { lights_on = 0.95, 'lights_off' = 0.45 }
    x.y = 1979-05-27 07:32:00Z
    nested = [[1, 2], [3,
      4]]
    [[runs]]
    id = 1
    [[runs]]
    id = 2
    [a . "b c"]
    d = 'x'
    ''')


def test_the_text_is_valid_toml() -> None:
    data = tomllib.loads(TEXT)
    assert data["scenario"]["switches"][1]["to"] == "on"
    assert data["a"]["b c"]["d"] == "x"


def test_lines_of_keys() -> None:
    lines = key_lines(TEXT)
    assert lines["scenario",] == 2
    assert lines["scenario", "episodes"] == 3
    assert lines["scenario", "initial_state"] == 4
    assert lines["scenario", "switches"] == 5
    assert lines["scenario", "switches", 0] == 6
    assert lines["scenario", "switches", 0, "observed"] == 6
    assert lines["scenario", "switches", 1, "to"] == 7
    assert lines["scenario", "note"] == 8
    assert lines["scenario", "lit"] == 10
    assert lines["reliability", "a11"] == 12
    assert lines["reliability", "a31", "lights_off"] == 13
    assert lines["reliability", "x", "y"] == 14
    assert lines["reliability", "nested", 1, 1] == 16
    assert lines["runs", 0, "id"] == 18
    assert lines["runs", 1, "id"] == 20
    assert lines["a", "b c", "d"] == 22


def test_line_of_falls_back_to_the_longest_prefix() -> None:
    lines = key_lines(TEXT)
    assert line_of(lines, ("reliability", "a99")) == 11
    assert line_of(lines, ("nowhere",), default=7) == 7
