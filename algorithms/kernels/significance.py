"""The paired significance of one pose's per-beam gain over another's (a witness's evidence, :mod:`..evidence`)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True)
def gain_z(gain: NDArray[np.float64], batches: int) -> float:
    """How many standard errors the summed per-beam gain of one pose over another (in log-likelihood, or a
    fall in squared residual) lies above zero: Vuong's (1989) paired statistic for two models of the same
    observations, its standard error from the sums of ``batches`` runs of consecutive beams (batch means,
    Schmeiser 1982), since neighbouring beams on one surface err together and their spread alone would call a
    shift of noise significant. inf where every batch gains the same (a gain without spread), 0 where nothing
    is gained."""
    n = gain.shape[0]
    b = min(batches, n)
    total = 0.0
    for i in range(n):
        total += gain[i]
    if b < 2 or total <= 0.0:
        return 0.0 if total <= 0.0 else math.inf
    sums = np.zeros(b)
    q, r = divmod(n, b)  # np.array_split's runs: the first r one beam longer
    for i in range(n):
        sums[i // (q + 1) if i < r * (q + 1) else r + (i - r * (q + 1)) // q] += gain[i]
    mean = total / b
    ss = 0.0
    for j in range(b):
        ss += (sums[j] - mean) ** 2
    se = math.sqrt(b * ss / (b - 1))
    return total / se if se > 0.0 else math.inf
