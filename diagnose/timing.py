"""Timing: the offset between scan and odometry stamps, stamp jitter and dropped scans.

The offset is the lag that best aligns the scans' own rotation (each scan registered to the one before, by
point-to-point ICP, Besl & McKay 1992, from the identity, so odometry cannot bias it) with the odometry's:
the tau minimising sum_k (dth_scan_k - [th_odo(t_k+1 - tau) - th_odo(t_k - tau)])^2 over a grid of
+-:data:`MAX_LAG_S`, refined by a parabola through the best three. A positive lag means the scans are
stamped later than they were measured. Its uncertainty is a block bootstrap over the per-scan terms. It is
not measured (no statistic) when the scans turn through less than a quarter circle in all, and it is NaN (not
significant) when the best lag lies on the edge of the search.

The twin replays the log's stamps (so its scans pair with the log's), but an ideal simulator's clock is
regular: jitter (robust spread of the scan periods, bunched and missing ones aside), bunched scans (periods
under a quarter of the median: stamps of buffered scans, given when they were read out) and dropped scans
(gaps, counted in missing periods; only on a clock without bunching, where a gap means a lost scan) are
compared with zero.

Whether the stamps are actually wrong is a separate question, which the scans answer (an irregular clock can
stamp every scan right, and then nothing is wrong with the log). A scan stamped e_k off its measurement time
makes the odometry's rotation between two stamps differ from the scans' own (ICP) rotation by
r_k = w_{k+1} e_{k+1} - w_k e_k (w: the turn rate), so with independent stamp errors of variance sigma^2
consecutive residuals covary by -w_{k+1}^2 sigma^2, and residuals two apart do not. Noise of the odometry or
of ICP that is white, or smooth (a scale error), cancels in r_k r_{k+2} - r_k r_{k+1}, whose regression on
w_{k+1}^2 (with an intercept, which takes up noise of each scan's own pose) has slope sigma^2: the *scan stamp
error*. Noise that is positively correlated from one scan to the next (odometry shared between two
intervals) lowers the slope, so the statistic is a lower bound; it is floored at zero.
"""

from __future__ import annotations

import hashlib
import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smokenav.core.tracks import PoseTrack

from .compare import Statistic, measure
from .icp import icp as icp_points

MAX_LAG_S = 0.5
LAG_STEP_S = 0.002
ICP_ITERATIONS = 20
ICP_MATCH_M = 0.3
TOL_LAG_S = 0.01  # what ICP on a twin's own scans resolves
MIN_TURN_RAD = math.pi / 2  # the scans must turn through a quarter circle in all for the lag to be measured
TOL_JITTER = 0.05  # of the scan period
TOL_DROPS = 0.002
TOL_STAMP_S = 0.002  # stamp error the ideal twins show (see :func:`stamp_error_terms`)
MAX_RESIDUAL_RAD = 0.1  # a rotation residual beyond this is a failed ICP match, not a stamp error


@dataclass(frozen=True, eq=False)
class TimingDetail:
    lags_s: NDArray[np.float64]
    cost_real: NDArray[np.float64]  # normalised cost per candidate lag
    cost_twin: NDArray[np.float64]
    periods_s: NDArray[np.float64]


def icp(a: NDArray[np.float64], b: NDArray[np.float64], match_m: float = 0.3
        ) -> tuple[float, float, float] | None:
    """Pose (x, y, theta) of point set ``b``'s frame in ``a``'s, by point-to-point ICP (Besl & McKay 1992) from
    the identity with a match gate (:func:`~.icp.icp`); None when too few points match."""
    return icp_points(a, b, match_m, ICP_ITERATIONS)


def icp_rotation(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    """Heading change from point set ``a`` (previous scan, laser frame) to ``b`` (this scan)."""
    r = icp(a, b, ICP_MATCH_M)
    return math.nan if r is None else r[2]


def scan_points(r: NDArray[np.float32], angles: NDArray[np.float64], range_max: float) -> NDArray[np.float64]:
    with np.errstate(invalid="ignore"):
        m = np.isfinite(r) & (r < range_max)
    return np.column_stack((r[m] * np.cos(angles[m]), r[m] * np.sin(angles[m]))).astype(np.float64)


def scan_rotations(ranges: NDArray[np.float32], angles: NDArray[np.float64], range_max: float) -> NDArray[np.float64]:
    """Heading change between consecutive scans (N-1,), from the scans alone.

    A diagnosis asks this of the same recorded scans once per twin it compares with them, so the last few
    results are kept, keyed by a digest of the scans, their angles and the range limit."""
    h = hashlib.blake2b(digest_size=16)
    for a in (ranges, angles, np.float64(range_max)):
        h.update(np.ascontiguousarray(a).tobytes())
        h.update(str(np.asarray(a).shape).encode())
    key = h.hexdigest()
    hit = _ROTATIONS.get(key)
    if hit is not None:
        _ROTATIONS.move_to_end(key)
        return hit.copy()
    pts = [scan_points(r, angles, range_max) for r in ranges]
    out = np.array([icp_rotation(pts[k], pts[k + 1]) for k in range(len(pts) - 1)])
    _ROTATIONS[key] = out.copy()
    while len(_ROTATIONS) > ROTATIONS_KEPT:
        _ROTATIONS.popitem(last=False)
    return out


ROTATIONS_KEPT = 4  # scan sets whose rotations are kept (the recorded log's, and its halves')
_ROTATIONS: OrderedDict[str, NDArray[np.float64]] = OrderedDict()  # a memo of a pure function, not configuration


def _lag_costs(stamps_ns: NDArray[np.int64], dth_scan: NDArray[np.float64], odom: PoseTrack
               ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    lags = np.arange(-MAX_LAG_S, MAX_LAG_S + 1e-12, LAG_STEP_S)
    t = (stamps_ns - stamps_ns[0]) / 1e9
    to = (odom.stamps_ns - stamps_ns[0]) / 1e9
    th = np.unwrap(odom.poses[:, 2])
    ok = np.isfinite(dth_scan)
    C = np.zeros((lags.size, dth_scan.size))
    for i, lag in enumerate(lags):
        h = np.interp(t - lag, to, th)
        d = dth_scan - np.diff(h)
        C[i] = np.where(ok, d * d, 0.0)
    return lags, C


def _best_lag(lags: NDArray[np.float64], cost: NDArray[np.float64]) -> float:
    """The lag of least cost, refined by a parabola; NaN when the minimum is at the edge of the search (the
    rotation does not pin the lag down, or it lies outside the range searched)."""
    i = int(np.argmin(cost))
    if i in (0, lags.size - 1):
        return math.nan
    if 0 < i < lags.size - 1:
        y0, y1, y2 = cost[i - 1], cost[i], cost[i + 1]
        den = y0 - 2 * y1 + y2
        if den > 0:
            return float(lags[i] + 0.5 * (y0 - y2) / den * (lags[1] - lags[0]))
    return float(lags[i])


def stamp_error_terms(stamps_ns: NDArray[np.int64], dth_scan: NDArray[np.float64], odom: PoseTrack
                      ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per scan k, y_k = r_k r_{k+2} - r_k r_{k+1} and x_k = w_{k+1}^2 of the rotation residuals r (odometry's
    rotation between the stamps minus the scans'), NaN where a residual is missing or a failed match; the slope
    of y on x is the stamp error's variance (module docstring)."""
    t = (stamps_ns - stamps_ns[0]) / 1e9
    to = (odom.stamps_ns - stamps_ns[0]) / 1e9
    th = np.unwrap(odom.poses[:, 2])
    r = np.diff(np.interp(t, to, th)) - dth_scan
    r = np.where(np.abs(r) < MAX_RESIDUAL_RAD, r, np.nan)
    h = max(float(np.median(np.diff(to))) if to.size > 1 else 0.0, 0.02)
    w = (np.interp(t + h, to, th) - np.interp(t - h, to, th)) / (2 * h)
    if r.size < 3:
        return np.zeros(0), np.zeros(0)
    y = r[:-2] * r[2:] - r[:-2] * r[1:-1]
    return y, w[1:-2] ** 2


def _stamp_sigma(y: NDArray[np.float64], x: NDArray[np.float64]) -> float:
    ok = np.isfinite(y) & np.isfinite(x)
    if ok.sum() < 10 or np.ptp(x[ok]) <= 0:
        return math.nan
    coef, *_ = np.linalg.lstsq(np.column_stack((x[ok], np.ones(int(ok.sum())))), y[ok], rcond=None)
    return math.sqrt(max(float(coef[0]), 0.0))


def timing_statistics(stamps_ns: NDArray[np.int64], real_ranges: NDArray[np.float32],
                      twin_ranges: NDArray[np.float32], angles: NDArray[np.float64], range_max: float,
                      odom_real: PoseTrack | None, odom_twin: PoseTrack | None, seed: int
                      ) -> tuple[list[Statistic], TimingDetail]:
    out: list[Statistic] = []
    periods = np.diff(stamps_ns) / 1e9
    nominal = float(np.median(periods)) if periods.size else 0.1
    lags = np.zeros(0)
    cr = ct = np.zeros(0)
    if odom_real is not None and odom_twin is not None and stamps_ns.size > 20:
        rot_r = scan_rotations(real_ranges, angles, range_max)
        rot_t = scan_rotations(twin_ranges, angles, range_max)
        lags, Cr = _lag_costs(stamps_ns, rot_r, odom_real)
        _, Ct = _lag_costs(stamps_ns, rot_t, odom_twin)
        turned = float(np.nansum(np.abs(rot_r)))
        if turned >= MIN_TURN_RAD:  # without turning the rotation cannot align anything
            out.append(measure("timing", "scan-odometry lag", "s", Cr.shape[1],
                               lambda i: (_best_lag(lags, Cr[:, i].sum(1)), _best_lag(lags, Ct[:, i].sum(1))),
                               TOL_LAG_S, seed))
            yr, xr = stamp_error_terms(stamps_ns, rot_r, odom_real)
            yt, xt = stamp_error_terms(stamps_ns, rot_t, odom_twin)
            out.append(measure("timing", "scan stamp error", "s", yr.size,
                               lambda i: (_stamp_sigma(yr[i], xr[i]), _stamp_sigma(yt[i], xt[i])), TOL_STAMP_S, seed))
        cr = Cr.sum(1) / max(Cr.sum(1).max(), 1e-18)
        ct = Ct.sum(1) / max(Ct.sum(1).max(), 1e-18)
    if periods.size > 10:
        dev = periods - nominal
        bunched = periods < 0.25 * nominal  # stamps of buffered scans, given when they were read out
        missing = np.where(periods > 1.5 * nominal, np.round(periods / nominal) - 1.0, 0.0)

        def jitter(i: NDArray[np.int64]) -> tuple[float, float]:
            d = dev[i]
            d = d[(missing[i] == 0) & ~bunched[i]]
            return (float(1.4826 * np.median(np.abs(d - np.median(d)))) if d.size else 0.0), 0.0

        out.append(measure("timing", "scan stamp jitter", "s", periods.size, jitter, TOL_JITTER * nominal, seed))
        out.append(measure("timing", "bunched scans", "1", periods.size,
                           lambda i: (float(bunched[i].mean()), 0.0), TOL_DROPS, seed))
        if bunched.mean() < 0.05:  # gaps mean lost scans only on a clock that is otherwise regular
            out.append(measure("timing", "dropped scans", "1", periods.size,
                               lambda i: (float(missing[i].sum() / (i.size + missing[i].sum())), 0.0), TOL_DROPS,
                               seed))
    return out, TimingDetail(lags, cr, ct, periods)

