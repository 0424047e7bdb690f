"""A new learning scheme is one module: registered, it runs everywhere a scheme runs.

`toy_scheme.EpsilonGreedy` lives in the test tree, outside the runtime;
registered, it is accepted by `Options`, learns in the reference `Learner`
and in the numpy engine (every replica's trace replayed through the learner
gives the same numbers), is offered by `grammarc run --scheme` with its
help and reported by name, is a value of a study's `scheme` key, and the
compiled engine says it does not run it. Unregistered, it is gone again.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import hlsa
import numpy as np
import pytest
from hlsa import Learner, Options, OptionsError
from hlsa.engines import compiled
from hlsa.learning.estimates import tie_lambda
from hlsa.learning.params import Number
from hlsa.learning.schemes import SCHEMES, STEP, EstimatorScheme
from hlsa.simulation.generate import layered
from hlsa.studies.keys import apply, resolve

from grammarc.cli import main

from .conftest import SPECS
from .test_schemes import _replay_check
from .toy_scheme import EpsilonGreedy

NAME = EpsilonGreedy.name


@pytest.fixture
def registered() -> Iterator[None]:
    SCHEMES.register(EpsilonGreedy)
    try:
        yield
    finally:
        SCHEMES.unregister(NAME)


def test_options_accept_it_only_while_registered(registered: None) -> None:
    o = Options(scheme=NAME, step=0.2)
    assert o.scheme == NAME and Options.from_dict(o.to_dict()) == o
    assert SCHEMES.of(o).describe() == f"{NAME} step=0.2"
    with pytest.raises(OptionsError, match=f"'top-two' or '{NAME}', not 'epsilon'"):
        Options(scheme="epsilon")


def test_unregistered_it_is_refused() -> None:
    assert NAME not in SCHEMES
    with pytest.raises(OptionsError, match="scheme must be 'paper' or 'lri' or 'pursuit' or "
                                           "'thompson' or 'top-two', not 'epsilon-greedy'"):
        Options(scheme=NAME)


def test_the_learner_follows_it(registered: None, paper: hlsa.Machine,
                                lights_on: hlsa.Scenario) -> None:
    """After every episode each subset it used is (1 - eps)*lambda + eps/K of its J."""
    eps = 0.3
    learner = Learner(paper, options=Options(scheme=NAME, step=eps), seed=4)
    env = hlsa.Simulator(lights_on, seed=5)
    for _ in range(30):
        record = learner.run_episode(env.execute, env.observe())
        probs = learner.production_probabilities(record.state)
        for x, costs in record.production_costs.items():
            lam = tie_lambda(list(costs.values()))
            want = [(1 - eps) * lk + eps / len(lam) for lk in lam]
            np.testing.assert_allclose(list(probs[x].values()), want, rtol=0, atol=1e-15)


@pytest.mark.parametrize("valuation", ["production", "task"])
def test_the_numpy_engine_gives_the_learners_numbers(registered: None, paper: hlsa.Machine,
                                                      lights_off: hlsa.Scenario,
                                                      valuation: str) -> None:
    options = Options(scheme=NAME, step=0.2, valuation=valuation)
    _replay_check(paper, lights_off, options, N=8)
    m, sc = layered(primitives=6, actions=3, layers=3, width=2, alternatives=3, states=2,
                    episodes=20, markov=0.2, seed=8)
    _replay_check(m, sc, options, N=10)


def test_simulate_learns_with_it(registered: None, paper: hlsa.Machine,
                                 lights_on: hlsa.Scenario) -> None:
    run = hlsa.simulate(paper, lights_on, replicas=40, episodes=150, seed=2,
                        options=Options(scheme=NAME, step=0.1))
    p = run.state.p[0]
    assert p.min() >= 0.1 / 3 - 1e-12      # every production keeps eps/K at least
    lay = run.layout
    for x, best in run.optimal()["lights_on"]["productions"].items():
        rows = lay.nonterminal_productions[lay.nonterminals.index(x)]
        chosen = rows.start + np.argmax(p[rows.start:rows.stop], axis=0)
        assert (chosen == lay.production_text.index(best)).mean() > 0.5, x


def test_the_command_line_offers_and_runs_it(registered: None,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    out = " ".join(capsys.readouterr().out.split()).replace("- ", "-")   # unwrapped
    assert "{paper,lri,pursuit,thompson,top-two,epsilon-greedy}" in out
    assert f"{NAME}: the estimates' best choice" in out
    assert "used by lri, pursuit, epsilon-greedy" in out
    status = main(["run", str(SPECS / "grab_strut.hgd"), "--scenario",
                   str(SPECS / "grab_strut_lights_on.toml"), "--scheme", NAME, "--step", "0.2",
                   "-n", "20", "-r", "5"])
    out, err = capsys.readouterr()
    assert status == 0, err
    assert f"scheme={NAME} step=0.2" in out
    status = main(["run", str(SPECS / "grab_strut.hgd"), "--scenario",
                   str(SPECS / "grab_strut_lights_on.toml"), "--scheme", NAME,
                   "--engine", "compiled"])
    err = capsys.readouterr().err
    assert status == 2
    assert (f"scheme '{NAME}' (it runs 'paper' or 'lri' or 'pursuit' or 'thompson' or "
            f"'top-two')") in err


def test_a_study_can_sweep_it(registered: None, paper: hlsa.Machine) -> None:
    lay = hlsa.Layout.of(paper)
    keys = {k: resolve(k, lay) for k in ("scheme", "step")}
    setup = apply({"scheme": keys["scheme"].convert(NAME), "step": keys["step"].convert("0.2")},
                  keys)
    assert setup.options == Options(scheme=NAME, step=0.2)
    assert compiled.covers(setup.options) is not None


def test_what_cannot_be_registered_is_refused(registered: None) -> None:
    class Again(EpsilonGreedy):
        pass

    with pytest.raises(OptionsError, match="there is a learning scheme called"):
        SCHEMES.register(Again)

    class OwnParameter(EpsilonGreedy):
        name = "own-parameter"
        parameters = (STEP, Number("epsilon", 0.1, "exploration", low=0.0, high=1.0))

    with pytest.raises(OptionsError, match="parameter epsilon is not an option field"):
        SCHEMES.register(OwnParameter)

    class Nameless(EstimatorScheme):
        pass

    with pytest.raises(OptionsError, match="needs a name"):
        SCHEMES.register(Nameless)
    assert "own-parameter" not in SCHEMES


def test_a_scheme_is_one_module() -> None:
    """The toy touches nothing but its own module: its source names no runtime file."""
    text = Path(__file__).with_name("toy_scheme.py").read_text(encoding="utf-8")
    assert "register(" not in text.split('"""', 2)[2]       # registered by the tests only
    assert SCHEMES.names() == ("paper", "lri", "pursuit", "thompson", "top-two")


def test_a_parameter_must_be_the_fields_own(registered: None) -> None:
    class OtherStep(EpsilonGreedy):
        name = "other-step"
        parameters = (Number("step", 0.5, "another step", low=0.0, high=1.0),)

    with pytest.raises(OptionsError, match="parameter step differs"):
        SCHEMES.register(OtherStep)
    assert "other-step" not in SCHEMES
