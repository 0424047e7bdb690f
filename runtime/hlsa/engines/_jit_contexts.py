"""Conditioned estimates in the compiled engine: one replica's context slots, as the reference.

With `Options(estimates="context")` an action's reliability is estimated per
context of its execution (`hlsa.learning.contexts`): the site where the
derivation ran it, and whether every action before it in the episode
succeeded. The kernel follows the derivation through the command's context
graph (a node per derivation state: `next_node`, `site`), learns each
execution's slot in step a (`learn`), and values actions, primitive tasks and
productions where they run by the conditioned estimates, `(Wc*Rc + k*R) /
(Wc + k)` (`combine`), with the reference's operations, so that a replica's
trace replayed through `Learner` gives the same bits.

A replica's slots of its believed state lie together in an array of their
own (float64 whatever the precision, as `LearningState.R_ctx`): `[N, S, 2M]`
flat, the M running means, then their M weights. An episode reads a slot
into per-chunk scratch the first time it needs it (`get`, stamped with the
episode's tag), learns there, and writes back the slots step a changed
(`put`) with the rest of the state: until then nothing has changed, so a
replica whose scratch is too small can run again.

The context graph's nodes and productions also make a grammar of their own
(a node per nonterminal, sites for terminals), which the whole-task hulls of
`_jit_hulls` build and read unchanged: `site_value` values a site's primitive
task there after steps a and b, `sites_J` a production by its own terminals'
sites. A sampling scheme samples a site when the episode first needs it
(`sample_site`: its actions' theta once per episode, then each clean
context's Beta given its action's), and learns its p and q towards the task
the estimates make best (`targets`, the reference's `_Targets`: where that
task runs each subset and primitive).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._jit_hulls import alternatives, build
from ._jit_rng import beta_any
from ._jit_slots import estimate, ld, sample

__all__ = ["TARGET_DONE", "TARGET_GROW", "TARGET_HULLS", "combine", "get", "learn", "put",
           "restart", "sample_J", "sample_site", "sampled_J", "site_value", "sites_J",
           "targets", "view", "walked"]

#: sampled reliabilities are kept this far inside (0, 1) before a context's draw
#: (`hlsa.learning.estimators.context`)
_EDGE = 1e-9
#: what `targets` says: done; the scratch's hulls or its walk are too small
TARGET_DONE, TARGET_HULLS, TARGET_GROW = 0, 1, 2


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def combine(R: float, Rc: float, Wc: float, k: float) -> float:
    """The conditioned estimate of an action of estimate R in a context of running mean Rc
    and weight Wc, shrunk by k pseudo-observations (`ContextEstimates.combine`)."""
    return (Wc * Rc + k * R) / (Wc + k)


@njit(cache=True, nogil=True, inline="always")
def get(m: int, tag: int, stamp: np.ndarray, Rv: np.ndarray, Wv: np.ndarray,
        state: np.ndarray, base: int, M: int) -> tuple[float, float]:
    """Slot m's running mean and weight, read into the scratch at its first use this
    episode (the replica's slots start at `base` of the state)."""
    if stamp[m] != tag:
        stamp[m] = tag
        Rv[m] = state[base + m]
        Wv[m] = state[base + M + m]
    return Rv[m], Wv[m]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def learn(m: int, o: float, f_R: float, Rv: np.ndarray, Wv: np.ndarray) -> None:
    """Step a in slot m (read into the scratch): `W <- f_R*W + 1`, `Rc += (o - Rc)/W`."""
    W = f_R * Wv[m] + 1.0
    Wv[m] = W
    Rv[m] += (o - Rv[m]) / W


@njit(cache=True, nogil=True, inline="always")
def put(m: int, tag: int, stamp: np.ndarray, Rv: np.ndarray, Wv: np.ndarray,
        state: np.ndarray, base: int, M: int) -> None:
    """Write slot m back to the state (once: its stamp then says so)."""
    if stamp[m] == tag:
        stamp[m] = -tag
        state[base + m] = Rv[m]
        state[base + M + m] = Wv[m]


@njit(cache=True, nogil=True, inline="always")
def restart(a: int, slot_start: np.ndarray, slot_count: np.ndarray, slots: np.ndarray,
            state: np.ndarray, base: int, M: int) -> None:
    """Every context of action a back to no data (the change detector fired for a)."""
    for h in range(slot_start[a], slot_start[a] + slot_count[a]):
        m = slots[h]
        state[base + m] = 0.0
        state[base + M + m] = 0.0


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def view(l0: int, a0: int, K: int, R: np.ndarray, k: float, tag: int, stamp: np.ndarray,
         Rv: np.ndarray, Wv: np.ndarray, state: np.ndarray, base: int, M: int,
         out: np.ndarray) -> None:
    """out[a0 + j] for j < K: the conditioned estimates of actions a0 + j at a site whose
    clean slots start at l0, from their own estimates R[a0 + j] (`_Conditioned.view`)."""
    for j in range(K):
        Rc, Wc = get(l0 + j, tag, stamp, Rv, Wv, state, base, M)
        out[a0 + j] = combine(R[a0 + j], Rc, Wc, k)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _estimates_at(site: int, tag: int, val: tuple, out: np.ndarray) -> bool:
    """out[a] for the actions a of the site's primitive: their conditioned (clean)
    estimates there, from their own estimates after step a (the scratch's if the episode
    learned the primitive, else the block's); whether it did."""
    (c_prim, c_first, c_k, _stv, _vR, _vC), slots, learned, block, acts = val
    c_st, c_R, c_W, c_state, cb, c_M = slots
    st_e, sRv, _sqv = learned
    f8, f4, cp, blk, sR, _sq = block
    first_act, n_act = acts[0], acts[1]
    e = c_prim[site]
    a0, K = first_act[e], n_act[e]
    own = st_e[e] == tag                 # learned in this episode: in the scratch
    for a in range(a0, a0 + K):
        out[a] = sRv[a] if own else ld(f8, f4, cp, blk + sR[a])
    view(c_first[site], a0, K, out, c_k, tag, c_st, c_R, c_W, c_state, cb, c_M, out)
    return own


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def site_value(site: int, tag: int, val: tuple, rho: float, greedy: bool, tmpR: np.ndarray,
               tmpq: np.ndarray, ident: np.ndarray) -> None:
    """c_vR[site], c_vC[site]: the site's primitive task valued there after steps a and b
    (conditioned estimates, clean; q-weighted, or of the least J when greedy), once per
    episode (`Learner`'s `_Conditioned.values`)."""
    (c_prim, _first, _k, c_stv, c_vR, c_vC), _slots, learned, block, acts = val
    first_act, n_act, cost = acts
    if c_stv[site] == tag:
        return
    c_stv[site] = tag
    e = c_prim[site]
    own = _estimates_at(site, tag, val, tmpR)
    sqv = learned[2]
    f8, f4, cp, blk, _sR, sq = block
    for a in range(first_act[e], first_act[e] + n_act[e]):
        tmpq[a] = sqv[a] if own else ld(f8, f4, cp, blk + sq[a])
    c_vR[site], c_vC[site] = estimate(tmpR, tmpq, 0, ident, ident, e, first_act, n_act, cost,
                                      rho, greedy)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def sites_J(node: int, k: int, L: int, tag: int, c_site: np.ndarray, val: tuple, rho: float,
            greedy: bool, null_J: float, tmpR: np.ndarray, tmpq: np.ndarray,
            ident: np.ndarray) -> float:
    """J of production k of a context node valued by its L terminals at their sites
    (`Learner`'s `_sites_cost`)."""
    if L == 0:
        return null_J
    c_vR, c_vC = val[0][4], val[0][5]
    site = c_site[node, k, 0]
    site_value(site, tag, val, rho, greedy, tmpR, tmpq, ident)
    Rp, Cp = c_vR[site], c_vC[site]
    for j in range(1, L):
        site = c_site[node, k, j]
        site_value(site, tag, val, rho, greedy, tmpR, tmpq, ident)
        Rp = Rp * c_vR[site]
        Cp = Cp + c_vC[site]
    return (1.0 - Rp) + rho * Cp


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def sample_site(site: int, z: np.uint64, gg: np.uint64, tag: int, smp: tuple, rho: float
                ) -> np.uint64:
    """Thompson's sample at a site with conditioned estimates (once per episode): each
    action's theta (`_jit_slots.sample`, once per primitive), then its clean context's reliability
    from Beta(k*t + Wc*Rc, k*(1 - t) + Wc*(1 - Rc)), t = theta kept inside (0, 1)
    (`ContextEstimates.draw`); the action of least sampled J there (the first on a tie),
    whose reliability and cost are the site's values under the sample."""
    (c_prim, c_first, c_k, c_sts, c_tbest, c_tR, c_tC, c_state, cb, c_M), thompson, block, \
        acts = smp
    st_t, theta, tbest, tR, tC = thompson
    f8, f4, cp, blk, sR, sW = block
    first_act, n_act, cost = acts
    if c_sts[site] == tag:
        return z
    c_sts[site] = tag
    e = c_prim[site]
    z = sample(z, gg, e, tag, st_t, theta, tbest, tR, tC, f8, f4, cp, blk, sR, sW, first_act,
               n_act, cost, rho)
    a0, K = first_act[e], n_act[e]
    l0 = c_first[site]
    best, low, bR = a0, 0.0, 0.0
    for a in range(a0, a0 + K):
        m = l0 + (a - a0)
        Rc, Wc = c_state[cb + m], c_state[cb + c_M + m]    # the episode has not learned yet
        t = min(max(theta[a], _EDGE), 1.0 - _EDGE)
        z, ts = beta_any(z, gg, c_k * t + Wc * Rc, c_k * (1.0 - t) + Wc * (1.0 - Rc))
        Ja = (1.0 - ts) + rho * cost[a]
        if a == a0 or Ja < low:
            best, low, bR = a, Ja, ts
    c_tbest[site] = best
    c_tR[site], c_tC[site] = bR, cost[best]
    return z


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def sampled_J(node: int, k: int, L: int, z: np.uint64, gg: np.uint64, tag: int,
              c_site: np.ndarray, smp: tuple, rho: float, null_J: float
              ) -> tuple[np.uint64, float]:
    """J of production k of a context node by its own terminals' sampled site values."""
    if L == 0:
        return z, null_J
    c_tR, c_tC = smp[0][5], smp[0][6]
    Rp, Cp = 1.0, 0.0
    for j in range(L):
        site = c_site[node, k, j]
        z = sample_site(site, z, gg, tag, smp, rho)
        Rp = Rp * c_tR[site]
        Cp = Cp + c_tC[site]
    return z, (1.0 - Rp) + rho * Cp


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def sample_J(node: int, k: int, L: int, c_site: np.ndarray, c_tR: np.ndarray,
             c_tC: np.ndarray, rho: float, null_J: float) -> float:
    """J of production k of a context node by its own terminals' sampled site values (every
    site sampled already)."""
    if L == 0:
        return null_J
    Rp, Cp = 1.0, 0.0
    for j in range(L):
        site = c_site[node, k, j]
        Rp = Rp * c_tR[site]
        Cp = Cp + c_tC[site]
    return (1.0 - Rp) + rho * Cp


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def target_site(site: int, tag: int, val: tuple, plan: tuple, rho: float, tmpR: np.ndarray
                ) -> None:
    """A site's values for the targets (`targets`): its action of least J under the
    conditioned estimates after step a (the first on a tie), that estimate and its cost."""
    c_prim = val[0][0]
    first_act, n_act, cost = val[4]
    p_st, p_vR, p_vC = plan
    if p_st[site] == tag:
        return
    p_st[site] = tag
    e = c_prim[site]
    a0, K = first_act[e], n_act[e]
    _estimates_at(site, tag, val, tmpR)
    best = a0
    low = (1.0 - tmpR[a0]) + rho * cost[a0]
    for a in range(a0 + 1, a0 + K):
        Ja = (1.0 - tmpR[a]) + rho * cost[a]
        if Ja < low:
            best, low = a, Ja
    p_vR[site], p_vC[site] = tmpR[best], cost[best]


@njit(cache=True, nogil=True, error_model="numpy")
def targets(tag: int, by_task: bool, limit: int, start: int, grammar: tuple, c_grammar: tuple,
            c_order: tuple, c_site: np.ndarray, c_next: np.ndarray, c_start: int,
            c_sites: np.ndarray, val: tuple, plan: tuple, walk: tuple, hulls: tuple,
            rho: float, null_J: float, seen: np.ndarray, tmpR: np.ndarray) -> int:
    """Where the task the estimates make best runs each subset and primitive, for a
    sampling scheme's steps b and c with conditioned estimates (`Learner`'s `_Targets`):
    each site valued by its action of least J under the estimates after step a, the walk
    from the start symbol choosing at each node the production of least J (its own
    terminals, or the best whole task through it with these values' hulls; the first on a
    tie), up to the derivation limit: each step's node and production (w_node, w_k), the
    step each nonterminal is first met (t_first, stamped by t_st) and the site each
    primitive first runs at (t_site, stamped by ts_st). TARGET_DONE, or TARGET_HULLS or
    TARGET_GROW when the scratch is too small."""
    n_terms, terms, nxt, first_prod, n_alt = grammar
    _, p_vR, p_vC = plan
    w_node, w_k, t_st, t_first, ts_st, t_site = walk
    hR, hC, hN, cR, cC = hulls
    if by_task:
        for u in range(c_sites.size):
            target_site(c_sites[u], tag, val, plan, rho, tmpR)
        if not build(p_vR, p_vC, c_grammar, c_order, hR, hC, hN, cR, cC):
            return TARGET_HULLS
    x, node, n_w = start, c_start, 0
    R_pre, C_pre, emp = 1.0, 0.0, True
    while x >= 0 and n_w < limit:
        if n_w >= w_node.size:
            return TARGET_GROW
        if t_st[x] != tag:
            t_st[x] = tag
            t_first[x] = n_w
        K = n_alt[x]
        k = 0
        if K > 1:
            if by_task:
                alternatives(node, R_pre, C_pre, emp, p_vR, p_vC, c_grammar, c_order[4], hR,
                             hC, hN, rho, null_J, seen)
            else:
                for kk in range(K):
                    L = n_terms[first_prod[x] + kk]
                    if L == 0:
                        seen[kk] = null_J
                        continue
                    Rp, Cp = 1.0, 0.0
                    for j in range(L):
                        site = c_site[node, kk, j]
                        target_site(site, tag, val, plan, rho, tmpR)
                        Rp = Rp * p_vR[site]
                        Cp = Cp + p_vC[site]
                    seen[kk] = (1.0 - Rp) + rho * Cp
            for kk in range(1, K):
                if seen[kk] < seen[k]:
                    k = kk
        w_node[n_w], w_k[n_w] = node, k
        n_w += 1
        i = first_prod[x] + k
        for j in range(n_terms[i]):
            site = c_site[node, k, j]
            e = terms[i, j]
            if ts_st[e] != tag:
                ts_st[e] = tag
                t_site[e] = site
            if by_task:
                R_pre = R_pre * p_vR[site]
                C_pre = C_pre + p_vC[site]
                emp = False
        node = c_next[node, k]
        x = nxt[i]
    return TARGET_DONE


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def walked(n: int, w_node: np.ndarray, w_k: np.ndarray, c_site: np.ndarray, c_grammar: tuple,
           vR: np.ndarray, vC: np.ndarray) -> tuple[float, float, bool]:
    """R (product, in order), C (sum) of the terminals of the first n steps of the
    targets' walk, valued by vR, vC (their sites), and whether there are none."""
    g_n_terms, g_first = c_grammar[0], c_grammar[3]
    R, C, empty = 1.0, 0.0, True
    for u in range(n):
        node, k = w_node[u], w_k[u]
        for j in range(g_n_terms[g_first[node] + k]):
            site = c_site[node, k, j]
            R = R * vR[site]
            C = C + vC[site]
            empty = False
    return R, C, empty
