"""Bilinear map lookup with gradient, and Gauss-Newton scan-to-map alignment.

Both follow Kohlbrecher, von Stryk, Meyer & Klingauf, "A flexible and scalable SLAM system with
full 3D motion estimation", SSRR 2011, §IV.A: the occupancy probability M is interpolated
bilinearly between the four surrounding cell centres, its gradient is that of the interpolant,
and the pose ξ = (x, y, θ) minimising Σ (1 − M(S_i(ξ)))² is found by Gauss-Newton steps
Δξ = H⁻¹ Σ [∇M ∂S_i/∂ξ]ᵀ (1 − M(S_i(ξ))).
The kernels read the probability layer that the ray update keeps next to the log-odds
(:func:`~smokenav.algorithms.kernels.raytrace.update_rays`); unknown cells and cells outside the
grid read 0.5.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True, inline="always")
def _p(prob: NDArray[np.float32], r: int, c: int) -> float:
    h, w = prob.shape
    if r < 0 or r >= h or c < 0 or c >= w:
        return 0.5
    return float(prob[r, c])


@njit(cache=True, inline="always")
def _sample(prob: NDArray[np.float32], ox: float, oy: float, inv: float, x: float, y: float
            ) -> tuple[float, float, float]:
    # continuous cell coordinates with cell centres at integers
    u = (x - ox) * inv - 0.5
    v = (y - oy) * inv - 0.5
    c0 = int(math.floor(u))
    r0 = int(math.floor(v))
    fu = u - c0
    fv = v - r0
    p00 = _p(prob, r0, c0)
    p01 = _p(prob, r0, c0 + 1)
    p10 = _p(prob, r0 + 1, c0)
    p11 = _p(prob, r0 + 1, c0 + 1)
    top = p10 + fu * (p11 - p10)
    bot = p00 + fu * (p01 - p00)
    m = bot + fv * (top - bot)
    dmdu = (1.0 - fv) * (p01 - p00) + fv * (p11 - p10)
    dmdv = top - bot
    return m, dmdu * inv, dmdv * inv


@njit(cache=True)
def bilinear_prob(prob: NDArray[np.float32], origin_x: float, origin_y: float, resolution: float,
                  points: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, 3): interpolated occupancy probability and its gradient (per metre) at map-frame points."""
    inv = 1.0 / resolution
    out = np.empty((points.shape[0], 3))
    for i in range(points.shape[0]):
        m, gx, gy = _sample(prob, origin_x, origin_y, inv, points[i, 0], points[i, 1])
        out[i, 0] = m
        out[i, 1] = gx
        out[i, 2] = gy
    return out


@njit(cache=True)
def _cost(prob: NDArray[np.float32], ox: float, oy: float, inv: float, points: NDArray[np.float64],
          weights: NDArray[np.float64], x: float, y: float, th: float) -> float:
    c = math.cos(th)
    s = math.sin(th)
    total = 0.0
    weighted = weights.shape[0] == points.shape[0]
    for i in range(points.shape[0]):
        px = points[i, 0]
        py = points[i, 1]
        m, _, _ = _sample(prob, ox, oy, inv, x + c * px - s * py, y + s * px + c * py)
        w = weights[i] if weighted else 1.0
        total += w * (1.0 - m) * (1.0 - m)
    return total


@njit(cache=True, inline="always")
def _solve3(A: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    # symmetric 3x3 solve by the adjugate; NaN when singular
    c00 = A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1]
    c01 = A[1, 2] * A[2, 0] - A[1, 0] * A[2, 2]
    c02 = A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]
    det = A[0, 0] * c00 + A[0, 1] * c01 + A[0, 2] * c02
    out = np.empty(3)
    if not (abs(det) > 1e-12):
        out[:] = np.nan
        return out
    c11 = A[0, 0] * A[2, 2] - A[0, 2] * A[2, 0]
    c12 = A[0, 1] * A[2, 0] - A[0, 0] * A[2, 1]
    c22 = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    inv = 1.0 / det
    out[0] = (c00 * b[0] + c01 * b[1] + c02 * b[2]) * inv
    out[1] = (c01 * b[0] + c11 * b[1] + c12 * b[2]) * inv
    out[2] = (c02 * b[0] + c12 * b[1] + c22 * b[2]) * inv
    return out


@njit(cache=True)
def gauss_newton_match(prob: NDArray[np.float32], origin_x: float, origin_y: float, resolution: float,
                       points: NDArray[np.float64], weights: NDArray[np.float64], pose: NDArray[np.float64],
                       iterations: int,
                       max_angle_step: float, backtrack: bool = False, max_step: float = np.inf
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Refine ``pose`` (x, y, θ) so that base-frame ``points`` land on occupied cells; ``weights`` (per
    point, or empty for all 1: a filter's confidence in each) weight the squared residuals.

    Returns the refined pose and the last Gauss-Newton Hessian H (3×3, in metres and radians),
    whose inverse scaled by the residual is the usual covariance estimate. Each step's rotation is
    clamped to ``max_angle_step`` (as hector_mapping does) and its translation to ``max_step`` (our
    guard: a near-singular H, e.g. in a corridor, otherwise throws the pose kilometres away). With ``backtrack`` a
    step that does not lower the cost is halved (up to 5 times) before it is taken, and the search
    stops if none does: an addition to the paper's plain Gauss-Newton, which on the piecewise-bilinear
    map can overshoot and oscillate around the optimum.
    """
    inv = 1.0 / resolution
    xi = pose.copy()
    H = np.zeros((3, 3))
    weighted = weights.shape[0] == points.shape[0]
    for _ in range(iterations):
        c = math.cos(xi[2])
        s = math.sin(xi[2])
        H[:, :] = 0.0
        g = np.zeros(3)
        cost = 0.0
        for i in range(points.shape[0]):
            px = points[i, 0]
            py = points[i, 1]
            wx = xi[0] + c * px - s * py
            wy = xi[1] + s * px + c * py
            m, gx, gy = _sample(prob, origin_x, origin_y, inv, wx, wy)
            r = 1.0 - m
            j2 = gx * (-s * px - c * py) + gy * (c * px - s * py)
            if weighted:
                w = weights[i]
                cost += w * r * r
                g[0] += w * gx * r
                g[1] += w * gy * r
                g[2] += w * j2 * r
                H[0, 0] += w * gx * gx
                H[0, 1] += w * gx * gy
                H[0, 2] += w * gx * j2
                H[1, 1] += w * gy * gy
                H[1, 2] += w * gy * j2
                H[2, 2] += w * j2 * j2
                continue
            cost += r * r
            g[0] += gx * r
            g[1] += gy * r
            g[2] += j2 * r
            H[0, 0] += gx * gx
            H[0, 1] += gx * gy
            H[0, 2] += gx * j2
            H[1, 1] += gy * gy
            H[1, 2] += gy * j2
            H[2, 2] += j2 * j2
        H[1, 0] = H[0, 1]
        H[2, 0] = H[0, 2]
        H[2, 1] = H[1, 2]
        if H[0, 0] <= 0.0 or H[1, 1] <= 0.0 or H[2, 2] <= 0.0:
            break
        d = _solve3(H, g)
        if not (np.isfinite(d[0]) and np.isfinite(d[1]) and np.isfinite(d[2])):
            break
        norm = math.hypot(d[0], d[1])
        if norm > max_step:  # beyond one cell the bilinear linearisation says nothing
            d[0] *= max_step / norm
            d[1] *= max_step / norm
        if d[2] > max_angle_step:
            d[2] = max_angle_step
        elif d[2] < -max_angle_step:
            d[2] = -max_angle_step
        accepted = not backtrack
        for _half in range(6 if backtrack else 0):
            if _cost(prob, origin_x, origin_y, inv, points, weights, xi[0] + d[0], xi[1] + d[1], xi[2] + d[2]) < cost:
                accepted = True
                break
            d *= 0.5
        if not accepted:
            break
        xi += d
        if abs(d[0]) < 1e-6 and abs(d[1]) < 1e-6 and abs(d[2]) < 1e-7:
            break
    xi[2] = math.atan2(math.sin(xi[2]), math.cos(xi[2]))
    return xi, H


@njit(cache=True)
def gauss_newton_pyramid(probs: tuple[NDArray[np.float32], ...], origins: NDArray[np.float64],
                         resolutions: NDArray[np.float64], points: NDArray[np.float64], weights: NDArray[np.float64],
                         pose: NDArray[np.float64], iterations_coarse: int, iterations_fine: int,
                         max_angle_step: float, backtrack: bool) -> NDArray[np.float64]:
    """:func:`gauss_newton_match` coarse to fine over a map pyramid in one call (hector_mapping's
    ``matchData`` over its levels): level k (0 finest) reads ``probs[k]`` at ``origins[k]`` and
    ``resolutions[k]``, starts from the coarser level's pose, and clamps each step to one of its cells."""
    xi = pose.copy()
    for k in range(len(probs) - 1, -1, -1):
        xi, _ = gauss_newton_match(probs[k], origins[k, 0], origins[k, 1], resolutions[k], points, weights, xi,
                                   iterations_fine if k == 0 else iterations_coarse, max_angle_step, backtrack,
                                   resolutions[k])
    return xi
