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


@dataclass(frozen=True)
class FutureOptions(Options):
    """Options as they may grow: a scheme and its step (validated like the others)."""

    scheme: Literal["nikolic_fu", "constant"] = "nikolic_fu"
    step: float | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.scheme not in ("nikolic_fu", "constant"):
            raise OptionsError(f"scheme must be 'nikolic_fu' or 'constant', not {self.scheme!r}")
        if self.step is not None and not 0.0 < self.step <= 1.0:
            raise OptionsError(f"step must lie in (0, 1], not {self.step!r}")
        if self.step is not None and self.scheme != "constant":
            raise OptionsError("step goes with scheme = 'constant'")

    def replace(self, **changes: object) -> FutureOptions:
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]


def test_new_options_fields_need_no_change_here(monkeypatch: pytest.MonkeyPatch,
                                                lay: Layout) -> None:
    """The keys come from the dataclass: a field added to Options is a key at once, its
    values converted to its type and checked by Options itself."""
    monkeypatch.setattr(keys_module, "Options", FutureOptions)
    assert "step" in option_fields()
    scheme, step = resolve("scheme", lay), resolve("step", lay)
    assert scheme.convert("constant") == "constant"
    assert step.numeric and step.convert("none") is None
    assert step.convert("0.25") == 0.25     # valid with scheme = constant: checked together
    with pytest.raises(StudyError, match=r"step=x: not a number"):
        step.convert("x")
    keys = {"scheme": scheme, "step": step, "f_R": resolve("f_R", lay)}
    assert apply({"scheme": "constant", "step": 0.25}, keys).options == FutureOptions(
        scheme="constant", step=0.25)
    with pytest.raises(StudyError, match=r"^scheme=fast: scheme must be"):
        apply({"scheme": "fast", "f_R": 0.9}, keys)
    with pytest.raises(StudyError, match=r"^step=2.0: step must lie in \(0, 1\]"):
        apply({"scheme": "constant", "step": 2.0, "f_R": 0.9}, keys)
    with pytest.raises(StudyError, match=r"^step=0.25: step goes with"):
        apply({"scheme": "nikolic_fu", "step": 0.25}, keys)
    with pytest.raises(StudyError, match=r"^f_R=1.5: forgetting factor f_R"):
        apply({"scheme": "constant", "step": 0.25, "f_R": 1.5}, keys)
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
