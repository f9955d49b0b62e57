"""What a log's unexpected short returns say about people walking past: their size and their speed.

A person at the laser's height is, to the catalogue's ``moving-people`` effect, a circle of radius r. Seen
from distance d to its centre it covers adjacent beams over an angle w = 2 asin(r / d), and the nearest of
them reads d - r. A run of k adjacent beams all short of the mapped surface (beyond the gate), whose two
neighbours read the surface itself, is such a shadow: with s = sin(k Δθ / 2) (k Δθ is an unbiased width: a
circle spanning w radians covers w / Δθ beams on average) and m its nearest range, r = m s / (1 - s). A
neighbour with nothing in range for the log and the twin alike counts as background too. Runs cut by a
depth edge of the twin, a dropout or another shadow are left out, so a person half behind a
corner does not shrink the estimate; the median over runs is the radius.

The centre of each shadow, at m + r along its middle beam in the map frame, is matched to the nearest
centre a fixed lag later (:data:`LAG_S`, long enough that the step dwarfs the centre's quantisation of
about d Δθ / 2); the median step over the lag is the walking speed. A fixed object the map lacks (moved
furniture) gives a speed near zero. Both come with a 95 % bootstrap interval of the median (seeded).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .laser import EDGE_JUMP_M, GATE_M
from .pairing import Pair

MIN_BEAMS = 3  # shorter runs are as often noise or a chair leg as a person
LAG_S = 0.3  # between the scans whose shadow centres are matched
MAX_SPEED_MPS = 3.0  # a match further than this over the lag (plus the quantisation) is another object
BOOTSTRAP = 200


@dataclass(frozen=True, slots=True)
class Shadows:
    """The log's person-like shadows and what they give."""

    runs: int  # shadows measured
    radius_m: float  # median radius (nan: no shadow)
    radius_ci: tuple[float, float]
    matches: int  # centre matches over the lag
    speed_mps: float  # median speed (nan: no match)
    speed_ci: tuple[float, float]


def _runs(short: NDArray[np.bool_], background: NDArray[np.bool_]) -> tuple[NDArray[np.int64], ...]:
    """(scan, first beam, length) of every maximal run of ``short`` beams whose neighbours are both
    ``background``."""
    n, b = short.shape
    pad = np.zeros((n, b + 2), dtype=np.int8)
    pad[:, 1:-1] = short
    d = np.diff(pad, axis=1)
    si, sb = np.nonzero(d == 1)  # run starts (beam index)
    ei, eb = np.nonzero(d == -1)  # one past each run's end; row-major order pairs them up
    length = eb - sb
    left, right = sb - 1, eb
    ok = (left >= 0) & (right < b)
    ok[ok] &= background[si[ok], left[ok]] & background[si[ok], right[ok]]
    return si[ok], sb[ok], length[ok]


def _median_ci(x: NDArray[np.float64], seed: int) -> tuple[float, tuple[float, float]]:
    if x.size == 0:
        return math.nan, (math.nan, math.nan)
    rng = np.random.default_rng(seed)
    meds = np.median(x[rng.integers(x.size, size=(BOOTSTRAP, x.size))], axis=1)
    lo, hi = np.percentile(meds, [2.5, 97.5])
    return float(np.median(x)), (float(lo), float(hi))


def shadows(p: Pair, seed: int = 0) -> Shadows:
    """The shadows of ``p``'s log (see the module docstring)."""
    _, boundary = p.depth_edges(EDGE_JUMP_M)
    near_edge = np.zeros(p.real.shape, dtype=bool)
    near_edge[:, :-1] |= boundary
    near_edge[:, 1:] |= boundary
    real = p.real.astype(np.float64)
    with np.errstate(invalid="ignore"):
        hit = np.isfinite(real) & (real >= p.range_min) & (real < p.range_max)
        e = real - p.twin
        short = hit & ~np.isnan(p.twin) & ~near_edge & (e < -GATE_M)
        # the mapped surface, or nothing in range for both (a person against the end of a long corridor)
        background = ((p.usable() & (np.abs(e) <= GATE_M)) | (~hit & ~p.twin_hit() & ~np.isnan(p.twin))) & ~near_edge
    scan, first, k = _runs(short, background)
    keep = k >= MIN_BEAMS
    scan, first, k = scan[keep], first[keep], k[keep]
    if scan.size == 0:
        return Shadows(0, math.nan, (math.nan, math.nan), 0, math.nan, (math.nan, math.nan))
    step = float(np.median(np.abs(np.diff(p.angles)))) if p.angles.size > 1 else 0.0
    nearest = np.array([real[i, j:j + n].min() for i, j, n in zip(scan, first, k, strict=True)])
    s = np.sin(np.minimum(k * step / 2.0, math.pi / 2 - 1e-3))
    radius = nearest * s / (1.0 - s)
    r_med, r_ci = _median_ci(radius, seed)
    # centres in the map frame, matched across the lag
    mid = (p.angles[first] + p.angles[first + k - 1]) / 2.0
    a = p.laser_poses[scan, 2] + mid
    dist = nearest + r_med
    cx, cy = p.laser_poses[scan, 0] + dist * np.cos(a), p.laser_poses[scan, 1] + dist * np.sin(a)
    t = p.stamps_ns.astype(np.float64) * 1e-9
    period = float(np.median(np.diff(t))) if t.size > 1 else math.inf
    lag = max(int(round(LAG_S / period)), 1) if math.isfinite(period) and period > 0 else 1
    speeds = []
    order = np.argsort(scan, kind="stable")
    scan_s, cx_s, cy_s = scan[order], cx[order], cy[order]
    starts = np.searchsorted(scan_s, np.arange(p.scans + 1))
    for i in np.unique(scan_s):
        j = i + lag
        if j >= p.scans:
            break
        a0, a1 = starts[i], starts[i + 1]
        b0, b1 = starts[j], starts[j + 1]
        if b1 == b0:
            continue
        dt = t[j] - t[i]
        if dt <= 0:
            continue
        gate = MAX_SPEED_MPS * dt + 2.0 * dist[order][a0:a1].max() * step
        dx = cx_s[a0:a1, None] - cx_s[None, b0:b1]
        dy = cy_s[a0:a1, None] - cy_s[None, b0:b1]
        dd = np.hypot(dx, dy).min(axis=1)
        speeds.extend((dd[dd < gate] / dt).tolist())
    v = np.asarray(speeds, dtype=np.float64)
    v_med, v_ci = _median_ci(v, seed + 1)
    return Shadows(int(scan.size), r_med, r_ci, int(v.size), v_med, v_ci)
