"""Study keys: every Options field by name, typed values, priors and confidences."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

import hlsa
import pytest
from hlsa import Layout, Options, OptionsError, StudyError
from hlsa.studies import keys as keys_module
from hlsa.studies.keys import apply, machine_variant, option_fields, resolve


@pytest.fixture(scope="module")
def lay(paper: hlsa.Machine) -> Layout:
    return Layout.of(paper)


def test_every_options_field_is_a_key_of_its_type(lay: Layout) -> None:
    fields = option_fields()
    assert list(fields) == [f.name for f in dataclasses.fields(Options)]
    for name in fields:
        key = resolve(name, lay)
        assert key.kind == "option" and key.fields == (name,)
        default = getattr(Options(), name)
        assert key.convert(str(default).lower() if isinstance(default, bool)
                           else str(default)) == default


def test_values_are_converted_to_the_field_type_and_options_checks_them(lay: Layout) -> None:
    assert resolve("f_R", lay).convert("1") == 1.0 and isinstance(
        resolve("f_R", lay).convert(1), float)
    assert resolve("max_derivation", lay).convert("200") == 200
    assert resolve("max-derivation", lay).name == "max_derivation"
    with pytest.raises(StudyError, match=r"max_derivation=1\.5: not a whole number"):
        resolve("max_derivation", lay).convert("1.5")
    with pytest.raises(StudyError, match=r"f_R=abc: not a number"):
        resolve("f_R", lay).convert("abc")
    keys = {k: resolve(k, lay) for k in ("f_R", "propagation")}
    with pytest.raises(StudyError, match=r"^f_R=1\.5: forgetting factor f_R must lie in"):
        apply({"f_R": 1.5, "propagation": "greedy"}, keys)
    with pytest.raises(StudyError, match=r"^propagation=best: propagation must be 'expected' "):
        apply({"f_R": 0.9, "propagation": "best"}, keys)
    assert resolve("propagation", lay).convert("greedy") == "greedy"


def test_the_learning_schemes_options_are_keys(lay: Layout) -> None:
    keys = {k: resolve(k, lay) for k in ("scheme", "step", "resolution", "detect",
                                           "ph_threshold", "valuation")}
    config = {k: keys[k].convert(v) for k, v in (
        ("scheme", "pursuit"), ("step", "0.05"), ("resolution", "10"),
        ("detect", "page-hinkley"), ("ph_threshold", "3"), ("valuation", "task"))}
    assert config["resolution"] == 10 and config["ph_threshold"] == 3.0
    assert apply(config, keys).options == Options(scheme="pursuit", step=0.05, resolution=10,
                                                  detect="page-hinkley", ph_threshold=3.0,
                                                  valuation="task")
    with pytest.raises(StudyError, match=r"^scheme=pursuits: scheme must be .*did you mean"):
        apply({"scheme": "pursuits", "step": 0.1}, keys)
    with pytest.raises(StudyError, match=r"^step=0.0: step must be a number in \(0, 1\]"):
        apply({"scheme": "lri", "step": 0.0}, keys)
    with pytest.raises(StudyError, match=r"resolution=2.5: not a whole number"):
        keys["resolution"].convert("2.5")


@dataclass(frozen=True)
class FutureOptions(Options):
    """Options as they may grow: a gain and its rate, valid only together."""

    gain: Literal["flat", "tuned"] = "flat"
    rate: float | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.gain not in ("flat", "tuned"):
            raise OptionsError(f"gain must be 'flat' or 'tuned', not {self.gain!r}")
        if self.rate is not None and not 0.0 < self.rate <= 1.0:
            raise OptionsError(f"rate must lie in (0, 1], not {self.rate!r}")
        if self.rate is not None and self.gain != "tuned":
            raise OptionsError("rate goes with gain = 'tuned'")

    def replace(self, **changes: object) -> FutureOptions:
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]


def test_new_options_fields_need_no_change_here(monkeypatch: pytest.MonkeyPatch,
                                                lay: Layout) -> None:
    """The keys come from the dataclass: a field added to Options is a key at once, its
    values converted to its type and checked by Options itself, together."""
    monkeypatch.setattr(keys_module, "Options", FutureOptions)
    assert "rate" in option_fields()
    gain, rate = resolve("gain", lay), resolve("rate", lay)
    assert gain.convert("tuned") == "tuned"
    assert rate.numeric and rate.convert("none") is None
    assert rate.convert("0.25") == 0.25     # valid with gain = tuned: checked together
    with pytest.raises(StudyError, match=r"rate=x: not a number"):
        rate.convert("x")
    keys = {"gain": gain, "rate": rate, "f_R": resolve("f_R", lay)}
    assert apply({"gain": "tuned", "rate": 0.25}, keys).options == FutureOptions(
        gain="tuned", rate=0.25)
    with pytest.raises(StudyError, match=r"^gain=fast: gain must be"):
        apply({"gain": "fast", "f_R": 0.9}, keys)
    with pytest.raises(StudyError, match=r"^rate=2.0: rate must lie in \(0, 1\]"):
        apply({"gain": "tuned", "rate": 2.0, "f_R": 0.9}, keys)
    with pytest.raises(StudyError, match=r"^rate=0.25: rate goes with"):
        apply({"gain": "flat", "rate": 0.25}, keys)
    with pytest.raises(StudyError, match=r"^f_R=1.5: forgetting factor f_R"):
        apply({"gain": "tuned", "rate": 0.25, "f_R": 1.5}, keys)
    both = {k: resolve(k, lay) for k in ("f_R", "f_q")}
    with pytest.raises(StudyError, match=r"^f_R=1.5, f_q=2.0: forgetting factor f_R"):
        apply({"f_R": 1.5, "f_q": 2.0}, both)
    assert keys_module._convert(bool, "yes") is True
    with pytest.raises(ValueError, match="not true or false"):
        keys_module._convert(bool, "maybe")


def test_unknown_keys_name_the_nearest(lay: Layout) -> None:
    with pytest.raises(StudyError, match=r"unknown key 'forgeting' \(did you mean forgetting"):
        resolve("forgeting", lay)
    with pytest.raises(StudyError, match=r"'a33' is no action, primitive or state .*"
                                         r"did you mean prior\.a32"):
        resolve("prior.a33", lay)
    with pytest.raises(StudyError, match=r"no state 'lights' \(did you mean lights_on"):
        resolve("confidence.a31.lights", lay)


def test_aliases_set_the_fields_of_grammarc_run(lay: Layout) -> None:
    keys = {k: resolve(k, lay) for k in ("forgetting", "forgetting_top", "propagation")}
    setup = apply({"forgetting": 0.9, "forgetting_top": 0.8, "propagation": "greedy"}, keys)
    assert setup.options == Options(f_R=0.9, f_q=0.9, f_p=0.8, propagation="greedy")
    both = {k: resolve(k, lay) for k in ("forgetting", "f_R")}
    with pytest.raises(StudyError, match="forgetting and f_R both set option f_R"):
        apply({"forgetting": 0.9, "f_R": 0.8}, both)


def test_priors_and_confidences_more_specific_wins(paper: hlsa.Machine, lay: Layout) -> None:
    names = ["confidence", "confidence.e3", "confidence.a31.lights_on", "prior.lights_off",
             "replicas"]
    keys = {k: resolve(k, lay) for k in names}
    setup = apply({"confidence.a31.lights_on": 7, "confidence": 2, "confidence.e3": 5,
                   "prior.lights_off": 0.25, "replicas": 30}, keys)
    assert setup.replicas == 30 and setup.episodes is None
    m = machine_variant(paper, setup.changes)
    got = Layout.of(m)
    a31, a32, a11 = (lay.actions.index(a) for a in ("a31", "a32", "a11"))
    on, off = lay.states.index("lights_on"), lay.states.index("lights_off")
    assert got.confidence[on, a31] == 7 and got.confidence[off, a31] == 5
    assert got.confidence[on, a32] == 5 and got.confidence[on, a11] == 2
    assert (got.prior[off] == 0.25).all()
    assert (got.prior[on] == lay.prior[on]).all()
    assert machine_variant(paper, ()) is paper


def test_machine_values_are_checked(lay: Layout) -> None:
    with pytest.raises(StudyError, match=r"prior\.a31=1\.2: a prior .* lies in \[0, 1\]"):
        resolve("prior.a31", lay).convert("1.2")
    with pytest.raises(StudyError, match=r"confidence=-1: a confidence is a number"):
        resolve("confidence", lay).convert("-1")
    with pytest.raises(StudyError, match="replicas=0: replicas must be a positive"):
        resolve("replicas", lay).convert("0")
