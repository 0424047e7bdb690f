"""The `cell` backend: conformance, determinism, options, the lights, the batch."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import hlsa
import numpy as np
import pytest
from hlsa import BackendError
from hlsa.backends import check_environment, create

ROOT = Path(__file__).resolve().parents[3]
TASK = [("e3", "a31"), ("e4", "a41"), ("e1", "a12"), ("e2", "a23")]


def _outcomes(env: hlsa.Environment, episodes: int, start: int = 0) -> list[list[bool]]:
    out = []
    for k in range(start, start + episodes):
        env.set_episode(k)  # type: ignore[attr-defined]
        env.observe()
        out.append([env.execute(p, a) for p, a in TASK])
    return out


def test_hlsa_and_the_registry_do_not_import_mujoco() -> None:
    code = ("import sys, hlsa, hlsa.cell, hlsa.backends as b\n"
            "b.find('cell')\n"
            "print(','.join(sorted(m for m in sys.modules if m.split('.')[0] == 'mujoco')))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT, timeout=120)
    assert out.stdout.strip() == ""


def test_without_mujoco_the_backend_says_what_to_install(paper: hlsa.Machine) -> None:
    code = ("import sys\nsys.modules['mujoco'] = None\n"
            "import grammarc\nfrom hlsa.backends import create\n"
            "m = grammarc.compile_file('specs/grab_strut.hgd')\n"
            "try:\n    create('cell', m)\nexcept Exception as e:\n    print(type(e).__name__, e)\n"
            "from grammarc.cli import main\n"
            "print(main(['run', 'specs/grab_strut.hgd', '--backend', 'cell', '-n', '2']))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT, timeout=120)
    lines = out.stdout.strip().splitlines()
    assert lines[0] == ("BackendError the cell backend needs MuJoCo: "
                        "pip install 'grammarc[cell]'")
    assert lines[-1] == "2"
    assert "pip install 'grammarc[cell]'" in out.stderr


def test_the_cell_conforms(paper: hlsa.Machine) -> None:
    pytest.importorskip("mujoco")
    check_environment(create("cell", paper, {"seed": "3"}), paper, episodes=2)


def test_the_same_seed_gives_the_same_episodes_and_another_seed_others(
        paper: hlsa.Machine) -> None:
    pytest.importorskip("mujoco")
    a = _outcomes(create("cell", paper, {"seed": "5"}), 4)
    b = _outcomes(create("cell", paper, {"seed": "5"}), 4)
    assert a == b
    c = _outcomes(create("cell", paper, {"seed": "6"}), 4)
    assert a != c
    # an episode depends only on the seed, the replica and its index: resumed, it repeats
    env = create("cell", paper, {"seed": "5"})
    assert _outcomes(env, 1, start=3) == a[3:]


def test_the_lights_go_off_unannounced(paper: hlsa.Machine) -> None:
    pytest.importorskip("mujoco")
    env = create("cell", paper, {"lights_off_at": "2", "announce": "false"})
    said, true = [], []
    for _ in range(4):
        said.append(env.observe())
        true.append(env.true_state)  # type: ignore[attr-defined]
    assert said == ["lights_on", None, None, None]
    assert true == ["lights_on", "lights_on", "lights_off", "lights_off"]


def test_a_locate_then_grasp_beats_the_rough_pose(paper: hlsa.Machine) -> None:
    """The dependence arises by itself: the grasp aims at the located pose."""
    pytest.importorskip("mujoco")
    env = create("cell", paper, {"seed": "1"})
    located, rough = 0, 0
    for k in range(8):             # the same strut twice: located first, then the rough pose
        env.set_episode(k)  # type: ignore[attr-defined]
        env.observe()
        ok = [env.execute(p, a) for p, a in [*TASK[:3], ("e2", "a22")]]
        located += ok[0] and ok[-1]
        env.set_episode(k)  # type: ignore[attr-defined]
        env.observe()
        rough += [env.execute(p, a) for p, a in [*TASK[1:3], ("e2", "a22")]][-1]
    assert located >= 7            # measured: a grasp after a locate almost never fails
    assert rough <= 6              # from the rough pose about half do


@pytest.mark.parametrize(("options", "message"), [
    ({"lights": "dim"}, "lights must be one of on, off, alternate, not 'dim'"),
    ({"lights": "off", "lights_off_at": "3"}, "it needs lights=on"),
    ({"camera": "infrared"}, "camera='infrared' is not geometric or rendered"),
    ({"seed": "-1"}, "seed='-1' is not a whole number of at least 0"),
    ({"algorithms": "a11:a99"}, "action a11 is not an algorithm of the cell"),
    ({"states": "lights_on:bright"}, "has no state 'bright'"),
    ({"speed": "2"}, "has no option 'speed'"),
])
def test_bad_options_are_refused_with_a_reason(paper: hlsa.Machine, options: dict[str, str],
                                               message: str) -> None:
    pytest.importorskip("mujoco")
    with pytest.raises(BackendError, match=message.replace("(", r"\(").replace(")", r"\)")):
        create("cell", paper, options)


def test_a_batch_replica_is_the_single_cell_with_that_replica(paper: hlsa.Machine) -> None:
    pytest.importorskip("mujoco")
    from hlsa.cell.batch import CellBatch
    from hlsa.model.layout import Layout

    lay = Layout.of(paper)
    ids = np.array([lay.actions.index(a) for _, a in TASK])
    singles = [_outcomes(create("cell", paper, {"seed": "9", "replica": str(r)}), 2)
               for r in range(2)]
    for jobs in (1, 2):
        with CellBatch(paper, 2, jobs=jobs, seed=9) as batch:
            rows = []
            for _ in range(2):
                assert batch.observe().tolist() == [0, 0]
                rows.append(np.stack([batch.execute(np.full(2, a)) for a in ids], axis=1))
        for r in range(2):
            assert [row[r].tolist() for row in rows] == singles[r], (jobs, r)
