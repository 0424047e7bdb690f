"""The plot: a PNG when matplotlib is there, a clear message when it is not."""

from __future__ import annotations

import builtins
import sys

import hlsa
import pytest
from hlsa import HlsaError, plot_run, simulate


def test_plot_writes_a_png(paper, lights_off, tmp_path) -> None:
    pytest.importorskip("matplotlib")
    run = simulate(paper, lights_off, replicas=10, seed=0)
    out = plot_run(run, tmp_path / "run.png")
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_plot_needs_trajectories(paper, lights_on, tmp_path) -> None:
    run = simulate(paper, lights_on, replicas=2, episodes=2, record=False)
    with pytest.raises(HlsaError, match="record=False"):
        plot_run(run, tmp_path / "x.png")


def test_missing_matplotlib_says_how_to_install(paper, lights_on, tmp_path, monkeypatch) -> None:
    run = simulate(paper, lights_on, replicas=2, episodes=2)
    real = builtins.__import__

    def fake(name, *args, **kwargs):
        if name.startswith("matplotlib"):
            raise ImportError(name)
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake)
    with pytest.raises(HlsaError) as err:
        plot_run(run, tmp_path / "x.png")
    assert str(err.value) == "plotting needs matplotlib: pip install 'grammarc[plot]'"


def test_importing_hlsa_does_not_import_matplotlib() -> None:
    import subprocess

    code = "import sys, hlsa; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
    assert hlsa.plot_run is plot_run
