"""open_karto's correlative scan matcher: coarse-to-fine search with response-weighted covariance.

Olson, "Real-time correlative scan matching", ICRA 2009, in the form open_karto implements it:
the coarse search visits every second cell of the search window over ±coarse angle offset, the
positional covariance is the response-weighted second moment of the cells whose (best-over-angles)
response is within 0.1 of the best, floored at 0.1·step² and divided by the best response; the fine
search visits the 3 × 3 cells around the best at the fine angle resolution over ±½ coarse step and
gives the angular variance the same way. Poses sharing the best response are averaged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .kernels.correlative import correlate, correlate_pruned, fill_grid, smear_kernel, valid_points_many, window_max

MAX_VARIANCE = 500.0
COVARIANCE_WINDOW = 0.1  # responses within this of the best shape the covariance (open_karto)
PRUNE_BLOCK = 8  # positions per side of a branch-and-bound block
AMBIGUITY_WINDOW = 0.01  # the scan cannot tell apart positions whose unpenalised responses differ by less


@dataclass(frozen=True, slots=True)
class SearchSpace:
    """One matcher's window: side length, cell size and smear of its correlation grid."""

    dimension: float  # m, side of the square translation window
    resolution: float  # m
    smear_deviation: float  # m


@dataclass(frozen=True, slots=True)
class Penalties:
    distance_variance: float  # m², σ² of the distance penalty
    angle_variance: float  # rad²
    minimum_distance: float
    minimum_angle: float
    coarse_angle_offset: float  # rad, half-width of the coarse angular window
    coarse_angle_resolution: float  # rad
    fine_angle_resolution: float  # rad


@dataclass(frozen=True, slots=True, eq=False)
class PreparedGrid:
    """A correlation grid built once and matched against many times (its reference points fixed)."""

    grid: NDArray[np.uint8]
    origin_x: float
    origin_y: float
    empty: bool


@dataclass(frozen=True, slots=True, eq=False)
class Spread:
    """What the scan alone leaves open along one axis through a match (:meth:`CorrelativeMatcher._spread`)."""

    axis: NDArray[np.float64]  # (2,) unit vector, map frame: the major axis of the match's covariance
    variance: float  # m², of the positions along it that the scan cannot tell from the best
    step: float  # m, between the profile's samples
    plausible: NDArray[np.bool_]  # (2h + 1,) sample k at offset (k − h)·step: within the window of the best

    def allows(self, offset: float) -> bool:
        """Whether a position ``offset`` (m) along the axis from the match is one the scan cannot rule out."""
        h = self.plausible.shape[0] // 2
        k = int(round(offset / self.step)) + h
        return 0 <= k < self.plausible.shape[0] and bool(self.plausible[k])


@dataclass(frozen=True, slots=True)
class Match:
    pose: NDArray[np.float64]  # (3,) sensor pose in the map frame
    covariance: NDArray[np.float64]  # (3, 3), map frame
    response: float  # best response in [0, 1]
    spread: Spread | None = None  # see CorrelativeMatcher.match(spread=True)


class CorrelativeMatcher:
    """Matches a scan (sensor-frame points) against reference points in the map frame."""

    def __init__(self, space: SearchSpace, penalties: Penalties) -> None:
        self.space = space
        self.pen = penalties
        self.kernel = smear_kernel(space.resolution, space.smear_deviation)
        self.half_cells = int(round(0.5 * space.dimension / space.resolution))

    def _grid(self, local: NDArray[np.float64], centre: NDArray[np.float64], angles: NDArray[np.float64],
              ref: NDArray[np.float64]) -> tuple[NDArray[np.uint8], float, float]:
        """The correlation grid over every cell the scan can reach from the search window."""
        res = self.space.resolution
        th = centre[2] + angles[[0, angles.size // 2, -1]]
        c, s = np.cos(th)[:, None], np.sin(th)[:, None]
        wx = c * local[None, :, 0] - s * local[None, :, 1]
        wy = s * local[None, :, 0] + c * local[None, :, 1]
        # the rotation between two extreme angles bulges the arc by at most r·(1 − cos(Δ/2))
        bulge = float(np.sqrt((local ** 2).sum(axis=1)).max()) * (1.0 - math.cos(0.5 * float(np.ptp(angles))))
        margin = (self.half_cells + self.kernel.shape[0] + 2) * res + bulge
        x0, x1 = centre[0] + wx.min() - margin, centre[0] + wx.max() + margin
        y0, y1 = centre[1] + wy.min() - margin, centre[1] + wy.max() + margin
        ox, oy = math.floor(x0 / res) * res, math.floor(y0 / res) * res
        w = int(math.ceil((x1 - ox) / res)) + 1
        h = int(math.ceil((y1 - oy) / res)) + 1
        grid = np.zeros((h, w), dtype=np.uint8)
        kr = (self.kernel.shape[0] // 2 + 1) * res
        near = ref[(ref[:, 0] > ox - kr) & (ref[:, 0] < ox + w * res + kr)
                   & (ref[:, 1] > oy - kr) & (ref[:, 1] < oy + h * res + kr)]
        fill_grid(grid, ox, oy, res, np.ascontiguousarray(near), self.kernel)
        return grid, ox, oy

    def prepare(self, local: NDArray[np.float64], centre: NDArray[np.float64], ref: NDArray[np.float64]
                ) -> PreparedGrid:
        """The grid :meth:`match` would build for ``local`` at ``centre``, for reuse by nearby scans.

        Points of a later scan that fall outside it count as misses for every candidate pose alike.
        """
        if local.shape[0] == 0 or ref.shape[0] == 0:
            return PreparedGrid(np.zeros((1, 1), dtype=np.uint8), 0.0, 0.0, True)
        grid, ox, oy = self._grid(local, np.asarray(centre, dtype=np.float64), self._coarse_angles(), ref)
        return PreparedGrid(grid, ox, oy, False)

    def _coarse_angles(self) -> NDArray[np.float64]:
        p = self.pen
        na = int(round(2.0 * p.coarse_angle_offset / p.coarse_angle_resolution)) + 1
        return -p.coarse_angle_offset + p.coarse_angle_resolution * np.arange(na)

    def match(self, local: NDArray[np.float64], guess: NDArray[np.float64], ref: NDArray[np.float64] | None,
              penalize: bool = True, refine: bool = True, prepared: PreparedGrid | None = None,
              total_points: int = 0, spread: bool = False) -> Match:
        """Best pose of the points ``local`` (sensor frame, (N, 2)) near ``guess`` against ``ref`` (map frame),
        or against a ``prepared`` grid. ``total_points`` (if more than N) is the size of the scan that ``local``
        was taken from: the response stays the mean over the whole scan, the points left out scoring nothing.
        ``spread`` also gives the positions the scan alone cannot tell apart (:meth:`_spread`)."""
        guess = np.asarray(guess, dtype=np.float64)
        no_ref = prepared.empty if prepared is not None else (ref is None or ref.shape[0] == 0)
        if local.shape[0] == 0 or no_ref:
            cov = np.diag([MAX_VARIANCE, MAX_VARIANCE, 4.0 * self.pen.coarse_angle_resolution ** 2])
            return Match(guess.copy(), cov, 0.0)
        res = self.space.resolution
        p = self.pen
        n_half = self.half_cells // 2  # coarse: every second cell
        angles = self._coarse_angles()
        if prepared is not None:
            grid, ox, oy = prepared.grid, prepared.origin_x, prepared.origin_y
        else:
            assert ref is not None
            grid, ox, oy = self._grid(local, guess, angles, ref)
        if not penalize and 2 * n_half + 1 >= 3 * PRUNE_BLOCK:
            # wide unpenalised windows (loop closure): branch and bound, exact for everything within
            # COVARIANCE_WINDOW of the best response
            wmax = window_max(grid, (PRUNE_BLOCK - 1) * 2 + 1)
            resp = correlate_pruned(grid, wmax, PRUNE_BLOCK, ox, oy, res, local, guess[0], guess[1], guess[2], n_half,
                                    2, angles, COVARIANCE_WINDOW)
        else:
            resp = correlate(grid, ox, oy, res, local, guess[0], guess[1], guess[2], n_half, 2, angles, penalize,
                             p.distance_variance, p.angle_variance, p.minimum_distance, p.minimum_angle)
        scale = local.shape[0] / total_points if total_points > local.shape[0] else 1.0
        if scale != 1.0:
            resp *= scale
        best, mean = self._best(resp, guess, 2 * res, angles, n_half)
        cov = self._positional_covariance(resp.max(axis=0), best, mean, guess, 2 * res, n_half)
        if refine:
            nf = int(round(p.coarse_angle_resolution / p.fine_angle_resolution)) + 1
            fine_angles = -0.5 * p.coarse_angle_resolution + p.fine_angle_resolution * np.arange(nf)
            centre = mean
            fr = correlate(grid, ox, oy, res, local, centre[0], centre[1], centre[2], 1, 1, fine_angles, penalize,
                           p.distance_variance, p.angle_variance, p.minimum_distance, p.minimum_angle)
            if scale != 1.0:
                fr *= scale
            best, mean = self._best(fr, centre, res, fine_angles, 1)
            cov[2, 2] = self._angular_variance(fr, best, mean, centre, fine_angles, res)
        amb = self._spread(grid, ox, oy, local, mean, cov, scale) if spread else None
        return Match(mean, cov, min(best, 1.0), amb)

    def _spread(self, grid: NDArray[np.uint8], ox: float, oy: float, local: NDArray[np.float64],
                best: NDArray[np.float64], cov: NDArray[np.float64], scale: float) -> Spread:
        """What the scan alone leaves open along the major axis u of the match's covariance. The response
        without the odometry penalty (the prior, which is what shapes a featureless corridor's response) is
        profiled along the line best + t·u over the search window, every cell of the grid; the positions within
        ``AMBIGUITY_WINDOW`` of the profile's best are those the scan cannot tell apart, and their
        response-weighted variance is the part of the match that Zhang, Kaess & Singh (2016) call degenerate.
        A sharp match leaves a cell or two; a featureless corridor the whole window along its axis; a second
        peak as high as the first, both. The profile runs along the exact line, not the coarse search grid, so
        a corridor at any angle is seen as flat."""
        _, v = np.linalg.eigh(0.5 * (cov[:2, :2] + cov[:2, :2].T))
        u = v[:, 1].copy()
        res = self.space.resolution
        t = res * np.arange(-self.half_cells, self.half_cells + 1)
        zero = np.zeros(1)
        prof = np.array([correlate(grid, ox, oy, res, local, float(best[0] + ti * u[0]), float(best[1] + ti * u[1]),
                                   float(best[2]), 0, 1, zero, False, 1.0, 1.0, 0.0, 0.0)[0, 0, 0] for ti in t])
        prof *= scale  # the mean over the whole scan, as the response is
        top = float(prof.max())
        if top <= 0.0:
            return Spread(u, MAX_VARIANCE, res, np.ones(t.shape, dtype=bool))
        ok = prof >= top - AMBIGUITY_WINDOW
        wt = np.where(ok, prof, 0.0)
        wt /= wt.sum()
        mt = float((wt * t).sum())
        return Spread(u, float((wt * (t - mt) ** 2).sum()), res, ok)

    @staticmethod
    def _best(resp: NDArray[np.float64], centre: NDArray[np.float64], step: float, angles: NDArray[np.float64],
              n_half: int) -> tuple[float, NDArray[np.float64]]:
        best = float(resp.max())
        a, iy, ix = np.nonzero(resp >= best - 1e-12) if best > 0 else (np.array([angles.size // 2]),
                                                                      np.array([n_half]), np.array([n_half]))
        x = centre[0] + (ix - n_half) * step
        y = centre[1] + (iy - n_half) * step
        th = centre[2] + angles[a]
        heading = math.atan2(float(np.sin(th).mean()), float(np.cos(th).mean()))
        return best, np.array([float(x.mean()), float(y.mean()), heading])

    def _positional_covariance(self, pos_resp: NDArray[np.float64], best: float, mean: NDArray[np.float64],
                               centre: NDArray[np.float64], step: float, n_half: int) -> NDArray[np.float64]:
        cov = np.eye(3)
        if best < 1e-9:
            return np.diag([MAX_VARIANCE, MAX_VARIANCE, 4.0 * self.pen.coarse_angle_resolution ** 2])
        off = (np.arange(2 * n_half + 1) - n_half) * step
        ox, oy = np.meshgrid(off, off)  # [iy, ix]
        dx, dy = mean[0] - centre[0], mean[1] - centre[1]
        sel = pos_resp >= best - COVARIANCE_WINDOW
        w = pos_resp[sel]
        norm = float(w.sum())
        if norm > 1e-9:
            ex, ey = ox[sel] - dx, oy[sel] - dy
            vxx = max(float((ex * ex * w).sum() / norm), 0.1 * step * step)
            vyy = max(float((ey * ey * w).sum() / norm), 0.1 * step * step)
            vxy = float((ex * ey * w).sum() / norm)
            cov[0, 0], cov[1, 1] = vxx / best, vyy / best
            cov[0, 1] = cov[1, 0] = vxy / best
        cov[2, 2] = 4.0 * self.pen.coarse_angle_resolution ** 2
        if cov[0, 0] == 0.0:
            cov[0, 0] = MAX_VARIANCE
        if cov[1, 1] == 0.0:
            cov[1, 1] = MAX_VARIANCE
        return cov

    def _angular_variance(self, resp: NDArray[np.float64], best: float, mean: NDArray[np.float64],
                          centre: NDArray[np.float64], angles: NDArray[np.float64], res: float) -> float:
        ix = int(np.clip(round((mean[0] - centre[0]) / res), -1, 1)) + 1
        iy = int(np.clip(round((mean[1] - centre[1]) / res), -1, 1)) + 1
        prof = resp[:, iy, ix]
        best_angle = math.remainder(mean[2] - centre[2], 2.0 * math.pi)
        sel = prof >= best - COVARIANCE_WINDOW
        norm = float(prof[sel].sum())
        step = self.pen.fine_angle_resolution
        if norm <= 1e-9:
            return 1000.0 * step * step
        acc = float((((angles[sel] - best_angle) ** 2) * prof[sel]).sum())
        if acc < 1e-9:
            acc = step * step
        return acc / norm


def facing_points_many(scans: list[NDArray[np.float64]], view: NDArray[np.float64]) -> NDArray[np.float64]:
    """The points of several scans (map frame, beam order) that face ``view`` (open_karto's FindValidPoints)."""
    starts = np.zeros(len(scans) + 1, dtype=np.int64)
    np.cumsum([s.shape[0] for s in scans], out=starts[1:])
    pts = np.vstack(scans) if scans else np.zeros((0, 2))
    return pts[valid_points_many(pts, starts, float(view[0]), float(view[1]))]
