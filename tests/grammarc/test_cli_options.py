"""`grammarc run`'s learning options, generated from the fields of `hlsa.Options`."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest
from hlsa import Options
from hlsa.learning.options import FIELDS

from grammarc.cli import build_parser, main
from grammarc.cli.options import options_from_args

ROOT = Path(__file__).resolve().parents[2]
RUN = ["run", str(ROOT / "specs" / "grab_strut.hgd"), "--scenario",
       str(ROOT / "specs" / "grab_strut_lights_on.toml")]


def _options(*flags: str) -> Options:
    return options_from_args(build_parser().parse_args([*RUN, *flags]))


def test_no_flag_gives_the_defaults_and_every_field_has_a_flag(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert _options() == Options()
    fields = {f.name for f in dataclasses.fields(Options)}
    assert {p.name for p in FIELDS} == fields
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    help_text = capsys.readouterr().out
    for p in FIELDS:
        assert f"--{p.flag} " in help_text, p.flag


def test_the_flags_set_their_fields() -> None:
    assert _options("--forgetting", "0.9", "--forgetting-top", "0.8") == \
        Options(f_R=0.9, f_q=0.9, f_p=0.8)
    assert _options("--scheme", "pursuit", "--step", "0.2", "--resolution", "3",
                    "--detect", "page-hinkley", "--ph-delta", "0", "--ph-threshold", "2",
                    "--max-derivation", "50", "--on-failure", "abort", "--propagation",
                    "greedy", "--valuation", "task") == \
        Options(scheme="pursuit", step=0.2, resolution=3, detect="page-hinkley", ph_delta=0.0,
                ph_threshold=2.0, max_derivation=50, on_failure="abort",
                propagation="greedy", valuation="task")


@pytest.mark.parametrize("flags, message", [
    (["--forgetting", "1.5"], "--forgetting: forgetting factor f_R must lie in (0, 1], not 1.5"),
    (["--forgetting-top", "x"], "--forgetting-top: not a number: 'x'"),
    (["--scheme", "thomson"], "--scheme: scheme must be 'paper' or 'lri' or 'pursuit' or "
                              "'thompson' or 'top-two', not 'thomson' (did you mean "
                              "'thompson'?)"),
    (["--step", "0"], "--step: step must be a number in (0, 1], not 0.0"),
    (["--step", "nan"], "--step: step must be a number in (0, 1], not nan"),
    (["--resolution", "2.5"], "--resolution: not a whole number: '2.5'"),
    (["--resolution", "-1"], "--resolution: resolution must be a whole number >= 0"),
    (["--ph-threshold", "0"], "--ph-threshold: ph_threshold must be a number > 0, not 0.0"),
    (["--ph-delta", "-1"], "--ph-delta: ph_delta must be a number >= 0, not -1.0"),
    (["--max-derivation", "0"], "--max-derivation: max_derivation must be a positive whole "
                                "number of productions, not 0"),
    (["--detect", "cusum"], "--detect: detect must be 'none' or 'page-hinkley', not 'cusum'"),
])
def test_a_bad_value_is_one_line_naming_its_flag(flags: list[str], message: str,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    status = main([*RUN, *flags])
    err = capsys.readouterr().err
    assert status == 2
    assert err.splitlines() == [f"grammarc: error: {err.split('error: ', 1)[1].strip()}"]
    assert message in err and "usage:" not in err


def test_building_the_command_line_imports_no_runtime() -> None:
    code = ("import sys\nfrom grammarc.cli import build_parser\nbuild_parser()\n"
            "assert 'hlsa' not in sys.modules, 'hlsa imported'\n"
            "assert 'numpy' not in sys.modules, 'numpy imported'\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr


def test_sweep_names_every_key_of_the_options(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["sweep", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    keys = out.split("an option (", 1)[1].split(")", 1)[0].split(", ")
    assert keys == [*(f.name for f in dataclasses.fields(Options)), "forgetting",
                    "forgetting_top"]
