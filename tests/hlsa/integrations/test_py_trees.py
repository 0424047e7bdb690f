"""hlsa.integrations.py_trees: a py_trees tree whose episodes are the HLSA's.

Driven by py_trees' own tick loop against the built-in simulator, it learns bit
for bit what `Learner.run` learns (same seeds), RUNNING behaviours and abort
included; many such learners are statistically indistinguishable from the
replicas of `grammarc run` (the vectorised engine) on the same scenario, and
reach its optimum as often; with a `Store` it resumes exactly; a preempted
episode is discarded.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import hlsa
import numpy as np
import pytest

from ..test_equivalence import ALPHA, corrected_worst

py_trees = pytest.importorskip("py_trees")
from hlsa.integrations.py_trees import learning_tree  # noqa: E402

FIELDS = ("p", "q", "R", "W_R", "W_q", "W_p", "executions", "successes", "uses", "episodes",
          "belief")


class Slow(py_trees.behaviour.Behaviour):
    """An action that runs for `ticks` ticks, then asks the simulator for its outcome."""

    def __init__(self, sim: hlsa.Simulator, primitive: str, action: str,
                 ticks: int = 2) -> None:
        super().__init__(action)
        self.sim, self.primitive, self.ticks = sim, primitive, ticks
        self.left = 0
        self.setups = 0

    def setup(self, **kwargs: Any) -> None:
        self.setups += 1

    def initialise(self) -> None:
        self.left = self.ticks

    def update(self) -> py_trees.common.Status:
        self.left -= 1
        if self.left > 0:
            return py_trees.common.Status.RUNNING
        ok = self.sim.execute(self.primitive, self.name)
        return py_trees.common.Status.SUCCESS if ok else py_trees.common.Status.FAILURE


def behaviours_of(machine: hlsa.Machine, sim: hlsa.Simulator, slow: set[str] = frozenset()
                  ) -> dict[str, Any]:
    """Every action: a `Slow` behaviour if named in `slow`, else a plain callable."""
    out: dict[str, Any] = {}
    for prim in machine.primitives:
        for act in prim.actions:
            if act.name in slow:
                out[act.name] = Slow(sim, prim.name, act.name)
            else:
                out[act.name] = (lambda e=prim.name, a=act.name: sim.execute(e, a))
    return out


def run_tree(machine: hlsa.Machine, scenario: hlsa.Scenario, seed: int, episodes: int,
             options: hlsa.Options | None = None, slow: set[str] = frozenset()
             ) -> hlsa.Learner:
    """A learner taught through a py_trees BehaviourTree ticked until `episodes` ended."""
    learn, env = hlsa.seed_streams(seed)
    learner = hlsa.Learner(machine, options=options, seed=learn)
    sim = hlsa.Simulator(scenario, env)
    root = learning_tree(learner, behaviours_of(machine, sim, slow), observe=sim.observe)
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup()
    ticks = 0
    while learner.episodes < episodes:
        tree.tick()
        ticks += 1
        assert ticks < 100 * episodes
    return learner


def run_reference(machine: hlsa.Machine, scenario: hlsa.Scenario, seed: int, episodes: int,
                  options: hlsa.Options | None = None) -> hlsa.Learner:
    learn, env = hlsa.seed_streams(seed)
    learner = hlsa.Learner(machine, options=options, seed=learn)
    learner.run(hlsa.Simulator(scenario, env), episodes)
    return learner


def same_state(a: hlsa.LearningState, b: hlsa.LearningState) -> bool:
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in FIELDS)


@pytest.mark.parametrize(("options", "slow"), [
    (None, frozenset()),
    (hlsa.Options(on_failure="abort"), frozenset({"a31", "a12", "a23"})),
    (hlsa.Options(f_R=0.95, f_q=0.95, propagation="greedy"), frozenset({"a41"})),
])
def test_learns_exactly_what_the_learner_learns(paper: hlsa.Machine, lights_off: hlsa.Scenario,
                                                options: hlsa.Options | None,
                                                slow: frozenset[str]) -> None:
    for seed in (0, 1, 2):
        through_tree = run_tree(paper, lights_off, seed, 120, options, slow)
        reference = run_reference(paper, lights_off, seed, 120, options)
        assert same_state(through_tree.state, reference.state), seed
        assert through_tree.rng.bit_generator.state == reference.rng.bit_generator.state


N = 120          # learners on each side
EPISODES = 150   # the scenario's own length


@pytest.mark.slow
def test_reaches_the_optimum_of_grammarc_run(paper: hlsa.Machine,
                                             lights_on: hlsa.Scenario) -> None:
    """N learners through py_trees against N replicas of `simulate` (what `grammarc run`
    runs): every final quantity indistinguishable (Welch and KS, Bonferroni), and the
    fractions at the optimum equal (two-proportion z test)."""
    learners = [run_tree(paper, lights_on, 1000 + k, EPISODES) for k in range(N)]
    tree_state = hlsa.LearningState.stack([lr.state for lr in learners])
    run = hlsa.simulate(paper, lights_on, replicas=N, episodes=EPISODES, seed=7, record=False)
    worst = corrected_worst(tree_state, run.state)
    assert worst >= ALPHA, f"corrected p = {worst:.2g}"
    at_tree = sum(bool(hlsa.RunResult.of_learner(lr, seed=0, environment="simulator",
                                                 scenario=lights_on).at_optimum_replicas()[0][0])
                  for lr in learners)
    at_run = int(run.at_optimum_replicas()[0].sum())
    assert at_run > 0
    pooled = (at_tree + at_run) / (2 * N)
    z = abs(at_tree - at_run) / N / math.sqrt(2 * pooled * (1 - pooled) / N)
    assert math.erfc(z / math.sqrt(2)) >= ALPHA, (at_tree, at_run)
    # the comparison has power: learners stopped after a fifth of the episodes are told apart
    early = hlsa.LearningState.stack([run_reference(paper, lights_on, 5000 + k, EPISODES // 5)
                                      .state for k in range(N)])
    assert corrected_worst(early, run.state) < ALPHA


def test_durable_with_a_store_resumes_exactly(paper: hlsa.Machine, lights_off: hlsa.Scenario,
                                              tmp_path: Path) -> None:
    db = tmp_path / "tree.db"

    def session(until: int) -> None:
        with hlsa.Store.open(db, paper, seed=4, backend="simulator") as store:
            learner = store.learner()
            sim = hlsa.Simulator(lights_off, hlsa.seed_streams(4)[1])
            store.restore_environment(sim)
            root = learning_tree(learner, behaviours_of(paper, sim, {"a23"}), store=store,
                                 observe=sim.observe, snapshot=sim.snapshot)
            tree = py_trees.trees.BehaviourTree(root)
            while store.episodes < until:
                tree.tick()

    for until in (17, 40, 75):  # three sessions, as three runs of `grammarc run --db`
        session(until)
    with hlsa.Store.read(db) as store:
        assert store.episodes == 75 and len(store.log()) == 75
        state = store.state()
    assert same_state(state, run_reference(paper, lights_off, 4, 75).state)


def test_a_preempted_episode_is_discarded(paper: hlsa.Machine,
                                          lights_on: hlsa.Scenario) -> None:
    learn, env = hlsa.seed_streams(3)
    learner = hlsa.Learner(paper, seed=learn)
    sim = hlsa.Simulator(lights_on, env)
    sim.observe()
    slow = {a.name for p in paper.primitives for a in p.actions}
    root = learning_tree(learner, behaviours_of(paper, sim, slow))
    guard = py_trees.behaviours.Failure(name="not yet")
    top = py_trees.composites.Selector("top", memory=False, children=[guard, root])
    tree = py_trees.trees.BehaviourTree(top)
    before = learner.state.copy()
    rng_before = learner.rng.bit_generator.state
    tree.tick()
    assert root.status == py_trees.common.Status.RUNNING and root.episode is not None
    task = root.episode.task
    # a higher-priority branch takes over: the running episode is stopped
    top.remove_child(guard)
    top.insert_child(py_trees.behaviours.Success(name="urgent"), 0)
    tree.tick()
    assert root.status == py_trees.common.Status.INVALID and root.episode is None
    assert same_state(learner.state, before) and learner.rng.bit_generator.state == rng_before
    assert learner.open_episode is None
    top.remove_child(top.children[0])
    tree.tick()
    assert root.episode is not None and root.episode.task == task  # the same episode again


def test_py_trees_machinery(paper: hlsa.Machine, lights_on: hlsa.Scenario) -> None:
    learn, env = hlsa.seed_streams(8)
    learner = hlsa.Learner(paper, seed=learn)
    sim = hlsa.Simulator(lights_on, env)
    sim.observe()  # the state comes from the blackboard here, not from the simulator
    behaviours = behaviours_of(paper, sim, {"a41"})
    writer = py_trees.blackboard.Client(name="robot")
    writer.register_key("/robot/state", access=py_trees.common.Access.WRITE)
    writer.set("/robot/state", "lights_on")
    root = learning_tree(learner, behaviours, state_key="/robot/state", name="grab")
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup()
    assert behaviours["a41"].setups == 1  # setup reaches behaviours not in the tree yet
    snapshot = py_trees.visitors.SnapshotVisitor()
    tree.visitors.append(snapshot)
    seen: set[str] = set()
    while learner.episodes < 3:
        tree.tick()
        seen |= {tree.root.__class__.__name__}
        seen |= {n.name for n in tree.root.iterate() if n.id in snapshot.visited}
    assert "a41" in seen and "A -> e4 e1 B" in seen
    text = py_trees.display.ascii_tree(root, show_status=True)
    assert "grab" in text and "e4: a41" in text and "A -> e4 e1 B" in text
    reader = py_trees.blackboard.Client(name="reader")
    for key in ("episode", "task", "record"):
        reader.register_key(f"/hlsa/grab/{key}", access=py_trees.common.Access.READ)
    assert reader.get("/hlsa/grab/episode") == 2
    assert reader.get("/hlsa/grab/record")["index"] == 2
    assert py_trees.display.dot_tree(root) is not None
    writer.set("/robot/state", "lights_off")
    while learner.episodes < 4:
        tree.tick()
    assert root.record is not None and root.record.state == "lights_off"


def test_bad_behaviours_are_refused(paper: hlsa.Machine) -> None:
    learner = hlsa.Learner(paper)
    with pytest.raises(hlsa.OptionsError, match="no behaviour for action"):
        learning_tree(learner, {"a11": lambda: True})
    everything = {a.name: (lambda: True) for p in paper.primitives for a in p.actions}
    with pytest.raises(hlsa.OptionsError, match="no such action"):
        learning_tree(learner, {**everything, "a99": lambda: True})
    root = learning_tree(learner, {**everything, "a41": lambda: "yes"})
    with pytest.raises(hlsa.OptionsError, match="returned 'yes'"):
        py_trees.trees.BehaviourTree(root).tick()


def test_import_hlsa_imports_no_py_trees() -> None:
    code = ("import sys, hlsa, hlsa.integrations\n"
            "print(any(m.split('.')[0] == 'py_trees' for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


def test_the_example_learns_and_resumes(tmp_path: Path) -> None:
    script = Path(__file__).resolve().parents[3] / "examples" / "py_trees_cell.py"

    def run(*args: str) -> str:
        out = subprocess.run([sys.executable, str(script), "--seed", "2", *args],
                             capture_output=True, text=True, check=True, timeout=300)
        return out.stdout

    straight = run("--episodes", "30")
    assert "--> grab_strut [" in straight and "30 episodes; learned in lights_on:" in straight
    db = str(tmp_path / "cell.db")
    run("--episodes", "12", "--db", db)
    resumed = run("--episodes", "30", "--db", db)
    learned = straight[straight.index("30 episodes"):]
    assert resumed.endswith(learned)


def test_a_context_free_command_becomes_nested_nodes_and_learns_alike() -> None:
    """The derivation tree as nested ProductionNodes: ticking it runs the task in order, and
    the tree learns, bit for bit, what the learner learns."""
    import grammarc

    root = Path(__file__).resolve().parents[3] / "specs"
    m = grammarc.compile_file(root / "strut_rack.hgd")
    sc = hlsa.Scenario.load(root / "strut_rack_lights_off.toml", m)
    for options, slow in ((None, frozenset({"a61"})),
                          (hlsa.Options(on_failure="abort"), frozenset({"a12", "a23"}))):
        through_tree = run_tree(m, sc, 3, 60, options, slow)
        reference = run_reference(m, sc, 3, 60, options)
        assert same_state(through_tree.state, reference.state)
    for seed in range(50):      # a learner whose first task nests (discard replays a seed's)
        learner = hlsa.Learner(m, seed=seed)
        learner.state.p[0, 3, 0], learner.state.p[0, 4, 0] = 0.9, 0.1   # W -> e1 W e6 mostly
        tree = learning_tree(learner, lambda e, a: True)
        tree._start()
        if len(tree.episode.derivation) > 5:
            break
        tree.episode.discard()
    else:
        pytest.fail("no seed of 50 derived more than 5 productions")
    def preorder(node: Any) -> list[Any]:     # py_trees' iterate() is post-order
        return [node, *[n for child in node.children for n in preorder(child)]]

    nodes = [n for n in preorder(tree)
             if isinstance(n, hlsa.integrations.py_trees.ProductionNode)]
    assert [n.name for n in nodes] == list(tree.episode.derivation)
    assert len(tree.children) == 1 and tree.children[0].name == tree.episode.derivation[0]
    steps = [n.primitive for n in preorder(tree)
             if isinstance(n, hlsa.integrations.py_trees.ActionStep)]
    assert tuple(steps) == tree.episode.task
    tree.episode.discard()
