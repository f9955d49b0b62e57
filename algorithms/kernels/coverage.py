"""Which points of a new scan the reference scans have seen (the space they observed, not only their hits).

A correlation grid knows only the reference scans' hits. A point of the new scan that lies where no
reference beam reached (beyond their range, in a no-return gap, outside their field of view) scores
nothing at the right pose, but something wherever a shift lays it on a mapped surface. Its pull is one-sided:
in a featureless corridor the new scan's far end lies beyond the mapped walls, so a shift backwards always
gains, and the match drifts backwards scan after scan. Olson (ICRA 2009) scores such cells by the map's prior
rather than as misses; here they simply do not vote.

A reference scan is kept as the bearings (sorted, base-frame orientation, from the sensor's origin) and
ranges of its hits. A point is seen by it if it lies between two adjacent hits in bearing, no farther apart
than ``max_gap`` (a larger gap is a no-return gap or the edge of the field of view), and no farther than the
farther of the two plus ``depth_tolerance`` (behind the reference's surface by more than the match can move,
it cannot be that surface).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

TWO_PI = 2.0 * math.pi


@njit(cache=True)
def _seen_by(qx: float, qy: float, bearings: NDArray[np.float64], ranges: NDArray[np.float64], a: int, b: int,
             max_gap: float, depth_tolerance: float) -> bool:
    n = b - a
    if n < 2:
        return False
    bearing = math.atan2(qy, qx)
    dist = math.sqrt(qx * qx + qy * qy)
    # first index with bearings[i] > bearing
    lo, hi = a, b
    while lo < hi:
        mid = (lo + hi) // 2
        if bearings[mid] > bearing:
            hi = mid
        else:
            lo = mid + 1
    if a < lo < b:
        i, j = lo - 1, lo
        gap = bearings[j] - bearings[i]
    else:  # outside the sorted span: between the last and the first hit, across ±π
        i, j = b - 1, a
        gap = bearings[j] + TWO_PI - bearings[i]
    if gap > max_gap:
        return False
    return dist <= max(ranges[i], ranges[j]) + depth_tolerance


@njit(cache=True)
def seen_points(world: NDArray[np.float64], sensor_poses: NDArray[np.float64], bearings: NDArray[np.float64],
                ranges: NDArray[np.float64], starts: NDArray[np.int64], max_gaps: NDArray[np.float64],
                depth_tolerance: float) -> NDArray[np.bool_]:
    """For each world point (M, 2): whether any reference scan saw it. Reference r has its sensor at
    ``sensor_poses[r]`` (x, y, heading of the base) and its hits' bearings and ranges in
    ``[starts[r], starts[r + 1])``, bearings sorted. The last references are tried first (the newest see most)."""
    m = world.shape[0]
    out = np.zeros(m, dtype=np.bool_)
    nr = sensor_poses.shape[0]
    for k in range(m):
        for r in range(nr - 1, -1, -1):
            dx = world[k, 0] - sensor_poses[r, 0]
            dy = world[k, 1] - sensor_poses[r, 1]
            c, s = math.cos(sensor_poses[r, 2]), math.sin(sensor_poses[r, 2])
            if _seen_by(c * dx + s * dy, -s * dx + c * dy, bearings, ranges, starts[r], starts[r + 1],
                        max_gaps[r], depth_tolerance):
                out[k] = True
                break
    return out
