"""Point-to-point ICP between two 2D point sets (numba): Besl & McKay, "A method for registration of 3-D
shapes", PAMI 1992, with a match gate and the closed-form rigid fit of Arun, Huang & Blostein (1987).

Nearest neighbours come from a uniform grid over the reference set with cells of the gate's size, so only
the 3 x 3 cells around a query can hold a match: the same neighbour a k-d tree queried with that distance
bound returns (ties between equidistant points aside), at a fraction of the cost for the few hundred points
of a scan. The diagnosis registers every pair of consecutive scans of a log and of each of its twins
(:mod:`.timing`), so this loop is most of a diagnosis's CPU.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

MIN_MATCHES = 10  # fewer matched points than this: no registration


@njit(cache=True)
def _grid(a: NDArray[np.float64], cell: float) -> tuple[float, float, int, int, NDArray[np.int64], NDArray[np.int64]]:
    """Bucket ``a``'s points into square cells: origin, size, each cell's first entry in ``order`` (CSR)."""
    x0 = a[0, 0]
    y0 = a[0, 1]
    x1 = x0
    y1 = y0
    for i in range(a.shape[0]):
        x0 = min(x0, a[i, 0])
        y0 = min(y0, a[i, 1])
        x1 = max(x1, a[i, 0])
        y1 = max(y1, a[i, 1])
    nx = int((x1 - x0) / cell) + 1
    ny = int((y1 - y0) / cell) + 1
    cells = np.empty(a.shape[0], np.int64)
    start = np.zeros(nx * ny + 1, np.int64)
    for i in range(a.shape[0]):
        c = int((a[i, 0] - x0) / cell) * ny + int((a[i, 1] - y0) / cell)
        cells[i] = c
        start[c + 1] += 1
    for c in range(nx * ny):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(a.shape[0], np.int64)
    for i in range(a.shape[0]):  # in index order within a cell, so ties go to the lower index
        order[fill[cells[i]]] = i
        fill[cells[i]] += 1
    return x0, y0, nx, ny, start, order


@njit(cache=True)
def icp_kernel(a: NDArray[np.float64], b: NDArray[np.float64], match_m: float, iterations: int
               ) -> tuple[bool, float, float, float]:
    """(found, x, y, theta): the pose of ``b``'s frame in ``a``'s, from the identity; a point of ``b`` pairs
    with its nearest point of ``a`` closer than ``match_m``. Stops when an iteration moves less than 1e-6 (m
    and rad); not found when fewer than ``MIN_MATCHES`` points pair."""
    if a.shape[0] < MIN_MATCHES or b.shape[0] < MIN_MATCHES:
        return False, 0.0, 0.0, 0.0
    x0, y0, nx, ny, start, order = _grid(a, match_m)
    gate2 = match_m * match_m
    R = np.eye(2)
    t = np.zeros(2)
    pair = np.empty(b.shape[0], np.int64)
    for _ in range(iterations):
        m = 0
        for i in range(b.shape[0]):
            qx = R[0, 0] * b[i, 0] + R[0, 1] * b[i, 1] + t[0]
            qy = R[1, 0] * b[i, 0] + R[1, 1] * b[i, 1] + t[1]
            pair[i] = -1
            fx = (qx - x0) / match_m
            fy = (qy - y0) / match_m
            if not (-1.0 <= fx <= nx + 1.0 and -1.0 <= fy <= ny + 1.0):  # off the grid (or NaN): no neighbour
                continue
            gx = int(math.floor(fx))
            gy = int(math.floor(fy))
            best = gate2
            for cx in range(max(gx - 1, 0), min(gx + 2, nx)):
                for cy in range(max(gy - 1, 0), min(gy + 2, ny)):
                    cc = cx * ny + cy
                    for k in range(start[cc], start[cc + 1]):
                        j = order[k]
                        dx = a[j, 0] - qx
                        dy = a[j, 1] - qy
                        d2 = dx * dx + dy * dy
                        if d2 < best or (d2 == best and pair[i] >= 0 and j < pair[i]):
                            best = d2
                            pair[i] = j
            m += pair[i] >= 0
        if m < MIN_MATCHES:
            return False, 0.0, 0.0, 0.0
        pcx = pcy = rcx = rcy = 0.0
        for i in range(b.shape[0]):
            if pair[i] >= 0:
                pcx += R[0, 0] * b[i, 0] + R[0, 1] * b[i, 1] + t[0]
                pcy += R[1, 0] * b[i, 0] + R[1, 1] * b[i, 1] + t[1]
                rcx += a[pair[i], 0]
                rcy += a[pair[i], 1]
        pcx /= m
        pcy /= m
        rcx /= m
        rcy /= m
        H = np.zeros((2, 2))
        for i in range(b.shape[0]):
            if pair[i] >= 0:
                px = R[0, 0] * b[i, 0] + R[0, 1] * b[i, 1] + t[0] - pcx
                py = R[1, 0] * b[i, 0] + R[1, 1] * b[i, 1] + t[1] - pcy
                rx = a[pair[i], 0] - rcx
                ry = a[pair[i], 1] - rcy
                H[0, 0] += px * rx
                H[0, 1] += px * ry
                H[1, 0] += py * rx
                H[1, 1] += py * ry
        U, _, Vt = np.linalg.svd(H)
        dR = Vt.T @ U.T
        if np.linalg.det(dR) < 0:
            Vt[1] *= -1.0
            dR = Vt.T @ U.T
        R = dR @ R
        step_x = rcx - (dR[0, 0] * pcx + dR[0, 1] * pcy)
        step_y = rcy - (dR[1, 0] * pcx + dR[1, 1] * pcy)
        t = dR @ t + np.array([step_x, step_y])
        if abs(math.atan2(dR[1, 0], dR[0, 0])) < 1e-6 and math.hypot(step_x, step_y) < 1e-6:
            break
    return True, t[0], t[1], math.atan2(R[1, 0], R[0, 0])


def icp(a: NDArray[np.float64], b: NDArray[np.float64], match_m: float, iterations: int
        ) -> tuple[float, float, float] | None:
    """Pose (x, y, theta) of point set ``b``'s frame in ``a``'s (both (N, 2), metres) by :func:`icp_kernel`;
    None when too few points match."""
    found, x, y, th = icp_kernel(np.ascontiguousarray(a, dtype=np.float64), np.ascontiguousarray(b, dtype=np.float64),
                                 float(match_m), int(iterations))
    return (x, y, th) if found else None


def warmup() -> None:
    """Compile (or load from numba's cache) the kernel on a tiny input."""
    pts = np.column_stack((np.linspace(0.0, 1.0, 12), np.zeros(12)))
    icp(pts, pts, 0.3, 2)
