"""Paired comparison of two setups over the seeds they share.

Two setups run on the same log with the same seed see the same simulated noise, so their difference
is paired: the seed-to-seed spread of either setup cancels. The mean difference gets a bootstrap
confidence interval over seeds (Efron & Tibshirani 1993, ch. 13, percentile interval; resampling
seeds, never runs) and a Wilcoxon signed-rank p-value (Wilcoxon 1945). A setup counts as better or
worse only when the interval excludes zero; otherwise the two are not told apart at that level, which
is what a table of means alone cannot say.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import stats


@dataclass(frozen=True, slots=True)
class Paired:
    """``b`` against ``a`` on one value (lower is better), over ``n`` shared seeds."""

    n: int
    mean_a: float
    mean_b: float
    diff: float  # mean of b - a
    lo: float  # confidence interval of the mean difference
    hi: float
    p_value: float  # Wilcoxon signed-rank, two-sided; NaN below 2 non-zero differences
    wins: int  # seeds where b < a
    losses: int  # seeds where b > a

    @property
    def ratio(self) -> float:
        return self.mean_b / self.mean_a if self.mean_a else math.nan

    @property
    def verdict(self) -> str:
        if self.n < 2 or not (math.isfinite(self.lo) and math.isfinite(self.hi)):
            return "too few seeds"
        if self.hi < 0.0:
            return "better"
        if self.lo > 0.0:
            return "worse"
        return "no difference"


def paired(a: NDArray[np.float64], b: NDArray[np.float64], level: float = 0.95, resamples: int = 4000,
           seed: int = 0) -> Paired:
    """Compare ``b`` with ``a``; element i of each is the same seed. Non-finite pairs are left out."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(f"paired values need equal 1-D shapes, got {a.shape} and {b.shape}")
    keep = np.isfinite(a) & np.isfinite(b)
    a, b = a[keep], b[keep]
    d = b - a
    n = len(d)
    if n == 0:
        return Paired(0, math.nan, math.nan, math.nan, math.nan, math.nan, math.nan, 0, 0)
    lo = hi = math.nan
    if n >= 2:
        if np.all(d == d[0]):
            lo = hi = float(d[0])
        else:
            rng = np.random.default_rng(seed)
            idx = rng.integers(0, n, size=(resamples, n))
            means = d[idx].mean(axis=1)
            tail = (1.0 - level) / 2.0
            lo, hi = (float(q) for q in np.quantile(means, [tail, 1.0 - tail]))
    nz = d[d != 0.0]
    p = float(stats.wilcoxon(nz).pvalue) if len(nz) >= 2 else math.nan
    return Paired(n, float(a.mean()), float(b.mean()), float(d.mean()), lo, hi, p,
                  int((d < 0).sum()), int((d > 0).sum()))
