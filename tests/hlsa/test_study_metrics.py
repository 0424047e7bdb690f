"""Metric expressions and the columns they stand for."""

from __future__ import annotations

import hlsa
import pytest
from hlsa import Layout, StudyError
from hlsa.studies.metrics import parse_metric, parse_metrics


@pytest.fixture(scope="module")
def lay(paper: hlsa.Machine) -> Layout:
    return Layout.of(paper)


def columns(text: str, lay: Layout) -> list[str]:
    return [m.column for m in parse_metric(text, lay, 0)]


def test_a_metric_without_its_state_or_target_stands_for_each(lay: Layout) -> None:
    assert columns("at_optimum", lay) == ["at_optimum(lights_on)", "at_optimum(lights_off)"]
    assert columns("p(S, lights_on)@150", lay) == ["p(S -> e3 A, lights_on)@150",
                                                   "p(S -> A, lights_on)@150"]
    assert len(columns("p", lay)) == 2 * 4          # two conflicting subsets of two, two states
    assert len(columns("q", lay)) == 2 * (2 + 4 + 2)  # e1, e2, e3 learn
    assert len(columns("R", lay)) == 2 * 10
    assert columns("q(e1, lights_off)", lay) == ["q(a11, lights_off)", "q(a12, lights_off)"]
    assert columns("prefers_optimum@5", lay) == ["prefers_optimum(production)@5",
                                                 "prefers_optimum(task)@5"]
    assert columns("regret", lay) == ["regret"]


def test_canonical_columns_read_back(lay: Layout) -> None:
    text = "reach(p(S->e3  A, lights_on), 0.90)"
    [col] = columns(text, lay)
    assert col == "reach(p(S -> e3 A, lights_on), 0.9)"
    assert columns(col, lay) == [col]
    [m] = parse_metric(col, lay, 0)
    assert m.inner is not None and m.inner.column == "p(S -> e3 A, lights_on)"
    assert m.threshold == 0.9 and not m.higher_is_better and m.curve
    assert parse_metrics(["at_optimum", "at_optimum(lights_on)"], lay, 0)[1].column == \
        "at_optimum(lights_off)"


@pytest.mark.parametrize("text, msg", [
    ("at_optimun", r"unknown metric 'at_optimun' \(did you mean at_optimum"),
    ("p(S -> e3 B)", r"no production 'S -> e3 B' \(did you mean 'S -> e3 A'"),
    ("p(X)", "'X' is no conflicting nonterminal"),
    ("q(a33)", r"'a33' is no action or primitive .*did you mean a32"),
    ("at_optimum(dark)", "no state 'dark'"),
    ("at_optimum@0", "episodes count from 1"),
    ("at_optimum@x", "the episode after @ is a whole number"),
    ("where_used@10", "at the end of the run only"),
    ("reach(p(S -> A)@10, 0.5)", "no @ inside it"),
    ("reach(regret, 1)", "reach follows p, q, at_optimum, prefers_optimum, not regret"),
    ("reach(p(S -> A))", r"write reach\(METRIC, THRESHOLD\)"),
    ("reach(p(S -> A), high)", "threshold 'high' is not a number"),
    ("p(S -> A", "expected NAME"),
    ("most_probable", "write most_probable"),
    ("prefers_optimum(best)", "write prefers_optimum"),
    ("regret(x)", "regret takes no arguments"),
    ("", "a metric must be an expression"),
])
def test_bad_metrics_say_what_is_wrong(lay: Layout, text: str, msg: str) -> None:
    with pytest.raises(StudyError, match=msg):
        parse_metric(text, lay, 0)
