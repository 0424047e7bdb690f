"""`grammarc export --format btcpp`: the XML loads and ticks in the real BehaviorTree.CPP
(its Python bindings, behaviortreepy), its model section is complete, and what the trees
do matches what is computed: the deploy tree's reliability and expected cost, and the
faithful tree's, which are the grammar's.

behaviortreepy registers Python actions, conditions and decorators, but no control
nodes: the faithful mode's custom controls are tested through `equivalent`, which
rewrites each into standard BehaviorTree.CPP nodes with the same semantics (a Python
action draws the child of an HlsaChoice; `_skipIf` skips the others).
"""

from __future__ import annotations

import itertools
import json
import math
import random
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from grammarc.btcpp import (
    BUILTIN_NODES,
    CUSTOM_MODELS,
    BtExport,
    BtExportError,
    Figures,
    Values,
    export_btcpp,
    grammar_figures,
)
from grammarc.cli import main
from grammarc.driver import compile_file, compile_text

bt = pytest.importorskip("behaviortreepy")
hlsa = pytest.importorskip("hlsa")

ROOT = Path(__file__).resolve().parents[2]
SPECS = ROOT / "specs"
#: Each spec with the scenario whose true reliabilities the tests tick it with.
SCENARIOS = {
    "docking.hgd": "docking.toml",
    "grab_strut.hgd": "grab_strut_lights_on.toml",
    "grab_strut_accelerated.hgd": "grab_strut_lights_off.toml",
    "inspection_retry.hgd": "inspection_retry.toml",
    "pick_and_place.hgd": "pick_and_place.toml",
    "worn_cell.hgd": "worn_cell.toml",
    "cabinet.hgd": "cabinet.toml",
    "strut_rack.hgd": "strut_rack_lights_off.toml",
    "subassembly.hgd": "subassembly.toml",
    "tidy.hgd": "tidy.toml",
}
#: The context-free ones among them (their nesting is unrolled, in both modes).
CONTEXT_FREE = {"cabinet.hgd", "strut_rack.hgd", "subassembly.hgd", "tidy.hgd"}
TICKS = 10_000
Z95 = 1.959963984540054


def test_every_spec_has_a_scenario_here() -> None:
    assert sorted(p.name for p in SPECS.glob("*.hgd")) == sorted(SCENARIOS)
    assert set(SCENARIOS) >= CONTEXT_FREE


def _case(spec: str, state: str | None = None) -> tuple[hlsa.Layout, Values]:
    machine = compile_file(str(SPECS / spec))
    scenario = hlsa.Scenario.load(SPECS / SCENARIOS[spec], machine)
    lay = hlsa.Layout.of(machine)
    values = Values.initial(lay, state or scenario.initial_state).with_truth(scenario)
    return lay, values


# -- running an exported document in BehaviorTree.CPP -----------------------------------------

class Leaves:
    """Python actions for every action of a machine: each succeeds with its reliability and
    adds its cost to the episode's."""

    def __init__(self, lay: hlsa.Layout, reliability: list[float], seed: int) -> None:
        self.rng = random.Random(seed)
        self.cost = 0.0
        self.lay, self.r = lay, reliability

    def register(self, factory: bt.BehaviorTreeFactory) -> None:
        for a, name in enumerate(self.lay.actions):
            factory.register_simple_action(name, self._tick(a))

    def _tick(self, a: int) -> Callable[[bt.TreeNode], bt.NodeStatus]:
        def tick(node: bt.TreeNode) -> bt.NodeStatus:
            self.cost += self.lay.cost_list[a]
            ok = self.rng.random() < self.r[a]
            return bt.NodeStatus.SUCCESS if ok else bt.NodeStatus.FAILURE
        return tick


def equivalent(xml_text: str, factory: bt.BehaviorTreeFactory, rng: random.Random) -> str:
    """The document with HlsaChoice, HlsaSequence and HlsaRepeat rewritten into standard
    nodes (and one registered Python action per HlsaChoice, which draws its child)."""
    counter = [0]

    def fresh(prefix: str) -> str:
        counter[0] += 1
        return f"{prefix}_{counter[0]}"

    def draw(weights: list[float], key: str) -> Callable[[bt.TreeNode], bt.NodeStatus]:
        def tick(node: bt.TreeNode) -> bt.NodeStatus:
            u, acc, pick = rng.random(), 0.0, len(weights) - 1
            for i, w in enumerate(weights):
                acc += w
                if u < acc:
                    pick = i
                    break
            node.config().blackboard.set_int(key, pick)
            return bt.NodeStatus.SUCCESS
        return tick

    def convert(el: ET.Element) -> ET.Element:
        kids = [convert(c) for c in el]
        keep = {k: v for k, v in el.attrib.items() if k in ("name", "_skipIf")}
        if el.tag == "HlsaChoice":
            key = fresh("hlsa_pick")
            weights = [float(w) for w in el.attrib["probabilities"].split(";")]
            assert len(weights) == len(kids)
            action = fresh("HlsaDraw")
            factory.register_simple_action(action, draw(weights, key))
            new = ET.Element("Sequence", keep)
            ET.SubElement(new, action)
            for i, kid in enumerate(kids):
                kid.set("_skipIf", f"{key} != {i}")
                new.append(kid)
            return new
        if el.tag == "HlsaSequence":
            failed = fresh("hlsa_failed")
            new = ET.Element("Sequence", keep)
            ET.SubElement(new, "Script", {"code": f"{failed} := false"})
            for kid in kids:
                kid.set("_onFailure", f"{failed} := true")
                ET.SubElement(new, "ForceSuccess").append(kid)
            ET.SubElement(new, "ScriptCondition", {"code": f"{failed} == false"})
            return new
        if el.tag == "HlsaRepeat":
            failed, again = fresh("hlsa_failed"), el.attrib["again"].strip("{}")
            new = ET.Element("Sequence", keep)
            ET.SubElement(new, "Script", {"code": f"{failed} := false"})
            retry = ET.SubElement(new, "RetryUntilSuccessful", {"num_attempts": "-1"})
            body = ET.SubElement(retry, "Sequence")
            ET.SubElement(body, "Script", {"code": f"{again} := false"})
            kids[0].set("_onFailure", f"{failed} := true")
            ET.SubElement(body, "ForceSuccess").append(kids[0])
            ET.SubElement(body, "ScriptCondition", {"code": f"{again} == false"})
            ET.SubElement(new, "ScriptCondition", {"code": f"{failed} == false"})
            return new
        new = ET.Element(el.tag, el.attrib)
        new.text = el.text
        new.extend(kids)
        return new

    return ET.tostring(convert(ET.fromstring(xml_text)), "unicode")


def tick_many(out: BtExport, lay: hlsa.Layout, values: Values, command: str, n: int,
              seed: int) -> tuple[int, list[float]]:
    """Successes and per-episode costs of `n` runs of the command's tree, loaded by
    BehaviorTree.CPP from the exported XML."""
    factory = bt.BehaviorTreeFactory()
    leaves = Leaves(lay, values.reliability.tolist(), seed)
    leaves.register(factory)
    text = out.xml if out.mode == "deploy" else equivalent(out.xml, factory,
                                                          random.Random(seed + 1))
    factory.register_behavior_tree_from_text(text)
    tree = factory.create_tree(command)
    ok, costs = 0, []
    for _ in range(n):
        leaves.cost = 0.0
        status = tree.tick_while_running(0)
        assert status in (bt.NodeStatus.SUCCESS, bt.NodeStatus.FAILURE)
        ok += status == bt.NodeStatus.SUCCESS
        costs.append(leaves.cost)
    return ok, costs


def within(figures: Figures, ok: int, costs: list[float], z: float) -> list[str]:
    """What lies outside the z-interval: the success rate (binomial, with the computed R)
    and the mean cost (with the sample's standard deviation)."""
    n = len(costs)
    wrong = []
    half = z * math.sqrt(max(figures.R * (1 - figures.R), 1e-12) / n)
    if abs(ok / n - figures.R) > half + 1e-12:
        wrong.append(f"success rate {ok / n:.4f}, computed {figures.R:.4f} ± {half:.4f}")
    mean = sum(costs) / n
    sd = math.sqrt(sum((c - mean) ** 2 for c in costs) / (n - 1))
    half = z * sd / math.sqrt(n)
    if abs(mean - figures.C) > half + 1e-12:
        wrong.append(f"mean cost {mean:.4f}, computed {figures.C:.4f} ± {half:.4f}")
    return wrong


# -- every spec loads and ticks; the model section is complete -------------------------------

def _documents() -> list[tuple[str, str]]:
    return [(spec, mode) for spec in sorted(SCENARIOS) for mode in ("deploy", "faithful")]


@pytest.mark.parametrize(("spec", "mode"), _documents())
def test_every_spec_loads_and_ticks(spec: str, mode: str) -> None:
    lay, _ = _case(spec)
    for state in lay.states:
        _, values = _case(spec, state)
        out = export_btcpp(values, mode)  # type: ignore[arg-type]
        for command in lay.commands:
            _ok, costs = tick_many(out, lay, values, command, 50, seed=len(command))
            assert len(costs) == 50 and max(costs) > 0


@pytest.mark.parametrize(("spec", "mode"), _documents())
def test_the_model_section_is_complete(spec: str, mode: str) -> None:
    lay, values = _case(spec)
    root = ET.fromstring(export_btcpp(values, mode).xml)  # type: ignore[arg-type]
    assert root.get("BTCPP_format") == "4"
    models = {m.get("ID"): m for m in root.find("TreeNodesModel") or []}
    used: set[str] = set()
    for tree in root.iter("BehaviorTree"):
        for node in tree.iter():
            if node is tree:
                continue
            used.add(node.tag)
            attrs = {k for k in node.attrib if k != "name" and not k.startswith("_")}
            if node.tag in BUILTIN_NODES:
                assert node.tag not in models
                allowed = {"SubTree": {"ID"}, "Script": {"code"}}.get(node.tag, set())
                assert attrs <= allowed, (node.tag, attrs)
                continue
            model = models.get(node.tag)
            assert model is not None, f"{node.tag} has no entry in TreeNodesModel"
            kind = "Action" if node.tag in lay.actions else CUSTOM_MODELS[node.tag][0]
            assert model.tag == kind
            ports = {p.get("name") for p in model
                     if p.tag in ("input_port", "output_port", "inout_port")}
            assert attrs == ports, (node.tag, attrs, ports)
            assert (model.findtext("description") or "").strip()
    assert set(models) == used - BUILTIN_NODES
    assert {"Fallback", "Sequence"} & used if mode == "deploy" else {"HlsaChoice"} <= used
    if mode == "faithful" and spec == "inspection_retry.hgd":
        assert {"HlsaRepeat", "Script"} <= used


# -- what the trees do is what is computed -----------------------------------------------------

@pytest.mark.parametrize("state", ["lights_on", "lights_off"])
def test_deploy_tree_of_the_paper_cell_measured_equals_computed(state: str) -> None:
    """10,000 ticks of the deploy tree in BehaviorTree.CPP: success rate and mean cost
    within the 95% interval of the computed reliability and expected cost."""
    lay, values = _case("grab_strut.hgd", state)
    out = export_btcpp(values, "deploy")
    fig = out.figures["grab_strut"]
    assert fig.tree is not None and fig.tree.R > fig.grammar.R  # a Fallback retries
    ok, costs = tick_many(out, lay, values, "grab_strut", TICKS, seed=11)
    assert within(fig.tree, ok, costs, Z95) == []
    # the same test tells the grammar's process (no retries) from the tree
    assert within(fig.grammar, ok, costs, Z95)


def test_deploy_trees_of_every_spec_measured_equal_computed() -> None:
    """Every command of every spec, in every state, with learned-looking values (the
    scenario's truth as estimates, so the Fallbacks are in their best order): all within
    the family-wise 95% interval (Bonferroni over every comparison)."""
    cases = []
    for spec in sorted(SCENARIOS):
        lay, _ = _case(spec)
        for state in lay.states:
            _, values = _case(spec, state)
            values = Values(lay, state, values.p, values.q, values.truth.copy(), values.truth)
            out = export_btcpp(values, "deploy")
            cases += [(spec, lay, values, out, c) for c in lay.commands]
    z = _z(0.05 / (2 * len(cases)))
    wrong = []
    for k, (spec, lay, values, out, command) in enumerate(cases):
        fig = out.figures[command].tree
        assert fig is not None
        ok, costs = tick_many(out, lay, values, command, TICKS, seed=100 + k)
        wrong += [f"{spec} {values.state} {command}: {w}" for w in within(fig, ok, costs, z)]
    assert wrong == []


@pytest.mark.parametrize(("spec", "on_failure"), [
    ("grab_strut.hgd", "continue"), ("grab_strut.hgd", "abort"),
    ("inspection_retry.hgd", "continue"), ("inspection_retry.hgd", "abort"),
    ("docking.hgd", "continue"), ("pick_and_place.hgd", "continue"),
    ("tidy.hgd", "continue"), ("tidy.hgd", "abort"), ("subassembly.hgd", "abort"),
    ("cabinet.hgd", "continue")])
def test_faithful_tree_runs_the_grammar_process(spec: str, on_failure: str) -> None:
    """The faithful tree (its custom nodes as their standard equivalents), 10,000 ticks:
    success rate and mean cost are the grammar's (a context-free command's: its cut
    tree's), within the family-wise 95% interval over the commands."""
    lay, values = _case(spec)
    out = export_btcpp(values, "faithful", on_failure=on_failure)
    z = _z(0.05 / (2 * len(lay.commands)))
    for k, command in enumerate(lay.commands):
        c = lay.commands.index(command)
        assert (out.figures[command].tree is not None) == lay.command_context_free[c]
        fig = out.figures[command].tree or out.figures[command].grammar
        ok, costs = tick_many(out, lay, values, command, TICKS, seed=200 + k)
        assert within(fig, ok, costs, z) == [], command


def test_the_grammar_figures_by_hand() -> None:
    lay, values = _case("grab_strut.hgd")
    r = dict(zip(lay.actions, values.truth.tolist(), strict=True))
    e = {"e1": (r["a11"] + r["a12"]) / 2, "e2": sum(r[f"a2{i}"] for i in "1234") / 4,
         "e3": (r["a31"] + r["a32"]) / 2, "e4": r["a41"], "e5": r["a51"]}
    R_B = (e["e2"] + e["e5"]) / 2
    R_A = e["e4"] * e["e1"] * R_B
    fig = grammar_figures(values, 0)
    assert pytest.approx(0.5 * e["e3"] * R_A + 0.5 * R_A, rel=1e-12) == fig.R
    C_B = ((0.18 + 0.14 + 0.16 + 0.22) / 4 + 0.3) / 2
    assert pytest.approx(0.5 * 0.35 + 0.495 + C_B, rel=1e-12) == fig.C
    abort = grammar_figures(values, 0, "abort")
    assert pytest.approx(fig.R, rel=1e-12) == abort.R and abort.C < fig.C


#: A context-free command with closed forms: n objects picked, then placed in reverse.
_NEST = """
primitive look { action eye cost 0.05 }
primitive pick { action grab cost 0.10  action suck cost 0.30 }
primitive place { action put cost 0.20 }
primitive done { action check cost 0.01 }
command tidy context_free { T -> look pick T place [0.4] | done [0.6] }
"""


def _nest(p_nest: float = 0.4) -> Values:
    lay = hlsa.Layout.of(compile_text(_NEST, "nest.hgd"))
    values = Values.initial(lay, lay.states[0])
    p = values.p.copy()
    p[:2] = [p_nest, 1 - p_nest]
    truth = np.array([0.9, 0.8, 0.6, 0.95, 0.99])  # eye, grab, suck, put, check
    return Values(lay, values.state, p, values.q, truth, truth)


def test_the_context_free_figures_by_hand() -> None:
    """R solves R = 0.4 * r_look r_pick R r_place + 0.6 r_done; the expected cost is the
    first moment (continue), or paid only after successes (abort)."""
    values = _nest()
    look, pick, place, done = 0.9, (0.8 + 0.6) / 2, 0.95, 0.99
    k_look, k_pick, k_place, k_done = 0.05, 0.2, 0.2, 0.01
    R = 0.6 * done / (1 - 0.4 * look * pick * place)
    fig = grammar_figures(values, 0)
    assert pytest.approx(R, rel=1e-12) == fig.R
    assert pytest.approx((0.4 * (k_look + k_pick + k_place) + 0.6 * k_done) / 0.6,
                         rel=1e-12) == fig.C
    # abort: C = 0.4 (k_look + look k_pick + look pick C + look pick R k_place) + 0.6 k_done
    w = 0.4 * look * pick
    C = (0.4 * (k_look + look * k_pick + look * pick * R * k_place) + 0.6 * k_done) / (1 - w)
    abort = grammar_figures(values, 0, "abort")
    assert pytest.approx(R, rel=1e-12) == abort.R
    assert pytest.approx(C, rel=1e-12) == abort.C


def test_a_context_free_tree_comes_closer_to_the_grammar_as_it_unrolls() -> None:
    values = _nest()
    grammar = grammar_figures(values, 0)
    gaps = []
    for unroll in range(7):
        out = export_btcpp(values, "faithful", unroll=unroll)
        tree = out.figures["tidy"].tree
        assert tree is not None
        cut = ET.fromstring(out.xml).findall(".//AlwaysFailure")
        assert [n.get("name") for n in cut] == [f"T: nested more than {unroll} times"]
        gaps.append(abs(grammar.R - tree.R) + abs(grammar.C - tree.C))
    assert all(b < a for a, b in itertools.pairwise(gaps)), gaps
    assert gaps[-1] < 0.4 ** 7 < gaps[0]
    # nested at most once: the deploy tree drops the alternative that would nest deeper,
    # the faithful one has it, and fails there
    deploy = export_btcpp(values, "deploy", unroll=1).xml
    faithful = export_btcpp(values, "faithful", unroll=1).xml
    assert "AlwaysFailure" not in deploy and "AlwaysFailure" in faithful
    assert deploy.count("T -&gt; look pick T place") == 1
    assert faithful.count("T -&gt; look pick T place") == 2


def test_a_supercritical_context_free_command_is_refused() -> None:
    m = compile_text("primitive a { action x cost 0.1 }\n"
                     "command go context_free { S -> S S [0.4] | a [0.6] }\n", "cf.hgd")
    lay = hlsa.Layout.of(m)
    v = Values.initial(lay, lay.states[0])
    assert pytest.approx(0.1 * (0.6 / 0.2), rel=1e-12) == grammar_figures(v, 0).C
    p = v.p.copy()
    p[:2] = [0.6, 0.4]  # terminates with probability 2/3
    with pytest.raises(BtExportError, match="does not end with probability 1"):
        export_btcpp(Values(lay, v.state, p, v.q, v.R), "faithful")
    p[:2] = [0.5, 0.5]  # critical: ends, after infinitely many productions on average
    with pytest.raises(BtExportError, match="finite expected"):
        grammar_figures(Values(lay, v.state, p, v.q, v.R), 0)


def test_a_derivation_that_never_ends_is_refused() -> None:
    m = compile_text("primitive a { action x cost 0.1 }\n"
                     "command go { S -> a [1] | X [0]\n  X -> a X [1] }\n", "trap.hgd")
    lay = hlsa.Layout.of(m)
    values = Values.initial(lay, lay.states[0])
    p = values.p.copy()
    p[:2] = [0.0, 1.0]
    with pytest.raises(BtExportError, match="does not end with probability 1"):
        export_btcpp(Values(lay, values.state, p, values.q, values.R), "faithful")


def test_an_action_named_like_a_builtin_node_is_refused() -> None:
    m = compile_text("primitive a { action Sequence cost 0.1 }\ncommand go { S -> a }\n",
                     "bad.hgd")
    lay = hlsa.Layout.of(m)
    with pytest.raises(BtExportError, match="action Sequence has the name"):
        export_btcpp(Values.initial(lay, lay.states[0]), "deploy")


def test_deploy_order_and_unrolling() -> None:
    _lay, values = _case("inspection_retry.hgd")
    out = export_btcpp(values, "deploy", unroll=0)
    root = ET.fromstring(out.xml)
    scan = next(n for n in root.iter("Fallback") if n.get("name") == "scan")
    # scan_slow (prior 0.8: J 0.65) before scan_fast (0.5: J 0.8)
    assert [c.tag for c in scan] == ["scan_slow", "scan_fast"]
    assert not [n for n in root.iter() if n.get("name") == "Judge -> scan Judge"]
    deeper = export_btcpp(values, "deploy", unroll=3)
    assert deeper.xml.count("Judge -&gt; scan Judge") == 3
    assert deeper.figures["inspect"].tree.R > out.figures["inspect"].tree.R


def _z(alpha: float) -> float:
    """The two-sided normal quantile for `alpha` (bisection on erfc)."""
    lo, hi = 0.0, 40.0
    for _ in range(200):
        mid = (lo + hi) / 2
        if math.erfc(mid / math.sqrt(2)) > alpha:
            lo = mid
        else:
            hi = mid
    return lo


# -- the command line ---------------------------------------------------------------------

def _cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    status = main(argv)
    out, err = capsys.readouterr()
    return status, out, err


def test_cli_from_a_spec(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "tree.xml"
    status, _, err = _cli(["export", "--format", "btcpp", str(SPECS / "grab_strut.hgd"),
                           "--scenario", str(SPECS / "grab_strut_lights_on.toml"),
                           "-o", str(out)], capsys)
    assert status == 0, err
    assert "the deploy tree (Fallbacks retry): reliability 0.999858" in err
    root = ET.fromstring(out.read_text())
    assert root.get("main_tree_to_execute") == "grab_strut"
    status, text, err = _cli(["export", "--format", "btcpp", "--mode", "faithful",
                              "--state", "lights_off", str(SPECS / "grab_strut.hgd")], capsys)
    assert status == 0 and "<HlsaChoice" in text and "state lights_off" in text


def test_cli_from_a_run_and_a_database(tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    spec, scen = str(SPECS / "grab_strut.hgd"), str(SPECS / "grab_strut_lights_on.toml")
    status, text, _ = _cli(["run", spec, "--scenario", scen, "--replicas", "8",
                            "--format", "json"], capsys)
    assert status == 0
    run = tmp_path / "run.json"
    run.write_text(text)
    data = json.loads(text)
    status, xml, err = _cli(["export", "--format", "btcpp", "--mode", "faithful", spec,
                             "--run", str(run)], capsys)
    assert status == 0, err
    p = data["final"]["lights_on"]["productions"]["S"]
    choice = next(n for n in ET.fromstring(xml).iter("HlsaChoice") if n.get("name") == "S")
    assert choice.get("probabilities") == f"{p['S -> e3 A']!r};{p['S -> A']!r}"
    db = tmp_path / "learn.db"
    status, _, err = _cli(["run", spec, "--scenario", scen, "--db", str(db), "--episodes",
                           "40"], capsys)
    assert status == 0, err
    status, xml, err = _cli(["export", "--format", "btcpp", "--db", str(db)], capsys)
    assert status == 0 and "learning database learn.db (40 episodes" in xml
    with hlsa.Store.read(db) as store:
        learner = store.learner()
    order = next(n.tag for n in ET.fromstring(xml).iter() if n.get("name") == "e1")
    costs = learner.action_costs()
    best = min(("a11", "a12"), key=lambda a: (costs[a], a))
    fallback = next(n for n in ET.fromstring(xml).iter("Fallback") if n.get("name") == "e1")
    assert order == "Fallback" and fallback[0].tag == best


@pytest.mark.parametrize(("argv", "status", "message"), [
    (["--format", "btcpp"], 2, "give a machine (SPEC), --db FILE"),
    (["--format", "btcpp", "--run", "x.json"], 2, "needs the machine it ran"),
    (["SPEC", "--format", "btcpp", "--state", "dusk"], 2, "--state dusk: no such state"),
    (["SPEC", "--format", "btcpp", "-c", "fly"], 2, "--command fly: no such command"),
    (["SPEC", "--format", "btcpp", "--unroll", "-1"], 2, "--unroll must be 0 or more"),
    (["SPEC"], 2, "SPEC only with --format btcpp"),
    (["SPEC", "--format", "btcpp", "--run", "BAD"], 1, "not JSON"),
    (["SPEC", "--format", "btcpp", "--run", "OTHER"], 1, "no final values for state"),
    (["SPEC", "--format", "btcpp", "--run", "MISSING"], 2, "no-such.json"),
    (["SPEC", "--format", "btcpp", "--db", "x.db"], 2, "not both"),
    (["SPEC", "--format", "btcpp", "-o", "SPEC"], 2, "is an input: refusing to overwrite"),
    (["SPEC", "--format", "btcpp", "--scenario", "SCENARIO"], 1, "unknown action"),
])
def test_cli_errors(argv: list[str], status: int, message: str, tmp_path: Path,
                    capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "bad.json").write_text("{nope")
    (tmp_path / "other.json").write_text('{"command": "grab_strut", "final": {}}')
    (tmp_path / "scenario.toml").write_text("[scenario]\nepisodes = 3\n[reliability]\n"
                                            "zz = 0.5\n")
    spec = str(SPECS / "grab_strut.hgd")
    names = {"SPEC": spec, "BAD": str(tmp_path / "bad.json"),
             "OTHER": str(tmp_path / "other.json"), "MISSING": str(tmp_path / "no-such.json"),
             "SCENARIO": str(tmp_path / "scenario.toml")}
    code, _, err = _cli(["export", *[names.get(a, a) for a in argv]], capsys)
    assert code == status and message in err, err
    assert err.startswith("grammarc")
