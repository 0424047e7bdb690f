"""Options: validation with clear messages, JSON round trip."""

from __future__ import annotations

import json

import pytest
from hlsa import Options, OptionsError


def test_defaults_are_the_paper_semantics() -> None:
    o = Options()
    assert o.to_dict() == {"scheme": "paper", "valuation": "production", "estimates": "action",
                           "propagation": "expected", "on_failure": "continue", "f_R": 1.0,
                           "f_q": 1.0, "f_p": 1.0, "step": 0.1, "resolution": 0,
                           "explore": 0.0, "leader": 0.5, "challenges": 10,
                           "detect": "none", "ph_delta": 0.1, "ph_threshold": 8.0,
                           "ph_on": "outcome", "ph_scale": "none", "context_depth": 1,
                           "shrinkage": 0.25,
                           "max_derivation": 10000, "precision": "full"}


def test_round_trip_through_json() -> None:
    o = Options(propagation="greedy", on_failure="abort", f_R=0.9, f_q=0.95, f_p=1,
                max_derivation=50)
    back = Options.from_dict(json.loads(json.dumps(o.to_dict())))
    assert back == o and isinstance(back.f_p, float)


def test_from_dict_fills_defaults() -> None:
    assert Options.from_dict({"f_R": 0.5}) == Options(f_R=0.5)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"propagation": "best"}, "propagation must be 'expected' or 'greedy', not 'best'"),
    ({"scheme": "thomson"}, "scheme must be 'paper' or 'lri' or 'pursuit' or 'thompson' or "
                            "'top-two', not 'thomson' (did you mean 'thompson'?)"),
    ({"valuation": "whole"}, "valuation must be 'production' or 'task', not 'whole'"),
    ({"step": 0}, "step must be a number in (0, 1], not 0"),
    ({"step": 1.5}, "step must be a number in (0, 1], not 1.5"),
    ({"resolution": -1}, "resolution must be a whole number >= 0"),
    ({"resolution": 2.5}, "resolution must be a whole number >= 0"),
    ({"detect": "cusum"}, "detect must be 'none' or 'page-hinkley', not 'cusum'"),
    ({"ph_threshold": 0}, "ph_threshold must be a number > 0, not 0"),
    ({"ph_delta": -0.1}, "ph_delta must be a number >= 0, not -0.1"),
    ({"on_failure": "stop"}, "on_failure must be 'continue' or 'abort', not 'stop'"),
    ({"f_R": 0.0}, "forgetting factor f_R must lie in (0, 1], not 0.0"),
    ({"f_q": 1.5}, "forgetting factor f_q must lie in (0, 1], not 1.5"),
    ({"f_p": float("nan")}, "forgetting factor f_p must lie in (0, 1], not nan"),
    ({"f_p": "0.9"}, "forgetting factor f_p must be a number in (0, 1], not '0.9'"),
    ({"f_R": True}, "forgetting factor f_R must be a number"),
    ({"max_derivation": 0}, "max_derivation must be a positive whole number"),
    ({"max_derivation": 2.5}, "max_derivation must be a positive whole number"),
])
def test_invalid_values_are_named(kwargs: dict, message: str) -> None:
    with pytest.raises(OptionsError) as err:
        Options(**kwargs)
    assert message in str(err.value)


def test_unknown_keys_suggest_the_nearest() -> None:
    with pytest.raises(OptionsError, match=r"unknown option 'f_r' \(did you mean f_R\?\)"):
        Options.from_dict({"f_r": 0.9})
    with pytest.raises(OptionsError, match=r"unknown option 'zzz' .known: scheme, valuation, "
                                           r"estimates, propagation"):
        Options.from_dict({"zzz": 1})
    with pytest.raises(OptionsError, match="did you mean on_failure"):
        Options().replace(on_failur="abort")
    with pytest.raises(OptionsError, match="options must be a mapping"):
        Options.from_dict([1, 2])


def test_frozen_and_replace_validates() -> None:
    o = Options()
    with pytest.raises(AttributeError):
        o.f_R = 0.5  # type: ignore[misc]
    assert o.replace(f_R=0.5).f_R == 0.5
    with pytest.raises(OptionsError):
        o.replace(f_R=2.0)
