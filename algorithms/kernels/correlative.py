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
def _centre_cell(cx: float, cy: float, ox: float, oy: float, resolution: float) -> tuple[int, int, float, float]:
    """The grid cell of the search centre and the centre's position inside it (in cells)."""
    gx0 = int(math.floor((cx - ox) / resolution))
    gy0 = int(math.floor((cy - oy) / resolution))
    return gx0, gy0, (cx - ox) / resolution - gx0, (cy - oy) / resolution - gy0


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
    gx0, gy0, fx, fy = _centre_cell(cx, cy, ox, oy, resolution)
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


@njit(cache=True)
def window_max(grid: NDArray[np.uint8], width: int) -> NDArray[np.uint8]:
    """m[y, x] = max of grid[y:y+width, x:x+width] (clipped at the edges); van Herk / Gil-Werman, O(1) a cell."""
    h, w = grid.shape
    tmp = np.empty((h, w), dtype=np.uint8)
    g = np.empty(max(h, w) + width, dtype=np.uint8)
    r = np.empty(max(h, w) + width, dtype=np.uint8)
    for y in range(h):  # along rows
        _line_max(grid[y], w, width, g, r, tmp[y])
    # along columns, a whole row at a time (contiguous)
    m = h + width
    gr = np.zeros((m, w), dtype=np.uint8)
    rr = np.zeros((m, w), dtype=np.uint8)
    for y in range(m):
        if y < h:
            if y % width == 0:
                gr[y] = tmp[y]
            else:
                for x in range(w):
                    gr[y, x] = max(gr[y - 1, x], tmp[y, x])
        elif y % width != 0:
            gr[y] = gr[y - 1]
    for y in range(m - 1, -1, -1):
        last = y % width == width - 1 or y == m - 1
        if y < h:
            if last:
                rr[y] = tmp[y]
            else:
                for x in range(w):
                    rr[y, x] = max(rr[y + 1, x], tmp[y, x])
        elif not last:
            rr[y] = rr[y + 1]
    out = np.empty((h, w), dtype=np.uint8)
    for y in range(h):
        for x in range(w):
            out[y, x] = max(rr[y, x], gr[y + width - 1, x])
    return out


@njit(cache=True)
def _line_max(src: NDArray[np.uint8], n: int, width: int, g: NDArray[np.uint8], r: NDArray[np.uint8],
              dst: NDArray[np.uint8]) -> None:
    m = n + width  # padded with zeros past the end
    for i in range(m):
        v = src[i] if i < n else np.uint8(0)
        g[i] = v if i % width == 0 else max(g[i - 1], v)
    for i in range(m - 1, -1, -1):
        v = src[i] if i < n else np.uint8(0)
        r[i] = v if (i % width == width - 1 or i == m - 1) else max(r[i + 1], v)
    for x in range(n):
        dst[x] = max(r[x], g[x + width - 1])


@njit(cache=True)
def correlate_pruned(grid: NDArray[np.uint8], wmax: NDArray[np.uint8], block: int, ox: float, oy: float,
                     resolution: float, local: NDArray[np.float64], cx: float, cy: float, cth: float, n_half: int,
                     step: int, angles: NDArray[np.float64], slack: float) -> NDArray[np.float64]:
    """:func:`correlate` without penalties, by branch and bound over blocks of block × block positions.

    ``wmax`` is :func:`window_max` of ``grid`` over (block − 1)·step + 1 cells, so a block's sum of
    ``wmax`` under the points bounds every response in it. Blocks are evaluated best bound first until
    the bound falls below the best response minus ``slack``; positions left out are returned as 0
    (their true response is below best − slack, so neither the best pose nor a covariance built from
    responses within ``slack`` of the best changes).
    """
    h, w = grid.shape
    n = 2 * n_half + 1
    na = angles.shape[0]
    npts = local.shape[0]
    out = np.zeros((na, n, n))
    if npts == 0:
        return out
    gx0, gy0, fx, fy = _centre_cell(cx, cy, ox, oy, resolution)
    nb = (n + block - 1) // block
    offx = np.empty((na, npts), dtype=np.int64)
    offy = np.empty((na, npts), dtype=np.int64)
    bounds = np.empty(na * nb * nb)
    for a in range(na):
        th = cth + angles[a]
        c, s = math.cos(th), math.sin(th)
        for k in range(npts):
            px = c * local[k, 0] - s * local[k, 1]
            py = s * local[k, 0] + c * local[k, 1]
            offx[a, k] = gx0 - n_half * step + int(math.floor(fx + px / resolution))
            offy[a, k] = gy0 - n_half * step + int(math.floor(fy + py / resolution))
        for bi in range(nb):
            for bj in range(nb):
                acc = 0
                for k in range(npts):
                    yy = offy[a, k] + bi * block * step
                    xx = offx[a, k] + bj * block * step
                    if 0 <= yy < h and 0 <= xx < w:
                        acc += wmax[yy, xx]
                    elif yy + block * step > 0 and xx + block * step > 0 and yy < h and xx < w:
                        acc += OCCUPIED  # window starts off the grid but reaches it: no bound known
                bounds[(a * nb + bi) * nb + bj] = acc / (npts * OCCUPIED)
    order = np.argsort(-bounds)
    best = -1.0
    for o in range(order.shape[0]):
        idx = order[o]
        if bounds[idx] < best - slack:
            break
        a = idx // (nb * nb)
        bi = (idx // nb) % nb
        bj = idx % nb
        for iy in range(bi * block, min(n, (bi + 1) * block)):
            for ix in range(bj * block, min(n, (bj + 1) * block)):
                acc = 0
                for k in range(npts):
                    yy = offy[a, k] + iy * step
                    xx = offx[a, k] + ix * step
                    if 0 <= yy < h and 0 <= xx < w:
                        acc += grid[yy, xx]
                r = acc / (npts * OCCUPIED)
                out[a, iy, ix] = r
                if r > best:
                    best = r
    return out
