"""Neighbourhood moments of scan points along the scan (numba), for surface normals (:mod:`..degeneracy`)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True)
def neighbourhood_moments(x: NDArray[np.float64], y: NDArray[np.float64], radius: NDArray[np.float64],
                          half_window: int) -> NDArray[np.float64]:
    """(N, 6) per point: the count of its neighbours within ``half_window`` indices and ``radius[i]`` metres
    (itself included), and the sums of dx, dy, dx², dx·dy, dy² of their offsets from it."""
    n = x.shape[0]
    out = np.zeros((n, 6))
    for i in range(n):
        r2 = radius[i] * radius[i]
        xi = x[i]
        yi = y[i]
        cnt = 0.0
        sx = 0.0
        sy = 0.0
        sxx = 0.0
        sxy = 0.0
        syy = 0.0
        for j in range(max(0, i - half_window), min(n, i + half_window + 1)):
            dx = x[j] - xi
            dy = y[j] - yi
            if dx * dx + dy * dy <= r2:
                cnt += 1.0
                sx += dx
                sy += dy
                sxx += dx * dx
                sxy += dx * dy
                syy += dy * dy
        out[i, 0] = cnt
        out[i, 1] = sx
        out[i, 2] = sy
        out[i, 3] = sxx
        out[i, 4] = sxy
        out[i, 5] = syy
    return out


@njit(cache=True)
def line_normals(x: NDArray[np.float64], y: NDArray[np.float64], half_window: int, neighbour_radius: float,
                 spacings: float, min_neighbours: int, max_thickness: float
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """(M, 2) unit normals of the line-like neighbourhoods of scan points in beam order, (M,) each one's
    spread (σ, m) across its line, and (M,) the index of its point:
    :func:`~smokenav.algorithms.degeneracy.surface_normals` in one pass."""
    n = x.shape[0]
    if n < min_neighbours:
        return np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=np.int64)
    step = 0.0
    if n > 1:
        gaps = np.empty(n - 1)
        prev = math.atan2(y[0], x[0])
        for i in range(1, n):
            a = math.atan2(y[i], x[i])
            gaps[i - 1] = abs(a - prev)
            prev = a
        step = np.median(gaps)
    radius = np.empty(n)
    for i in range(n):
        radius[i] = max(neighbour_radius, spacings * math.hypot(x[i], y[i]) * step)
    mom = neighbourhood_moments(x, y, radius, half_window)
    normals = np.empty((n, 2))
    spread = np.empty(n)
    index = np.empty(n, dtype=np.int64)
    m = 0
    t2 = max_thickness * max_thickness
    for i in range(n):
        c = mom[i, 0]
        if c < min_neighbours:
            continue
        mx = mom[i, 1] / c
        my = mom[i, 2] / c
        cxx = mom[i, 3] / c - mx * mx
        cxy = mom[i, 4] / c - mx * my
        cyy = mom[i, 5] / c - my * my
        half_diff = 0.5 * (cxx - cyy)
        root = math.sqrt(half_diff * half_diff + cxy * cxy)
        mean = 0.5 * (cxx + cyy)
        major = mean + root
        minor = max(mean - root, 0.0)
        if major > 0.0 and minor <= t2 * major:
            theta = 0.5 * math.atan2(2.0 * cxy, 2.0 * half_diff) + 0.5 * math.pi  # the normal is ⟂ the major axis
            normals[m, 0] = math.cos(theta)
            normals[m, 1] = math.sin(theta)
            spread[m] = math.sqrt(minor)
            index[m] = i
            m += 1
    return normals[:m].copy(), spread[:m].copy(), index[:m].copy()


@njit(cache=True)
def median(a: NDArray[np.float64]) -> float:
    """np.median, compiled (the same value; numpy's costs a hundred microseconds of dispatch on a short array)."""
    return np.median(a)


@njit(cache=True)
def turn_levers(points: NDArray[np.float64], nrm: NDArray[np.float64], idx: NDArray[np.int64]) -> NDArray[np.float64]:
    """(M,) pᵢ × nᵢ for each normal (M, 2) and the index of the point (N, 2) it belongs to, term by term as
    numpy's ``p[:, 0] * n[:, 1] - p[:, 1] * n[:, 0]`` (the same bits)."""
    out = np.empty(nrm.shape[0])
    for k in range(nrm.shape[0]):
        i = idx[k]
        out[k] = points[i, 0] * nrm[k, 1] - points[i, 1] * nrm[k, 0]
    return out
