"""Finding backends: built-in table, entry points, module:attr; options; "did you mean"."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import hlsa
import pytest
from hlsa import BackendError
from hlsa.backends import BUILTIN, ENTRY_POINT_GROUP, available, create, find

from .conftest import ROOT


def test_builtin_backends_are_listed_and_found() -> None:
    assert set(BUILTIN) == {"simulator", "python", "gymnasium", "process", "tcp", "cell"}
    assert set(BUILTIN) <= set(available())
    for name in BUILTIN:
        assert callable(find(name))


def test_nothing_optional_is_imported_until_asked_for() -> None:
    code = ("import sys, hlsa, hlsa.backends as b\n"
            "b.find('python'); b.find('process')\n"
            "print(','.join(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('gymnasium', 'lark', 'grammarc') or m == 'hlsa.backends.gym')))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=ROOT, timeout=60)
    assert out.stdout.strip() == ""


def test_unknown_names_get_a_suggestion() -> None:
    with pytest.raises(BackendError, match=r"unknown backend 'pyhton'; did you mean 'python'\? "
                                           r"\(backends: .*gymnasium.*, or module:attr\)"):
        find("pyhton")
    with pytest.raises(BackendError, match="unknown backend 'zzzz' \\(backends"):
        find("zzzz")


def _factory(machine: hlsa.Machine, speed: str = "1", *, colour: str = "red") -> Any:
    from hlsa.backends.python import make

    return make(machine, execute=lambda p, a: True)


def test_module_attr_backends(paper, monkeypatch: pytest.MonkeyPatch) -> None:
    import types

    mod = types.ModuleType("my_backend_mod")
    mod.make = _factory  # type: ignore[attr-defined]
    mod.not_callable = 3  # type: ignore[attr-defined]
    mod.bad = lambda machine: object()  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "my_backend_mod", mod)
    env = create("my_backend_mod:make", paper, {"speed": "2", "colour": "blue"})
    assert env.execute("e3", "a31") is True
    with pytest.raises(BackendError, match="has no option 'sped'; did you mean 'speed'\\? "
                                           "\\(its options: speed, colour\\)"):
        create("my_backend_mod:make", paper, {"sped": "2"})
    with pytest.raises(BackendError, match="module 'my_backend_mod' has no 'nothing'"):
        find("my_backend_mod:nothing")
    with pytest.raises(BackendError, match="is not callable"):
        find("my_backend_mod:not_callable")
    with pytest.raises(BackendError, match="cannot import module 'no_such_pkg_q'"):
        find("no_such_pkg_q:make")
    with pytest.raises(BackendError, match="made a object, which lacks observe, execute, close"):
        create("my_backend_mod:bad", paper)


def test_entry_point_backends(paper, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A distribution on sys.path that declares a backend in the entry-point group."""
    pkg = tmp_path / "acme_robot"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(textwrap.dedent("""
        from hlsa.backends.python import make as _make

        def make(machine, gain="1"):
            return _make(machine, execute=lambda p, a: a.endswith("1"))

        def broken(machine):
            raise AssertionError
    """), encoding="utf-8")
    (pkg / "loader_error.py").write_text("raise ImportError('no driver for the arm')\n",
                                         encoding="utf-8")
    dist = tmp_path / "acme_robot-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: acme-robot\nVersion: 1.0\n",
                                   encoding="utf-8")
    (dist / "entry_points.txt").write_text(
        f"[{ENTRY_POINT_GROUP}]\nacme = acme_robot:make\nacme_broken = acme_robot.loader_error:x\n",
        encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert "acme" in available()
    env = create("acme", paper, {"gain": "2"})
    assert env.execute("e3", "a31") is True and env.execute("e3", "a32") is False
    with pytest.raises(BackendError, match=r"backend 'acme_broken' \(entry point "
                                           r"acme_robot.loader_error:x\) cannot be loaded: "
                                           r"ImportError: no driver for the arm"):
        find("acme_broken")
    with pytest.raises(BackendError, match="did you mean 'acme'"):
        find("acme_")


def test_missing_gymnasium_says_how_to_install(paper, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "gymnasium", None)   # import gymnasium -> ImportError
    with pytest.raises(BackendError, match=r"the gymnasium backend needs Gymnasium: "
                                           r"pip install 'grammarc\[gym\]'"):
        create("gymnasium", paper, {"env": "CartPole-v1", "actions": "a11:0"})
    monkeypatch.delitem(sys.modules, "hlsa.backends.gym_example", raising=False)
    with pytest.raises(BackendError, match=r"pip install 'grammarc\[gym\]'"):
        find("hlsa.backends.gym_example:StrutCellEnv")


def test_required_options_are_named(paper) -> None:
    with pytest.raises(BackendError, match=r"backend 'gymnasium' needs the options env, actions "
                                           r"\(--backend-arg env=\.\.\.\)"):
        create("gymnasium", paper, {})
