"""The vectorised engine: by hand, replayed through the reference learner, at scale."""

from __future__ import annotations

import io
import json

import hlsa
import numpy as np
import pytest
from hlsa import DerivationLimitError, Layout, Learner, Options, OptionsError, simulate
from hlsa.engines._kernel import Engine
from hlsa.simulation.simulator import BatchSimulator

from .conftest import act, assert_valid_distributions, machine, prod, replay, scenario
from .test_learner import hand_machine


def test_one_episode_by_hand() -> None:
    m = hand_machine()
    sc = scenario(m, {"a1": 0.0, "a2": 0.0, "a3": 1.0}, episodes=1)
    st = simulate(m, sc, replicas=3, seed=7).state
    for r in range(3):
        assert st.R[0, :, r].tolist() == [0.0, 0.75, 1.0]
        assert st.W_R[0, :, r].tolist() == [1.0, 2.0, 1.0]
        assert st.q[0, :, r].tolist() == [0.5, 0.5, 1.0]
        assert st.W_q[0, :, r].tolist() == [2.0, 1.0]
        assert st.p[0, :, r].tolist() == [0.5, 0.5, 1.0]
        assert st.W_p[0, :, r].tolist() == [2.0, 1.0]
    assert st.executions[0].tolist() == [[1] * 3, [0] * 3, [1] * 3]
    assert st.successes[0].tolist() == [[0] * 3, [0] * 3, [1] * 3]
    assert st.uses[0].tolist() == [[1] * 3, [0] * 3, [1] * 3]
    assert st.episodes.tolist() == [[1, 1, 1]]


def test_greedy_and_ties_by_hand() -> None:
    sc = {"a1": 0.0, "a2": 0.0, "a3": 1.0}
    m = hand_machine(c3=0.875)
    greedy = simulate(m, scenario(m, sc, 1), replicas=2, options=Options(propagation="greedy"))
    assert greedy.state.p[0, :2].tolist() == [[1.0, 1.0], [0.0, 0.0]]
    m = hand_machine(c3=1.0)
    tie = simulate(m, scenario(m, sc, 1), replicas=2)
    assert tie.state.p[0, :2].tolist() == [[0.75, 0.75], [0.25, 0.25]]


CYCLE = machine({"e1": [act("a1", 0.1), act("a2", 0.05)], "e2": [act("a3", 0.2)]},
                {"go": {"S": [prod("e1", "S"), prod("e2")]}})
UNIT = machine({"e1": [act("a1", 0.1), act("a2", 0.2)], "e2": [act("a3", 0.1)]},
               {"go": {"S": [prod("A"), prod("e2", "e1", "e1"), prod()],
                       "A": [prod("e1", "e1", "B"), prod("B")],
                       "B": [prod("e2", p=0.5), prod("e1", "A", p=0.25), prod(p=0.25)]}})
TWO = machine({"e1": [act("a1", 0.1), act("a2", 0.2), act("a3", 0.05)],
               "e2": [act("a4", 0.1)]},
              {"go": {"S": [prod("e1")]},
               "back": {"S": [prod("e2", "T")], "T": [prod("e1", "e1"), prod("e2", "S")]}},
              states=("on", "off"))


def cases(paper):
    on = {"a11": 0.9, "a12": 0.8, "a21": 0.7, "a22": 0.6, "a23": 0.9, "a24": 0.5,
          "a31": {"lights_on": 0.97, "lights_off": 0.3}, "a32": 0.6, "a41": 0.99, "a51": 0.7}
    markov = "[transitions]\nobserved = {}\nlights_on = {{ lights_off = 0.2 }}\n" \
             "lights_off = {{ lights_on = 0.3 }}\n"
    return {
        "paper": (paper, None, on, "", Options()),
        "paper-greedy-forgetting": (paper, None, on, "",
                                    Options(propagation="greedy", f_R=0.9, f_q=0.8, f_p=0.95)),
        "paper-abort": (paper, None, on, "", Options(on_failure="abort")),
        "paper-small-forgetting": (paper, None, on, "", Options(f_R=0.3, f_q=0.2, f_p=0.1)),
        "paper-switch": (paper, None, on,
                         'switches = [ {at = 10, to = "lights_off"}, '
                         '{at = 25, to = "lights_on", observed = false} ]', Options()),
        "paper-markov-observed": (paper, None, on, "\n" + markov.format("true"), Options()),
        "paper-markov-unobserved": (paper, None, on, "\n" + markov.format("false"),
                                    Options(f_q=0.9)),
        # (reliabilities that keep the learned derivations finite)
        "cycle": (CYCLE, None, {"a1": 0.3, "a2": 0.2, "a3": 0.95}, "", Options()),
        "unit-and-empty": (UNIT, None, {"a1": 0.5, "a2": 0.4, "a3": 0.95}, "",
                           Options(on_failure="abort", f_q=0.7)),
        "second-command": (TWO, "back", {"a1": 0.5, "a2": 0.9, "a3": 0.7, "a4": 0.3},
                           'switches = [ {at = 5, to = "off"} ]', Options()),
    }


@pytest.mark.parametrize("case", ["paper", "paper-greedy-forgetting", "paper-abort",
                                  "paper-small-forgetting", "paper-switch",
                                  "paper-markov-observed", "paper-markov-unobserved", "cycle",
                                  "unit-and-empty", "second-command"])
def test_replay_through_the_reference_learner(paper, case: str) -> None:
    """Every replica's trace, learned by `Learner.end()`, gives the vectorised state."""
    m, command, rel, extra, options = cases(paper)[case]
    if "transitions" in extra:
        sc = hlsa.Scenario.parse(_scenario_text(rel, 40, "") + extra, m)
    else:
        sc = scenario(m, rel, episodes=40, extra=extra)
    N = 12
    out = io.StringIO()
    run = simulate(m, sc, command=command, replicas=N, seed=11, options=options,
                   trace=out, trace_replicas=range(N))
    rows = [json.loads(line) for line in out.getvalue().splitlines()]
    assert len(rows) == 40 * N
    learners = [Learner(m, command=command, options=options) for _ in range(N)]
    for row in rows:
        replay(learners[row["replica"]], command, row["believed"], row["derivation"],
               list(zip(row["actions"], row["outcomes"], strict=True)))
        if options.on_failure == "abort" and False in row["outcomes"]:
            assert row["outcomes"].index(False) == len(row["outcomes"]) - 1
    for r, learner in enumerate(learners):
        got, want = run.state.replica(r), learner.state
        for k in ("R", "W_R", "executions", "successes", "uses", "episodes", "belief"):
            assert np.array_equal(getattr(got, k), getattr(want, k)), (k, r)
        for k in ("q", "p", "W_q", "W_p"):   # closed form of k updates vs one at a time
            np.testing.assert_allclose(getattr(got, k), getattr(want, k), rtol=1e-12,
                                       atol=1e-13, err_msg=f"{k} of replica {r}")


def _scenario_text(rel: dict, episodes: int, extra: str) -> str:
    lines = ["[scenario]", f"episodes = {episodes}", extra, "[reliability]"]
    for a, r in rel.items():
        if isinstance(r, dict):
            lines.append(f"{a} = {{ {', '.join(f'{k} = {v}' for k, v in r.items())} }}")
        else:
            lines.append(f"{a} = {r}")
    return "\n".join(lines) + "\n"


def test_derivation_limit_names_episode_and_replica() -> None:
    m = machine({"e1": [act("a1", 0.1)], "e2": [act("a2", 0.1)]},
                {"loop": {"S": [prod("e1", "S", p=0.5), prod("e2", p=0.5)]}})
    sc = scenario(m, {"a1": 1.0, "a2": 0.0}, episodes=400)
    with pytest.raises(DerivationLimitError,
                       match=r"command loop: in episode \d+, replica \d+'s derivation used more "
                             r"than 300 productions"):
        simulate(m, sc, replicas=20, seed=0, options=Options(max_derivation=300))


def test_probabilities_stay_valid_distributions(paper, lights_off) -> None:
    """About 2 million closed-form updates, checked during the run and after it."""
    lay = Layout.of(paper)
    for options in (Options(), Options(f_R=0.9, f_q=0.9, f_p=0.99, propagation="greedy")):
        st = hlsa.LearningState.initial(lay, 1000)
        seqs = np.random.SeedSequence(1).spawn(2)
        env = BatchSimulator(lights_off, 1000, np.random.default_rng(seqs[1]))
        eng = Engine(lay, 0, options, st, np.random.default_rng(seqs[0]), env)
        for t in range(400):
            eng.episode(t)
            if t % 50 == 49:   # between renormalisations too
                assert_valid_distributions(lay, st, tol=1e-13)
        eng.finish()
        assert_valid_distributions(lay, st, tol=1e-14)


def test_deterministic_given_the_seed(paper, lights_off) -> None:
    def run(seed: int) -> hlsa.RunResult:
        return simulate(paper, lights_off, replicas=64, seed=seed, episodes=120,
                        options=Options(f_R=0.95, f_q=0.95))

    a, b, c = run(3), run(3), run(4)
    assert a.state.to_bytes() == b.state.to_bytes()
    assert a.trajectories.p_mean.tobytes() == b.trajectories.p_mean.tobytes()
    assert a.to_json() == b.to_json()
    assert a.state.to_bytes() != c.state.to_bytes()


def test_continuing_a_run_from_its_state(paper, lights_on) -> None:
    first = simulate(paper, lights_on, replicas=10, episodes=30, seed=1)
    more = simulate(paper, lights_on, replicas=10, episodes=30, seed=2, state=first.state)
    assert more.state.episodes.sum() == 600
    assert first.state.episodes.sum() == 300          # the input state is not modified
    with pytest.raises(OptionsError, match="the state has 10 replicas, not 5"):
        simulate(paper, lights_on, replicas=5, state=first.state)


def test_trajectories_progress_and_trace_file(paper, lights_off, tmp_path) -> None:
    calls = []
    path = tmp_path / "trace.jsonl"
    run = simulate(paper, lights_off, replicas=40, seed=0, trace=path, trace_replicas=[3, 0],
                   progress=lambda done, total: calls.append((done, total)))
    traj = run.trajectories
    assert traj.p_mean.shape == (400, 2, 5) and traj.q_mean.shape == (400, 2, 10)
    assert calls[-1] == (400, 400) and len(calls) == 400
    rows = [json.loads(x) for x in path.read_text().splitlines()]
    assert len(rows) == 800 and {r["replica"] for r in rows} == {0, 3}
    row = rows[-1]
    assert set(row) == {"episode", "replica", "believed", "true", "task", "derivation",
                        "actions", "outcomes"}
    assert row["episode"] == 399 and row["believed"] == "lights_on" and row["true"] == \
        "lights_off"
    assert len(row["actions"]) == len(row["task"]) == len(row["outcomes"])
    # the unobserved switch: everyone keeps believing lights_on, though truly lights_off
    assert (traj.believed[:, 0] == 1).all() and traj.true[149, 0] == 1 and traj.true[150, 1] == 1
    # state lights_off never learned: its rows keep their initial values
    assert (traj.p_mean[:, 1, [0, 1, 3, 4]] == 0.5).all() and (traj.p_std[:, 1] == 0).all()
    # a lone production keeps p = 1, spread 0
    assert (traj.p_mean[:, :, 2] == 1).all() and (traj.p_std[:, :, 2] == 0).all()
    # the mean of the last episode is the mean of the final state
    np.testing.assert_allclose(traj.p_mean[-1, 0], run.state.p[0].mean(axis=1), atol=1e-12)
    np.testing.assert_allclose(traj.p_std[-1, 0], run.state.p[0].std(axis=1), atol=1e-7)
    assert simulate(paper, lights_off, replicas=4, episodes=3, record=False).trajectories is None


def test_markov_runs_track_occupancy(paper) -> None:
    text = _scenario_text({a: 0.5 for a in Layout.of(paper).actions}, 200, "") + \
        "[transitions]\nlights_on = { lights_off = 0.1 }\nlights_off = { lights_on = 0.1 }\n"
    sc = hlsa.Scenario.parse(text, paper)
    run = simulate(paper, sc, replicas=2000, seed=5)
    traj = run.trajectories
    assert abs(traj.true[-50:, 1].mean() - 0.5) < 0.05
    np.testing.assert_allclose(traj.believed, traj.true)     # observed transitions
    assert (run.state.episodes.sum(axis=0) == 200).all()
    assert run.state.episodes[1].sum() > 0.3 * 2000 * 200


def test_bad_arguments(paper, lights_on) -> None:
    with pytest.raises(OptionsError, match="episodes must be a positive"):
        simulate(paper, lights_on, episodes=0)
    with pytest.raises(OptionsError, match="replicas must be a positive"):
        simulate(paper, lights_on, replicas=0)
    with pytest.raises(OptionsError, match="seed must be"):
        simulate(paper, lights_on, seed=-3)
    with pytest.raises(OptionsError, match="trace replica 9 out of range"):
        simulate(paper, lights_on, replicas=5, trace=io.StringIO(), trace_replicas=[9])
    with pytest.raises(OptionsError, match="has no command"):
        simulate(paper, lights_on, command="fly")
    with pytest.raises(OptionsError, match=r"options must be hlsa\.Options"):
        simulate(paper, lights_on, options={"f_R": 0.5})  # type: ignore[arg-type]


class _ByReplica:
    """A batch environment where every replica reports its own state, changing at random,
    and the actions of odd replicas always fail (so results show whose they are)."""

    def __init__(self, n: int, seed: int) -> None:
        self.n = n
        self.rng = np.random.default_rng(seed)
        self.state = np.zeros(n, dtype=np.int64)
        self.asked: list[np.ndarray] = []

    @property
    def replicas(self) -> int:
        return self.n

    def observe(self) -> np.ndarray:
        flip = self.rng.random(self.n) < 0.3
        self.state[flip] = 1 - self.state[flip]
        return self.state.copy()

    def execute(self, actions: np.ndarray, replicas: np.ndarray | None = None) -> np.ndarray:
        assert replicas is not None
        self.asked.append(replicas.copy())
        return (replicas % 2 == 0) & (self.rng.random(actions.size) < 0.9)

    def close(self) -> None:
        pass


def test_replicas_keep_their_identity_when_beliefs_differ(paper) -> None:
    """The engine moves replicas' columns to keep each believed state's replicas together;
    environments, results, snapshots and traces still name every replica by its number."""
    N, T = 60, 80
    env = _ByReplica(N, 3)
    out = io.StringIO()
    run = simulate(paper, env, episodes=T, seed=1, snapshots=[40], trace=out,
                   trace_replicas=[1, 2, 59])
    st = run.state
    assert (st.belief == env.state).all()
    odd = np.arange(N) % 2 == 1
    assert st.executions[..., odd].sum() > 0 and st.successes[..., odd].sum() == 0
    assert st.successes[..., ~odd].sum() > 0.8 * st.executions[..., ~odd].sum()
    assert (st.episodes.sum(axis=0) == T).all()
    rows = [json.loads(line) for line in out.getvalue().splitlines()]
    assert [r["replica"] for r in rows[:3]] == [1, 2, 59]
    assert {r["believed"] for r in rows} == set(Layout.of(paper).states)
    for r in rows:
        assert r["outcomes"] and (not any(r["outcomes"]) if r["replica"] % 2 else True)
    assert any(any(r["outcomes"]) for r in rows if r["replica"] == 2)
    # the snapshot is the state a run of 40 episodes ends with
    again = simulate(paper, _ByReplica(N, 3), episodes=40, seed=1)
    assert run.snapshots[40].to_bytes() == again.state.to_bytes()
