"""LearningState: initial values as docs/runtime.md gives them, exact bytes, replicas."""

from __future__ import annotations

import numpy as np
import pytest
from hlsa import Layout, LearningState, OptionsError, StoreError

from .conftest import act, machine, prod


@pytest.fixture()
def lay() -> Layout:
    m = machine({"e1": [act("a1", 0.1, prior=[0.9, 0.2], confidence=3)],
                 "e2": [act("a2", 0.2, p=[0.25, 0.5]), act("a3", 0.3, p=[0.75, 0.5])]},
                {"go": {"S": [prod("e1", p=[0.3, 0.6]), prod("e2", "S", p=[0.7, 0.4])]}},
                states=("on", "off"))
    return Layout.of(m)


def test_initial_values(lay: Layout) -> None:
    st = LearningState.initial(lay, replicas=4)
    assert st.R.shape == (2, 3, 4) and st.R[:, 0, 0].tolist() == [0.9, 0.2]
    assert st.R[:, 1:, :].tolist() == [[[0.5] * 4] * 2] * 2
    assert st.W_R[:, :, 3].tolist() == [[3.0, 0.0, 0.0]] * 2
    assert st.q[0, :, 1].tolist() == [1.0, 0.25, 0.75]
    assert st.q[1, :, 1].tolist() == [1.0, 0.5, 0.5]
    assert (st.W_q == 1).all() and (st.W_p == 1).all()
    assert st.p[:, :, 2].tolist() == [[0.3, 0.7], [0.6, 0.4]]
    for counter in (st.executions, st.successes, st.uses, st.episodes, st.belief):
        assert counter.dtype == np.int64 and not counter.any()


def test_bytes_round_trip_is_bit_exact(lay: Layout) -> None:
    st = LearningState.initial(lay, replicas=3)
    rng = np.random.default_rng(5)
    st.R[...] = rng.random(st.R.shape)
    st.p[...] = rng.random(st.p.shape) / 3
    st.uses[...] = rng.integers(0, 10**12, st.uses.shape)
    st.belief[...] = [1, 0, 1]
    data = st.to_bytes()
    back = LearningState.from_bytes(data, lay)
    assert back.equals(st)
    assert back.to_bytes() == data          # deterministic bytes
    back.R[0, 0, 0] = np.nextafter(back.R[0, 0, 0], 2)
    assert not back.equals(st)


def test_corrupt_or_foreign_bytes(lay: Layout) -> None:
    st = LearningState.initial(lay, replicas=2)
    data = st.to_bytes()
    with pytest.raises(StoreError, match="bad magic"):
        LearningState.from_bytes(b"nope" + data)
    with pytest.raises(StoreError, match="corrupt"):
        LearningState.from_bytes(data[:-5])
    with pytest.raises(StoreError, match="corrupt"):
        LearningState.from_bytes(data + b"x")
    other = Layout.of(machine({"e1": [act("a1", 0.1)]}, {"go": {"S": [prod("e1")]}}))
    with pytest.raises(StoreError, match="does not fit machine test: R is float64"):
        LearningState.from_bytes(data, other)


def test_replica_and_stack(lay: Layout) -> None:
    st = LearningState.initial(lay, replicas=3)
    st.R[0, 1, :] = [0.1, 0.2, 0.3]
    one = st.replica(1)
    assert one.n_replicas == 1 and one.R[0, 1, 0] == 0.2
    one.R[0, 1, 0] = 0.9                    # a copy, not a view
    assert st.R[0, 1, 1] == 0.2
    assert st.replica(-1).R[0, 1, 0] == 0.3
    both = LearningState.stack([st.replica(2), st.replica(0)])
    assert both.R[0, 1].tolist() == [0.3, 0.1]
    with pytest.raises(OptionsError, match="replica 3 out of range"):
        st.replica(3)
    with pytest.raises(OptionsError, match="replicas must be a positive"):
        LearningState.initial(lay, 0)
