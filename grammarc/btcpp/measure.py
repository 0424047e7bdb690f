"""Reliability and expected cost, exactly: of a command's grammar (the HLSA's process,
which the faithful tree runs) and of a deploy tree (whose Fallbacks retry).

Outcomes are independent, each action succeeding with its reliability r; the
cost of an episode is the sum of the costs of the actions executed.

The grammar's process, with `on_failure = continue` (every primitive task of
the derived task runs): for each nonterminal X,
`R_X = sum_i p_i * prod_e rho_e * R_next(i)` and
`C_X = sum_i p_i * (sum_e kappa_e + C_next(i))`, where `rho_e = sum_a q_a r_a`
and `kappa_e = sum_a q_a c_a` (an action drawn by q). With `abort` the task
stops at the first failure: a production's terminals cost
`kappa_1 + rho_1 kappa_2 + rho_1 rho_2 kappa_3 + ...` and the rest of the task
is paid only if they all succeeded. Cycles make these linear systems; they are
solved exactly (numpy), and a grammar whose derivation does not end with
probability 1 is refused.

A context-free command: `R_X = sum_i p_i * prod_s R_s` over the production's
symbols in order (`R_s = rho_e` for a primitive task, `R_Y` for a
nonterminal) is a polynomial system, whose least fixed point (iterated from 0)
is the probability that the derivation ends and every action succeeds; the
expected cost is linear given it, `C_X = sum_i p_i * sum_s w_s C_s` with
`w_s = 1` (continue) or the product of the `R` of the symbols before s (abort).
A command whose derivation may not end, or whose expected cost is infinite, is
refused.

A tree, bottom up (a faithful tree of a context-free command is cut where it
nests too deep, so its figures are its own): an `HlsaChoice` mixes its
children by its probabilities, an `HlsaSequence` runs every child,
`R = prod R_i`, `C = sum_i C_i`; an action `(r_a, c_a)`; a `Sequence` stops at the
first failure, `R = prod R_i`, `C = sum_i (prod_{j<i} R_j) C_i`; a `Fallback`
stops at the first success, `R = 1 - prod (1 - R_i)`,
`C = sum_i (prod_{j<i} (1 - R_j)) C_i`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .tree import Node, Tree
from .values import BtExportError, Values

__all__ = ["Figures", "grammar_figures", "tree_figures"]


@dataclass(frozen=True)
class Figures:
    """Success probability R, expected cost C and J = 1 - R + rho*C of one episode."""

    R: float
    C: float
    rho: float

    @property
    def J(self) -> float:
        return (1.0 - self.R) + self.rho * self.C

    def text(self) -> str:
        return f"reliability {self.R:.6f}, expected cost {self.C:.6f}, J {self.J:.6f}"


def grammar_figures(values: Values, command: int, on_failure: str = "continue") -> Figures:
    """R and C of one episode of the grammar's process (what the faithful tree does)."""
    lay = values.layout
    r = values.reliability.tolist()
    q = values.q.tolist()
    cost = lay.cost_list
    rho_e, kappa_e = [], []
    for acts in lay.primitive_actions:
        rho_e.append(sum(q[a] * r[a] for a in acts))
        kappa_e.append(sum(q[a] * cost[a] for a in acts))
    if lay.command_context_free[command]:
        return _context_free_figures(values, command, on_failure, rho_e, kappa_e)
    nts = lay.reachable(command)
    index = {x: k for k, x in enumerate(nts)}
    n = len(nts)
    M, P = np.zeros((n, n)), np.zeros((n, n))
    b, k = np.zeros(n), np.zeros(n)
    for x in nts:
        row = index[x]
        for i in lay.nonterminal_productions[x]:
            p = float(values.p[i])
            Rs, Cs, Ca = 1.0, 0.0, 0.0
            for e in lay.production_terminals[i]:
                Ca += Rs * kappa_e[e]       # abort: paid only if everything before succeeded
                Rs *= rho_e[e]
                Cs += kappa_e[e]
            nxt = int(lay.production_next[i])
            k[row] += p * (Cs if on_failure == "continue" else Ca)
            if nxt >= 0:
                M[row, index[nxt]] += p * Rs
                P[row, index[nxt]] += p * (1.0 if on_failure == "continue" else Rs)
            else:
                b[row] += p * Rs
    start = index[lay.command_start[command]]
    chain = np.zeros((n, n))
    for x in nts:
        for i in lay.nonterminal_productions[x]:
            nxt = int(lay.production_next[i])
            if nxt >= 0:
                chain[index[x], index[nxt]] += float(values.p[i])
    if n and max(abs(np.linalg.eigvals(chain))) >= 1.0 - 1e-12:
        raise BtExportError(f"command {lay.commands[command]}: with these probabilities its "
                            f"derivation does not end with probability 1")
    eye = np.eye(n)
    R = np.linalg.solve(eye - M, b)
    C = np.linalg.solve(eye - P, k)
    return Figures(float(R[start]), float(C[start]), lay.rho)


#: The least fixed point is iterated until no value moves by more than this.
_TOLERANCE = 1e-15
_MAX_ITERATIONS = 100_000


def _context_free_figures(values: Values, command: int, on_failure: str,
                          rho_e: list[float], kappa_e: list[float]) -> Figures:
    lay = values.layout
    nts = lay.reachable(command)
    index = {x: k for k, x in enumerate(nts)}
    p = values.p.tolist()
    rules = [[(p[i], lay.production_symbols[i]) for i in lay.nonterminal_productions[x]]
             for x in nts]

    def least_fixed_point(terminal: list[float]) -> np.ndarray:
        v = np.zeros(len(nts))
        for _ in range(_MAX_ITERATIONS):
            new = np.array([sum(pi * math.prod(terminal[s] if s >= 0 else v[index[~s]]
                                               for s in syms) for pi, syms in rule)
                            for rule in rules])
            if np.max(np.abs(new - v), initial=0.0) <= _TOLERANCE:
                return new
            v = new
        return v

    name = lay.commands[command]
    # below 1 the derivation ends with probability 1 after finitely many productions on
    # average; above, it may never end; at 1 (critical) it ends, but after infinitely many
    growth = max(abs(np.linalg.eigvals(_moments(lay, nts, index, p))), default=0.0)
    if growth > 1.0 + 1e-12:
        raise BtExportError(f"command {name}: with these probabilities its derivation does "
                            f"not end with probability 1")
    if growth >= 1.0 - 1e-12:
        raise BtExportError(f"command {name}: with these probabilities its derivation ends, "
                            f"but not after a finite expected number of productions")
    R = least_fixed_point(rho_e)
    n = len(nts)
    A, k = np.zeros((n, n)), np.zeros(n)
    for row, rule in enumerate(rules):
        for pi, syms in rule:
            w = 1.0
            for s in syms:
                if s >= 0:
                    k[row] += pi * w * kappa_e[s]
                else:
                    A[row, index[~s]] += pi * w
                if on_failure == "abort":
                    w *= rho_e[s] if s >= 0 else R[index[~s]]
    C = np.linalg.solve(np.eye(n) - A, k)
    start = index[lay.command_start[command]]
    return Figures(float(R[start]), float(C[start]), lay.rho)


def _moments(lay: Any, nts: tuple[int, ...], index: dict[int, int],
             p: list[float]) -> np.ndarray:
    """The first-moment matrix: expected uses of each nonterminal in one production."""
    M = np.zeros((len(nts), len(nts)))
    for x in nts:
        for i in lay.nonterminal_productions[x]:
            for y in lay.production_nonterminals[i]:
                M[index[x], index[y]] += p[i]
    return M


def tree_figures(values: Values, trees: list[Tree], tree: Tree) -> Figures:
    """R and C of one run of a tree without loops (SubTrees looked up in `trees`)."""
    lay = values.layout
    r = values.reliability.tolist()
    by_id = {t.id: t for t in trees}
    memo: dict[str, tuple[float, float]] = {}

    def go(node: Node) -> tuple[float, float]:
        kind = node.kind
        if kind == "action":
            return r[node.action], lay.cost_list[node.action]
        if kind == "success":
            return 1.0, 0.0
        if kind == "failure":
            return 0.0, 0.0
        if kind == "subtree":
            if node.ref not in memo:
                memo[node.ref] = go(by_id[node.ref].root)
            return memo[node.ref]
        if kind == "choice":
            parts = [go(child) for child in node.children]
            return (sum(w * Ri for w, (Ri, _) in zip(node.weights, parts, strict=True)),
                    sum(w * Ci for w, (_, Ci) in zip(node.weights, parts, strict=True)))
        if kind == "to_end":
            parts = [go(child) for child in node.children]
            return math.prod(Ri for Ri, _ in parts), sum(Ci for _, Ci in parts)
        if kind in ("sequence", "fallback"):
            reach, R, C = 1.0, 1.0, 0.0
            for child in node.children:
                Ri, Ci = go(child)
                C += reach * Ci
                if kind == "sequence":
                    reach *= Ri
                    R = reach
                else:
                    reach *= 1.0 - Ri
                    R = 1.0 - reach
            return R, C
        raise BtExportError(f"node {node.tag} ({kind}) loops: its tree has no closed figures")

    R, C = go(tree.root)
    return Figures(R, C, lay.rho)
