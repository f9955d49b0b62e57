"""openslam_gmapping's scan matcher on a shared tiled map (Grisetti, Stachniss & Burgard, T-RO 2007).

For each beam the hit point is compared with the mean hit point of the nearest cell within
``kernel_size`` that is occupied (occupancy > 0.1) while the cell one ``free_delta`` before it along
the beam is not: the score adds exp(−|μ|²/σ) and the log-likelihood adds −|μ|²/σ_l, or the no-hit
penalty −0.5/σ_l when no such cell exists (gmapping's ``score`` and ``likelihoodAndScore``).
``optimize`` is gmapping's hill climbing over ±lstep in x, y and ±astep in θ, halving the steps
``iterations`` times. ``proposal`` evaluates the likelihood (times the motion prior) on a grid
around the match and returns the Gaussian fitted to it and its normaliser (the paper's improved
proposal and weight). ``beam_likelihoods`` gives each beam's log-likelihood term and ``gain_z`` the
significance of one pose's gain over another's, summed over the beams (gmapping's ``matchEvidence``).

Each beam carries a weight (a filter's confidence that it is a real surface; 1 without one) that
scales its terms in the score and the log-likelihood, as a tempered likelihood p(z)^w.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from .sharedgrid import TILE_MASK, TILE_SHIFT
from .significance import gain_z


FULLNESS = 0.1
NULL_LIKELIHOOD = -0.5


@njit(cache=True, inline="always")
def _state(table: NDArray[np.int32], vh: NDArray[np.int32], r: int, c: int) -> tuple[int, int, int]:
    """(tile, visits, hits) of a cell; tile -1 outside or never allocated."""
    th, tw = table.shape
    if r < 0 or c < 0 or (r >> TILE_SHIFT) >= th or (c >> TILE_SHIFT) >= tw:
        return -1, 0, 0
    t = table[r >> TILE_SHIFT, c >> TILE_SHIFT]
    if t < 0:
        return -1, 0, 0
    return t, vh[t, r & TILE_MASK, c & TILE_MASK, 0], vh[t, r & TILE_MASK, c & TILE_MASK, 1]


@njit(cache=True)
def _match_terms(table: NDArray[np.int32], vh: NDArray[np.int32], sxy: NDArray[np.float32], ox: float, oy: float,
                 res: float, ranges: NDArray[np.float64], cos_a: NDArray[np.float64], sin_a: NDArray[np.float64],
                 wts: NDArray[np.float64], mount: NDArray[np.float64], px: float, py: float, pt: float, sigma: float,
                 lsigma: float, kernel: int, free_delta: float, terms: NDArray[np.float64], nan_unmatched: bool
                 ) -> tuple[float, float, int]:
    """(score, log-likelihood, beams matched) of the pose (px, py, pt), each beam's log-likelihood term written to
    ``terms`` where it has a slot per beam (NaN for a beam no cell matched, with ``nan_unmatched``)."""
    inv = 1.0 / res
    keep_terms = terms.shape[0] == ranges.shape[0]
    c = math.cos(pt)
    s = math.sin(pt)
    lx = px + c * mount[0] - s * mount[1]
    ly = py + s * mount[0] + c * mount[1]
    cl = math.cos(pt + mount[2])
    sl = math.sin(pt + mount[2])
    score = 0.0
    like = 0.0
    matched = 0
    no_hit = NULL_LIKELIHOOD / lsigma
    th, tw = table.shape
    for i in range(ranges.shape[0]):
        r = ranges[i]
        ca = cl * cos_a[i] - sl * sin_a[i]
        sa = sl * cos_a[i] + cl * sin_a[i]
        hx = lx + r * ca
        hy = ly + r * sa
        hc = int(math.floor((hx - ox) * inv))
        hr = int(math.floor((hy - oy) * inv))
        found = False
        best = 1e300
        if free_delta > 0.0:  # the paper's test: the cell free_delta before the hit along the beam must be free
            fc = int(math.floor((lx + (r - free_delta) * ca - ox) * inv)) - hc
            fr = int(math.floor((ly + (r - free_delta) * sa - oy) * inv)) - hr
            for dy in range(-kernel, kernel + 1):
                for dx in range(-kernel, kernel + 1):
                    t, v, n = _state(table, vh, hr + dy, hc + dx)
                    if v == 0 or 10 * n <= v:
                        continue
                    _, fv, fn = _state(table, vh, hr + dy + fr, hc + dx + fc)
                    if fv > 0 and 10 * fn >= fv:
                        continue
                    rr = (hr + dy) & TILE_MASK
                    cc = (hc + dx) & TILE_MASK
                    mx = sxy[t, rr, cc, 0] / n - hx
                    my = sxy[t, rr, cc, 1] / n - hy
                    d2 = mx * mx + my * my
                    if d2 < best:
                        best = d2
                        found = True
        elif kernel == 1 and 0 < (hr & TILE_MASK) < TILE_MASK and 0 < (hc & TILE_MASK) < TILE_MASK \
                and hr >= 0 and hc >= 0 and (hr >> TILE_SHIFT) < th and (hc >> TILE_SHIFT) < tw:
            # the 3 x 3 cells lie inside one tile (36 of 64 positions): one table lookup, no bounds checks
            t = table[hr >> TILE_SHIFT, hc >> TILE_SHIFT]
            if t >= 0:
                lr = hr & TILE_MASK
                lc = hc & TILE_MASK
                for dy in range(-1, 2):
                    for dx in range(-1, 2):
                        v = vh[t, lr + dy, lc + dx, 0]
                        n = vh[t, lr + dy, lc + dx, 1]
                        if 10 * n <= v:
                            continue
                        mx = sxy[t, lr + dy, lc + dx, 0] / n - hx
                        my = sxy[t, lr + dy, lc + dx, 1] / n - hy
                        d2 = mx * mx + my * my
                        if d2 < best:
                            best = d2
                            found = True
        else:
            for dy in range(-kernel, kernel + 1):
                for dx in range(-kernel, kernel + 1):
                    t, v, n = _state(table, vh, hr + dy, hc + dx)
                    if 10 * n <= v:  # occupancy > FULLNESS (0.1) needs n / v > 0.1 (and so v > 0)
                        continue
                    rr = (hr + dy) & TILE_MASK
                    cc = (hc + dx) & TILE_MASK
                    mx = sxy[t, rr, cc, 0] / n - hx
                    my = sxy[t, rr, cc, 1] / n - hy
                    d2 = mx * mx + my * my
                    if d2 < best:
                        best = d2
                        found = True
        term = wts[i] * (-best / lsigma) if found else wts[i] * no_hit
        if found:
            score += wts[i] * math.exp(-best / sigma)
            matched += 1
        like += term
        if keep_terms:
            terms[i] = term if found or not nan_unmatched else np.nan
    return score, like, matched


@njit(cache=True, inline="always")
def _match(table: NDArray[np.int32], vh: NDArray[np.int32], sxy: NDArray[np.float32], ox: float, oy: float, res: float,
           ranges: NDArray[np.float64], cos_a: NDArray[np.float64], sin_a: NDArray[np.float64], wts: NDArray[np.float64],
           mount: NDArray[np.float64], px: float, py: float, pt: float, sigma: float, lsigma: float, kernel: int,
           free_delta: float) -> tuple[float, float, int]:
    return _match_terms(table, vh, sxy, ox, oy, res, ranges, cos_a, sin_a, wts, mount, px, py, pt, sigma, lsigma,
                        kernel, free_delta, cos_a[:0], False)  # an empty view: no terms kept


@njit(cache=True)
def likelihood_and_score(table: NDArray[np.int32], vh: NDArray[np.int32], sxy: NDArray[np.float32], ox: float, oy: float, res: float,
                         ranges: NDArray[np.float64], angles: NDArray[np.float64], wts: NDArray[np.float64], mount: NDArray[np.float64],
                         pose: NDArray[np.float64], sigma: float, lsigma: float, kernel: int, free_delta: float
                         ) -> tuple[float, float, int]:
    """(score, log-likelihood, beams matched) of ``pose`` (map→base)."""
    return _match(table, vh, sxy, ox, oy, res, ranges, np.cos(angles), np.sin(angles), wts, mount,
                  pose[0], pose[1], pose[2], sigma, lsigma, kernel, free_delta)


@njit(cache=True)
def beam_likelihoods(table: NDArray[np.int32], vh: NDArray[np.int32], sxy: NDArray[np.float32], ox: float, oy: float,
                     res: float, ranges: NDArray[np.float64], angles: NDArray[np.float64], wts: NDArray[np.float64],
                     mount: NDArray[np.float64], pose: NDArray[np.float64], sigma: float, lsigma: float, kernel: int,
                     free_delta: float, nan_unmatched: bool = False) -> NDArray[np.float64]:
    """Each beam's term of the log-likelihood of ``pose`` (their sum is :func:`likelihood_and_score`'s); NaN for a
    beam that no map cell near its end matched, with ``nan_unmatched`` (its term is then the fixed no-hit one)."""
    out = np.empty(ranges.shape[0])
    _match_terms(table, vh, sxy, ox, oy, res, ranges, np.cos(angles), np.sin(angles), wts, mount, pose[0], pose[1],
                 pose[2], sigma, lsigma, kernel, free_delta, out, nan_unmatched)
    return out


@njit(cache=True)
def optimize(table: NDArray[np.int32], vh: NDArray[np.int32], sxy: NDArray[np.float32], ox: float, oy: float, res: float, ranges: NDArray[np.float64],
             angles: NDArray[np.float64], wts: NDArray[np.float64], mount: NDArray[np.float64], start: NDArray[np.float64], sigma: float,
             lsigma: float, kernel: int, free_delta: float, lstep: float, astep: float, iterations: int
             ) -> tuple[NDArray[np.float64], float]:
    """gmapping's ScanMatcher::optimize: hill climbing with step halving; returns the pose and its score.

    A round that moved keeps its steps, so the next round's opposite move would land on the pose just left,
    whose score is lower than the current one: that move is not scored again (gmapping scores it; it can never
    be taken, so the result is the same with a sixth fewer scans scored in such rounds)."""
    return _climb(table, vh, sxy, ox, oy, res, ranges, np.cos(angles), np.sin(angles), wts, mount, start, sigma,
                  lsigma, kernel, free_delta, lstep, astep, iterations)


@njit(cache=True)
def match_particles(tables: NDArray[np.int32], vh: NDArray[np.int32], sxy: NDArray[np.float32], ox: float, oy: float,
                    res: float, ranges: NDArray[np.float64], angles: NDArray[np.float64], wts: NDArray[np.float64],
                    mount: NDArray[np.float64], starts: NDArray[np.float64], sigma: float, lsigma: float, kernel: int,
                    free_delta: float, lstep: float, astep: float, iterations: int, minimum_score: float,
                    targets: NDArray[np.float64], axis_x: float, axis_y: float, keep: float,
                    odometric: NDArray[np.float64], batches: int
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
                               NDArray[np.float64], NDArray[np.float64]]:
    """Every particle's update of gmapping's ``optimum`` path in one call: each particle ``i`` (map
    ``tables[i]``, pose ``starts[i]``) climbs to its match, keeps its start where the match scores at most
    ``minimum_score``, and gets the log-likelihood of the pose it keeps. With ``keep`` < 1 the match's position
    along the scan's weak axis (``axis_x``, ``axis_y``, base frame) keeps only ``keep`` of its difference from
    ``targets[i]`` (the particle's odometric pose), as :func:`~smokenav.algorithms.graphslam._odometry_along`
    does for karto, and the likelihood is that of the fused pose. With ``batches`` > 0 each particle's pose is
    also set against its odometric pose ``odometric[i]``: how many standard errors the match's log-likelihood
    gain over it lies above zero (:func:`gain_z`, ``batches`` runs of beams), and that pose's log-likelihood.
    Returns (poses (P, 3), scores, log-likelihoods, the matches before the fusion (P, 3), the gains' z (P,),
    the odometric poses' log-likelihoods (P,); both NaN without ``batches``)."""
    n = starts.shape[0]
    ca = np.cos(angles)
    sa = np.sin(angles)
    poses = np.empty((n, 3))
    raw = np.empty((n, 3))
    scores = np.empty(n)
    likes = np.empty(n)
    zs = np.full(n, np.nan)
    likes_o = np.full(n, np.nan)
    at_match = np.empty(ranges.shape[0] if batches > 0 else 0)
    at_odometry = np.empty_like(at_match)
    for i in range(n):
        best, score = _climb(tables[i], vh, sxy, ox, oy, res, ranges, ca, sa, wts, mount, starts[i], sigma, lsigma,
                             kernel, free_delta, lstep, astep, iterations)
        centre = best if score > minimum_score else starts[i].copy()
        raw[i] = centre
        if keep < 1.0 and score > minimum_score:
            c, s = math.cos(centre[2]), math.sin(centre[2])
            wx, wy = c * axis_x - s * axis_y, s * axis_x + c * axis_y
            shift = (1.0 - keep) * (wx * (centre[0] - targets[i, 0]) + wy * (centre[1] - targets[i, 1]))
            centre = centre.copy()
            centre[0] -= wx * shift
            centre[1] -= wy * shift
        _, like, _ = _match_terms(tables[i], vh, sxy, ox, oy, res, ranges, ca, sa, wts, mount, centre[0], centre[1],
                                  centre[2], sigma, lsigma, kernel, free_delta, at_match, False)
        if batches > 0:
            o = odometric[i]
            _, likes_o[i], _ = _match_terms(tables[i], vh, sxy, ox, oy, res, ranges, ca, sa, wts, mount, o[0], o[1],
                                            o[2], sigma, lsigma, kernel, free_delta, at_odometry, False)
            zs[i] = gain_z(at_match - at_odometry, batches)
        poses[i] = centre
        scores[i] = score
        likes[i] = like
    return poses, scores, likes, raw, zs, likes_o


@njit(cache=True)
def _climb(table: NDArray[np.int32], vh: NDArray[np.int32], sxy: NDArray[np.float32], ox: float, oy: float, res: float,
           ranges: NDArray[np.float64], ca: NDArray[np.float64], sa: NDArray[np.float64], wts: NDArray[np.float64],
           mount: NDArray[np.float64], start: NDArray[np.float64], sigma: float, lsigma: float, kernel: int,
           free_delta: float, lstep: float, astep: float, iterations: int) -> tuple[NDArray[np.float64], float]:
    current = start.copy()
    cur_score, _, _ = _match(table, vh, sxy, ox, oy, res, ranges, ca, sa, wts, mount, current[0], current[1],
                             current[2], sigma, lsigma, kernel, free_delta)
    best_score = -1.0
    ld = lstep
    ad = astep
    refinement = 0
    came_from = -1  # the move that leads back to the pose the last round left (its score is known to be lower)
    while True:
        if best_score >= cur_score:
            refinement += 1
            ld *= 0.5
            ad *= 0.5
            came_from = -1
        best_score = cur_score
        best_local = current.copy()
        taken = -1
        for move in range(6):
            if move == came_from:
                continue
            cand = current.copy()
            if move == 0:
                cand[0] += ld
            elif move == 1:
                cand[0] -= ld
            elif move == 2:
                cand[1] -= ld
            elif move == 3:
                cand[1] += ld
            elif move == 4:
                cand[2] -= ad
            else:
                cand[2] += ad
            sc, _, _ = _match(table, vh, sxy, ox, oy, res, ranges, ca, sa, wts, mount, cand[0], cand[1],
                              cand[2], sigma, lsigma, kernel, free_delta)
            if sc > cur_score:
                cur_score = sc
                best_local = cand
                taken = move
        current = best_local
        came_from = taken ^ 1 if taken >= 0 else -1
        if not (cur_score > best_score or refinement < iterations):
            break
    return current, best_score


@njit(cache=True)
def proposal(table: NDArray[np.int32], vh: NDArray[np.int32], sxy: NDArray[np.float32], ox: float, oy: float, res: float, ranges: NDArray[np.float64],
             angles: NDArray[np.float64], wts: NDArray[np.float64], mount: NDArray[np.float64], centre: NDArray[np.float64],
             prior_mean: NDArray[np.float64], prior_sigma: NDArray[np.float64], sigma: float, lsigma: float,
             kernel: int, free_delta: float, lrange: float, lstep_s: float, arange_: float, astep_s: float
             ) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """Mean and covariance of the Gaussian fitted to likelihood × motion prior sampled on a grid around
    ``centre``, and the log of their sum (the particle's weight factor)."""
    nl = int(round(lrange / lstep_s)) if lstep_s > 0 else 0
    na = int(round(arange_ / astep_s)) if astep_s > 0 else 0
    n = (2 * nl + 1) * (2 * nl + 1) * (2 * na + 1)
    poses = np.empty((n, 3))
    logw = np.empty(n)
    ca = np.cos(angles)
    sa = np.sin(angles)
    k = 0
    for ix in range(-nl, nl + 1):
        for iy in range(-nl, nl + 1):
            for it in range(-na, na + 1):
                p = centre.copy()
                p[0] += ix * lstep_s
                p[1] += iy * lstep_s
                p[2] += it * astep_s
                _, like, _ = _match(table, vh, sxy, ox, oy, res, ranges, ca, sa, wts, mount, p[0], p[1], p[2],
                                    sigma, lsigma, kernel, free_delta)
                lp = 0.0
                for j in range(3):
                    dj = p[j] - prior_mean[j]
                    if j == 2:
                        dj = math.atan2(math.sin(dj), math.cos(dj))
                    sj = prior_sigma[j]
                    lp += -0.5 * dj * dj / (sj * sj) - math.log(sj)
                poses[k] = p
                logw[k] = like + lp
                k += 1
    lmax = logw.max()
    w = np.exp(logw - lmax)
    total = w.sum()
    mean = np.zeros(3)
    for j in range(n):
        mean += w[j] * poses[j]
    mean /= total
    cov = np.zeros((3, 3))
    for j in range(n):
        d = poses[j] - mean
        for a in range(3):
            for b in range(3):
                cov[a, b] += w[j] * d[a] * d[b]
    cov /= total
    return mean, cov, lmax + math.log(total)
