"""Whether a context-free command's derivations end, and how long they are, under learned p.

A derivation of a context-free command is a branching process: a use of a
nonterminal is replaced by the symbols of the production drawn for it, which
may hold several nonterminals. Under production probabilities p (one state's,
of one replica or the replicas' mean):

* the *termination probability* `x_A` of a derivation from A is the least
  solution of `x_A = sum over A's productions of p * prod of x_B over the
  nonterminals B of the alternative`, found per strongly connected component
  (those a component leads to first) by Newton's method from 0, which
  increases monotonically to it (Etessami & Yannakakis), carried out on
  `1 - x` so that a value close to 1 keeps its digits;
* the *first-moment matrix* `M[A][B]` is the expected number of B in the
  production drawn for A; the expected number of productions `N = 1 + M N`
  and of primitive tasks `L = t + M L` (t: the expected terminals of A's
  production) are finite exactly when the spectral radius of every
  component's block is below 1.

The compiler decides these exactly on the declared probabilities; learning
moves p, and can move a command towards a critical grammar (radius 1:
derivations end, but their expected length is infinite) or a supercritical
one (derivations escape with positive probability, and the derivation limit
stops them). These floating-point figures say where learning has taken it;
`GRAMMAR_KINDS` names the verdicts.

>>> import numpy as np
>>> from hlsa.model.machine import EXAMPLE_CF, Machine
>>> lay = Layout.of(Machine.from_data(EXAMPLE_CF))         # S -> e1 S S [p] | e2 [1 - p]
>>> m = moments(lay, 0, np.array([0.3, 0.7]))
>>> round(float(m.termination), 12), round(float(m.productions), 12), m.kind
(1.0, 2.5, 'subcritical')
>>> m = moments(lay, 0, np.array([0.6, 0.4]))
>>> round(float(m.termination), 12), m.kind                # (1 - p)/p
(0.666666666667, 'supercritical')
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np

from ..model.graph import components
from ..model.layout import Layout

__all__ = ["GRAMMAR_KINDS", "NEAR_CRITICAL", "Moments", "limit_note", "moments"]

#: The verdicts on a grammar's derivations, from the best to the worst.
GRAMMAR_KINDS = ("subcritical", "near-critical", "critical", "supercritical")
#: A spectral radius from which a grammar is near-critical (its derivations, though finite
#: on average, grow long: about 1/(1 - radius) uses of the component at least).
NEAR_CRITICAL = 0.99
#: How close to 1 a figure must be to count as 1 (floating point: learned p are not exact).
_ONE = 1e-9
_NEWTON_STEPS = 200


@dataclass(frozen=True)
class Moments:
    """What the derivations of a command's start symbol do under some p (arrays of shape
    [N] for p of shape [P, N], 0-d for p of shape [P])."""

    #: the probability that a derivation ends
    termination: np.ndarray
    #: the expected number of productions a derivation uses (inf when not finite)
    productions: np.ndarray
    #: the expected number of primitive tasks of a task (inf when not finite)
    length: np.ndarray
    #: the largest spectral radius of the first-moment matrices of the components the start
    #: reaches by productions of positive probability
    radius: np.ndarray

    @property
    def kinds(self) -> np.ndarray:
        """The verdict (an index into `GRAMMAR_KINDS`) of every p: supercritical when a
        derivation may not end, critical when it ends but its expected length is infinite,
        near-critical when the radius is at least `NEAR_CRITICAL`, else subcritical."""
        out = np.zeros(self.radius.shape, dtype=np.int64)
        out[self.radius >= NEAR_CRITICAL] = 1
        out[(self.radius >= 1.0 - _ONE) | ~np.isfinite(self.productions)] = 2
        out[self.termination < 1.0 - _ONE] = 3
        return out

    @property
    def kind(self) -> str:
        """The verdict of a single p (0-d arrays)."""
        return GRAMMAR_KINDS[int(self.kinds)]


def moments(lay: Layout, command: int, p: np.ndarray) -> Moments:
    """The termination probability, expected productions and primitive tasks, and largest
    spectral radius of a command's derivations under production probabilities p ([P], or
    [P, N] for N sets at once; only the command's rows are read)."""
    p = np.asarray(p, dtype=np.float64)
    single = p.ndim == 1
    pp = p[:, None] if single else p
    n = pp.shape[1]
    nts = lay.reachable(command)
    kids = lay.production_nonterminals
    succ = {x: sorted({y for i in lay.nonterminal_productions[x] for y in kids[i]})
            for x in nts}
    x_end = {x: np.zeros(n) for x in nts}
    y_esc = {x: np.ones(n) for x in nts}
    N = {x: np.zeros(n) for x in nts}
    L = {x: np.zeros(n) for x in nts}
    radius = {x: np.zeros(n) for x in nts}
    #: the largest radius of the components reached from x by productions of positive p
    reach: dict[int, np.ndarray] = {}
    for comp in components(succ):                     # those a component leads to first
        _termination(lay, comp, pp, x_end, y_esc)
        _first_moments(lay, comp, pp, N, L, radius)
        top = radius[comp[0]].copy()
        for x in comp:
            for i in lay.nonterminal_productions[x]:
                for y in kids[i]:
                    if y not in comp:
                        top = np.where(pp[i] > 0, np.maximum(top, reach[y]), top)
        for x in comp:
            reach[x] = top
    start = lay.command_start[command]
    out = Moments(x_end[start], N[start], L[start], reach[start])
    if single:
        return Moments(*(np.asarray(a[0]) for a in (out.termination, out.productions,
                                                     out.length, out.radius)))
    return out


def _escape(lay: Layout, comp: list[int], pp: np.ndarray, y: dict[int, np.ndarray],
            ) -> tuple[np.ndarray, np.ndarray]:
    """h(y) ([k, n]): the probability of not ending after one production, given each
    nonterminal's probability y of not ending; and h's Jacobian ([n, k, k]) over the
    component's unknowns. `1 - prod(1 - y_B)` is summed as `c <- c + y*(1 - c)`, of
    nonnegative terms, so that small probabilities keep their digits."""
    kids = lay.production_nonterminals
    at = {b: j for j, b in enumerate(comp)}
    k, n = len(comp), pp.shape[1]
    h = np.zeros((k, n))
    J = np.zeros((n, k, k))
    for a, xa in enumerate(comp):
        for i in lay.nonterminal_productions[xa]:
            ys = kids[i]
            if not ys:
                continue
            w = pp[i]
            c = np.zeros(n)
            for b in ys:
                c = c + y[b] * (1.0 - c)
            h[a] += w * c
            for m, b in enumerate(ys):
                if b not in at:
                    continue
                d = w.copy()
                for m2, b2 in enumerate(ys):
                    if m2 != m:
                        d = d * (1.0 - y[b2])
                J[:, a, at[b]] += d
    return h, J


def _termination(lay: Layout, comp: list[int], pp: np.ndarray,
                 x: dict[int, np.ndarray], y: dict[int, np.ndarray]) -> None:
    """Newton's method on the component's termination probabilities, from 0, carried out
    on the probabilities of not ending (y = 1 - x, from 1: the same iterates, with the
    digits of a probability close to 1); into x and y."""
    k, n = len(comp), pp.shape[1]
    cur = np.ones((k, n))
    eye = np.eye(k)
    for _ in range(_NEWTON_STEPS):
        for j, b in enumerate(comp):
            y[b] = cur[j]
        h, J = _escape(lay, comp, pp, y)
        g = cur - h                                       # >= 0 above the solution
        if not (g > 0).any():
            break
        step = _solve(eye - J, g, k, n)
        bad = ~np.isfinite(step).all(axis=0) | (step < 0).any(axis=0)
        step[:, bad] = g[:, bad]                          # a plain fixed-point step there
        new = np.maximum(cur - step, 0.0)
        if np.array_equal(new, cur):
            break
        cur = new
    for j, b in enumerate(comp):
        y[b] = cur[j]
        x[b] = 1.0 - cur[j]


def _solve(A: np.ndarray, b: np.ndarray, k: int, n: int) -> np.ndarray:
    """A[r] @ s[:, r] = b[:, r] for every r ([n, k, k], [k, n]); NaN where singular."""
    if k == 1:
        with np.errstate(divide="ignore", invalid="ignore"):
            return b / A[:, 0, 0][None]
    try:
        return np.linalg.solve(A, b.T[:, :, None])[:, :, 0].T
    except np.linalg.LinAlgError:
        out = np.full((k, n), np.nan)
        for r in range(n):
            with contextlib.suppress(np.linalg.LinAlgError):
                out[:, r] = np.linalg.solve(A[r], b[:, r])
        return out


def _first_moments(lay: Layout, comp: list[int], pp: np.ndarray, N: dict[int, np.ndarray],
                   L: dict[int, np.ndarray], radius: dict[int, np.ndarray]) -> None:
    """Expected productions and primitive tasks from the component's nonterminals (inf
    where the component's radius is 1 or more, or a production of positive probability
    leads to where they are infinite), and the component's spectral radius."""
    kids, terms = lay.production_nonterminals, lay.production_terminals
    at = {y: j for j, y in enumerate(comp)}
    k, n = len(comp), pp.shape[1]
    M = np.zeros((n, k, k))
    cN, cL = np.ones((k, n)), np.zeros((k, n))
    for a, xa in enumerate(comp):
        for i in lay.nonterminal_productions[xa]:
            w = pp[i]
            cL[a] += w * len(terms[i])
            for y in kids[i]:
                if y in at:
                    M[:, a, at[y]] += w
                else:
                    with np.errstate(invalid="ignore"):
                        cN[a] += np.where(w > 0, w * N[y], 0.0)
                        cL[a] += np.where(w > 0, w * L[y], 0.0)
    rad = np.abs(np.linalg.eigvals(M)).max(axis=1) if k > 1 else np.abs(M[:, 0, 0])
    eye = np.eye(k)
    ok = rad < 1.0 - _ONE
    sN = _solve(eye - M, cN, k, n)
    sL = _solve(eye - M, cL, k, n)
    for j, y in enumerate(comp):
        good = ok & np.isfinite(cN[j]) & np.isfinite(sN[j])
        N[y] = np.where(good, sN[j], np.inf)
        L[y] = np.where(good & np.isfinite(cL[j]) & np.isfinite(sL[j]), sL[j], np.inf)
        radius[y] = rad


def limit_note(lay: Layout, command: int, s: int, p: np.ndarray) -> str:
    """What the derivation limit's error adds for a context-free command: where the
    learned probabilities p ([P]) of state s have taken its derivations."""
    m = moments(lay, command, p)
    state = lay.states[s]
    if m.kind == "supercritical":
        return (f"; with the probabilities learned in state {state} a derivation ends with "
                f"probability {float(m.termination):.6g} only: the grammar has become "
                f"supercritical")
    if m.kind == "critical":
        return (f"; with the probabilities learned in state {state} derivations end but their "
                f"expected length is infinite: the grammar has become critical")
    return (f"; with the probabilities learned in state {state} a derivation uses "
            f"{float(m.productions):.6g} productions on average ({m.kind})")
