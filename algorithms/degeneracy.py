"""Which way a scan cannot fix the robot's position: the degeneracy of scan matching.

A scan fixes position only along the normals of the surfaces it sees. The translational information of
point-to-surface matching is H = Σ nᵢnᵢᵀ over the scan's surface normals (Censi, "An accurate closed-form
estimate of ICP's covariance", ICRA 2007); along the eigenvector of its smallest eigenvalue λ the match is
only as good as λ points seen head-on make it. Zhang, Kaess & Singh ("On degeneracy of optimization-based
state estimation problems", ICRA 2016) take the prior's solution along such a degenerate direction and the
match's across it. Along a featureless corridor both walls' normals point across, λ is about 0, and a
correlative match drifts there (its response favours laying the scan's far end on walls already mapped);
one door frame or an end wall gives λ its points back.

The normals come from the scan alone: each point's neighbours along the scan (beam order) within
``NEIGHBOUR_RADIUS``, fitted by a line; points whose neighbourhood is not line-like (corners, clutter) give
none. O(N) per scan (a numba kernel).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .kernels.normals import line_normals, median, turn_levers

HALF_WINDOW = 12  # neighbours each side along the scan at most
NEIGHBOUR_RADIUS = 0.2  # m: the neighbourhood, wide against range noise; farther points belong to another surface
SPACINGS = 5.0  # or this many beam spacings at the point's range, if wider
MIN_NEIGHBOURS = 5  # the point and at least four neighbours
MAX_THICKNESS = 0.2  # a line-like neighbourhood: minor/major spread ratio (σ) at most this
MIN_INFORMATION = 1e-9  # of the largest: a smaller eigenvalue of Σ nnᵀ is no information (a corridor's length)
# the fusion of a match with the odometry along the weak axis (karto, lago, gmapping)
PRIOR_VAR_T = 0.05**2  # m^2 per unit of motion: the odometry's noise before it is learned (poor wheels: 5 %)
MATCH_WEIGHT_KEPT = 0.5  # along the weak axis, a match at least as precise as the odometry is kept as it is
MATCH_VAR_R = 0.01**2  # rad^2: a match's heading variance where a matcher without covariance (gmapping)
# teaches the learner of the odometry's noise (loopgate): all matches count alike there
PRIOR_VAR_R = PRIOR_VAR_T  # rad^2 per unit of motion: the odometry's heading noise before it is learned (5 %)
TURN_GATE_CHI2 = 10.83  # chi^2 of one degree of freedom at 99.9 %, the loop gate's confidence (16.27: three)


@dataclass(frozen=True, slots=True)
class Degeneracy:
    """The scan's translational information Σ nnᵀ, in points seen head-on."""

    weak_axis: NDArray[np.float64]  # (2,) unit vector, base frame: the least constrained direction
    weak_points: float  # information along it (the smallest eigenvalue of Σ nnᵀ)
    strong_points: float  # across it (the largest)
    normals: int  # points with a normal
    noise: float  # m: median spread of the points across their fitted lines, the range noise seen (0: none)
    heading_points: float = 0.0  # m^2: information on the heading with the position free (see degeneracy)


def surface_normals(points: NDArray[np.float64]
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """(M, 2) unit normals of the line-like neighbourhoods of scan points given in beam order, (M,) the
    spread (σ, m) of each neighbourhood across its line, and (M,) the index of the point each belongs to."""
    return line_normals(np.ascontiguousarray(points[:, 0], dtype=np.float64),
                        np.ascontiguousarray(points[:, 1], dtype=np.float64), HALF_WINDOW, NEIGHBOUR_RADIUS, SPACINGS,
                        MIN_NEIGHBOURS, MAX_THICKNESS)


def degeneracy(points: NDArray[np.float64], counted: NDArray[np.bool_] | None = None, heading: bool = False
               ) -> Degeneracy:
    """The scan's translational information and its weakest direction (points in beam order, the frame of the pose a
    match estimates); with ``counted``, only the normals of those points sum into it (the normals themselves still
    fitted over every point): the points a match can use, e.g. those on surfaces its map already holds. With
    ``heading``, ``heading_points`` is the heading's information once the position is left free (0 without), the
    Schur complement H_θθ − H_θt H_tt⁺ H_tθ of :func:`match_information`'s Σ JᵢᵀJᵢ (Censi 2007): a short wall seen
    by a few points fixes the heading only as well as their lever arm along it allows."""
    nrm, spread, idx = surface_normals(points)
    if counted is not None:
        keep = counted[idx]
        nrm, spread, idx = nrm[keep], spread[keep], idx[keep]
    h = nrm.T @ nrm if nrm.shape[0] else np.zeros((2, 2))
    w, v = np.linalg.eigh(h)
    noise = float(median(spread)) if spread.size else 0.0
    information = 0.0
    if heading and nrm.shape[0]:
        lever = _turn_levers(points, nrm, idx)
        h_tr = nrm.T @ lever
        inv = np.zeros((2, 2))  # the pseudo-inverse of Σ nnᵀ, over the eigenvalues that carry information
        for i in range(2):
            if w[i] > MIN_INFORMATION * max(w[1], 1.0):
                inv = inv + v[:, i, None] * v[None, :, i] / w[i]  # np.outer, without its call
        information = max(float(lever @ lever - h_tr @ inv @ h_tr), 0.0)
    return Degeneracy(v[:, 0].copy(), float(max(w[0], 0.0)), float(w[1]), int(nrm.shape[0]), noise, information)


def match_information(points: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
    """The scan's point-to-surface information in (x, y, θ) about its own frame, Σ JᵢᵀJᵢ with
    Jᵢ = (nᵢ, pᵢ × nᵢ) over the points with a normal, in points seen head-on (Censi 2007), and the median spread
    of the points across their lines (m): the range noise seen."""
    nrm, spread, idx = surface_normals(points)
    if nrm.shape[0] == 0:
        return np.zeros((3, 3)), 0.0
    j = np.column_stack((nrm, _turn_levers(points, nrm, idx)))
    return j.T @ j, float(median(spread))


def _turn_levers(points: NDArray[np.float64], nrm: NDArray[np.float64], idx: NDArray[np.int64]
                 ) -> NDArray[np.float64]:
    """pᵢ × nᵢ for each normal and the point it belongs to: how far a turn about the origin moves the point
    across its surface (the heading column of Censi's Jᵢ)."""
    return turn_levers(np.ascontiguousarray(points, dtype=np.float64), np.ascontiguousarray(nrm, dtype=np.float64),
                       np.ascontiguousarray(idx, dtype=np.int64))


def weak_axis_variance(d: Degeneracy, floor: float) -> float:
    """Variance (m²) of a match's position along the weak axis: the point noise (at least ``floor``, what the
    matcher resolves) over the information there, ``weak_points`` head-on points (Censi 2007, to first order)."""
    sigma = max(d.noise, floor)
    return sigma * sigma / max(d.weak_points, 1e-12)


def heading_variance(d: Degeneracy, floor: float) -> float:
    """Variance (rad²) of a match's heading from the scan's surfaces: the point noise (at least ``floor``) over
    ``heading_points`` (Censi 2007, to first order)."""
    sigma = max(d.noise, floor)
    return sigma * sigma / max(d.heading_points, 1e-12)


def cell_variance(resolution: float) -> float:
    """Variance (m²) of a grid matcher's position per axis where it has no covariance of its own (hector's
    Gauss-Newton): a uniform error over one cell, res² / 12. It is what such a match teaches the learner of the
    odometry's noise with (:class:`~smokenav.algorithms.loopgate.LoopGate`); res² itself is the learner's
    ``MAX_INFORMATIVE_VAR_T`` at 5 cm cells, and with the weak axis's share added no position component would
    ever count, the noise left at its prior (which gmapping keeps on purpose: see its ``add`` call)."""
    return resolution ** 2 / 12.0


def fusion_weight(var_match: float, var_odometry: float) -> float | None:
    """The match's weight along the weak axis against the odometry, by their variances; None where the match
    is at least as precise as ``MATCH_WEIGHT_KEPT`` makes it worth keeping as it is."""
    w = var_odometry / (var_odometry + var_match)
    return None if w > MATCH_WEIGHT_KEPT else w


def turn_refused(turn: float, var_odometry: float, gate: float) -> bool:
    """Whether a match's heading, ``turn`` (rad) off the odometric one, is outside the validation gate of the
    odometry's heading variance and a converged match's own (``MATCH_VAR_R``): turn² > ``gate`` · (σ²_odometry +
    σ²_match), the χ² test of an innovation (Bar-Shalom & Fortmann, "Tracking and Data Association", 1988)."""
    return turn * turn > gate * (var_odometry + MATCH_VAR_R)


def along_axis(pose: NDArray[np.float64], target: NDArray[np.float64], axis: NDArray[np.float64], keep: float
               ) -> NDArray[np.float64]:
    """``pose`` (x, y, θ) with only ``keep`` of its lead on ``target`` left along ``axis`` (a unit vector in the
    pose's own frame); across the axis and in heading, ``pose`` as it is. Zhang, Kaess & Singh (2016) remap a
    degenerate direction to the prior's solution; here the match keeps the share its information along the
    axis earns it (:func:`fusion_weight`)."""
    c, s = math.cos(float(pose[2])), math.sin(float(pose[2]))
    w = np.array([c * axis[0] - s * axis[1], s * axis[0] + c * axis[1]])
    out = pose.copy()
    out[:2] = pose[:2] - w * ((1.0 - keep) * float(w @ (pose[:2] - target[:2])))
    return out

