"""Correlative scan matching kernels (Olson, "Real-time correlative scan matching", ICRA 2009, as in
open_karto's ScanMatcher).

A *correlation grid* marks the cells hit by the reference scans with 100 and smears a Gaussian of
the smear deviation around each hit (cell value = max over hits). The response of a pose is the mean
grid value under the matched scan's points ÷ 100, in [0, 1]. Search positions are whole multiples
of the grid cell, so each angle's points become integer cell offsets computed once.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

OCCUPIED = 100


@njit(cache=True)
def valid_points(pts: NDArray[np.float64], vx: float, vy: float) -> NDArray[np.bool_]:
    """open_karto's FindValidPoints: keep a scan's world points that face the view point (vx, vy).

    Walking the points in beam order, a step of more than 0.1 m whose turn, seen from the view point,
    is clockwise marks the points since the last kept step as the far side of a surface.
    """
    n = pts.shape[0]
    keep = np.zeros(n, dtype=np.bool_)
    if n == 0:
        return keep
    fx, fy = pts[0, 0], pts[0, 1]
    trail = 0
    for k in range(n):
        cx, cy = pts[k, 0], pts[k, 1]
        if (fx - cx) ** 2 + (fy - cy) ** 2 > 0.01:
            a = vy - fy
            b = fx - vx
            c = fy * vx - fx * vy
            ss = cx * a + cy * b + c
            fx, fy = cx, cy
            if ss < 0.0:
                trail = k
            else:
                for t in range(trail, k):
                    keep[t] = True
                trail = k
    return keep


@njit(cache=True)
def smear_kernel(resolution: float, deviation: float) -> NDArray[np.uint8]:
    """Gaussian kernel of half-width ceil(2σ/res) cells, scaled to 0..100."""
    half = int(math.ceil(2.0 * deviation / resolution)) if deviation > 0 else 0
    k = np.zeros((2 * half + 1, 2 * half + 1), dtype=np.uint8)
    for i in range(-half, half + 1):
        for j in range(-half, half + 1):
            d2 = (i * resolution) ** 2 + (j * resolution) ** 2
            v = math.exp(-0.5 * d2 / (deviation * deviation)) if deviation > 0 else (1.0 if d2 == 0 else 0.0)
            k[i + half, j + half] = np.uint8(int(OCCUPIED * v))
    return k


@njit(cache=True)
def fill_grid(grid: NDArray[np.uint8], ox: float, oy: float, resolution: float, pts: NDArray[np.float64],
              kernel: NDArray[np.uint8]) -> None:
    """Mark world points (N, 2) in ``grid`` (rows = y) and smear them with ``kernel`` (max)."""
    h, w = grid.shape
    half = kernel.shape[0] // 2
    for k in range(pts.shape[0]):
        gx = int(math.floor((pts[k, 0] - ox) / resolution))
        gy = int(math.floor((pts[k, 1] - oy) / resolution))
        if gx < 0 or gy < 0 or gx >= w or gy >= h or grid[gy, gx] == OCCUPIED:
            continue
        for i in range(-half, half + 1):
            yy = gy + i
            if yy < 0 or yy >= h:
                continue
            for j in range(-half, half + 1):
                xx = gx + j
                if xx < 0 or xx >= w:
                    continue
                v = kernel[i + half, j + half]
                grid[yy, xx] = max(grid[yy, xx], v)


@njit(cache=True)
def correlate(grid: NDArray[np.uint8], ox: float, oy: float, resolution: float, local: NDArray[np.float64],
              cx: float, cy: float, cth: float, n_half: int, step: int, angles: NDArray[np.float64],
              penalize: bool, distance_variance: float, angle_variance: float, min_distance_penalty: float,
              min_angle_penalty: float) -> NDArray[np.float64]:
    """Responses (n_angles, n, n) of the sensor-frame points ``local`` at poses
    (cx + dx, cy + dy, cth + angle), dx, dy = (−n_half..n_half)·step cells.

    ``penalize`` applies open_karto's odometry penalty 1 − 0.2·d²/σ²_d (≥ min) × 1 − 0.2·Δθ²/σ²_θ (≥ min).
    Points are visited in the outer loop and translations in the inner ones, so each point reads a
    small patch of the grid row by row; points that fall off the grid count as zero.
    """
    h, w = grid.shape
    n = 2 * n_half + 1
    na = angles.shape[0]
    npts = local.shape[0]
    out = np.zeros((na, n, n))
    if npts == 0:
        return out
    gx0 = int(math.floor((cx - ox) / resolution))
    gy0 = int(math.floor((cy - oy) / resolution))
    fx = (cx - ox) / resolution - gx0  # sub-cell position of the centre
    fy = (cy - oy) / resolution - gy0
    span = (n - 1) * step
    acc = np.zeros((n, n), dtype=np.int32)  # ≤ 100 per point: int32 holds 2e7 points
    flat = grid.ravel()
    for a in range(na):
        th = cth + angles[a]
        c, s = math.cos(th), math.sin(th)
        acc[:, :] = 0
        for k in range(npts):
            px = c * local[k, 0] - s * local[k, 1]
            py = s * local[k, 0] + c * local[k, 1]
            x0 = gx0 - n_half * step + int(math.floor(fx + px / resolution))
            y0 = gy0 - n_half * step + int(math.floor(fy + py / resolution))
            if x0 >= 0 and y0 >= 0 and x0 + span < w and y0 + span < h:
                base = y0 * w + x0
                for iy in range(n):
                    b = base + iy * step * w
                    for ix in range(n):
                        acc[iy, ix] += flat[b + ix * step]
            else:
                for iy in range(n):
                    yy = y0 + iy * step
                    if yy < 0 or yy >= h:
                        continue
                    for ix in range(n):
                        xx = x0 + ix * step
                        if 0 <= xx < w:
                            acc[iy, ix] += grid[yy, xx]
        ap = 1.0
        if penalize:
            ap = max(1.0 - 0.2 * angles[a] * angles[a] / angle_variance, min_angle_penalty)
        for iy in range(n):
            dy = (iy - n_half) * step * resolution
            for ix in range(n):
                r = acc[iy, ix] / (npts * OCCUPIED)
                if penalize and r > 0.0:
                    dx = (ix - n_half) * step * resolution
                    dp = max(1.0 - 0.2 * (dx * dx + dy * dy) / distance_variance, min_distance_penalty)
                    r *= dp * ap
                out[a, iy, ix] = r
    return out


@njit(cache=True)
def valid_points_many(pts: NDArray[np.float64], starts: NDArray[np.int64], vx: float, vy: float) -> NDArray[np.bool_]:
    """:func:`valid_points` for several scans stored back to back (scan k is pts[starts[k]:starts[k+1]])."""
    keep = np.zeros(pts.shape[0], dtype=np.bool_)
    for k in range(starts.shape[0] - 1):
        a, b = starts[k], starts[k + 1]
        if b > a:
            keep[a:b] = valid_points(pts[a:b], vx, vy)
    return keep
