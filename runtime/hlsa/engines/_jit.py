"""The compiled engine's kernel: one replica's whole episode at a time, in machine code.

Imported only when a run asks for the compiled engine (it needs numba, the
`compiled` extra). Each replica runs the reference learner's semantics
literally (docs/runtime.md, step 4): its task is derived and executed with
its own random stream (`uniform`), then, in execution order, every
reliability update (a); every execution of a multi-action primitive moves
q towards the least-J action and renormalises (b); every use of a
conflicting nonterminal moves p towards the least-J production, valued by
its own terminals after a and b, and renormalises (c). The arithmetic is the
reference's, operation for operation, so a replica's trace replayed through
`Learner` gives the same bits.

The arrays are the learning state's own, replica last (`[S, rows, N]`, read
flat with stride N): replicas run in order, so neighbours share cache lines.
An episode runs in two phases per replica: the derivation reads p and q only
and writes what happened into scratch buffers (if they are too small, the
replica's random stream is put back and the caller grows them and calls
again from that replica); then the learning. `run_chunks` runs chunks of
replicas over the threads, each with its own scratch. The kernel also keeps
what the listeners of a run need (the metrics' argmax masks and off-optimum
counts, the recorder's sums of changes and estimated J), so a recorded run
costs a few operations more per change, never a pass over the machine.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = ["prefers_counts", "run_chunks", "run_replicas", "seed_streams"]

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_TWO53 = 1.0 / 9007199254740992.0

#: what `run_replicas` says in status[0]
DONE, GROW, LIMIT = 0, 1, 2


def seed_streams(seq: np.random.SeedSequence, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per replica, a SplitMix64 state and an odd increment with well-mixed bits (as Java's
    SplittableRandom chooses its gammas), from a seed sequence: distinct increments give
    distinct sequences, whatever the states."""
    words = seq.generate_state(2 * n, dtype=np.uint64).reshape(2, n)
    state = words[0].copy()
    gamma = words[1] | np.uint64(1)
    flips = np.array([bin(int(g) ^ (int(g) >> 1)).count("1") < 24 for g in gamma.tolist()],
                     dtype=bool)
    gamma[flips] ^= np.uint64(0xAAAAAAAAAAAAAAAA)
    return state, gamma


@njit(cache=True, inline="always")
def uniform(state: np.ndarray, gamma: np.ndarray, r: int) -> float:
    """The next uniform in [0, 1) of replica r's stream (SplitMix64, 53 bits)."""
    z = state[r] + gamma[r]
    state[r] = z
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    z = z ^ (z >> _S31)
    return float(z >> _S11) * _TWO53


@njit(cache=True, inline="always")
def _pick(prob: np.ndarray, start: int, K: int, n: int, u: float) -> int:
    """The first k with u < prob[start] + ... + prob[start + k * n], the last taking the rest."""
    cum = prob[start]
    k = 0
    while k < K - 1 and u >= cum:
        k += 1
        cum = cum + prob[start + k * n]
    return k


@njit(cache=True, inline="always")
def _estimate(R: np.ndarray, q: np.ndarray, b: int, bq: int, n: int, e: int,
              first_act: np.ndarray, n_act: np.ndarray, cost: np.ndarray, rho: float,
              greedy: bool) -> tuple[float, float]:
    """R and C of primitive e (q-weighted, or of its least-J actions when greedy), added in
    the reference's order."""
    a0, K = first_act[e], n_act[e]
    if K == 1:
        Re, Ce = R[b + a0 * n], cost[a0]
    elif not greedy:
        Re = q[bq + a0 * n] * R[b + a0 * n]
        Ce = q[bq + a0 * n] * cost[a0]
        for k in range(1, K):
            Re = Re + q[bq + (a0 + k) * n] * R[b + (a0 + k) * n]
            Ce = Ce + q[bq + (a0 + k) * n] * cost[a0 + k]
    else:
        Re, Ce = _greedy_estimate(R, b, n, a0, K, cost, rho)
    return Re, Ce


@njit(cache=True, inline="always")
def _greedy_estimate(R: np.ndarray, b: int, n: int, a0: int, K: int, cost: np.ndarray,
                     rho: float) -> tuple[float, float]:
    """R and C of a primitive's least-J actions (exact ties sharing equally)."""
    low, hits = _low(R, b, n, a0, K, cost, rho)
    share = 1.0 if hits == 1 else 1.0 / hits
    w = share if (1.0 - R[b + a0 * n]) + rho * cost[a0] == low else 0.0
    Re = w * R[b + a0 * n]
    Ce = w * cost[a0]
    for k in range(1, K):
        w = share if (1.0 - R[b + (a0 + k) * n]) + rho * cost[a0 + k] == low else 0.0
        Re = Re + w * R[b + (a0 + k) * n]
        Ce = Ce + w * cost[a0 + k]
    return Re, Ce


@njit(cache=True, inline="always")
def _low(R: np.ndarray, b: int, n: int, a0: int, K: int, cost: np.ndarray,
         rho: float) -> tuple[float, int]:
    """The least J = 1 - R + rho*C of actions a0.., and how many actions have it."""
    low = (1.0 - R[b + a0 * n]) + rho * cost[a0]
    for k in range(1, K):
        Jk = (1.0 - R[b + (a0 + k) * n]) + rho * cost[a0 + k]
        if Jk < low:
            low = Jk
    hits = 0
    for k in range(K):
        if (1.0 - R[b + (a0 + k) * n]) + rho * cost[a0 + k] == low:
            hits += 1
    return low, hits


@njit(cache=True, inline="always")
def _tie(J: np.ndarray, K: int, lam: np.ndarray, row: int) -> None:
    """One-hot of the argmin of J[:K] into lam[row]; exact ties share equally."""
    low = J[0]
    for k in range(1, K):
        if J[k] < low:
            low = J[k]
    hits = 0
    for k in range(K):
        if J[k] == low:
            hits += 1
    share = 1.0 if hits == 1 else 1.0 / hits
    for k in range(K):
        lam[row, k] = share if J[k] == low else 0.0


@njit(cache=True, inline="always")
def _tie_actions(R: np.ndarray, b: int, n: int, a0: int, K: int, cost: np.ndarray, rho: float,
                 lam: np.ndarray, row: int) -> None:
    """The tie of the actions' J = 1 - R + rho*C into lam[row]."""
    low, hits = _low(R, b, n, a0, K, cost, rho)
    share = 1.0 if hits == 1 else 1.0 / hits
    for k in range(K):
        lam[row, k] = share if (1.0 - R[b + (a0 + k) * n]) + rho * cost[a0 + k] == low else 0.0


@njit(cache=True, inline="always")
def _production_cost(Rc: np.ndarray, Cc: np.ndarray, b: int, bC: int, n: int, i: int,
                     n_terms: np.ndarray, terms: np.ndarray, rho: float, null_J: float) -> float:
    """J of production i for replica r, valued by its own terminals (from the estimates)."""
    L = n_terms[i]
    if L == 0:
        return null_J
    e = terms[i, 0]
    Rp, Cp = Rc[b + e * n], Cc[bC + e * n]
    for j in range(1, L):
        e = terms[i, j]
        Rp = Rp * Rc[b + e * n]
        Cp = Cp + Cc[bC + e * n]
    return (1.0 - Rp) + rho * Cp


@njit(cache=True, inline="always")
def _move(prob: np.ndarray, start: int, K: int, n: int, lam: np.ndarray, row: int,
          w: float) -> None:
    """`p <- p + (lambda - p)/W` on one group, then divide it by its sum (added in order)."""
    for k in range(K):
        v = prob[start + k * n]
        prob[start + k * n] = v + (lam[row, k] - v) / w
    total = prob[start]
    for k in range(1, K):
        total += prob[start + k * n]
    for k in range(K):
        prob[start + k * n] = prob[start + k * n] / total


@njit(cache=True, inline="always")
def _mask(prob: np.ndarray, start: int, K: int, n: int, top_bit: int) -> np.uint64:
    """Bit k set where row k of the group is its maximum (ties: all)."""
    hi = prob[start]
    for k in range(1, K):
        if prob[start + k * n] > hi:
            hi = prob[start + k * n]
    m = np.uint64(0)
    for k in range(K):
        if prob[start + k * n] == hi:
            m |= np.uint64(1) << np.uint64(min(k, top_bit))
    return m


@njit(cache=True, inline="always")
def _remask(amax: np.ndarray, b: int, n: int, bad: np.ndarray, opt: np.ndarray, s: int,
            g: int, r: int, m: np.uint64) -> None:
    """Replica r's mask of group g in state s (amax[b + g * n], amax being [S, G, N] flat)
    changed to m: its off-optimum count follows."""
    off = ~np.uint64(opt[s, g])
    was = np.uint64(amax[b + g * n])
    bad[s * n + r] += (1 if (m & off) != 0 else 0) - (1 if (was & off) != 0 else 0)
    amax[b + g * n] = m


@njit(cache=True, inline="always")
def _changed(prob: np.ndarray, start: int, K: int, n: int, old: np.ndarray, row: int,
             col: np.ndarray, row0: int, d: np.ndarray, d2: np.ndarray, sums: bool, s: int,
             metrics: bool, g: int, amax: np.ndarray, b: int, bad: np.ndarray,
             opt: np.ndarray, r: int, top_bit: int) -> None:
    """Replica r's group of K values at prob[start + k * n] (rows row0.., their values
    before the episode in old[row]) changed in state s: its metrics' mask (group g, if
    any) and the recorder's sums of changes (columns col, if recorded) follow."""
    if metrics and g >= 0:
        _remask(amax, b, n, bad, opt, s, g, r, _mask(prob, start, K, n, top_bit))
    if sums:
        for k in range(K):
            c = col[row0 + k]
            if c >= 0:
                new, was = prob[start + k * n], old[row, k]
                d[s, c] += new - was
                d2[s, c] += (new - was) * (new + was)


@njit(cache=True, parallel=True)
def run_chunks(ids, ends, status, tables, state, options, sim, streams, scratch, measuring,
               metrics, recorder, sums, tag0):
    """`run_replicas` on chunks of replicas at once, over the threads: chunk c = ids[k] runs
    the replicas status[c, 1]..ends[k] - 1 (unless status[c, 0] is DONE) with its own
    scratch (`scratch`, `sums`: arrays with a leading chunk axis)."""
    for k in prange(ids.size):
        c = ids[k]
        if status[c, 0] != DONE:
            d_i, x_e, x_a, x_o, n_out, stamp_e, stamp_x, lam_e, lam_x, old_e, old_x, seen = scratch
            p_d, p_d2, q_d, q_d2, J_d, J_d2, stamp_J = sums
            run_replicas(status[c, 1], ends[k], status[c], tables, state, options, sim,
                         streams, (d_i[c], x_e[c], x_a[c], x_o[c], n_out[c], stamp_e[c],
                                   stamp_x[c], lam_e[c], lam_x[c], old_e[c], old_x[c], seen[c]),
                         measuring, metrics, recorder,
                         (p_d[c], p_d2[c], q_d[c], q_d2[c], J_d[c], J_d2[c], stamp_J[c]), tag0)


@njit(cache=True, error_model="numpy")
def run_replicas(lo, hi, status, tables, state, options, sim, streams, scratch, measuring,
                 metrics, recorder, sums, tag0):
    """Run one episode for the replicas lo..hi-1 (see the module docstring).

    status[0] says how it ended (DONE; GROW: the scratch buffers are too small for replica
    status[1], whose stream is as it was before; LIMIT: replica status[1]'s derivation
    used more than `limit` productions), status[1] the replica it stopped at. The learning
    state's arrays are flat views of their [S, rows, N] selves (replica last, as the state
    keeps them: consecutive replicas share cache lines), n = N is their stride; the
    estimate cache Rc, Cc is [S, E + 1, N]. The arguments come in tuples (see
    `compiled.CompiledEngine._run`)."""
    (n_terms, terms, nxt, prod_nt, first_prod, n_alt, first_act, n_act, cost, start, rho,
     null_J) = tables
    (R, W_R, q, W_q, p, W_p, executions, successes, uses, episodes, belief, Rc, Cc, n, A, E,
     E1, P, X) = state
    f_R, f_q, f_p, abort, greedy, limit = options
    rel, true, measure, run_J = sim
    rs, gam = streams
    d_i, x_e, x_a, x_o, n_out, stamp_e, stamp_x, lam_e, lam_x, old_e, old_x, seen = scratch
    do_metrics, amax, G, bad, opt_mask, g_of_x, g_of_e, top_bit = metrics
    do_p, do_q, do_J, p_col, q_col, J_col, hold_start, hold_count, hold, Jv, nJ = recorder
    p_d, p_d2, q_d, q_d2, J_d, J_d2, stamp_J = sums
    cap_d, cap_x = d_i.size, x_e.size
    for r in range(lo, hi):
        s = belief[r]
        ts = true[r]
        keep = rs[r]
        bR = bWR = bq = bEx = bSu = s * A * n + r   # (s, row, r) is at b + row * n
        bWq = s * E * n + r
        bRc = bCc = s * E1 * n + r
        bp = bU = s * P * n + r
        bWp = s * X * n + r
        # -- the derivation and the executions: reads p and q only ----------------
        nd, nx = 0, 0
        alive = True
        run_R, run_C, ran = 1.0, 0.0, False
        x = start
        grow = False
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
            if K > 1:
                i += _pick(p, bp + i * n, K, n, uniform(rs, gam, r))
            d_i[nd] = i
            nd += 1
            for j in range(n_terms[i]):
                e = terms[i, j]
                a0, KA = first_act[e], n_act[e]
                if not alive:
                    if measuring:            # what it would have cost on average, under q
                        Re, Ce = 0.0, 0.0
                        for k in range(KA):
                            Re += q[bq + (a0 + k) * n] * measure[ts, a0 + k]
                            Ce += q[bq + (a0 + k) * n] * cost[a0 + k]
                        run_R *= Re
                        run_C += Ce
                        ran = True
                    continue
                if nx >= cap_x:
                    grow = True
                    break
                a = a0
                if KA > 1:
                    a += _pick(q, bq + a0 * n, KA, n, uniform(rs, gam, r))
                o = uniform(rs, gam, r) < rel[ts, a]
                x_e[nx], x_a[nx], x_o[nx] = e, a, o
                nx += 1
                if measuring:
                    run_R *= measure[ts, a]
                    run_C += cost[a]
                    ran = True
                if abort and not o:
                    alive = False
            if grow:
                break
            x = nxt[i]
        if grow:
            rs[r] = keep
            status[0] = GROW
            status[1] = r
            return
        n_out[0], n_out[1] = nd, nx
        if measuring:
            run_J[r] = (1.0 - run_R) + rho * run_C if ran else null_J
        tag = tag0 + r
        # -- a: every execution's reliability update, in execution order ----------
        for k in range(nx):
            a = x_a[k]
            W = f_R * W_R[bWR + a * n] + 1.0
            W_R[bWR + a * n] = W
            R[bR + a * n] += ((1.0 if x_o[k] else 0.0) - R[bR + a * n]) / W
            executions[bEx + a * n] += 1
            if x_o[k]:
                successes[bSu + a * n] += 1
        # -- b: every execution of a multi-action primitive -----------------------
        for k in range(nx):
            e = x_e[k]
            KA = n_act[e]
            if KA == 1:
                continue
            a0 = first_act[e]
            if stamp_e[e] != tag:
                stamp_e[e] = tag
                _tie_actions(R, bR, n, a0, KA, cost, rho, lam_e, e)
                for kk in range(KA):
                    old_e[e, kk] = q[bq + (a0 + kk) * n]
            W = f_q * W_q[bWq + e * n] + 1.0
            W_q[bWq + e * n] = W
            _move(q, bq + a0 * n, KA, n, lam_e, e, W)
        # the estimates of everything executed (R changed, and q for several actions)
        for k in range(nx):
            e = x_e[k]
            Rc[bRc + e * n], Cc[bCc + e * n] = _estimate(R, q, bR, bq, n, e, first_act, n_act,
                                                         cost, rho, greedy)
        # -- c: every use of a conflicting nonterminal, in derivation order ---------
        for k in range(nd):
            i = d_i[k]
            uses[bU + i * n] += 1
            xx = prod_nt[i]
            K = n_alt[xx]
            if K == 1:
                continue
            i0 = first_prod[xx]
            if stamp_x[xx] != tag:
                stamp_x[xx] = tag
                for kk in range(K):
                    seen[kk] = _production_cost(Rc, Cc, bRc, bCc, n, i0 + kk, n_terms, terms,
                                                rho, null_J)
                    old_x[xx, kk] = p[bp + (i0 + kk) * n]
                _tie(seen, K, lam_x, xx)
            W = f_p * W_p[bWp + xx * n] + 1.0
            W_p[bWp + xx * n] = W
            _move(p, bp + i0 * n, K, n, lam_x, xx, W)
        episodes[s * n + r] += 1
        # -- what the listeners keep: once per group changed ----------------------
        if do_metrics or do_p or do_q or do_J:
            for k in range(nx):
                e = x_e[k]
                KA = n_act[e]
                if KA > 1 and stamp_e[e] == tag:
                    stamp_e[e] = -1                 # handled (live tags are >= 0)
                    a0 = first_act[e]
                    _changed(q, bq + a0 * n, KA, n, old_e, e, q_col, a0, q_d, q_d2, do_q, s,
                             do_metrics, g_of_e[e], amax, s * G * n + r, bad, opt_mask, r,
                             top_bit)
                if do_J:
                    for h in range(hold_start[e], hold_start[e] + hold_count[e]):
                        i = hold[h]
                        c = J_col[i]
                        if stamp_J[c] == tag:
                            continue
                        stamp_J[c] = tag
                        new = _production_cost(Rc, Cc, bRc, bCc, n, i, n_terms, terms, rho, null_J)
                        old = Jv[(s * nJ + c) * n + r]
                        Jv[(s * nJ + c) * n + r] = new
                        J_d[s, c] += new - old
                        J_d2[s, c] += (new - old) * (new + old)
            for k in range(nd):
                xx = prod_nt[d_i[k]]
                K = n_alt[xx]
                if K > 1 and stamp_x[xx] == tag:
                    stamp_x[xx] = -1
                    i0 = first_prod[xx]
                    _changed(p, bp + i0 * n, K, n, old_x, xx, p_col, i0, p_d, p_d2, do_p, s,
                             do_metrics, g_of_x[xx], amax, s * G * n + r, bad, opt_mask, r,
                             top_bit)
    status[0] = DONE
    status[1] = hi


@njit(cache=True)
def prefers_counts(amax, belief, true, path_len, path_g, path_need, out):
    """Per criterion c, how many replicas' most probable choices (of the state they believe)
    follow the optimal derivation of the state they are in (path_len[t, c] < 0: none)."""
    for c in range(out.size):
        out[c] = 0
    for r in range(belief.size):
        b, t = belief[r], true[r]
        for c in range(out.size):
            L = path_len[t, c]
            if L < 0:
                continue
            ok = True
            for j in range(L):
                if (np.uint64(amax[b, path_g[t, c, j], r]) & ~np.uint64(path_need[t, c, j])) != 0:
                    ok = False
                    break
            if ok:
                out[c] += 1
