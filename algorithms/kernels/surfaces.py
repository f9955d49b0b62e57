"""A scan's hits joined into the surfaces they sample, for correlation grids.

A grid built from bare hits is dense where its scans saw a surface head-on and dotted where they saw it at
a grazing angle, far away. A point of the new scan scores more the denser the reference there, so a match
is pulled towards where the reference scans stood: in a featureless corridor, backwards, scan after scan.
Joining adjacent hits of one surface makes the reference as continuous at a grazing angle as head-on.

Two hits of adjacent beams (bearing step at most ``max_gap``) are one surface if they lie no farther apart
than the adaptive breakpoint distance of Borges & Aldon ("Line extraction in 2D range images for mobile
robotics", J. Intell. Robot. Syst. 40, 2004): r·sin Δφ / sin(λ − Δφ) + 3σ_r, the gap a plane seen at the
incidence λ leaves between them, and if the hits on either side (of adjacent beams too) lie within 3σ_r of the
line through them (one at least, so a wall's last gap before a no-return is joined too), so an edge or a depth
jump is never bridged. The gap is filled with points every ``spacing``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True)
def _fill_count(d: float, spacing: float) -> int:
    return int(math.ceil(d / spacing)) - 1 if d > spacing else 0


@njit(cache=True)
def _off_line(local: NDArray[np.float64], i: int, j: int, k: int) -> float:
    """Distance of hit k from the line through hits i and j."""
    dx, dy = local[j, 0] - local[i, 0], local[j, 1] - local[i, 1]
    n = math.sqrt(dx * dx + dy * dy)
    return abs(dx * (local[k, 1] - local[i, 1]) - dy * (local[k, 0] - local[i, 0])) / n


@njit(cache=True)
def _adjacent(local: NDArray[np.float64], i: int, ox: float, oy: float, max_gap: float) -> bool:
    step = abs(math.atan2(local[i + 1, 1] - oy, local[i + 1, 0] - ox) - math.atan2(local[i, 1] - oy, local[i, 0] - ox))
    if step > math.pi:
        step = 2.0 * math.pi - step
    return step <= max_gap


@njit(cache=True)
def _joined(local: NDArray[np.float64], i: int, ox: float, oy: float, max_gap: float, incidence: float,
            noise3: float, min_gap: float) -> float:
    """The distance between hits i and i + 1 if they are one surface and further apart than ``min_gap``, else −1.
    One surface: adjacent beams, within the breakpoint distance, and the hits on either side (of adjacent beams;
    at least one) lie within ``noise3`` of the line through them (a surface that goes on, not an edge)."""
    n = local.shape[0]
    ax, ay = local[i, 0] - ox, local[i, 1] - oy
    bx, by = local[i + 1, 0] - ox, local[i + 1, 1] - oy
    step = abs(math.atan2(by, bx) - math.atan2(ay, ax))
    if step > math.pi:
        step = 2.0 * math.pi - step
    if step > max_gap or step >= incidence:
        return -1.0
    r = min(math.sqrt(ax * ax + ay * ay), math.sqrt(bx * bx + by * by))
    d = math.sqrt((bx - ax) ** 2 + (by - ay) ** 2)
    if d <= min_gap or d > r * math.sin(step) / math.sin(incidence - step) + noise3:
        return -1.0
    # the surface goes on: every neighbouring hit of an adjacent beam lies on the line, and there is one
    before = i >= 1 and _adjacent(local, i - 1, ox, oy, max_gap)
    after = i + 2 < n and _adjacent(local, i + 1, ox, oy, max_gap)
    if not (before or after):
        return -1.0
    if before and _off_line(local, i, i + 1, i - 1) > noise3:
        return -1.0
    if after and _off_line(local, i, i + 1, i + 2) > noise3:
        return -1.0
    return d


@njit(cache=True)
def join_surfaces(local: NDArray[np.float64], ox: float, oy: float, max_gap: float, incidence: float,
                  noise3: float, spacing: float, min_gap: float = 0.0) -> NDArray[np.float64]:
    """The hits ``local`` (N, 2, beam order, base frame; the sensor at (ox, oy)) with the gaps wider than
    ``min_gap`` between adjacent hits of one surface filled every ``spacing``, in beam order."""
    n = local.shape[0]
    extra = 0
    for i in range(n - 1):
        d = _joined(local, i, ox, oy, max_gap, incidence, noise3, min_gap)
        if d > 0.0:
            extra += _fill_count(d, spacing)
    out = np.empty((n + extra, 2))
    k = 0
    for i in range(n):
        out[k, 0], out[k, 1] = local[i, 0], local[i, 1]
        k += 1
        if i == n - 1:
            break
        d = _joined(local, i, ox, oy, max_gap, incidence, noise3, min_gap)
        if d > 0.0:
            m = _fill_count(d, spacing)
            for j in range(1, m + 1):
                t = j / (m + 1)
                out[k, 0] = local[i, 0] + t * (local[i + 1, 0] - local[i, 0])
                out[k, 1] = local[i, 1] + t * (local[i + 1, 1] - local[i, 1])
                k += 1
    return out
