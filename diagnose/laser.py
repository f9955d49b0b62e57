"""Laser: residuals of the log's ranges against the twin's ray casts.

For beams where both read a surface, the residual e = r_log - r_twin is fitted jointly (least squares on
per-scan normal equations, so the bootstrap is cheap) to

    e = bias + (scale - 1) r + J_mount (dx, dy, dyaw) - lag J v + skew J v tau_b,

where J_mount is the first-order change of a ray's range to a plane when the laser origin moves by
(dx, dy) (base frame) and its heading by dyaw: dr = -(n . R dp)/(n . u) - r dyaw (n . u_perp)/(n . u), with
n the surface normal and u the ray direction (the standard range Jacobian of a planar surface; e.g.
Censi, "An accurate closed-form estimate of ICP's covariance", 2007), v the laser's velocity along the
path and tau_b the beam's time after the scan's stamp (``time_increment`` apart): a lag moves the whole
scan, a sweep that takes time skews it (motion distortion; the twin's beams are simultaneous). The skew
is reported under timing. Beams within 25 degrees of grazing are left out of the fit. What the fit leaves is the noise (beams within 45 degrees of the normal), given as a
robust sigma by range (1.4826 x MAD). The tolerances grow with 1/cos(incidence) over the beams used: a
surface anywhere within its cell of a grid world is that much further along a slanted ray.

The beams the twin sees but the log does not are dropouts, binned by incidence; the beams at the twin's
depth edges whose range lies between both sides are mixed pixels (Tang et al., "Characterization of
mixed pixels", 2007). Residuals beyond :data:`GATE_M` are not laser error but the environment (a person,
glass, smoke): :mod:`.environment` takes them.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .compare import Reducer, Statistic, measure
from .pairing import Pair

GATE_M = 0.3  # |residual| beyond which a beam is an environment difference, not laser error
EDGE_JUMP_M = 0.3  # a depth edge: neighbouring twin ranges this far apart
RANGE_BINS = (0.0, 1.0, 2.0, 4.0, 8.0, 16.0, math.inf)
INCIDENCE_BINS_DEG = (0.0, 30.0, 50.0, 60.0, 70.0, 80.0, 90.01)
MIN_COS_FIT = math.cos(math.radians(65.0))
MIN_COS_NOISE = math.cos(math.radians(45.0))  # the noise is measured on beams within 45 degrees of the normal
NP = 7  # fitted: bias, scale - 1, mount dx, dy, dyaw, lag (s), sweep skew (1 = beams time_increment apart)
TOL_SKEW = 0.15


@dataclass(frozen=True, eq=False)
class LaserDetail:
    """What the figures show: per-beam samples and binned curves."""

    residual_sample: NDArray[np.float32]  # a deterministic subsample of gated residuals after the fit
    real_ranges: NDArray[np.float32]  # subsample of the log's ranges (hits)
    twin_ranges: NDArray[np.float32]
    sigma_by_range: tuple[tuple[float, float, float, int], ...]  # (lo, hi, sigma, beams)
    dropout_by_incidence: tuple[tuple[float, float, float, float, int], ...]  # (lo, hi deg, real, twin, beams)
    fit: tuple[float, ...]  # bias, scale-1, dx, dy, dyaw, lag, skew


def _design(p: Pair, k: int, use: NDArray[np.bool_]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    t = p.twin[k, use].astype(np.float64)
    e = p.real[k, use].astype(np.float64) - t
    th = p.laser_poses[k, 2]
    a = th + p.angles[use]
    ux, uy = np.cos(a), np.sin(a)
    nx, ny = p.normals[k, use, 0].astype(np.float64), p.normals[k, use, 1].astype(np.float64)
    nu = nx * ux + ny * uy
    nu = np.where(np.abs(nu) < 1e-6, 1e-6, nu)
    c, s = math.cos(th), math.sin(th)  # a base-frame offset (dx, dy) of the laser, in the map frame
    jx = -(nx * c + ny * s) / nu
    jy = -(-nx * s + ny * c) / nu
    jt = -t * (nx * -uy + ny * ux) / nu
    # the range change for a move of the laser by its velocity for one second (world frame)
    vx, vy, w = p.laser_velocity[k]
    jv = -(nx * vx + ny * vy) / nu - t * w * (nx * -uy + ny * ux) / nu
    tau = np.flatnonzero(use) * p.time_increment  # each beam's time after the scan's stamp
    X = np.column_stack((np.ones_like(t), t, jx, jy, jt, -jv, jv * tau))
    return X, e


def robust_fit(p: Pair, gate_m: float = 1.0, iterations: int = 6, max_rows: int = 300_000) -> NDArray[np.float64]:
    """The joint fit by iteratively reweighted least squares with Tukey's biweight (c = 4.685 robust sigmas),
    over residuals up to ``gate_m``: what a mis-mounted laser does to every beam is fitted, while what the
    environment does to some (smoke, people, glass) is weighed out. For compensating before the statistics."""
    with np.errstate(invalid="ignore"):
        res = p.real.astype(np.float64) - p.twin
        m = p.usable() & (np.abs(res) < gate_m) & (p.cos_incidence > MIN_COS_FIT)
    total = int(m.sum())
    step = max(1, total // max_rows)
    Xs, es = [], []
    seen = 0
    for k in range(p.scans):
        if not m[k].any():
            continue
        X, e = _design(p, k, m[k])
        sel = (np.arange(e.size) + seen) % step == 0
        seen += e.size
        Xs.append(X[sel])
        es.append(e[sel])
    if not Xs:
        return np.zeros(NP)
    X, e = np.concatenate(Xs), np.concatenate(es)
    w = np.ones(e.size)
    beta = np.zeros(NP)
    for _ in range(iterations):
        Xw = X * w[:, None]
        beta = np.linalg.solve(X.T @ Xw + np.eye(NP) * 1e-9, Xw.T @ e)
        r = e - X @ beta
        sigma = max(1.4826 * float(np.median(np.abs(r))), 1e-4)
        u = r / (4.685 * sigma)
        w = np.where(np.abs(u) < 1.0, (1.0 - u * u) ** 2, 0.0)
    return beta


def laser_statistics(p: Pair, seed: int, exclude: NDArray[np.bool_] | None = None,
                     mount_prior: tuple[float, float, float] = (0.0, 0.0, 0.0)
                     ) -> tuple[list[Statistic], LaserDetail]:
    """``exclude``: beams left out (those aimed at environment hotspots); ``mount_prior``: a mount error the
    pair's twin was already compensated for (added to the fitted mount statistics)."""
    usable = p.usable()
    twin_hit = p.twin_hit()
    if exclude is not None:
        usable = usable & ~exclude
        twin_hit = twin_hit & ~exclude
    n = p.scans
    fid = p.fidelity
    # --- the joint fit, from per-scan normal equations --------------------------------------------
    A = np.zeros((n, NP, NP))
    bvec = np.zeros((n, NP))
    with np.errstate(invalid="ignore"):
        res = p.real.astype(np.float64) - p.twin
    gated = usable & (np.abs(res) < GATE_M)
    fit_mask = gated & (p.cos_incidence > MIN_COS_FIT)
    for k in range(n):
        m = fit_mask[k]
        if m.sum() < 5:
            continue
        X, e = _design(p, k, m)
        A[k] = X.T @ X
        bvec[k] = X.T @ e

    def solve(idx: NDArray[np.int64]) -> NDArray[np.float64]:
        AA = A[idx].sum(0) + np.eye(NP) * 1e-9
        return np.linalg.solve(AA, bvec[idx].sum(0))

    beta = solve(np.arange(n))
    # --- residual spread after the fit, by range --------------------------------------------------
    fitted = np.full(res.shape, np.nan)
    for k in range(n):
        m = gated[k]
        if m.any():
            X, e = _design(p, k, m)
            fitted[k, m] = e - X @ beta
    spread_gate = np.isfinite(fitted) & (p.cos_incidence > MIN_COS_NOISE)
    mad = float(np.median(np.abs(fitted[spread_gate]))) if spread_gate.any() else 0.0
    core = spread_gate & (np.abs(np.nan_to_num(fitted, nan=np.inf)) < max(6 * 1.4826 * mad, 3 * fid.noise_m))
    sq = np.where(core, fitted, 0.0) ** 2
    cnt = core.sum(1).astype(np.float64)
    sq_sum = sq.sum(1)

    # per-scan tallies for the rates
    keep = np.ones(p.real.shape, dtype=bool) if exclude is None else ~exclude
    with np.errstate(invalid="ignore"):
        nr_real = (keep & (~np.isfinite(p.real) | (p.real >= p.range_max))).sum(1).astype(np.float64)
        nr_twin = (keep & (~np.isfinite(p.twin) | (p.twin >= p.range_max))).sum(1).astype(np.float64)
    kept = keep.sum(1).astype(np.float64)
    lost = twin_hit & ~np.isfinite(p.real)
    hits = twin_hit.sum(1).astype(np.float64)
    inc = np.degrees(np.arccos(np.clip(p.cos_incidence, 0.0, 1.0)))
    grazing = twin_hit & (inc >= 70.0)
    frontal = twin_hit & (inc < 60.0)
    g_lost, g_all = (lost & grazing).sum(1).astype(float), grazing.sum(1).astype(float)
    f_lost, f_all = (lost & frontal).sum(1).astype(float), frontal.sum(1).astype(float)
    # mixed pixels at the twin's depth edges
    t = p.twin
    edge, _ = p.depth_edges(EDGE_JUMP_M)
    with np.errstate(invalid="ignore"):
        jump = np.abs(np.diff(t, axis=1))
        lo_side = np.fmin(t[:, :-1], t[:, 1:])
        hi_side = np.fmax(t[:, :-1], t[:, 1:])
        margin = 0.2 * jump

        # the twin's ranges of the beams around each edge: a log range near any of them is the edge a beam
        # away (a grid's staircase), not a mixed pixel
        tp = np.pad(t, ((0, 0), (1, 1)), constant_values=np.nan)
        near_t = np.stack([tp[:, j:j + t.shape[1] - 1] for j in range(4)])  # beams k-1 .. k+2 around edge k

        def mixed_of(r: NDArray[np.float32]) -> NDArray[np.bool_]:
            a, b = r[:, :-1], r[:, 1:]

            def between(x: NDArray[np.float32]) -> NDArray[np.bool_]:
                off = np.all(~(np.abs(near_t - x[None]) <= margin[None]), axis=0)
                return np.isfinite(x) & (x > lo_side + margin) & (x < hi_side - margin) & off

            return edge & (between(a) | between(b))

        mix_real = mixed_of(p.real).sum(1).astype(float)
        mix_twin = mixed_of(p.twin).sum(1).astype(float)
    edges = edge.sum(1).astype(float)

    def ratio(num: NDArray[np.float64], den: NDArray[np.float64]) -> Reducer:
        return lambda idx: (float(num[idx].sum() / max(den[idx].sum(), 1.0)), 0.0)

    def ratio2(num_r: NDArray[np.float64], num_t: NDArray[np.float64], den: NDArray[np.float64]) -> Reducer:
        return lambda idx: (float(num_r[idx].sum() / max(den[idx].sum(), 1.0)),
                            float(num_t[idx].sum() / max(den[idx].sum(), 1.0)))

    med_r = float(np.nanmedian(np.where(usable, p.twin, np.nan))) if usable.any() else 1.0
    out: list[Statistic] = []
    names = ("range bias", "range scale error", "mount x offset", "mount y offset", "mount yaw offset")
    units = ("m", "1", "m", "m", "rad")
    # a surface anywhere in its cell is off by up to the fidelity along its normal, 1/cos(incidence) along a ray
    sec_fit = float(np.mean(1.0 / p.cos_incidence[fit_mask])) if fit_mask.any() else 1.0
    sec_noise = float(np.sqrt(np.mean(1.0 / p.cos_incidence[core] ** 2))) if core.any() else 1.0
    r_tol = fid.range_m * sec_fit
    tols = (r_tol, r_tol / max(med_r, 1.0), r_tol, r_tol, r_tol / max(med_r, 1.0))
    rh, th_ = p.real[usable], p.twin[usable]
    step = max(1, rh.size // 20000)
    prior = (0.0, 0.0, *mount_prior, 0.0, 0.0)
    for j, (nm, un, tol) in enumerate(zip(names, units, tols, strict=True)):
        dist = (rh[::step], th_[::step]) if j == 0 else (None, None)
        out.append(measure("laser", nm, un, n, lambda idx, j=j: (float(solve(idx)[j]) + prior[j], 0.0), tol, seed,
                           *dist))
    if p.time_increment > 0:
        out.append(measure("timing", "sweep skew", "1", n, lambda idx: (float(solve(idx)[6]), 0.0), TOL_SKEW, seed))
    resid_s = fitted[core]
    sub = resid_s[:: max(1, resid_s.size // 20000)].astype(np.float32)
    out.append(measure("laser", "range noise sigma", "m", n,
                       lambda idx: (float(math.sqrt(sq_sum[idx].sum() / max(cnt[idx].sum(), 1.0))), 0.0),
                       fid.noise_m * sec_noise, seed))
    out.append(measure("laser", "no-return rate", "1", n,
                       ratio2(nr_real, nr_twin, kept), fid.rate, seed))
    out.append(measure("laser", "dropout rate", "1", n, ratio(lost.sum(1).astype(float), hits), fid.rate, seed))
    out.append(measure("laser", "grazing dropout excess", "1", n,
                       lambda idx: (float(g_lost[idx].sum() / max(g_all[idx].sum(), 1.0)
                                          - f_lost[idx].sum() / max(f_all[idx].sum(), 1.0)), 0.0),
                       fid.rate * 2, seed))
    out.append(measure("laser", "mixed-pixel rate at depth edges", "1", n, ratio2(mix_real, mix_twin, edges),
                       fid.edge_rate, seed))

    # --- figure data ---------------------------------------------------------------------------------
    sig_bins = []
    for lo, hi in itertools.pairwise(RANGE_BINS):
        m = core & (p.twin >= lo) & (p.twin < hi)
        if m.sum() >= 50:
            v = fitted[m]
            sig_bins.append((lo, hi, float(1.4826 * np.median(np.abs(v - np.median(v)))), int(m.sum())))
    drop_bins = []
    for lo, hi in itertools.pairwise(INCIDENCE_BINS_DEG):
        m = twin_hit & (inc >= lo) & (inc < hi)
        if m.sum() >= 50:
            drop_bins.append((lo, min(hi, 90.0), float((lost & m).sum() / m.sum()), 0.0, int(m.sum())))
    fit = tuple(float(x) + prior[j] for j, x in enumerate(beta))
    detail = LaserDetail(sub, rh[::step].astype(np.float32), th_[::step].astype(np.float32), tuple(sig_bins),
                         tuple(drop_bins), fit)  # type: ignore[arg-type]
    return out, detail

