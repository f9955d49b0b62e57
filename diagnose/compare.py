"""One statistic, measured the same way on the log and on its twin, with its uncertainty.

Samples along a log are correlated in time, so the uncertainty comes from a moving-block bootstrap
(Künsch 1989) over units (scans, or odometry segments) with blocks of about n^(1/3) units (Politis &
White 2004's rate), drawing the *same* blocks for the log and the twin: the twin replays the log's stamps,
so unit k of one is unit k of the other, and the bootstrap is of the paired difference.

A statistic is *significant* when the difference is beyond the twin's fidelity (``tolerance``: what the
simulator cannot reproduce even without any effect, e.g. half a cell of a grid world) by more than
:data:`Z_SIGNIFICANT` standard errors. Its ``score`` is that excess in standard errors (floored at a tenth
of the tolerance, and widened by ``spread``: how far the difference moves when the reference moves within
its own uncertainty, i.e. a grid map shifted by half a cell, or another mapper's estimate), so scores of
different statistics and stages compare.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import stats

Z_SIGNIFICANT = 3.0
BOOTSTRAP_REPLICATES = 200

Reducer = Callable[[NDArray[np.int64]], tuple[float, float]]  # unit indices -> (real, twin)


@dataclass(frozen=True, slots=True)
class Statistic:
    """A statistic of one stage, on the log (``real``) and on the twin, with the difference's uncertainty."""

    stage: str
    name: str
    unit: str
    real: float
    twin: float
    ci_low: float  # 95 % bootstrap interval of real - twin
    ci_high: float
    se: float  # bootstrap standard error of real - twin
    tolerance: float  # |real - twin| the twin cannot resolve
    wasserstein: float | None = None  # between the per-sample distributions, in ``unit``
    ks_p: float | None = None  # two-sample Kolmogorov-Smirnov p-value
    samples: int = 0
    spread: float = 0.0  # how far the difference moves within the reference's own uncertainty (see below)

    @property
    def difference(self) -> float:
        return self.real - self.twin

    @property
    def score(self) -> float:
        """The excess of |real - twin| over the tolerance, in standard errors; the error has a floor of a
        tenth of the tolerance, so that a deterministic difference scores finitely (10 per tolerance)."""
        d = abs(self.difference)
        if not math.isfinite(d):
            return 0.0
        excess = max(0.0, d - self.tolerance)
        floor = self.tolerance / 10.0
        return excess / max(math.sqrt(self.se**2 + floor**2 + self.spread**2), 1e-12) if excess > 0 else 0.0

    @property
    def significant(self) -> bool:
        return self.score > Z_SIGNIFICANT

    def as_dict(self) -> dict[str, object]:
        return {"stage": self.stage, "name": self.name, "unit": self.unit, "real": _f(self.real),
                "twin": _f(self.twin), "difference": _f(self.difference), "ci95": [_f(self.ci_low), _f(self.ci_high)],
                "se": _f(self.se), "tolerance": _f(self.tolerance), "wasserstein": _f(self.wasserstein),
                "ks_p": _f(self.ks_p), "samples": self.samples, "reference_spread": _f(self.spread),
                "score": _f(self.score),
                "significant": self.significant}


def _f(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def block_indices(n: int, rng: np.random.Generator, block: int | None = None) -> NDArray[np.int64]:
    """One moving-block bootstrap draw of ``n`` unit indices."""
    if n <= 0:
        return np.zeros(0, dtype=np.int64)
    b = max(1, min(n, block or round(n ** (1.0 / 3.0))))
    starts = rng.integers(0, n - b + 1, size=math.ceil(n / b))
    return (starts[:, None] + np.arange(b)[None, :]).ravel()[:n]


def measure(stage: str, name: str, unit: str, n_units: int, reduce: Reducer, tolerance: float, seed: int,
            real_samples: NDArray[np.floating] | None = None, twin_samples: NDArray[np.floating] | None = None
            ) -> Statistic:
    """``reduce`` over all units gives the statistic; over bootstrap draws, its uncertainty.

    ``real_samples`` and ``twin_samples`` (the per-sample values behind it, if it has a distribution) give the
    Wasserstein distance and the KS test.
    """
    real, twin = reduce(np.arange(n_units, dtype=np.int64))
    rng = np.random.default_rng(np.random.SeedSequence([seed, *name.encode()]))
    diffs = []
    for _ in range(BOOTSTRAP_REPLICATES if n_units > 1 else 0):
        r, t = reduce(block_indices(n_units, rng))
        if math.isfinite(r - t):
            diffs.append(r - t)
    d = np.asarray(diffs)
    if d.size >= 10:
        lo, hi = np.percentile(d, [2.5, 97.5])
        se = float(d.std(ddof=1))
    else:
        lo = hi = se = math.nan
    w = ks = None
    if real_samples is not None and twin_samples is not None:
        a = np.asarray(real_samples, dtype=np.float64)
        b = np.asarray(twin_samples, dtype=np.float64)
        a, b = a[np.isfinite(a)], b[np.isfinite(b)]
        if a.size and b.size:
            w = float(stats.wasserstein_distance(a, b))
            ks = float(stats.ks_2samp(a, b).pvalue)
    return Statistic(stage, name, unit, float(real), float(twin), float(lo), float(hi),
                     se if math.isfinite(se) else math.inf, float(tolerance), w, ks, int(n_units))
