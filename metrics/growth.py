"""How a mapper's CPU per scan changes along a log: whether its cost stays flat in log length.

- :func:`binned_cpu`: the scans cut into bins of equal count, the mean CPU per scan of each bin;
- :func:`cpu_growth`: the mean CPU per scan of the last quarter of the scans over the first quarter's,
  and the trend of the bin means, a Theil–Sen slope (Sen 1968, robust to the few scans that carry a
  map update or a loop closure) times the log's length, relative to the mean: 0 is flat, 1 means the
  last scans cost one whole mean more than the first;
- for a graph mapper, its back end: each run's CPU against the graph's nodes as a log-log least-squares
  exponent (1: linear in the graph, as a sparse solver on a pose chain should be), and the back end's
  share of all mapping CPU.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import stats


@dataclass(frozen=True, slots=True)
class CpuGrowth:
    scans: int
    mean_ms: float  # CPU per scan over the whole log
    first_quarter_ms: float
    last_quarter_ms: float
    ratio: float  # last quarter / first quarter
    trend: float  # Theil–Sen slope of the bin means × scans / mean
    backend_runs: int  # back-end runs of a graph mapper (0: none, or not a graph mapper)
    backend_share: float | None  # back-end CPU / all mapping CPU
    backend_exponent: float | None  # d log(CPU of a run) / d log(nodes); None below 3 runs of distinct sizes

    def as_dict(self) -> dict[str, float | int | None]:
        return asdict(self)


def binned_cpu(cpu_ns: NDArray[np.int64], bins: int = 50) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Bin centres (scan index) and the mean CPU per scan (ms) of each of ``bins`` bins of equal scan count."""
    n = int(cpu_ns.shape[0])
    if n == 0:
        return np.zeros(0), np.zeros(0)
    b = max(1, min(bins, n))
    edges = np.linspace(0, n, b + 1).round().astype(np.int64)
    ms = np.asarray(cpu_ns, dtype=np.float64) * 1e-6
    sums = np.add.reduceat(ms, edges[:-1])
    return 0.5 * (edges[:-1] + edges[1:] - 1), sums / np.diff(edges)


def cpu_growth(cpu_ns: NDArray[np.int64], backend_runs: Sequence[Sequence[float]] = (), bins: int = 50
               ) -> CpuGrowth:
    """The growth figures of one run; ``backend_runs`` rows are (scan index, nodes, CPU s), as a graph
    mapper reports them in its run info."""
    n = int(cpu_ns.shape[0])
    if n < 8:
        raise ValueError(f"CPU growth needs at least 8 scans, got {n}")
    ms = np.asarray(cpu_ns, dtype=np.float64) * 1e-6
    q = n // 4
    first, last = float(ms[:q].mean()), float(ms[-q:].mean())
    mean = float(ms.mean())
    x, y = binned_cpu(cpu_ns, bins)
    slope = float(stats.theilslopes(y, x)[0]) if len(x) >= 2 else 0.0
    runs = np.asarray(backend_runs, dtype=np.float64).reshape(-1, 3)
    share = float(runs[:, 2].sum()) / (mean * 1e-3 * n) if len(runs) and mean > 0 else None
    exponent = None
    ok = (runs[:, 1] > 0) & (runs[:, 2] > 0)
    if len(np.unique(runs[ok, 1])) >= 3:
        exponent = float(np.polyfit(np.log(runs[ok, 1]), np.log(runs[ok, 2]), 1)[0])
    return CpuGrowth(n, mean, first, last, last / first if first > 0 else math.inf,
                     slope * n / mean if mean > 0 else 0.0, len(runs), share, exponent)
