"""The compiled engine's random numbers: one SplitMix64 stream per replica, and what it draws.

A replica's stream is a state and an odd increment (`seed_streams`, from the
run's seed). The kernels keep the state in a local variable while a replica
runs (each draw returns the new state with its value) and store it back
once. From the stream come uniforms in [0, 1) (53 bits), standard normals (a
128-layer ziggurat, Marsaglia & Tsang 2000, on 64-bit draws: 7 bits choose
the layer, one the sign, 52 the abscissa), gamma variates of shape a >= 1
(Marsaglia & Tsang 2000) and beta variates as X/(X + Y) of two gammas: what
Thompson sampling needs, since its shapes `1 + R*W` and `1 + (1 - R)*W` are
never below 1.

>>> import numpy as np
>>> state, gamma = seed_streams(np.random.SeedSequence(0), 3)
>>> bool((gamma & np.uint64(1)).all()), state.dtype
(True, dtype('uint64'))
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["ZIGGURAT", "beta", "beta_any", "gamma", "log_gamma", "next_u64", "normal",
           "seed_streams", "uniform"]

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_S7, _S8, _S12 = np.uint64(7), np.uint64(8), np.uint64(12)
_LOW7 = np.uint64(127)
_ONE = np.uint64(1)
_TWO53 = 1.0 / 9007199254740992.0
_TWO52 = 4503599627370496.0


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


def _ziggurat_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The 128-layer ziggurat of the standard normal (Marsaglia & Tsang 2000) for 52-bit
    abscissas: per layer, the bound k under which a draw is inside the layer's rectangle,
    the width w of one unit, and f, the density at the layer's edge (layer 0 is the base,
    with the tail beyond r)."""
    r, v, m = 3.442619855899, 9.91256303526217e-3, _TWO52
    k = np.zeros(128, dtype=np.int64)
    w = np.zeros(128)
    f = np.zeros(128)
    dn = tn = r
    q = v / math.exp(-0.5 * dn * dn)
    k[0] = int((dn / q) * m)
    k[1] = 0
    w[0], w[127] = q / m, dn / m
    f[0], f[127] = 1.0, math.exp(-0.5 * dn * dn)
    for i in range(126, 0, -1):
        dn = math.sqrt(-2.0 * math.log(v / dn + math.exp(-0.5 * dn * dn)))
        k[i + 1] = int((dn / tn) * m)
        tn = dn
        f[i] = math.exp(-0.5 * dn * dn)
        w[i] = dn / m
    return k, w, f


#: (k, w, f) of `_ziggurat_tables`; the samplers read them as constants compiled in
ZIGGURAT = _ziggurat_tables()
_ZK, _ZW, _ZF = ZIGGURAT
_R = 3.442619855899


@njit(cache=True, nogil=True)
def next_u64(z: np.uint64, g: np.uint64) -> tuple[np.uint64, np.uint64]:
    """The stream's next state and its 64 mixed bits (SplitMix64)."""
    z = z + g
    x = (z ^ (z >> _S30)) * _M1
    x = (x ^ (x >> _S27)) * _M2
    return z, x ^ (x >> _S31)


@njit(cache=True, nogil=True)
def uniform(z: np.uint64, g: np.uint64) -> tuple[np.uint64, float]:
    """The next state and a uniform in [0, 1) (the top 53 bits of the next draw)."""
    z, x = next_u64(z, g)
    return z, float(x >> _S11) * _TWO53


@njit(cache=True, nogil=True, error_model="numpy")
def normal(z: np.uint64, g: np.uint64) -> tuple[np.uint64, float]:
    """The next state and a standard normal (ziggurat). The
    common case (a point inside a layer's rectangle, 98.8 %) is small enough to be
    inlined where it is used; the rest is a call."""
    z, x = next_u64(z, g)
    i = np.int64(x & _LOW7)
    j = np.int64(x >> _S12)                    # 52 bits: a signed integer converts faster
    if j < _ZK[i]:
        v = float(j) * _ZW[i]
        return z, -v if ((x >> _S7) & _ONE) != 0 else v
    return _normal_edge(z, g, x)


@njit(cache=True, nogil=True, error_model="numpy")
def _normal_edge(z: np.uint64, g: np.uint64, x: np.uint64) -> tuple[np.uint64, float]:
    """The ziggurat outside the rectangles: the wedge tests and the tail, from draw x."""
    while True:
        i = np.int64(x & _LOW7)
        negative = ((x >> _S7) & _ONE) != 0
        j = np.int64(x >> _S12)
        v = float(j) * _ZW[i]
        if j < _ZK[i]:
            return z, -v if negative else v
        if i == 0:                             # the tail beyond r
            while True:
                z, u1 = uniform(z, g)
                z, u2 = uniform(z, g)
                t = -math.log(1.0 - u1) / _R
                y = -math.log(1.0 - u2)
                if y + y >= t * t:
                    break
            return z, -(_R + t) if negative else _R + t
        z, u = uniform(z, g)
        if _ZF[i] + u * (_ZF[i - 1] - _ZF[i]) < math.exp(-0.5 * v * v):
            return z, -v if negative else v
        z, x = next_u64(z, g)


@njit(cache=True, nogil=True, error_model="numpy")
def gamma(z: np.uint64, g: np.uint64, a: float) -> tuple[np.uint64, float]:
    """The next state and a Gamma(a, 1) variate, a >= 1 (Marsaglia & Tsang 2000)."""
    d = a - 1.0 / 3.0
    c = 1.0 / math.sqrt(9.0 * d)
    while True:
        z, x = normal(z, g)
        v = 1.0 + c * x
        if v <= 0.0:
            continue
        v = v * v * v
        z, u = uniform(z, g)
        xx = x * x
        if u < 1.0 - 0.0331 * xx * xx:
            return z, d * v
        if u > 0.0 and math.log(u) < 0.5 * xx + d * (1.0 - v + math.log(v)):
            return z, d * v


@njit(cache=True, nogil=True, error_model="numpy")
def beta(z: np.uint64, g: np.uint64, a: float, b: float) -> tuple[np.uint64, float]:
    """The next state and a Beta(a, b) variate, a, b >= 1: X/(X + Y), X ~ Gamma(a),
    Y ~ Gamma(b)."""
    z, x = gamma(z, g, a)
    z, y = gamma(z, g, b)
    return z, x / (x + y)


@njit(cache=True, nogil=True, error_model="numpy")
def log_gamma(z: np.uint64, g: np.uint64, a: float) -> tuple[np.uint64, float]:
    """The next state and the log of a Gamma(a, 1) variate, any a > 0: below 1, Marsaglia
    and Tsang's boost, Gamma(a + 1) * U^(1/a), added in logs (a tiny a would underflow)."""
    if a >= 1.0:
        z, x = gamma(z, g, a)
        return z, math.log(x)
    z, x = gamma(z, g, a + 1.0)
    z, u = uniform(z, g)
    return z, math.log(x) + math.log(1.0 - u) / a


@njit(cache=True, nogil=True, error_model="numpy")
def beta_any(z: np.uint64, g: np.uint64, a: float, b: float) -> tuple[np.uint64, float]:
    """The next state and a Beta(a, b) variate, any a, b > 0 (`beta` when both are >= 1;
    else from the logs of the two gamma variates, scaled by the larger)."""
    if a >= 1.0 and b >= 1.0:
        return beta(z, g, a, b)
    z, lx = log_gamma(z, g, a)
    z, ly = log_gamma(z, g, b)
    top = max(lx, ly)
    x, y = math.exp(lx - top), math.exp(ly - top)
    return z, x / (x + y)


@njit(cache=True, nogil=True)
def draws(kind: int, n: int, a: float, b: float, z: np.uint64, g: np.uint64) -> np.ndarray:
    """n draws of one stream (kind 0: uniform, 1: normal, 2: Gamma(a), 3: Beta(a, b), 4:
    Beta(a, b) of any parameters), for checking the samplers against numpy's."""
    out = np.empty(n)
    for i in range(n):
        if kind == 0:
            z, out[i] = uniform(z, g)
        elif kind == 1:
            z, out[i] = normal(z, g)
        elif kind == 2:
            z, out[i] = gamma(z, g, a)
        elif kind == 3:
            z, out[i] = beta(z, g, a, b)
        else:
            z, out[i] = beta_any(z, g, a, b)
    return out
