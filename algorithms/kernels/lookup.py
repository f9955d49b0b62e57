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

# Multiply-adds may be fused (LLVM's ``contract``, nothing else of fast-math: no reassociation, NaN and
# infinity kept): about a sixth off the Gauss-Newton pass. The result is the same on every run of a machine;
# a CPU without FMA (x86 before 2013) rounds a few last bits differently.
_FMA = {"contract"}


@njit(cache=True, inline="always")
def _p(prob: NDArray[np.float32], r: int, c: int) -> float:
    h, w = prob.shape
    if r < 0 or r >= h or c < 0 or c >= w:
        return 0.5
    return float(prob[r, c])


@njit(cache=True, inline="always")
def _bilinear(prob: NDArray[np.float32], h: int, w: int, r0: int, c0: int, fu: float, fv: float, inv: float
              ) -> tuple[float, float, float]:
    # the interpolation and its gradient (per metre) from the cell (r0, c0) below and left of the point and
    # the fractions in it
    if 0 <= r0 and r0 + 1 < h and 0 <= c0 and c0 + 1 < w:  # the four cells inside: one test
        p00 = float(prob[r0, c0])
        p01 = float(prob[r0, c0 + 1])
        p10 = float(prob[r0 + 1, c0])
        p11 = float(prob[r0 + 1, c0 + 1])
    else:
        p00 = _p(prob, r0, c0)
        p01 = _p(prob, r0, c0 + 1)
        p10 = _p(prob, r0 + 1, c0)
        p11 = _p(prob, r0 + 1, c0 + 1)
    top = p10 + fu * (p11 - p10)
    bot = p00 + fu * (p01 - p00)
    m = bot + fv * (top - bot)
    return m, ((1.0 - fv) * (p01 - p00) + fv * (p11 - p10)) * inv, (top - bot) * inv


@njit(cache=True, inline="always")
def _sample(prob: NDArray[np.float32], ox: float, oy: float, inv: float, x: float, y: float
            ) -> tuple[float, float, float]:
    # continuous cell coordinates with cell centres at integers
    u = (x - ox) * inv - 0.5
    v = (y - oy) * inv - 0.5
    c0 = int(math.floor(u))
    r0 = int(math.floor(v))
    return _bilinear(prob, prob.shape[0], prob.shape[1], r0, c0, u - c0, v - r0, inv)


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


@njit(cache=True, fastmath=_FMA)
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


@njit(cache=True, fastmath=_FMA)
def _gn_level(prob: NDArray[np.float32], origin_x: float, origin_y: float, resolution: float,
              points: NDArray[np.float64], weights: NDArray[np.float64], x: float, y: float, t: float,
              iterations: int, max_angle_step: float, backtrack: bool, max_step: float, hess: NDArray[np.float64]
              ) -> tuple[float, float, float]:
    # Gauss-Newton on one level, in scalars; leaves the last H in ``hess`` (6,): h00, h01, h02, h11, h12, h22.
    # Each iteration takes two passes over the points: the first maps them into cells (arithmetic only), the
    # second reads the map and sums. The same operations in the same order as one pass, so the same bits; on
    # Intel's recorded matches a fifth less time than one pass
    inv = 1.0 / resolution
    weighted = weights.shape[0] == points.shape[0]
    n = points.shape[0]
    h, w = prob.shape
    cols = np.empty(n, np.int64)
    rows = np.empty(n, np.int64)
    fus = np.empty(n)
    fvs = np.empty(n)
    lever_x = np.empty(n)  # d(point)/d(theta), the rotated point turned a quarter
    lever_y = np.empty(n)
    for _ in range(iterations):
        c = math.cos(t)
        s = math.sin(t)
        for i in range(n):
            px = points[i, 0]
            py = points[i, 1]
            # continuous cell coordinates with cell centres at integers (as _sample)
            u = (x + c * px - s * py - origin_x) * inv - 0.5
            v = (y + s * px + c * py - origin_y) * inv - 0.5
            c0 = int(math.floor(u))
            r0 = int(math.floor(v))
            cols[i] = c0
            rows[i] = r0
            fus[i] = u - c0
            fvs[i] = v - r0
            lever_x[i] = -s * px - c * py
            lever_y[i] = c * px - s * py
        h00 = 0.0
        h01 = 0.0
        h02 = 0.0
        h11 = 0.0
        h12 = 0.0
        h22 = 0.0
        g0 = 0.0
        g1 = 0.0
        g2 = 0.0
        cost = 0.0
        if weighted:  # two loops, not a test per point: a few instructions and registers fewer in the plain one
            for i in range(n):
                m, gx, gy = _bilinear(prob, h, w, rows[i], cols[i], fus[i], fvs[i], inv)
                r = 1.0 - m
                j2 = gx * lever_x[i] + gy * lever_y[i]
                wi = weights[i]
                cost += wi * r * r
                g0 += wi * gx * r
                g1 += wi * gy * r
                g2 += wi * j2 * r
                h00 += wi * gx * gx
                h01 += wi * gx * gy
                h02 += wi * gx * j2
                h11 += wi * gy * gy
                h12 += wi * gy * j2
                h22 += wi * j2 * j2
        else:
            for i in range(n):
                m, gx, gy = _bilinear(prob, h, w, rows[i], cols[i], fus[i], fvs[i], inv)
                r = 1.0 - m
                j2 = gx * lever_x[i] + gy * lever_y[i]
                cost += r * r
                g0 += gx * r
                g1 += gy * r
                g2 += j2 * r
                h00 += gx * gx
                h01 += gx * gy
                h02 += gx * j2
                h11 += gy * gy
                h12 += gy * j2
                h22 += j2 * j2
        hess[0] = h00
        hess[1] = h01
        hess[2] = h02
        hess[3] = h11
        hess[4] = h12
        hess[5] = h22
        if h00 <= 0.0 or h11 <= 0.0 or h22 <= 0.0:
            break
        # the symmetric 3x3 solve H d = g by the adjugate
        c00 = h11 * h22 - h12 * h12
        c01 = h12 * h02 - h01 * h22
        c02 = h01 * h12 - h11 * h02
        det = h00 * c00 + h01 * c01 + h02 * c02
        if not (abs(det) > 1e-12):
            break
        c11 = h00 * h22 - h02 * h02
        c12 = h01 * h02 - h00 * h12
        c22 = h00 * h11 - h01 * h01
        di = 1.0 / det
        d0 = (c00 * g0 + c01 * g1 + c02 * g2) * di
        d1 = (c01 * g0 + c11 * g1 + c12 * g2) * di
        d2 = (c02 * g0 + c12 * g1 + c22 * g2) * di
        if not (math.isfinite(d0) and math.isfinite(d1) and math.isfinite(d2)):
            break
        norm = math.hypot(d0, d1)
        if norm > max_step:  # beyond one cell the bilinear linearisation says nothing
            d0 *= max_step / norm
            d1 *= max_step / norm
        if d2 > max_angle_step:
            d2 = max_angle_step
        elif d2 < -max_angle_step:
            d2 = -max_angle_step
        accepted = not backtrack
        for _half in range(6 if backtrack else 0):
            if _cost(prob, origin_x, origin_y, inv, points, weights, x + d0, y + d1, t + d2) < cost:
                accepted = True
                break
            d0 *= 0.5
            d1 *= 0.5
            d2 *= 0.5
        if not accepted:
            break
        x += d0
        y += d1
        t += d2
        if abs(d0) < 1e-6 and abs(d1) < 1e-6 and abs(d2) < 1e-7:
            break
    return x, y, math.atan2(math.sin(t), math.cos(t))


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
    hess = np.zeros(6)
    x, y, t = _gn_level(prob, origin_x, origin_y, resolution, points, weights, pose[0], pose[1], pose[2],
                        iterations, max_angle_step, backtrack, max_step, hess)
    xi = np.empty(3)
    xi[0] = x
    xi[1] = y
    xi[2] = t
    H = np.empty((3, 3))
    H[0, 0] = hess[0]
    H[0, 1] = H[1, 0] = hess[1]
    H[0, 2] = H[2, 0] = hess[2]
    H[1, 1] = hess[3]
    H[1, 2] = H[2, 1] = hess[4]
    H[2, 2] = hess[5]
    return xi, H


@njit(cache=True)
def gauss_newton_pyramid(probs: tuple[NDArray[np.float32], ...], origins: NDArray[np.float64],
                         resolutions: NDArray[np.float64], points: NDArray[np.float64], weights: NDArray[np.float64],
                         x: float, y: float, t: float, iterations_coarse: int, iterations_fine: int,
                         max_angle_step: float, backtrack: bool) -> tuple[float, float, float]:
    """:func:`gauss_newton_match` coarse to fine over a map pyramid in one call (hector_mapping's
    ``matchData`` over its levels): level k (0 finest) reads ``probs[k]`` at ``origins[k]`` and
    ``resolutions[k]``, starts from the coarser level's pose, and clamps each step to one of its cells.
    Starts from the pose (x, y, t) and returns the refined one."""
    hess = np.zeros(6)
    for k in range(len(probs) - 1, -1, -1):
        x, y, t = _gn_level(probs[k], origins[k, 0], origins[k, 1], resolutions[k], points, weights, x, y, t,
                            iterations_fine if k == 0 else iterations_coarse, max_angle_step, backtrack,
                            resolutions[k], hess)
    return x, y, t
