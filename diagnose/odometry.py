"""Odometry: its increments against the reference path's over segments, UMBmark-style.

The path is cut into segments of :data:`SEGMENT_M` of travel or :data:`SEGMENT_RAD` of turning, whichever
comes first. Over each, the odometry increment is compared with the reference increment (the true path,
or the scan-matched estimate): translation scale, and the heading error regressed on the turn and the
distance, (dth_odo - dth_ref) = k dth_ref + c L. ``k`` is the wheelbase (rotation scale) error and ``c``
the heading drift per metre that unequal wheel diameters give (Borenstein & Feng, "Measurement and
correction of systematic odometry errors in mobile robots", 1996). What the fit leaves is the random
error, translation and heading alike given per square root of the distance plus the turn (its variance grows
linearly with both, as in the odometry motion model of Thrun et al. 2005, section 5.4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smokenav.core.geometry import se2_between, wrap_angles

from .compare import Statistic, measure

SEGMENT_M = 1.0
SEGMENT_RAD = math.pi / 4
# what an ideal odometer interpolated at scan stamps still differs from its path by
TOL_SCALE = 0.003
TOL_DRIFT = 0.003  # rad/m
TOL_SPREAD_T = 0.003  # m/sqrt(m + rad)
TOL_SPREAD_R = 0.003  # rad/sqrt(m + rad)


@dataclass(frozen=True, eq=False)
class OdometryDetail:
    seg_length: NDArray[np.float64]
    seg_turn: NDArray[np.float64]
    err_real: NDArray[np.float64]  # (S, 2): translation and heading error per segment, bias removed
    err_twin: NDArray[np.float64]


def segments(ref: NDArray[np.float64], ok: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """Scan index pairs (a, b) bounding consecutive segments of the reference path."""
    out = []
    a = None
    dist = turn = 0.0
    for k in range(ref.shape[0]):
        if not ok[k]:
            a = None
            continue
        if a is None:
            a, dist, turn, last = k, 0.0, 0.0, k
            continue
        dist += float(np.hypot(*(ref[k, :2] - ref[last, :2])))
        turn += abs(float(wrap_angles(ref[k, 2] - ref[last, 2])))
        last = k
        if dist >= SEGMENT_M or turn >= SEGMENT_RAD:
            out.append((a, k))
            a, dist, turn = k, 0.0, 0.0
    return out


def increments(poses: NDArray[np.float64], segs: list[tuple[int, int]]) -> NDArray[np.float64]:
    a = np.array([s[0] for s in segs])
    b = np.array([s[1] for s in segs])
    return se2_between(poses[a], poses[b])


def odometry_statistics(ref_real: NDArray[np.float64], odo_real: NDArray[np.float64],
                        ref_twin: NDArray[np.float64], odo_twin: NDArray[np.float64], ok: NDArray[np.bool_],
                        seed: int) -> tuple[list[Statistic], OdometryDetail | None]:
    """``ref_*`` and ``odo_*`` are (N, 3) at the scan stamps; ``ok`` where all four are valid."""
    segs = segments(ref_real, ok)
    if len(segs) < 10:
        return [], None
    dr, dor = increments(ref_real, segs), increments(odo_real, segs)
    dt_, dot = increments(ref_twin, segs), increments(odo_twin, segs)
    L = np.array([float(np.hypot(*np.diff(ref_real[a:b + 1, :2], axis=0).T).sum()) for a, b in segs])

    def parts(ref: NDArray[np.float64], odo: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        sr = np.hypot(ref[:, 0], ref[:, 1])
        so = np.hypot(odo[:, 0], odo[:, 1])
        eth = wrap_angles(odo[:, 2] - ref[:, 2])
        return sr, so, ref[:, 2], eth

    pr, pt = parts(dr, dor), parts(dt_, dot)

    def scale(p: tuple[NDArray[np.float64], ...], idx: NDArray[np.int64]) -> float:
        return float(p[1][idx].sum() / max(p[0][idx].sum(), 1e-9) - 1.0)

    def heading_fit(p: tuple[NDArray[np.float64], ...], idx: NDArray[np.int64]) -> NDArray[np.float64]:
        X = np.column_stack((p[2][idx], L[idx]))
        sol, *_ = np.linalg.lstsq(X, p[3][idx], rcond=None)
        return sol

    def spread(p: tuple[NDArray[np.float64], ...], idx: NDArray[np.int64], which: int) -> float:
        if which == 0:
            e = p[1][idx] - (1.0 + scale(p, idx)) * p[0][idx]
        else:
            k, c = heading_fit(p, idx)
            e = p[3][idx] - k * p[2][idx] - c * L[idx]
        # both grow with travel and turn (a turn in place moves the wheels too): per metre of the one over a
        # segment of nothing but the other would be a variance over zero
        w = np.maximum(L[idx] + np.abs(p[2][idx]), 1e-3)
        return float(math.sqrt(np.mean(e * e / w)))

    n = len(segs)
    out = [
        measure("odometry", "translation scale error", "1", n, lambda i: (scale(pr, i), scale(pt, i)), TOL_SCALE, seed),
        measure("odometry", "rotation scale error", "1", n,
                lambda i: (float(heading_fit(pr, i)[0]), float(heading_fit(pt, i)[0])), TOL_SCALE, seed),
        measure("odometry", "heading drift per metre", "rad/m", n,
                lambda i: (float(heading_fit(pr, i)[1]), float(heading_fit(pt, i)[1])), TOL_DRIFT, seed),
        measure("odometry", "translation noise", "m/sqrt(m+rad)", n,
                lambda i: (spread(pr, i, 0), spread(pt, i, 0)), TOL_SPREAD_T, seed),
        measure("odometry", "rotation noise", "rad/sqrt(m+rad)", n,
                lambda i: (spread(pr, i, 1), spread(pt, i, 1)), TOL_SPREAD_R, seed),
    ]
    all_i = np.arange(n)

    def errs(p: tuple[NDArray[np.float64], ...]) -> NDArray[np.float64]:
        k, c = heading_fit(p, all_i)
        return np.column_stack((p[1] - (1 + scale(p, all_i)) * p[0], p[3] - k * p[2] - c * L))

    return out, OdometryDetail(L, np.abs(dr[:, 2]), errs(pr), errs(pt))
