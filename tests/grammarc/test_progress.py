"""The progress bar's estimate of the time left, and what it says while nothing comes."""

from __future__ import annotations

import io
import time
from pathlib import Path

import pytest

from grammarc.cli import progress
from grammarc.cli.progress import ProgressBar

SPECS = Path(__file__).resolve().parents[2] / "specs"


class _Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch) -> _Clock:
    c = _Clock()
    monkeypatch.setattr(progress.time, "monotonic", c)
    return c


def test_the_estimate_starts_after_the_first_call(clock: _Clock) -> None:
    out = io.StringIO()
    bar = ProgressBar("run", stream=out, enabled=True)
    clock.now = 30.0            # 30 s of compiling before the first episode
    bar(2, 2000)
    assert "estimating" in out.getvalue() and "s left" not in out.getvalue()
    clock.now = 31.0            # then 998 episodes a second
    bar(1000, 2000)
    last = out.getvalue().rsplit("\r", 1)[-1]
    assert "(31.0 s, 1.0 s left)" in last
    clock.now = 32.0
    bar(2000, 2000)
    assert "(32.0 s, done)" in out.getvalue().rsplit("\r", 1)[-1]


def test_no_estimate_until_the_pace_is_measured(clock: _Clock) -> None:
    out = io.StringIO()
    bar = ProgressBar("run", stream=out, enabled=True, delay=0.0)
    clock.now = 1.0
    bar(1, 2000)
    clock.now = 1.5            # half a second since the first call: too soon
    bar(3, 2000)
    assert "s left" not in out.getvalue()


def test_a_waiting_message_when_the_first_call_is_slow_in_coming() -> None:
    out = io.StringIO()
    bar = ProgressBar("run", stream=out, enabled=False, waiting=(0.05, "compiling"))
    time.sleep(0.5)
    bar.close()
    assert out.getvalue() == "compiling\n"
    out = io.StringIO()
    bar = ProgressBar("run", stream=out, enabled=False, waiting=(0.3, "compiling"))
    bar(1, 10)
    time.sleep(0.6)
    bar.close()
    assert out.getvalue() == ""


def test_the_compiled_engine_says_it_compiles(monkeypatch: pytest.MonkeyPatch,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    from hlsa.engines import compiled

    from grammarc.cli import main

    if not compiled.available():
        pytest.skip("numba is not installed")
    monkeypatch.setattr(compiled, "kernels_cached", lambda which=None: False)
    status = main(["run", str(SPECS / "grab_strut.hgd"), "--scenario",
                   str(SPECS / "grab_strut_lights_on.toml"), "-n", "3", "-r", "2",
                   "--engine", "compiled"])
    assert status == 0
    err = capsys.readouterr().err
    assert err.startswith(f"grammarc: compiling the kernels (once, about "
                          f"{compiled.COMPILE_SECONDS['plain']} s;")


def test_kernels_are_cached_after_a_compiled_run() -> None:
    import hlsa
    from hlsa.engines import compiled

    if not compiled.available():
        assert compiled.kernels_cached() is None
        return
    m = hlsa.Machine.model_validate(hlsa.model.machine.EXAMPLE)
    sc = hlsa.Scenario.parse("[scenario]\nepisodes = 3\n[reliability]\na1 = 0.2\n"
                             "a2 = 0.5\na3 = 0.9\n", m)
    hlsa.simulate(m, sc, replicas=2, engine="compiled")
    assert compiled.kernels_cached() is True
    assert compiled.kernels_cached("plain") is True
    hlsa.simulate(m, sc, replicas=2, engine="compiled",
                  options=hlsa.Options(precision="compact"))
    assert compiled.kernels_cached("general") is True


def test_each_run_says_the_variant_it_compiles(monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    """The message names the time of the variant the options need (the general one takes
    longer), and asks the cache about that variant."""
    from hlsa import Options
    from hlsa.engines import compiled

    from grammarc.cli.run_vectorised import compiling

    asked: list[str | None] = []

    def nothing_cached(which: str | None = None) -> bool:
        asked.append(which)
        return False

    monkeypatch.setattr(compiled, "kernels_cached", nothing_cached)
    cases = [(Options(), False, "plain"), (Options(scheme="thompson"), False, "general"),
             (Options(precision="compact"), False, "general"), (None, False, "general"),
             (Options(), True, "context-free"), (None, True, "context-free"),
             (Options(estimates="context"), False, "conditioned")]
    for options, context_free, variant in cases:
        assert compiling("compiled", options, context_free) is None
        assert f"about {compiled.COMPILE_SECONDS[variant]} s;" in capsys.readouterr().err
    said = ["plain", "general", "general", None, "context-free", "context-free", "conditioned"]
    assert asked == said
    assert compiling("numpy", Options()) is None and asked == said
