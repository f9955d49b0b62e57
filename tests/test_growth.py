"""CPU growth along a log (smokenav.metrics.growth) on series whose growth is known."""

from __future__ import annotations

import numpy as np
import pytest

from smokenav.metrics.growth import binned_cpu, cpu_growth


def _series(n: int, per_scan_ms, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    base = np.asarray(per_scan_ms, dtype=np.float64) * np.ones(n)
    heavy = rng.random(n) < 0.1  # a map update now and then: 6x the scan (hector on Intel: 9 % of scans)
    ms = base * rng.lognormal(0.0, 0.3, n) * np.where(heavy, 6.0, 1.0)
    return np.rint(ms * 1e6).astype(np.int64)


def test_a_flat_series_has_no_growth_and_a_linear_one_has_its_slope() -> None:
    n = 20000
    # the sampling error of both figures comes from how many heavy scans fall in each part: over eight seeds
    # of this model the flat series gave ratios 0.94-1.02 and trends -0.09 to +0.03
    flat = cpu_growth(_series(n, 0.05))
    assert abs(flat.ratio - 1.0) < 0.1 and abs(flat.trend) < 0.15
    # cost rising linearly from 1 to 3 units: the last quarter's mean over the first's is 2.75 / 1.25, and the
    # rise over the log is 2 units against a mean of 2 (the heavy scans scale with it)
    i = np.arange(n)
    g = cpu_growth(_series(n, 0.05 * (1.0 + 2.0 * i / (n - 1)), seed=1))
    assert g.ratio == pytest.approx(2.75 / 1.25, rel=0.1)
    assert g.trend == pytest.approx(1.0, abs=0.15)
    assert g.backend_runs == 0 and g.backend_share is None and g.backend_exponent is None


def test_the_back_end_exponent_and_share() -> None:
    n = 10000
    cpu = _series(n, 0.1)
    nodes = np.array([200, 500, 900, 1500, 2400])
    runs = [(int(k * 4), int(v), 2e-5 * v ** 1.5) for k, v in zip(nodes, nodes, strict=True)]
    g = cpu_growth(cpu, runs)
    assert g.backend_runs == 5 and g.backend_exponent == pytest.approx(1.5, abs=1e-9)
    assert g.backend_share == pytest.approx(sum(r[2] for r in runs) / (cpu.sum() * 1e-9))
    # two sizes say nothing of an exponent
    assert cpu_growth(cpu, runs[:2]).backend_exponent is None


def test_bins_cover_every_scan_once() -> None:
    cpu = np.arange(1, 1001, dtype=np.int64) * 1000
    x, y = binned_cpu(cpu, 7)
    edges = np.linspace(0, 1000, 8).round().astype(int)
    assert len(x) == 7 and np.allclose(y * np.diff(edges), [cpu[a:b].sum() * 1e-6 for a, b in zip(edges[:-1], edges[1:])])
    with pytest.raises(ValueError, match="at least 8 scans"):
        cpu_growth(cpu[:5])
