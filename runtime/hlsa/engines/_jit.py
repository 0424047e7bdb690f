"""The compiled engine's kernel: one replica's whole episode at a time, in machine code.

Imported only when a run asks for the compiled engine (it needs numba, the
`compiled` extra). Each replica runs the reference learner's semantics
literally (docs/runtime.md, step 4), for every scheme, valuation and option:
its task is derived and executed with its own random stream (`_jit_rng`;
a context-free command's leftmost, with a stack: `_jit_stack`), then, in
execution order, every reliability update (a), with the change detector's;
every execution of a multi-action primitive updates q by the scheme (b);
every use of a conflicting nonterminal updates p by the scheme, valued by its
own terminals (for a context-free command they lie apart in the task: each
execution is logged with its production's position) or by the best whole task
through it (c, with the hulls of `_jit_hulls`; a context-free command's, of
its derivation trees beside its stack, `_jit_trees`); then the detector's
restarts. The arithmetic is
the reference's, operation for operation, so a replica's trace replayed
through `Learner` gives the same bits.

The learning state is the engine's blocks (`_blocks`): one per replica and
believed state, read flat. A replica's episode reads the blocks only while
it derives, executes and learns, into per-chunk scratch (float64); then it
writes back what it learned (rounded to float32 in a compact state) and the
counters. Until then nothing of the state has changed, so a replica whose
derivation or hulls outgrow the scratch is simply run again (its stream is
stored back only at the end) once the caller has grown it. The kernel also
keeps what the listeners of a run need (the metrics' argmax masks and
off-optimum counts, the count of replicas at the optimum, the preference
for the optimal task, the recorder's sums of changes and estimated J), so a
recorded run costs a few operations more per change, never a pass over the
machine. `run_chunks` runs a list of chunks of replicas (each with its own
scratch), one after the other, without the GIL: the engine calls it from
several threads at once.

Precision: the block buffer is passed as four views (float64, float32,
int64, int32), two of them empty, and `compact` says which are used, so both
precisions run the same compiled code.

Variants: the options' last three flags, `conditioned`, `context_free` and
`general`, are True or None, and `run_chunks` passes them to `run_replicas`
as arguments of their own (`cond`, `cf`, `general`). A variant is a
signature, which numba compiles apart: all None is the plain variant,
`general` True the general one, `general` and `cf` True the context-free
one, `general` and `cond` True the conditioned one (conditioned estimates,
`_jit_contexts`: a regular command). The large branches of what the plain
variant lacks (sampling, whole-task hulls, the detector's statistics) are
guarded by `general is not None`, those of the stack and the trees' hulls by
`cf is not None`, those of the contexts by `cond is not None`, which numba
prunes before it types the kernel when the argument's type is None (only
then: a test `cf is None` is typed in every variant); the plain variant
compiles in a quarter of the context-free one's time, the general one in
half. The small ones (the compact state, dependent outcomes) LLVM folds away
after the flags are set to False. The
plain kernel has half the machine code, and takes a third less time per
episode. Each replica's loop also prefetches
the next replica's block (`_jit_prefetch`): the blocks lie too far apart for
the hardware to guess.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._jit_contexts import (
    TARGET_DONE,
    TARGET_GROW,
    combine,
    get,
    learn,
    put,
    restart,
    sample_J,
    sample_site,
    sampled_J,
    site_value,
    sites_J,
    targets,
    view,
    walked,
)
from ._jit_groups import LRI, SCHEME_CODES, THOMPSON, estimator_update, lri_update, tie
from ._jit_hulls import alternatives, build
from ._jit_prefetch import prefetch
from ._jit_rng import seed_streams, uniform
from ._jit_slots import block_estimate as _block_estimate
from ._jit_slots import estimate as _estimate
from ._jit_slots import iadd as _iadd
from ._jit_slots import ild as _ild
from ._jit_slots import ld as _ld
from ._jit_slots import sample as _sample
from ._jit_slots import st as _st
from ._jit_stack import apart, begin, expand, pop, realized
from ._jit_stamps import align
from ._jit_trees import tree_alternatives, tree_build, tree_enter, tree_fold

__all__ = ["DONE", "GROW", "HULLS", "LIMIT", "OVERFLOW", "SCHEME_CODES", "run_chunks",
           "seed_streams"]

align()        # before numba loads a cached kernel: a change to any kernel file counts

#: what `run_replicas` says in status[0]: done; the derivation scratch is too small for
#: replica status[1]; its hulls need more points; its derivation is longer than the limit;
#: a compact counter would overflow
DONE, GROW, HULLS, LIMIT, OVERFLOW = 0, 1, 2, 3, 4

# -- estimates (reading the block: `_jit_slots`) -----------------------------------------


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _production_J(i: int, n_terms: np.ndarray, terms: np.ndarray, vR: np.ndarray,
                  vC: np.ndarray, rho: float, null_J: float) -> float:
    """J of production i valued by its own terminals, from primitive values vR, vC."""
    L = n_terms[i]
    if L == 0:
        return null_J
    e = terms[i, 0]
    Rp, Cp = vR[e], vC[e]
    for j in range(1, L):
        e = terms[i, j]
        Rp = Rp * vR[e]
        Cp = Cp + vC[e]
    return (1.0 - Rp) + rho * Cp


# -- the listeners --------------------------------------------------------------------------


@njit(cache=True, nogil=True, inline="always")
def _mask(v: np.ndarray, i0: int, K: int, top_bit: int) -> np.uint64:
    """Bit k set where v[i0 + k] is the group's maximum (ties: all)."""
    hi = v[i0]
    for k in range(1, K):
        if v[i0 + k] > hi:
            hi = v[i0 + k]
    m = np.uint64(0)
    for k in range(K):
        if v[i0 + k] == hi:
            m |= np.uint64(1) << np.uint64(min(k, top_bit))
    return m


# -- one replica's episode ----------------------------------------------------------------


@njit(cache=True, nogil=True, error_model="numpy", _nrt=False)
def run_replicas(c, lo, hi, status, tables, slots, opts, variants, blocks, det, sim, streams,
                 scratch, hulls, listen, sums, contexts, tag0, general, cf, cond):
    """Run one episode for replicas lo..hi-1 with chunk c's scratch (module docstring).

    status[0] says how it ended (DONE, or GROW, HULLS, LIMIT, OVERFLOW for replica
    status[1], which has not learned: it runs again, from its stream as it was, once the
    caller has grown the scratch), status[1] the replica it stopped at. The arguments
    come in tuples (see `compiled.CompiledEngine`)."""
    (n_terms, terms, nxt, prod_nt, first_prod, n_alt, first_act, n_act, act_prim, cost,
     start, rho, null_J, S, B, n_syms, pushed) = tables
    sq, sR, sW, sx, ss, sWq, sp, su, sWp = slots
    (f_R, f_q, f_p, abort, greedy, limit, scheme, step, resolution, by_task, cp, detect,
     ph_delta, ph_threshold, ph_error, ph_scaled, explore, two, leader, challenges, _cond,
     _cf, _general) = opts
    (rew, bound, val_start, val_count, valuing, prior, confidence, q0, p0, order,
     used, trees) = variants
    f8, f4, i8, i4 = blocks
    (belief, true, rel, measure, run_J, measuring, dependent, has_rule, rule_row, rule_out,
     rule_act, rule_val, row_of) = sim
    rs, gam = streams
    (d_i_, x_e_, x_a_, x_o_, n_out_, st_e_, st_x_, st_v_, st_l_, st_t_, st_d_, R_, W_, q_,
     Wq_, p_, Wp_, oq_, op_, lama_, lamp_, vR_, vC_, th_, tb_, tR_, tC_, seen_,
     dS_, fired_, dep_, depok_, extra_, tmpR_, tmpq_, ident, stk_, stk_own_, x_k_, cf_ok_,
     cf_C_, cf_n_) = scratch
    hR_, hC_, hN_, cR_, cC_, eR_, eC_, eN_, eE_, tcR_, tcC_, gR_, gC_ = hulls
    (do_metrics, amax, NG, bad, opt_mask, g_of_x, g_of_e, top_bit, path_len, path_g,
     path_need, do_p, do_q, do_J, p_col, q_col, J_col, hold_start, hold_count, hold, Jv,
     nJ) = listen
    p_d_, p_d2_, q_d_, q_d2_, J_d_, J_d2_, stamp_J_, at_d_, pref_ = sums
    # conditioned estimates (_jit_contexts): the context graph, the slots, their scratch
    ((c_next, c_site, c_start, c_first, c_prim, c_half, c_M, c_k, c_slot_start, c_slot_count,
      c_slots, c_sites, c_grammar, c_order), c_state,
     (c_node_, c_xsite_, c_R_, c_W_, c_st_, c_lam_, c_stl_, c_vR_, c_vC_, c_stv_, c_sts_,
      c_tbest_, c_tR_, c_tC_, p_st_, p_vR_, p_vC_, w_node_, w_k_, t_st_, t_first_, ts_st_,
      t_site_)) = contexts
    c_node, c_xsite, c_R, c_W, c_st = c_node_[c], c_xsite_[c], c_R_[c], c_W_[c], c_st_[c]
    c_lam, c_stl, c_vR, c_vC, c_stv = c_lam_[c], c_stl_[c], c_vR_[c], c_vC_[c], c_stv_[c]
    # Thompson's sample of the sites; the targets of its p and q (`_jit_contexts.targets`)
    c_sts, c_tbest, c_tR, c_tC = c_sts_[c], c_tbest_[c], c_tR_[c], c_tC_[c]
    p_st, p_vR, p_vC, w_node, w_k = p_st_[c], p_vR_[c], p_vC_[c], w_node_[c], w_k_[c]
    t_st, t_first, ts_st, t_site = t_st_[c], t_first_[c], ts_st_[c], t_site_[c]
    c_empty = c_order[4]
    # chunk c's rows of the scratch
    d_i, x_e, x_a, x_o, n_out = d_i_[c], x_e_[c], x_a_[c], x_o_[c], n_out_[c]
    st_e, st_x, st_v, st_l = st_e_[c], st_x_[c], st_v_[c], st_l_[c]
    st_t, st_d = st_t_[c], st_d_[c]
    sRv, sWv, sqv, sWqv, spv, sWpv = R_[c], W_[c], q_[c], Wq_[c], p_[c], Wp_[c]
    oq, op, lam_a, lam_p, vR, vC = oq_[c], op_[c], lama_[c], lamp_[c], vR_[c], vC_[c]
    theta, tbest, tR, tC = th_[c], tb_[c], tR_[c], tC_[c]
    seen, dS, fired = seen_[c], dS_[c], fired_[c]
    dep, depok, extra, tmpR, tmpq = dep_[c], depok_[c], extra_[c], tmpR_[c], tmpq_[c]
    hR, hC, hN, cR, cC = hR_[c], hC_[c], hN_[c], cR_[c], cC_[c]
    stk, stk_own, x_k, cf_ok, cf_C, cf_n = (stk_[c], stk_own_[c], x_k_[c], cf_ok_[c], cf_C_[c],
                                            cf_n_[c])
    # a context-free command's hulls of derivation trees (_jit_trees)
    syms = (n_syms, pushed)
    t_nt = (hR, hC, hN, trees[4])
    t_tr = (eR_[c], eC_[c], eN_[c], eE_[c], tcR_[c], tcC_[c], gR_[c], gC_[c])
    t_order = (trees[0], trees[1], trees[2], trees[3])
    p_d, p_d2, q_d, q_d2, J_d, J_d2 = p_d_[c], p_d2_[c], q_d_[c], q_d2_[c], J_d_[c], J_d2_[c]
    stamp_J, at_d, pref = stamp_J_[c], at_d_[c], pref_[c]
    grammar = (n_terms, terms, nxt, first_prod, n_alt)
    empty = order[4]
    A, E = sq.size, sWq.size
    cap_d, cap_x = d_i.size, x_e.size
    sampling = scheme == THOMPSON
    context_free = cf is not None
    if not general:      # None: numba compiles this variant apart, without these features
        # (what `general is not None` guards below is pruned before typing)
        sampling, by_task, cp, detect, dependent = False, False, False, False, False
        explore, two = 0.0, False
    line = 16 if cp else 8                       # slots per cache line
    for r in range(lo, hi):
        if r + 1 < hi:                           # the next replica's block, while this runs
            nb = (r + 1) * S + belief[r + 1]
            for k in range(0, B + line, line):
                if cp:
                    prefetch(f4, min(nb * B + k, f4.size - 1))
                else:
                    prefetch(f8, min(nb * B + k, f8.size - 1))
        s = belief[r]
        ts = true[r]
        z = rs[r]
        gg = gam[r]
        blk = (r * S + s) * B
        tag = tag0 + r
        cb = (r * S + s) * 2 * c_M               # the replica's context slots
        node = c_start
        c_smp = ((c_prim, c_first, c_k, c_sts, c_tbest, c_tR, c_tC, c_state, cb, c_M),
                 (st_t, theta, tbest, tR, tC), (f8, f4, cp, blk, sR, sW),
                 (first_act, n_act, cost))
        # -- the derivation and the executions: they read the block only ----------------
        if dependent:
            for k in range(dep.size):
                dep[k] = 0
                depok[k] = 0
        # the hulls under this episode's sample (top-two: the leader's, or a challenger's;
        # with conditioned estimates, every site's sample and hulls over the context graph)
        if general is not None and sampling and (by_task or two):
            if cond is not None:
                for u_ in range(c_sites.size):
                    z = sample_site(c_sites[u_], z, gg, tag, c_smp, rho)
            else:
                for u_ in range(used.size):
                    z = _sample(z, gg, used[u_], tag, st_t, theta, tbest, tR, tC, f8, f4, cp,
                                blk, sR, sW, first_act, n_act, cost, rho)
            built = False
            if cf is None and two:       # (top-two runs regular commands only)
                z, u = uniform(z, gg)
                if u >= leader:          # a challenger: the first sample whose best task differs
                    if by_task and not _build_sample(cond, tR, tC, grammar, order, c_tR,
                                                     c_tC, c_grammar, c_order, hR, hC, hN, cR,
                                                     cC):
                        status[0] = HULLS
                        status[1] = r
                        return
                    plan = (start, limit, by_task, explore, grammar, (first_act, n_act),
                            (tbest, tR, tC), (i8, i4, cp, blk, su, sx), (empty, hR, hC, hN),
                            rho, null_J, seen,
                            (c_start, c_next, c_site, c_tbest, c_tR, c_tC, c_grammar, c_empty))
                    code, n_d, n_a = _plan(True, d_i, x_a, 0, 0, plan, cond)
                    if code == 2:
                        status[0] = GROW
                        status[1] = r
                        return
                    # the last sample drawn is kept: a challenger's, or, when none
                    # differs, one whose best task is the leader's, which makes every
                    # choice of the episode as the leader's would (the samples themselves
                    # teach nothing: Thompson's updates follow the estimates)
                    for _ in range(challenges):
                        for u_ in range(used.size):
                            st_t[used[u_]] = 0
                        if cond is not None:
                            for u_ in range(c_sites.size):
                                c_sts[c_sites[u_]] = 0
                            for u_ in range(c_sites.size):
                                z = sample_site(c_sites[u_], z, gg, tag, c_smp, rho)
                        else:
                            for u_ in range(used.size):
                                z = _sample(z, gg, used[u_], tag, st_t, theta, tbest, tR, tC,
                                            f8, f4, cp, blk, sR, sW, first_act, n_act, cost,
                                            rho)
                        if by_task and not _build_sample(cond, tR, tC, grammar, order, c_tR,
                                                         c_tC, c_grammar, c_order, hR, hC, hN,
                                                         cR, cC):
                            status[0] = HULLS
                            status[1] = r
                            return
                        if _plan(False, d_i, x_a, n_d, n_a, plan, cond)[0] == 1:
                            break
                    built = by_task              # the kept sample's hulls are built
            if by_task and not built:
                if cf is not None and context_free:
                    built = tree_build(tR, tC, t_order, syms, t_nt, t_tr, first_prod, n_alt)
                else:
                    built = _build_sample(cond, tR, tC, grammar, order, c_tR, c_tC,
                                          c_grammar, c_order, hR, hC, hN, cR, cC)
                if not built:
                    status[0] = HULLS
                    status[1] = r
                    return
        R_pre, C_pre, emp = 1.0, 0.0, True
        nd, nx = 0, 0
        alive = True
        run_R, run_C, ran = 1.0, 0.0, False
        x = start
        grow = False
        # leftmost, with a stack (_jit_stack)
        if cf is not None and context_free:
            top = begin(stk, stk_own, x)
            trees_now = sampling and by_task     # Thompson's sample valued by whole tasks
            if trees_now:
                tree_enter(x, t_nt, t_tr)
            x = -1                               # (the regular chain below does nothing)
            while top > 0:
                sym, own, top = pop(stk, stk_own, top)
                if sym >= 0:                     # a primitive task: run it now
                    if trees_now:
                        R_pre = R_pre * tR[sym]
                        C_pre = C_pre + tC[sym]
                        emp = False
                    n0 = nx
                    z, nx, alive, run_R, run_C, ran, room = _execute(
                        sym, z, gg, tag, nx, cap_x, alive, run_R, run_C, ran, ts,
                        (sampling, measuring, dependent, abort, explore),
                        (rel, measure, dep, depok, has_rule, rule_row, rule_out, rule_act,
                         rule_val, row_of),
                        (st_t, theta, tbest, tR, tC), (f8, f4, cp, blk, sR, sW, sq, i8, i4, sx),
                        (x_e, x_a, x_o), first_act, n_act, cost, rho)
                    if not room:
                        grow = True
                        break
                    if nx > n0:
                        x_k[n0] = own
                    continue
                if nd >= limit:
                    status[0] = LIMIT
                    status[1] = r
                    return
                if nd >= cap_d:
                    grow = True
                    break
                k_f = -1                        # forced exploration (Thompson)
                if general is not None and sampling and explore > 0.0 and n_alt[~sym] > 1:
                    k_f = _forced(i8, i4, cp, blk, su, first_prod[~sym], n_alt[~sym], explore)
                if k_f >= 0:
                    i = first_prod[~sym] + k_f
                    if trees_now and not tree_fold(i, top, tR, tC, syms, t_nt, t_tr):
                        status[0] = HULLS
                        status[1] = r
                        return
                elif trees_now:
                    i = first_prod[~sym]
                    if n_alt[~sym] > 1:
                        if not tree_alternatives(~sym, top, R_pre, C_pre, emp, tR, tC,
                                                 first_prod, n_alt, syms, t_nt, t_tr, rho,
                                                 null_J, seen):
                            status[0] = HULLS
                            status[1] = r
                            return
                        best = 0
                        for k in range(1, n_alt[~sym]):
                            if seen[k] < seen[best]:
                                best = k
                        i += best
                    if not tree_fold(i, top, tR, tC, syms, t_nt, t_tr):
                        status[0] = HULLS
                        status[1] = r
                        return
                else:
                    z, i = _choose(~sym, z, gg, tag, sampling, n_alt, first_prod, n_terms,
                                   terms, st_t, theta, tbest, tR, tC, f8, f4, cp, blk, sR, sW,
                                   sp, first_act, n_act, cost, rho, null_J, seen)
                d_i[nd] = i
                top = expand(stk, stk_own, top, pushed, n_syms, i, nd)
                nd += 1
        while x >= 0:
            if nd >= limit:
                status[0] = LIMIT
                status[1] = r
                return
            if nd >= cap_d:
                grow = True
                break
            K = n_alt[x]
            i = first_prod[x]
            k_f = -1                            # forced exploration (Thompson)
            if general is not None and sampling and explore > 0.0 and K > 1:
                k_f = _forced(i8, i4, cp, blk, su, i, K, explore)
            if k_f >= 0:
                i += k_f
            elif K > 1:
                if general is not None and sampling:
                    if cond is not None and by_task:
                        alternatives(node, R_pre, C_pre, emp, c_tR, c_tC, c_grammar, c_empty,
                                     hR, hC, hN, rho, null_J, seen)
                    elif cond is not None:
                        for k in range(K):
                            z, seen[k] = sampled_J(node, k, n_terms[i + k], z, gg, tag,
                                                   c_site, c_smp, rho, null_J)
                    elif by_task:
                        alternatives(x, R_pre, C_pre, emp, tR, tC, grammar, empty, hR, hC, hN,
                                     rho, null_J, seen)
                    else:
                        for k in range(K):
                            ii = i + k
                            for j in range(n_terms[ii]):
                                z = _sample(z, gg, terms[ii, j], tag, st_t, theta, tbest, tR,
                                            tC, f8, f4, cp, blk, sR, sW, first_act, n_act,
                                            cost, rho)
                            seen[k] = _production_J(ii, n_terms, terms, tR, tC, rho, null_J)
                    best = 0
                    for k in range(1, K):
                        if seen[k] < seen[best]:
                            best = k
                    i += best
                else:
                    z, u = uniform(z, gg)
                    cum = _ld(f8, f4, cp, blk + sp[i])
                    k = 0
                    while k < K - 1 and u >= cum:
                        k += 1
                        cum = cum + _ld(f8, f4, cp, blk + sp[i + k])
                    i += k
            d_i[nd] = i
            if cond is not None:
                c_node[nd] = node
            nd += 1
            for j in range(n_terms[i]):
                e = terms[i, j]
                site = -1                    # where it runs (conditioned estimates)
                if cond is not None:
                    site = c_site[node, i - first_prod[x], j]
                if general is not None and sampling and by_task:
                    if cond is not None:
                        R_pre = R_pre * c_tR[site]
                        C_pre = C_pre + c_tC[site]
                    else:
                        R_pre = R_pre * tR[e]
                        C_pre = C_pre + tC[e]
                    emp = False
                a0, KA = first_act[e], n_act[e]
                if not alive:
                    if measuring:            # what it would have cost on average, under q
                        Re, Ce = 0.0, 0.0
                        for a in range(a0, a0 + KA):
                            qa = _ld(f8, f4, cp, blk + sq[a])
                            Re += qa * _truth(a, ts, measure, dependent, depok, has_rule,
                                              rule_row, rule_out, rule_act, rule_val)
                            Ce += qa * cost[a]
                        if dependent and row_of[e] >= 0:
                            depok[row_of[e]] = 1
                        run_R *= Re
                        run_C += Ce
                        ran = True
                    continue
                if nx >= cap_x:
                    grow = True
                    break
                a = a0
                if KA > 1:
                    k_f = -1
                    if general is not None and sampling and explore > 0.0:
                        k_f = _forced(i8, i4, cp, blk, sx, a0, KA, explore)
                    if k_f >= 0:
                        a += k_f
                    elif cond is not None and sampling:
                        z = sample_site(site, z, gg, tag, c_smp, rho)
                        a = c_tbest[site]
                    elif general is not None and sampling:
                        z = _sample(z, gg, e, tag, st_t, theta, tbest, tR, tC, f8, f4, cp, blk,
                                    sR, sW, first_act, n_act, cost, rho)
                        a = tbest[e]
                    else:
                        z, u = uniform(z, gg)
                        cum = _ld(f8, f4, cp, blk + sq[a0])
                        k = 0
                        while k < KA - 1 and u >= cum:
                            k += 1
                            cum = cum + _ld(f8, f4, cp, blk + sq[a0 + k])
                        a += k
                if dependent:
                    ra = _truth(a, ts, rel, dependent, dep, has_rule, rule_row, rule_out,
                                rule_act, rule_val)
                else:
                    ra = rel[ts, a]
                z, u = uniform(z, gg)
                o = u < ra
                if dependent and row_of[e] >= 0:
                    dep[row_of[e]] = 1 if o else 2
                x_e[nx], x_a[nx], x_o[nx] = e, a, o
                if cond is not None:
                    c_xsite[nx] = site
                nx += 1
                if measuring:
                    run_R *= _truth(a, ts, measure, dependent, depok, has_rule, rule_row,
                                    rule_out, rule_act, rule_val)
                    if dependent and row_of[e] >= 0:
                        depok[row_of[e]] = 1
                    run_C += cost[a]
                    ran = True
                if abort and not o:
                    alive = False
            if grow:
                break
            if cond is not None:
                node = c_next[node, i - first_prod[x]]
            x = nxt[i]
        if grow:
            status[0] = GROW
            status[1] = r
            return
        n_out[0], n_out[1] = nd, nx
        if measuring:
            run_J[r] = (1.0 - run_R) + rho * run_C if ran else null_J
        # -- load what the episode learns from into the scratch ------------------------
        for k in range(nx):
            e = x_e[k]
            if st_e[e] != tag:
                st_e[e] = tag
                sWqv[e] = _ld(f8, f4, cp, blk + sWq[e])
                for a in range(first_act[e], first_act[e] + n_act[e]):
                    sRv[a] = _ld(f8, f4, cp, blk + sR[a])
                    sWv[a] = _ld(f8, f4, cp, blk + sW[a])
                    sqv[a] = _ld(f8, f4, cp, blk + sq[a])
                    oq[a] = sqv[a]
            if general is not None and detect:
                a = x_a[k]
                if st_d[a] != tag:
                    st_d[a] = tag
                    base = ((r * S + s) * A + a) * 7
                    for m in range(7):
                        dS[a, m] = det[base + m]
        # -- a: every execution's reliability update, in execution order ----------------
        n_fired = 0
        clean = True                        # every action before this one succeeded
        for k in range(nx):
            a = x_a[k]
            o_ = 1.0 if x_o[k] else 0.0
            m = 0                           # its context's slot (conditioned estimates)
            if cond is not None:
                site = c_xsite[k]
                m = c_first[site] + (a - first_act[x_e[k]]) + (0 if clean else c_half)
                get(m, tag, c_st, c_R, c_W, c_state, cb, c_M)
                clean = clean and x_o[k]
            watched = o_                    # what the detector sees: the outcome, or
            if general is not None and detect and ph_error:
                # its prediction error, before learning from it (by the estimate that
                # predicted it, and that estimate's weight)
                if cond is not None:
                    watched = o_ - combine(sRv[a], c_R[m], c_W[m], c_k)
                    n_ = c_W[m] + c_k
                else:
                    watched = o_ - sRv[a]
                    n_ = sWv[a]
                if ph_scaled:
                    watched = watched * np.sqrt(n_ / (n_ + 1.0))
            W = f_R * sWv[a] + 1.0
            sWv[a] = W
            sRv[a] += (o_ - sRv[a]) / W
            if cond is not None:
                learn(m, o_, f_R, c_R, c_W)
            if general is not None and detect and \
                    _page_hinkley(dS, a, watched, ph_delta, ph_threshold, ph_error):
                fired[n_fired] = a
                n_fired += 1
        # with conditioned estimates, a sampling scheme's p and q learn towards what the
        # estimates favour where the task they make best runs each subset and primitive
        c_val = ((c_prim, c_first, c_k, c_stv, c_vR, c_vC), (c_st, c_R, c_W, c_state, cb, c_M),
                 (st_e, sRv, sqv), (f8, f4, cp, blk, sR, sq), (first_act, n_act, cost))
        if cond is not None and sampling:
            code = targets(tag, by_task, limit, start, grammar, c_grammar, c_order, c_site,
                           c_next, c_start, c_sites, c_val, (p_st, p_vR, p_vC),
                            (w_node, w_k, t_st, t_first, ts_st, t_site), (hR, hC, hN, cR, cC),
                           rho, null_J, seen, tmpR)
            if code != TARGET_DONE:
                status[0] = GROW if code == TARGET_GROW else HULLS
                status[1] = r
                return
        # -- b: every execution of a multi-action primitive, by the scheme ---------------
        for k in range(nx):
            e = x_e[k]
            KA = n_act[e]
            if KA == 1:
                continue
            a0 = first_act[e]
            W = f_q * sWqv[e] + 1.0
            sWqv[e] = W
            if scheme == LRI:
                a = x_a[k]
                lri_update(sqv, a0, KA, a - a0, rew[a, 1 if x_o[k] else 0], step)
                continue
            if cond is not None:
                # towards the action of least J at the site where it ran (its conditioned
                # estimates there, clean), computed once per site
                site = c_xsite[k]
                if sampling and ts_st[e] == tag:     # where the best task runs e
                    site = t_site[e]
                l0 = c_first[site]
                if c_stl[site] != tag:
                    c_stl[site] = tag
                    view(l0, a0, KA, sRv, c_k, tag, c_st, c_R, c_W, c_state, cb, c_M, tmpR)
                    for kk in range(KA):
                        seen[kk] = (1.0 - tmpR[a0 + kk]) + rho * cost[a0 + kk]
                    tie(seen, KA, c_lam, l0)
                for kk in range(KA):
                    lam_a[a0 + kk] = c_lam[l0 + kk]
            elif st_l[e] != tag:
                st_l[e] = tag
                for kk in range(KA):
                    seen[kk] = (1.0 - sRv[a0 + kk]) + rho * cost[a0 + kk]
                tie(seen, KA, lam_a, a0)
            estimator_update(scheme, sqv, a0, KA, lam_a, W, step, resolution)
        # -- c: every use of a conflicting nonterminal, in derivation order ---------------
        whole = by_task and scheme != LRI
        # the hulls of the estimates after a and b
        # (with conditioned estimates: over the context graph, its sites valued there; a
        # sampling scheme's by their actions of least J)
        c_greedy = greedy or sampling
        if cond is not None and whole:
            for u_ in range(c_sites.size):
                site_value(c_sites[u_], tag, c_val, rho, c_greedy, tmpR, tmpq, ident)
            if not build(c_vR, c_vC, c_grammar, c_order, hR, hC, hN, cR, cC):
                status[0] = HULLS
                status[1] = r
                return
        elif general is not None and whole:
            for u_ in range(used.size):
                e = used[u_]
                _value(e, tag, st_e, st_v, vR, vC, sRv, sqv, f8, f4, cp, blk, sR, sq,
                       first_act, n_act, cost, rho, greedy, tmpR, tmpq, ident)
            if cf is not None and context_free:
                built = tree_build(vR, vC, t_order, syms, t_nt, t_tr, first_prod, n_alt)
            else:
                built = build(vR, vC, grammar, order, hR, hC, hN, cR, cC)
            if not built:
                status[0] = HULLS
                status[1] = r
                return
        R_pre, C_pre, emp = 1.0, 0.0, True
        walk = whole and context_free            # the derivation replayed with its trees
        if cf is not None and walk:
            w_top = begin(stk, stk_own, start)
            tree_enter(start, t_nt, t_tr)
        # the realised J of the whole task (lri valuing whole tasks)
        ok_all, cost_all = True, 0.0
        for k in range(nx):
            ok_all = ok_all and x_o[k]
            cost_all += cost[x_a[k]]
        J_task = null_J if _no_terminals(d_i, nd, n_terms) else \
            (1.0 - (1.0 if ok_all else 0.0)) + rho * cost_all
        # its productions' terminals lie apart
        if cf is not None and context_free and scheme == LRI:
            apart(nd, nx, x_k, x_o, x_a, cost, cf_ok, cf_C, cf_n)
        pos = 0
        for k in range(nd):
            i = d_i[k]
            xx = prod_nt[i]
            K = n_alt[xx]
            L = n_terms[i]
            # the primitive tasks above xx into the prefix, pop xx
            if cf is not None and walk:
                while True:
                    sym, own, w_top = pop(stk, stk_own, w_top)
                    if sym < 0:
                        break
                    R_pre = R_pre * vR[sym]
                    C_pre = C_pre + vC[sym]
                    emp = False
            if K > 1:
                i0 = first_prod[xx]
                if st_x[xx] != tag:
                    st_x[xx] = tag
                    sWpv[xx] = _ld(f8, f4, cp, blk + sWp[xx])
                    for ii in range(i0, i0 + K):
                        spv[ii] = _ld(f8, f4, cp, blk + sp[ii])
                        op[ii] = spv[ii]
                W = f_p * sWpv[xx] + 1.0
                sWpv[xx] = W
                if scheme == LRI:
                    if by_task:
                        J, valid = J_task, True
                    elif cf is not None and context_free:
                        J, valid = realized(k, L, cf_ok, cf_C, cf_n, rho, null_J)
                    else:
                        J, valid = _realized(L, pos, nx, x_o, x_a, cost, rho, null_J)
                    if valid:
                        beta_ = 1.0 - J / bound[xx]
                        if beta_ < 0.0:
                            beta_ = 0.0
                        lri_update(spv, i0, K, i - i0, beta_, step)
                else:
                    if cf is not None and walk:
                        if not tree_alternatives(xx, w_top, R_pre, C_pre, emp, vR, vC,
                                                 first_prod, n_alt, syms, t_nt, t_tr, rho,
                                                 null_J, seen):
                            status[0] = HULLS
                            status[1] = r
                            return
                        tie(seen, K, lam_p, i0)
                    elif cond is not None:
                        # where the derivation used xx (a sampling scheme: where the task the
                        # estimates make best does, after its terminals before)
                        at, Rq, Cq, eq = c_node[k], R_pre, C_pre, emp
                        if sampling and t_st[xx] == tag:
                            at = w_node[t_first[xx]]
                            Rq, Cq, eq = walked(t_first[xx], w_node, w_k, c_site, c_grammar,
                                                c_vR, c_vC)
                        if whole:
                            alternatives(at, Rq, Cq, eq, c_vR, c_vC, c_grammar, c_empty, hR, hC,
                                         hN, rho, null_J, seen)
                        else:   # each production by its own terminals where they would run
                            for kk in range(K):
                                seen[kk] = sites_J(at, kk, n_terms[i0 + kk], tag, c_site,
                                                   c_val, rho, c_greedy, null_J, tmpR, tmpq,
                                                   ident)
                        tie(seen, K, lam_p, i0)
                    elif general is not None and whole:
                        alternatives(xx, R_pre, C_pre, emp, vR, vC, grammar, empty, hR, hC,
                                     hN, rho, null_J, seen)
                        tie(seen, K, lam_p, i0)
                    elif st_l[E + xx] != tag:
                        st_l[E + xx] = tag
                        for kk in range(K):
                            ii = i0 + kk
                            for j in range(n_terms[ii]):
                                _value(terms[ii, j], tag, st_e, st_v, vR, vC, sRv, sqv, f8,
                                       f4, cp, blk, sR, sq, first_act, n_act, cost, rho,
                                       greedy, tmpR, tmpq, ident)
                            seen[kk] = _production_J(ii, n_terms, terms, vR, vC, rho, null_J)
                        tie(seen, K, lam_p, i0)
                    estimator_update(scheme, spv, i0, K, lam_p, W, step, resolution)
            # push i's symbols with their trees' hulls
            if cf is not None and walk:
                if not tree_fold(i, w_top, vR, vC, syms, t_nt, t_tr):
                    status[0] = HULLS
                    status[1] = r
                    return
                w_top = expand(stk, stk_own, w_top, pushed, n_syms, i, k)
            elif cond is not None and whole:
                for j in range(L):
                    site = c_site[c_node[k], i - first_prod[xx], j]
                    R_pre = R_pre * c_vR[site]
                    C_pre = C_pre + c_vC[site]
                    emp = False
            elif general is not None and whole:
                for j in range(L):
                    e = terms[i, j]
                    R_pre = R_pre * vR[e]
                    C_pre = C_pre + vC[e]
                    emp = False
            pos += L
        # -- write back what was learned, and the counters --------------------------------
        for k in range(nx):
            e = x_e[k]
            if st_e[e] == tag:
                st_e[e] = -tag                    # written back
                _st(f8, f4, cp, blk + sWq[e], sWqv[e])
                for a in range(first_act[e], first_act[e] + n_act[e]):
                    _st(f8, f4, cp, blk + sR[a], sRv[a])
                    _st(f8, f4, cp, blk + sW[a], sWv[a])
                    _st(f8, f4, cp, blk + sq[a], sqv[a])
            a = x_a[k]
            if not _iadd(i8, i4, cp, blk + sx[a], 1) or \
                    (x_o[k] and not _iadd(i8, i4, cp, blk + ss[a], 1)):
                status[0] = OVERFLOW
                status[1] = r
                return
            if general is not None and detect and st_d[a] == tag:
                st_d[a] = -tag
                base = ((r * S + s) * A + a) * 7
                for m in range(7):
                    det[base + m] = dS[a, m]
        if cond is not None:
            clean = True
            for k in range(nx):
                a = x_a[k]
                m = c_first[c_xsite[k]] + (a - first_act[x_e[k]]) + (0 if clean else c_half)
                put(m, tag, c_st, c_R, c_W, c_state, cb, c_M)
                clean = clean and x_o[k]
        for k in range(nd):
            i = d_i[k]
            xx = prod_nt[i]
            if st_x[xx] == tag:
                st_x[xx] = -tag
                _st(f8, f4, cp, blk + sWp[xx], sWpv[xx])
                for ii in range(first_prod[xx], first_prod[xx] + n_alt[xx]):
                    _st(f8, f4, cp, blk + sp[ii], spv[ii])
            if not _iadd(i8, i4, cp, blk + su[i], 1):
                status[0] = OVERFLOW
                status[1] = r
                return
        if not _iadd(i8, i4, cp, blk, 1):
            status[0] = OVERFLOW
            status[1] = r
            return
        # -- d: restart what the change detector says changed -----------------------------
        n_extra = 0
        for k in range(n_fired):
            a = fired[k]
            e = act_prim[a]
            if cond is not None:
                restart(a, c_slot_start, c_slot_count, c_slots, c_state, cb, c_M)
            _st(f8, f4, cp, blk + sR[a], prior[s, a])
            _st(f8, f4, cp, blk + sW[a], confidence[s, a])
            for b in range(first_act[e], first_act[e] + n_act[e]):
                _st(f8, f4, cp, blk + sq[b], q0[s, b])
            _st(f8, f4, cp, blk + sWq[e], 1.0)
            for h in range(val_start[e], val_start[e] + val_count[e]):
                xx = valuing[h]
                if st_x[xx] != -tag:              # not learned in this episode: its old p
                    st_x[xx] = -tag
                    for ii in range(first_prod[xx], first_prod[xx] + n_alt[xx]):
                        op[ii] = _ld(f8, f4, cp, blk + sp[ii])
                    extra[n_extra] = xx
                    n_extra += 1
                for ii in range(first_prod[xx], first_prod[xx] + n_alt[xx]):
                    _st(f8, f4, cp, blk + sp[ii], p0[s, ii])
                _st(f8, f4, cp, blk + sWp[xx], 1.0)
        # -- what the listeners keep: once per group changed ------------------------------
        if do_metrics or do_p or do_q or do_J:
            mb = (r * S + s) * NG
            was_ok = bad[r * S + s] == 0
            for k in range(nx):
                e = x_e[k]
                KA = n_act[e]
                a0 = first_act[e]
                if st_e[e] == -tag:
                    st_e[e] = 0                       # handled (tags are > 0)
                    if KA > 1:
                        for a in range(a0, a0 + KA):
                            tmpq[a] = _ld(f8, f4, cp, blk + sq[a])
                        if do_metrics and g_of_e[e] >= 0:
                            _remask(amax, mb + g_of_e[e], bad, r * S + s, opt_mask, s, g_of_e[e],
                                    _mask(tmpq, a0, KA, top_bit))
                        if do_q:
                            for a in range(a0, a0 + KA):
                                col = q_col[a]
                                if col >= 0:
                                    new, old = tmpq[a], oq[a]
                                    q_d[s, col] += new - old
                                    q_d2[s, col] += (new - old) * (new + old)
                    if do_J:
                        for h in range(hold_start[e], hold_start[e] + hold_count[e]):
                            i = hold[h]
                            col = J_col[i]
                            if stamp_J[col] == tag:
                                continue
                            stamp_J[col] = tag
                            for j in range(n_terms[i]):
                                ee = terms[i, j]
                                vR[ee], vC[ee] = _block_estimate(
                                    f8, f4, cp, blk, ee, sR, sq, first_act, n_act, cost, rho,
                                    greedy, tmpR, tmpq, ident)
                            new = _production_J(i, n_terms, terms, vR, vC, rho, null_J)
                            at = ((r * S + s) * nJ) + col
                            old = Jv[at]
                            Jv[at] = new
                            J_d[s, col] += new - old
                            J_d2[s, col] += (new - old) * (new + old)
            for k in range(nd + n_extra):
                xx = prod_nt[d_i[k]] if k < nd else extra[k - nd]
                K = n_alt[xx]
                if K > 1 and st_x[xx] == -tag:
                    st_x[xx] = 0
                    i0 = first_prod[xx]
                    if do_metrics and g_of_x[xx] >= 0:
                        _remask(amax, mb + g_of_x[xx], bad, r * S + s, opt_mask, s, g_of_x[xx],
                                _p_mask(f8, f4, cp, blk, sp, i0, K, top_bit))
                    if do_p:
                        for ii in range(i0, i0 + K):
                            col = p_col[ii]
                            if col >= 0:
                                new, old = _ld(f8, f4, cp, blk + sp[ii]), op[ii]
                                p_d[s, col] += new - old
                                p_d2[s, col] += (new - old) * (new + old)
            if do_metrics:
                now_ok = bad[r * S + s] == 0
                if now_ok != was_ok:
                    at_d[s] += 1 if now_ok else -1
                for cr in range(pref.size):
                    L = path_len[ts, cr]
                    if L < 0:
                        continue
                    ok = True
                    for j in range(L):
                        if (amax[(r * S + s) * NG + path_g[ts, cr, j]] &
                                ~path_need[ts, cr, j]) != 0:
                            ok = False
                            break
                    if ok:
                        pref[cr] += 1
        rs[r] = z
    status[0] = DONE
    status[1] = hi


@njit(cache=True, nogil=True, inline="always")
def _no_terminals(d_i: np.ndarray, nd: int, n_terms: np.ndarray) -> bool:
    """Whether the derivation has no terminal at all (the empty task)."""
    for k in range(nd):  # noqa: SIM110 (a loop numba compiles plainly)
        if n_terms[d_i[k]] > 0:
            return False
    return True


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _realized(L: int, pos: int, nx: int, x_o: np.ndarray, x_a: np.ndarray, cost: np.ndarray,
              rho: float, null_J: float) -> tuple[float, bool]:
    """The realised J of a production of L terminals executed from position pos (its own:
    1 if one failed, plus rho times their cost; null for none); invalid when some of them
    were not executed."""
    if L == 0:
        return null_J, True
    if pos + L > nx:
        return 0.0, False
    ok = True
    C = cost[x_a[pos]]
    for k in range(pos, pos + L):
        ok = ok and x_o[k]
        if k > pos:
            C = C + cost[x_a[k]]
    return (1.0 - (1.0 if ok else 0.0)) + rho * C, True


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _choose(x: int, z: np.uint64, gg: np.uint64, tag: int, sampling: bool, n_alt: np.ndarray,
            first_prod: np.ndarray, n_terms: np.ndarray, terms: np.ndarray, st_t: np.ndarray,
            theta: np.ndarray, tbest: np.ndarray, tR: np.ndarray, tC: np.ndarray,
            f8: np.ndarray, f4: np.ndarray, cp: bool, blk: int, sR: np.ndarray, sW: np.ndarray,
            sp: np.ndarray, first_act: np.ndarray, n_act: np.ndarray, cost: np.ndarray,
            rho: float, null_J: float, seen: np.ndarray) -> tuple[np.uint64, int]:
    """The production of nonterminal x in a context-free derivation, as the regular chain
    chooses one: sampled from p, or (Thompson) the least sampled J of its own terminals
    (the first on a tie)."""
    K = n_alt[x]
    i = first_prod[x]
    if K == 1:
        return z, i
    if sampling:
        for k in range(K):
            ii = i + k
            for j in range(n_terms[ii]):
                z = _sample(z, gg, terms[ii, j], tag, st_t, theta, tbest, tR, tC, f8, f4, cp,
                            blk, sR, sW, first_act, n_act, cost, rho)
            seen[k] = _production_J(ii, n_terms, terms, tR, tC, rho, null_J)
        best = 0
        for k in range(1, K):
            if seen[k] < seen[best]:
                best = k
        return z, i + best
    z, u = uniform(z, gg)
    cum = _ld(f8, f4, cp, blk + sp[i])
    k = 0
    while k < K - 1 and u >= cum:
        k += 1
        cum = cum + _ld(f8, f4, cp, blk + sp[i + k])
    return z, i + k


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _execute(e: int, z: np.uint64, gg: np.uint64, tag: int, nx: int, cap_x: int, alive: bool,
             run_R: float, run_C: float, ran: bool, ts: int, flags: tuple, truth: tuple,
             thompson: tuple, block: tuple, log: tuple, first_act: np.ndarray,
             n_act: np.ndarray, cost: np.ndarray, rho: float
             ) -> tuple[np.uint64, int, bool, float, float, bool, bool]:
    """Primitive task e of a context-free derivation, as the regular chain runs one: its
    action (from q, or Thompson's of least sampled J), the outcome from the scenario,
    logged at nx; after a failure with abort, only what it would have cost (measuring).
    The stream, executions, alive, the run's true R, C and whether it ran, and False
    (nothing done) when the log is full. (The arguments come in tuples: Python passes
    more than 30 as *args, which numba cannot inline.)"""
    sampling, measuring, dependent, abort, explore = flags
    (rel, measure, dep, depok, has_rule, rule_row, rule_out, rule_act, rule_val,
     row_of) = truth
    st_t, theta, tbest, tR, tC = thompson
    f8, f4, cp, blk, sR, sW, sq, i8, i4, sx = block
    x_e, x_a, x_o = log
    a0, KA = first_act[e], n_act[e]
    if not alive:
        if measuring:                # what it would have cost on average, under q
            Re, Ce = 0.0, 0.0
            for a in range(a0, a0 + KA):
                qa = _ld(f8, f4, cp, blk + sq[a])
                Re += qa * _truth(a, ts, measure, dependent, depok, has_rule, rule_row,
                                  rule_out, rule_act, rule_val)
                Ce += qa * cost[a]
            if dependent and row_of[e] >= 0:
                depok[row_of[e]] = 1
            run_R *= Re
            run_C += Ce
            ran = True
        return z, nx, alive, run_R, run_C, ran, True
    if nx >= cap_x:
        return z, nx, alive, run_R, run_C, ran, False
    a = a0
    if KA > 1:
        k_f = _forced(i8, i4, cp, blk, sx, a0, KA, explore) if sampling and explore > 0.0 \
            else -1
        if k_f >= 0:
            a += k_f
        elif sampling:
            z = _sample(z, gg, e, tag, st_t, theta, tbest, tR, tC, f8, f4, cp, blk, sR, sW,
                        first_act, n_act, cost, rho)
            a = tbest[e]
        else:
            z, u = uniform(z, gg)
            cum = _ld(f8, f4, cp, blk + sq[a0])
            k = 0
            while k < KA - 1 and u >= cum:
                k += 1
                cum = cum + _ld(f8, f4, cp, blk + sq[a0 + k])
            a += k
    if dependent:
        ra = _truth(a, ts, rel, dependent, dep, has_rule, rule_row, rule_out, rule_act,
                    rule_val)
    else:
        ra = rel[ts, a]
    z, u = uniform(z, gg)
    o = u < ra
    if dependent and row_of[e] >= 0:
        dep[row_of[e]] = 1 if o else 2
    x_e[nx], x_a[nx], x_o[nx] = e, a, o
    nx += 1
    if measuring:
        run_R *= _truth(a, ts, measure, dependent, depok, has_rule, rule_row, rule_out,
                        rule_act, rule_val)
        if dependent and row_of[e] >= 0:
            depok[row_of[e]] = 1
        run_C += cost[a]
        ran = True
    if abort and not o:
        alive = False
    return z, nx, alive, run_R, run_C, ran, True


@njit(cache=True, nogil=True, error_model="numpy")
def _plan(record: bool, d_i: np.ndarray, x_a: np.ndarray, n_d: int, n_a: int, plan: tuple,
          cond: bool | None) -> tuple[int, int, int]:
    """The task a sample makes best (top-two; `Learner`'s `_plan`): from the start symbol,
    each conflicting choice forced (exploration) or of least J under the sample (its own
    terminals, or the best whole task through it with the sample's hulls), each terminal's
    action forced or of least sampled J, up to the derivation limit. `record`: its
    productions into d_i, its actions into x_a, (0, their counts), or (2, ...) when they
    do not fit; else compared with the n_d and n_a recorded there: (0, ...) the same task,
    (1, ...) another."""
    (start, limit, by_task, explore, grammar, acts, thompson, counts, hulls, rho, null_J,
     seen, contexts) = plan
    n_terms, terms, nxt, first_prod, n_alt = grammar
    first_act, n_act = acts
    tbest, tR, tC = thompson
    i8, i4, cp, blk, su, sx = counts
    empty, hR, hC, hN = hulls
    # conditioned estimates (`cond` True, the kernel's variant flag: compiled apart): the
    # sample is the sites' (`_csample`), over the context graph
    node, c_next, c_site, c_tbest, c_tR, c_tC, c_grammar, c_empty = contexts
    x, steps, kd, ka = start, 0, 0, 0
    R_pre, C_pre, emp = 1.0, 0.0, True
    while x >= 0 and steps < limit:
        steps += 1
        K = n_alt[x]
        i = first_prod[x]
        k = 0
        if K > 1:
            k = _forced(i8, i4, cp, blk, su, i, K, explore) if explore > 0.0 else -1
            if k < 0:
                if cond is not None and by_task:
                    alternatives(node, R_pre, C_pre, emp, c_tR, c_tC, c_grammar, c_empty, hR,
                                 hC, hN, rho, null_J, seen)
                elif by_task:
                    alternatives(x, R_pre, C_pre, emp, tR, tC, grammar, empty, hR, hC, hN,
                                 rho, null_J, seen)
                elif cond is not None:
                    for kk in range(K):
                        seen[kk] = sample_J(node, kk, n_terms[i + kk], c_site, c_tR,
                                            c_tC, rho, null_J)
                else:
                    for kk in range(K):
                        seen[kk] = _production_J(i + kk, n_terms, terms, tR, tC, rho, null_J)
                k = 0
                for kk in range(1, K):
                    if seen[kk] < seen[k]:
                        k = kk
            i += k
        if record:
            if kd >= d_i.size:
                return 2, kd, ka
            d_i[kd] = i
        elif kd >= n_d or d_i[kd] != i:
            return 1, kd, ka
        kd += 1
        for j in range(n_terms[i]):
            e = terms[i, j]
            site = c_site[node, k, j] if cond is not None else -1
            a0, KA = first_act[e], n_act[e]
            a = a0
            if KA > 1:
                kf = _forced(i8, i4, cp, blk, sx, a0, KA, explore) if explore > 0.0 else -1
                a = a0 + kf if kf >= 0 else (c_tbest[site] if cond is not None else tbest[e])
            if record:
                if ka >= x_a.size:
                    return 2, kd, ka
                x_a[ka] = a
            elif ka >= n_a or x_a[ka] != a:
                return 1, kd, ka
            ka += 1
            if by_task:
                R_pre = R_pre * (c_tR[site] if cond is not None else tR[e])
                C_pre = C_pre + (c_tC[site] if cond is not None else tC[e])
                emp = False
        if cond is not None:
            node = c_next[node, k]
        x = nxt[i]
    if not record and (kd != n_d or ka != n_a):
        return 1, kd, ka
    return 0, kd, ka


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _forced(i8: np.ndarray, i4: np.ndarray, cp: bool, blk: int, slot: np.ndarray, i0: int,
            K: int, explore: float) -> int:
    """Forced exploration of one choice among K (`hlsa.learning.schemes.thompson.forced`):
    the first of the least-taken (its count at slot[i0 + k] of the block, as the episode
    began) if taken fewer than explore*sqrt(total) times, else -1."""
    low = _ild(i8, i4, cp, blk + slot[i0])
    at, total = 0, low
    for k in range(1, K):
        n = _ild(i8, i4, cp, blk + slot[i0 + k])
        total += n
        if n < low:
            low, at = n, k
    return at if low < explore * np.sqrt(float(total)) else -1


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _truth(a: int, ts: int, rel: np.ndarray, dependent: bool, status: np.ndarray,
           has_rule: np.ndarray, rule_row: np.ndarray, rule_out: np.ndarray,
           rule_act: np.ndarray, rule_val: np.ndarray) -> float:
    """The success probability of action a in true state ts: its `[reliability]`, or that of
    the first `[[when]]` rule holding for the episode's status."""
    if dependent and has_rule[a]:
        for k in range(rule_row.size):
            if rule_act[k, a] and status[rule_row[k]] == rule_out[k]:
                return rule_val[k, ts, a]
    return rel[ts, a]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _value(e: int, tag: int, st_e: np.ndarray, st_v: np.ndarray, vR: np.ndarray,
           vC: np.ndarray, sRv: np.ndarray, sqv: np.ndarray, f8: np.ndarray, f4: np.ndarray,
           cp: bool, blk: int, sR: np.ndarray, sq: np.ndarray, first_act: np.ndarray,
           n_act: np.ndarray, cost: np.ndarray, rho: float, greedy: bool, tmpR: np.ndarray,
           tmpq: np.ndarray, ident: np.ndarray) -> None:
    """vR[e], vC[e]: primitive e's estimate after steps a and b (from the scratch if the
    episode learned it, else from the block), once per episode."""
    if st_v[e] == tag:
        return
    st_v[e] = tag
    if st_e[e] == tag:
        vR[e], vC[e] = _estimate(sRv, sqv, 0, ident, ident, e, first_act, n_act, cost, rho,
                                 greedy)
    else:
        vR[e], vC[e] = _block_estimate(f8, f4, cp, blk, e, sR, sq, first_act, n_act, cost,
                                       rho, greedy, tmpR, tmpq, ident)


@njit(cache=True, nogil=True, error_model="numpy")
def _build_sample(cond: bool | None, tR: np.ndarray, tC: np.ndarray, grammar: tuple, order: tuple,
                  c_tR: np.ndarray, c_tC: np.ndarray, c_grammar: tuple, c_order: tuple,
                  hR: np.ndarray, hC: np.ndarray, hN: np.ndarray, cR: np.ndarray,
                  cC: np.ndarray) -> bool:
    """The hulls under the episode's sample: of the primitives over the nonterminals, or
    (conditioned estimates: `cond` True, the kernel's variant flag) of the sites over the
    context graph."""
    if cond is not None:
        return build(c_tR, c_tC, c_grammar, c_order, hR, hC, hN, cR, cC)
    return build(tR, tC, grammar, order, hR, hC, hN, cR, cC)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _page_hinkley(dS: np.ndarray, a: int, x: float, delta: float, threshold: float,
                  centred: bool) -> bool:
    """One outcome x into action a's Page-Hinkley statistics (count, mean, U, min U, L,
    min L, alarms), as `hlsa.learning.detectors.page_hinkley.update`; True when it fires
    (the statistics restart and the alarms count it). `centred`: x is a prediction error,
    the sums are taken around 0."""
    n = dS[a, 0] + 1.0
    mean = dS[a, 1] * 0.0 if centred else dS[a, 1] + (x - dS[a, 1]) / n
    up = dS[a, 2] + ((x - mean) - delta)
    dn = dS[a, 4] + ((mean - x) - delta)
    up_min = up if up < dS[a, 3] else dS[a, 3]
    dn_min = dn if dn < dS[a, 5] else dS[a, 5]
    dS[a, 0], dS[a, 1], dS[a, 2], dS[a, 4] = n, mean, up, dn
    dS[a, 3], dS[a, 5] = up_min, dn_min
    if (up - up_min) > threshold or (dn - dn_min) > threshold:
        for m in range(6):
            dS[a, m] = 0.0
        dS[a, 6] += 1.0
        return True
    return False


@njit(cache=True, nogil=True, inline="always")
def _p_mask(f8: np.ndarray, f4: np.ndarray, cp: bool, blk: int, sp: np.ndarray, i0: int,
            K: int, top_bit: int) -> np.uint64:
    """The argmax mask of a production group, read from the block."""
    hi = _ld(f8, f4, cp, blk + sp[i0])
    for k in range(1, K):
        v = _ld(f8, f4, cp, blk + sp[i0 + k])
        if v > hi:
            hi = v
    m = np.uint64(0)
    for k in range(K):
        if _ld(f8, f4, cp, blk + sp[i0 + k]) == hi:
            m |= np.uint64(1) << np.uint64(min(k, top_bit))
    return m


@njit(cache=True, nogil=True, inline="always")
def _remask(amax: np.ndarray, at: int, bad: np.ndarray, rs_: int, opt_mask: np.ndarray, s: int,
            g: int, m: np.uint64) -> None:
    """Mask amax[at] (group g of a replica in state s) is m now: its off-optimum count
    bad[rs_] follows."""
    off = ~opt_mask[s, g]
    was = amax[at]
    bad[rs_] += (1 if (m & off) != 0 else 0) - (1 if (was & off) != 0 else 0)
    amax[at] = m


@njit(cache=True, nogil=True, _nrt=False)
def run_chunks(chunks, ends, status, tables, slots, opts, variants, blocks, det, sim, streams,
               scratch, hulls, listen, sums, contexts, tag0):
    """`run_replicas` for each chunk chunks[k] (replicas status[c, 1]..ends[k] - 1, unless
    status[c, 0] is DONE), one after the other, each with its own scratch."""
    for k in range(chunks.size):
        c = chunks[k]
        if status[c, 0] != DONE:
            run_replicas(c, status[c, 1], ends[k], status[c], tables, slots, opts, variants,
                         blocks, det, sim, streams, scratch, hulls, listen, sums, contexts,
                         tag0, opts[-1], opts[-2], opts[-3])
