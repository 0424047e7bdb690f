"""Two-sample tests for the baselines' statistical checks (no scipy needed)."""

from __future__ import annotations

import math

import numpy as np


def chi2_sf(x: float, df: int) -> float:
    """P(chi2_df >= x), by the Wilson-Hilferty normal approximation (good to a few
    per cent of the p-value for df >= 3, plenty for a threshold of 0.001)."""
    if x <= 0:
        return 1.0
    z = ((x / df) ** (1 / 3) - (1 - 2 / (9 * df))) / math.sqrt(2 / (9 * df))
    return 0.5 * math.erfc(z / math.sqrt(2))


def homogeneity_p(a: np.ndarray, b: np.ndarray) -> float:
    """Chi-square test that two count vectors over the same categories come from one
    distribution (categories with fewer than 5 expected in total are pooled)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    total = a + b
    small = total < 10
    if small.any():
        a = np.append(a[~small], a[small].sum())
        b = np.append(b[~small], b[small].sum())
        total = a + b
        keep = total > 0
        a, b, total = a[keep], b[keep], total[keep]
    if a.size < 2:
        return 1.0
    na, nb = a.sum(), b.sum()
    ea, eb = total * na / (na + nb), total * nb / (na + nb)
    stat = float(((a - ea) ** 2 / ea).sum() + ((b - eb) ** 2 / eb).sum())
    return chi2_sf(stat, int(a.size) - 1)


def welch_p(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided p-value of equal means (normal approximation, large samples)."""
    va, vb = a.var(ddof=1) / a.size, b.var(ddof=1) / b.size
    if va + vb == 0.0:
        return 1.0 if a.mean() == b.mean() else 0.0
    z = abs(a.mean() - b.mean()) / math.sqrt(va + vb)
    return math.erfc(z / math.sqrt(2.0))


def ks_p(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sample Kolmogorov-Smirnov p-value (asymptotic)."""
    both = np.concatenate([a, b])
    fa = np.searchsorted(np.sort(a), both, side="right") / a.size
    fb = np.searchsorted(np.sort(b), both, side="right") / b.size
    d = float(np.abs(fa - fb).max())
    if d == 0.0:
        return 1.0
    en = math.sqrt(a.size * b.size / (a.size + b.size))
    lam = (en + 0.12 + 0.11 / en) * d
    p = 2.0 * sum((-1) ** (k - 1) * math.exp(-2.0 * k * k * lam * lam) for k in range(1, 101))
    return min(1.0, max(0.0, p))
