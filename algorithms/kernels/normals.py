"""Neighbourhood moments of scan points along the scan (numba), for surface normals (:mod:`..degeneracy`)."""

from __future__ import annotations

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
        for j in range(max(0, i - half_window), min(n, i + half_window + 1)):
            dx = x[j] - x[i]
            dy = y[j] - y[i]
            if dx * dx + dy * dy <= r2:
                out[i, 0] += 1.0
                out[i, 1] += dx
                out[i, 2] += dy
                out[i, 3] += dx * dx
                out[i, 4] += dx * dy
                out[i, 5] += dy * dy
    return out
