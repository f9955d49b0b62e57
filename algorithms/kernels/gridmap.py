"""A log-odds occupancy grid that grows as the robot explores, and a multi-resolution pyramid.

The grid is axis-aligned in the map frame (REP 105); cell (row 0, col 0) has its lower-left corner
at ``origin``. It starts around the first pose and grows, re-allocating with a margin, whenever a
beam would leave it, so no mapper needs a map size parameter that silently truncates a long log.
The origin stays on a multiple of ``align`` metres, so that every level of a pyramid keeps its
cells nested in the coarser ones. A side that must grow grows by the margin or by half the grid's span
along it, whichever is more, so a log that keeps exploring re-allocates its grid a logarithmic number of
times (each time a copy and fresh pages: on Intel, nine times at 0.05 m with a fixed 10 m margin, 1.3 ms
a scan of hector's CPU on average before this), at most 2.25 times the area it needs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from smokenav.core.geometry import Pose2D
from smokenav.core.grid import OccupancyGrid

from .raytrace import update_rays


_NO_WEIGHTS = np.ones(0, np.float32)


def log_odds(p: float) -> float:
    return math.log(p / (1.0 - p))


@dataclass(frozen=True, slots=True)
class UpdateModel:
    """Inverse sensor model in probabilities (hector_mapping's update factors by default)."""

    p_free: float = 0.4
    p_occ: float = 0.9
    clamp: float = 50.0  # |log-odds| bound, so a cell can always change its mind

    @property
    def l_free(self) -> float:
        return log_odds(self.p_free)

    @property
    def l_occ(self) -> float:
        return log_odds(self.p_occ)


class GrowingGrid:
    """Axis-aligned layers of one shape that grow together, keeping the origin on ``align`` multiples.

    Subclasses name their layers and fill values in :meth:`_layers`; :meth:`ensure` re-allocates all
    of them with a margin when a box would leave the grid.
    """

    GROWTH = 0.5  # a growing side adds at least this fraction of the grid's span along it

    def __init__(self, resolution: float, centre: tuple[float, float] = (0.0, 0.0), size_m: float = 20.0,
                 align: float | None = None, margin_m: float = 10.0) -> None:
        if not (resolution > 0 and math.isfinite(resolution)):
            raise ValueError(f"map resolution must be > 0 m, got {resolution}")
        self.resolution = float(resolution)
        self.align = float(align or resolution)
        self.margin = float(margin_m)
        a = self.align
        self.origin_x = math.floor((centre[0] - size_m / 2) / a) * a
        self.origin_y = math.floor((centre[1] - size_m / 2) / a) * a
        n = int(math.ceil(size_m / a)) * int(round(a / self.resolution))
        for name, (dtype, fill) in self._layers().items():
            setattr(self, name, np.full((n, n), fill, dtype=dtype))
        self._shape = (n, n)  # every layer's (rows, cols), kept with them (read at every scan)

    def _layers(self) -> dict[str, tuple[type, float]]:
        raise NotImplementedError

    @property
    def shape(self) -> tuple[int, int]:
        return self._shape

    @property
    def extent(self) -> tuple[float, float, float, float]:
        h, w = self._shape
        return (self.origin_x, self.origin_y, self.origin_x + w * self.resolution,
                self.origin_y + h * self.resolution)

    def ensure(self, xmin: float, ymin: float, xmax: float, ymax: float) -> bool:
        """Grow so that the box lies inside with two cells to spare; returns whether it grew."""
        x0, y0, x1, y1 = self.extent
        pad = 2 * self.resolution
        if xmin - pad >= x0 and ymin - pad >= y0 and xmax + pad <= x1 and ymax + pad <= y1:
            return False
        a = self.align
        mx = max(self.margin, self.GROWTH * (x1 - x0))
        my = max(self.margin, self.GROWTH * (y1 - y0))
        nx0 = x0 if xmin - pad >= x0 else math.floor((xmin - mx) / a) * a
        ny0 = y0 if ymin - pad >= y0 else math.floor((ymin - my) / a) * a
        nx1 = x1 if xmax + pad <= x1 else math.ceil((xmax + mx) / a) * a
        ny1 = y1 if ymax + pad <= y1 else math.ceil((ymax + my) / a) * a
        r = self.resolution
        dc = int(round((x0 - nx0) / r))
        dr = int(round((y0 - ny0) / r))
        w = int(round((nx1 - nx0) / r))
        h = int(round((ny1 - ny0) / r))
        oh, ow = self.shape
        for name, (dtype, fill) in self._layers().items():
            new = np.empty((h, w), dtype=dtype)  # the old layer, and the fill only around it
            new[:dr] = fill
            new[dr + oh:] = fill
            new[dr:dr + oh, :dc] = fill
            new[dr:dr + oh, dc + ow:] = fill
            new[dr:dr + oh, dc:dc + ow] = getattr(self, name)
            setattr(self, name, new)
        self._shape = (h, w)
        self.origin_x, self.origin_y = nx0, ny0
        return True

    def ensure_rays(self, sensor_xy: tuple[float, float], ends: NDArray[np.float64]) -> None:
        self.ensure(*rays_box(float(sensor_xy[0]), float(sensor_xy[1]), ends))

    def crop_box(self, known: NDArray[np.bool_]) -> tuple[slice, slice, float, float]:
        """Slices of the bounding box of ``known`` and its origin."""
        return crop_box(known, self.origin_x, self.origin_y, self.resolution)


@njit(cache=True)
def rays_box(sx: float, sy: float, ends: NDArray[np.float64]) -> tuple[float, float, float, float]:
    """The bounding box (xmin, ymin, xmax, ymax) of a sensor origin and its beam ends."""
    x0 = sx
    y0 = sy
    x1 = sx
    y1 = sy
    for i in range(ends.shape[0]):
        x = ends[i, 0]
        y = ends[i, 1]
        x0 = min(x0, x)
        x1 = max(x1, x)
        y0 = min(y0, y)
        y1 = max(y1, y)
    return x0, y0, x1, y1


def crop_box(known: NDArray[np.bool_], origin_x: float, origin_y: float, resolution: float
             ) -> tuple[slice, slice, float, float]:
    """Row and column slices of the bounding box of ``known`` cells, and the box's origin."""
    if not known.any():
        return slice(None), slice(None), origin_x, origin_y
    rows = np.flatnonzero(known.any(axis=1))
    cols = np.flatnonzero(known.any(axis=0))
    r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    return slice(r0, r1), slice(c0, c1), origin_x + c0 * resolution, origin_y + r0 * resolution


class GridMap(GrowingGrid):
    """Log-odds grid with its probability layer (kept in step by the ray update, read by the matchers)
    and per-cell update tags (``mark`` > 0: observed at least once)."""

    lo: NDArray[np.float32]
    prob: NDArray[np.float32]
    mark: NDArray[np.int32]

    def __init__(self, resolution: float, centre: tuple[float, float] = (0.0, 0.0), size_m: float = 20.0,
                 align: float | None = None, margin_m: float = 10.0, probability_layer: bool = True) -> None:
        self._with_prob = probability_layer
        super().__init__(resolution, centre, size_m, align, margin_m)
        if not probability_layer:
            self.prob = np.zeros((0, 0), dtype=np.float32)
        self.scan_id = 0

    def _layers(self) -> dict[str, tuple[type, float]]:
        layers: dict[str, tuple[type, float]] = {"lo": (np.float32, 0.0), "mark": (np.int32, 0)}
        if self._with_prob:
            layers["prob"] = (np.float32, 0.5)
        return layers

    def integrate(self, sensor_xy: tuple[float, float], ends: NDArray[np.float64], hit: NDArray[np.bool_],
                  model: UpdateModel, weights: NDArray[np.float32] | None = None,
                  box: tuple[float, float, float, float] | None = None) -> int:
        """Add one scan (map-frame beam ends; ``weights`` per end scale the occupied updates, see
        :func:`~.raytrace.update_rays`); returns the number of cells marked occupied. ``box`` is
        :func:`rays_box` of the scan, when the caller has it already."""
        if ends.shape[0] == 0:
            return 0
        if box is None:
            self.ensure_rays(sensor_xy, ends)
        else:
            self.ensure(*box)
        self.scan_id += 1
        return int(update_rays(self.lo, self.prob, self.mark, self.scan_id, self.origin_x, self.origin_y, self.resolution,
                               float(sensor_xy[0]), float(sensor_xy[1]),
                               np.ascontiguousarray(ends, dtype=np.float64),
                               np.ascontiguousarray(hit, dtype=np.bool_),
                               model.l_free, model.l_occ, -model.clamp, model.clamp,
                               _NO_WEIGHTS if weights is None else np.ascontiguousarray(weights, dtype=np.float32)))

    def known(self) -> NDArray[np.bool_]:
        return self.mark > 0

    def to_occupancy(self, crop: bool = True) -> OccupancyGrid:
        """The map as an OccupancyGrid (never-observed cells unknown), cropped to what was seen."""
        known = self.known()
        if not crop:
            return OccupancyGrid.from_log_odds(self.lo, self.resolution, Pose2D(self.origin_x, self.origin_y),
                                               known=known)
        rs, cs, ox, oy = self.crop_box(known)
        return OccupancyGrid.from_log_odds(self.lo[rs, cs], self.resolution, Pose2D(ox, oy, 0.0),
                                           known=known[rs, cs])


class MapPyramid:
    """Levels of ``resolution · 2^k`` (k = 0 finest), each updated with every integrated scan."""

    def __init__(self, resolution: float, levels: int, centre: tuple[float, float] = (0.0, 0.0),
                 size_m: float = 20.0) -> None:
        if levels < 1:
            raise ValueError(f"a map pyramid needs at least 1 level, got {levels}")
        coarse = resolution * 2 ** (levels - 1)
        self.levels = [GridMap(resolution * 2 ** k, centre, size_m, align=coarse) for k in range(levels)]
        self._arrays: tuple[tuple[NDArray[np.float32], ...], NDArray[np.float64], NDArray[np.float64]] | None = None

    def __len__(self) -> int:
        return len(self.levels)

    def __getitem__(self, k: int) -> GridMap:
        return self.levels[k]

    def match_arrays(self) -> tuple[tuple[NDArray[np.float32], ...], NDArray[np.float64], NDArray[np.float64]]:
        """Every level's probability layer, origins (L, 2) and resolutions (L,), finest first: the arguments of
        :func:`~.lookup.gauss_newton_pyramid`, kept until the next integration."""
        if self._arrays is None:
            self._arrays = (tuple(g.prob for g in self.levels),
                            np.array([(g.origin_x, g.origin_y) for g in self.levels]),
                            np.array([g.resolution for g in self.levels]))
        return self._arrays

    def supported(self, xy: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(N,) whether each map-frame point (N, 2) has an occupied cell (probability above 0.5) among the four
        its bilinear lookup on the coarsest level reads: the points a match on the pyramid can be pulled by a
        surface the map holds (the others lie where it has seen nothing, or only free space)."""
        g = self.levels[-1]
        return _supported(g.prob, g.origin_x, g.origin_y, g.resolution, 0.0, 0.0, 1.0, 0.0,
                          np.ascontiguousarray(xy, dtype=np.float64))

    def supported_at(self, pose: Pose2D, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        """:meth:`supported` of base-frame ``points`` (N, 2) seen from ``pose``: the same bits as
        ``supported(pose.transform_points(points))`` in one kernel call."""
        g = self.levels[-1]
        return _supported(g.prob, g.origin_x, g.origin_y, g.resolution, pose.x, pose.y, math.cos(pose.theta),
                          math.sin(pose.theta), np.ascontiguousarray(points, dtype=np.float64))

    def integrate(self, sensor_xy: tuple[float, float], ends: NDArray[np.float64], hit: NDArray[np.bool_],
                  model: UpdateModel, weights: NDArray[np.float32] | None = None) -> None:
        if ends.shape[0] == 0:
            return
        box = rays_box(float(sensor_xy[0]), float(sensor_xy[1]), ends)
        self._arrays = None  # a level that grows re-allocates its layers
        for g in self.levels:
            g.integrate(sensor_xy, ends, hit, model, weights, box)


@njit(cache=True)
def _supported(prob: NDArray[np.float32], ox: float, oy: float, res: float, x: float, y: float, c: float, s: float,
               points: NDArray[np.float64]) -> NDArray[np.bool_]:
    # MapPyramid.supported of the points mapped by (x, y, c, s) term by term as Pose2D.transform_points
    rows, cols = prob.shape
    out = np.zeros(points.shape[0], dtype=np.bool_)
    for k in range(points.shape[0]):
        px = points[k, 0]
        py = points[k, 1]
        i0 = int(math.floor((x + c * px - s * py - ox) / res - 0.5))
        j0 = int(math.floor((y + s * px + c * py - oy) / res - 0.5))
        for dj in range(2):
            for di in range(2):
                j = j0 + dj
                i = i0 + di
                if 0 <= j < rows and 0 <= i < cols and prob[j, i] > 0.5:
                    out[k] = True
    return out
