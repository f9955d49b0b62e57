"""A world given as an occupancy grid (a map_server map, or a map estimated from a log).

A real site has no segment model, so the simulator also casts rays through a grid: a voxel traversal
(Amanatides & Woo, "A fast voxel traversal algorithm for ray tracing", Eurographics 1987) from the
sensor to the first occupied cell. The range is the middle of the ray's chord through that cell, which
is within half a cell of the wall the cell was drawn from for rays near the normal. The cell's surface
normal, for incidence-dependent effects (dropout, sonar specular reflection, multipath), is the minor
axis of the occupied cells around it (a structure tensor over a 5 x 5 window).

Hits report the flat cell index (``row * width + col``) where a segment world reports a segment index;
every cell is of one :class:`~.world.Material` (``wall`` unless told otherwise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba as nb
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from smokenav.core.grid import OccupancyGrid

from .world import MATERIALS, Material

OCCUPIED_THRESH = 0.65  # map_server's default occupied_thresh


@nb.njit(cache=True)
def _traverse(ox, oy, ang, occ, x0, y0, res, max_range):  # pragma: no cover - compiled
    n = ang.shape[0]
    h, w = occ.shape
    d = np.full(n, np.inf)
    idx = np.full(n, -1, np.int64)
    tmax_all = max_range / res
    for k in range(n):
        dx = math.cos(ang[k])
        dy = math.sin(ang[k])
        gx = (ox[k] - x0) / res
        gy = (oy[k] - y0) / res
        # clip the ray to the grid (slab method), in cell units along the ray
        t0 = 0.0
        t1 = tmax_all
        ok = True
        for o, dd, hi in ((gx, dx, float(w)), (gy, dy, float(h))):
            if abs(dd) < 1e-15:
                if o < 0.0 or o >= hi:
                    ok = False
            else:
                a = (0.0 - o) / dd
                b = (hi - o) / dd
                if a > b:
                    a, b = b, a
                t0 = max(t0, a)
                t1 = min(t1, b)
        if not ok or t0 >= t1:
            continue
        px = gx + dx * (t0 + 1e-9)
        py = gy + dy * (t0 + 1e-9)
        cx = min(max(int(math.floor(px)), 0), w - 1)  # noqa: RUF046 - numba
        cy = min(max(int(math.floor(py)), 0), h - 1)  # noqa: RUF046 - numba
        sx = 1 if dx > 0 else -1
        sy = 1 if dy > 0 else -1
        tdx = abs(1.0 / dx) if abs(dx) > 1e-15 else np.inf
        tdy = abs(1.0 / dy) if abs(dy) > 1e-15 else np.inf
        tx = ((cx + (1 if dx > 0 else 0)) - gx) / dx if abs(dx) > 1e-15 else np.inf
        ty = ((cy + (1 if dy > 0 else 0)) - gy) / dy if abs(dy) > 1e-15 else np.inf
        t_in = t0
        first = t0 == 0.0  # the sensor's own cell never blocks its rays
        while t_in <= t1:
            t_out = min(tx, ty)
            if occ[cy, cx] and not first:
                d[k] = 0.5 * (t_in + min(t_out, t1)) * res
                idx[k] = cy * w + cx
                break
            first = False
            if tx < ty:
                cx += sx
                t_in = tx
                tx += tdx
                if cx < 0 or cx >= w:
                    break
            else:
                cy += sy
                t_in = ty
                ty += tdy
                if cy < 0 or cy >= h:
                    break
        if d[k] > max_range:
            d[k] = np.inf
            idx[k] = -1
    return d, idx


def _normals(occ: NDArray[np.bool_]) -> NDArray[np.float32]:
    """Per cell, the direction (rad) of the wall's normal: the structure tensor's minor axis."""
    ys, xs = np.mgrid[-2:3, -2:3].astype(np.float64)
    o = occ.astype(np.float64)
    n = ndimage.correlate(o, np.ones((5, 5)), mode="constant")
    mx = ndimage.correlate(o, xs, mode="constant") / np.maximum(n, 1)
    my = ndimage.correlate(o, ys, mode="constant") / np.maximum(n, 1)
    sxx = ndimage.correlate(o, xs * xs, mode="constant") / np.maximum(n, 1) - mx * mx
    syy = ndimage.correlate(o, ys * ys, mode="constant") / np.maximum(n, 1) - my * my
    sxy = ndimage.correlate(o, xs * ys, mode="constant") / np.maximum(n, 1) - mx * my
    major = 0.5 * np.arctan2(2 * sxy, sxx - syy)  # the wall's direction
    return np.where(occ, major + np.pi / 2, np.nan).astype(np.float32)


@dataclass(frozen=True, eq=False)
class GridWorld:
    """An occupancy grid the simulator casts rays through (REP 105 map frame, SI units)."""

    name: str
    grid: OccupancyGrid
    material: Material = field(default_factory=lambda: MATERIALS["wall"])
    description: str = ""
    occupied: NDArray[np.bool_] = field(init=False, repr=False)
    normal_angle: NDArray[np.float32] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        with np.errstate(invalid="ignore"):
            occ = np.ascontiguousarray(np.nan_to_num(self.grid.prob, nan=0.0) >= OCCUPIED_THRESH)
        if not occ.any():
            raise ValueError(f"world {self.name}: the map has no occupied cell (occupied_thresh {OCCUPIED_THRESH})")
        occ.setflags(write=False)
        object.__setattr__(self, "occupied", occ)
        nrm = _normals(occ)
        nrm.setflags(write=False)
        object.__setattr__(self, "normal_angle", nrm)

    # --- what the simulator asks of a world ---------------------------------------------------------
    @property
    def resolution(self) -> float:
        return self.grid.resolution

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        h, w = self.occupied.shape
        o = self.grid.origin
        return (o.x, o.y, o.x + w * self.resolution, o.y + h * self.resolution)

    def _per_cell(self, value: float | bool) -> NDArray[np.generic]:
        return np.broadcast_to(np.asarray(value), (self.occupied.size,))

    @property
    def transparent(self) -> NDArray[np.bool_]:
        return self._per_cell(self.material.transparent)  # type: ignore[return-value]

    @property
    def laser_dropout(self) -> NDArray[np.float64]:
        return self._per_cell(float(self.material.laser_dropout))  # type: ignore[return-value]

    @property
    def critical_angle(self) -> NDArray[np.float64]:
        return self._per_cell(float(self.material.sonar_critical_angle))  # type: ignore[return-value]

    def cast(self, origins: NDArray[np.float64], angles: NDArray[np.float64], max_range: float = 1e4
             ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64], NDArray[np.int64]]:
        """Like :func:`~.raycast.cast_rays`: (distance, cell) over all cells and over opaque ones (the same)."""
        if self.grid.origin.theta != 0.0:
            raise ValueError(f"world {self.name}: a rotated map origin is not supported")
        ang = np.ascontiguousarray(angles, dtype=np.float64).ravel()
        o = np.broadcast_to(np.asarray(origins, dtype=np.float64).reshape(-1, 2), (ang.size, 2))
        d, i = _traverse(np.ascontiguousarray(o[:, 0]), np.ascontiguousarray(o[:, 1]), ang, self.occupied,
                         self.grid.origin.x, self.grid.origin.y, self.resolution, float(max_range))
        return d, i, d, i

    def normals(self, idx: NDArray[np.int64]) -> NDArray[np.float64]:
        """(N, 2) unit normals of the cells hit (zeros where ``idx`` < 0)."""
        a = self.normal_angle.ravel()[np.maximum(idx, 0)].astype(np.float64)
        a = np.where((idx >= 0) & np.isfinite(a), a, np.nan)
        out = np.column_stack((np.cos(a), np.sin(a)))
        return np.nan_to_num(out)

    def cos_incidence(self, angles: NDArray[np.float64], idx: NDArray[np.int64]) -> NDArray[np.float64]:
        nv = self.normals(idx)
        return np.abs(np.cos(angles) * nv[:, 0] + np.sin(angles) * nv[:, 1])

    def clearance(self, xy: NDArray[np.floating]) -> NDArray[np.float64]:
        """Distance (m) from each (x, y) to the nearest occupied cell's centre (inf off the map)."""
        dist = ndimage.distance_transform_edt(~self.occupied) * self.resolution
        p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        c = np.floor((p[:, 0] - self.grid.origin.x) / self.resolution).astype(np.int64)
        r = np.floor((p[:, 1] - self.grid.origin.y) / self.resolution).astype(np.int64)
        h, w = self.occupied.shape
        ok = (r >= 0) & (r < h) & (c >= 0) & (c < w)
        out = np.full(p.shape[0], np.inf)
        out[ok] = dist[r[ok], c[ok]]
        return out

    def ground_truth_map(self, resolution: float | None = None) -> OccupancyGrid:
        if resolution is not None and not math.isclose(resolution, self.resolution):
            raise ValueError(f"world {self.name}: a grid world's map is at {self.resolution} m, not {resolution}")
        return self.grid


def warmup() -> None:
    occ = np.zeros((4, 4), dtype=np.bool_)
    occ[0] = True
    _traverse(np.array([0.1]), np.array([0.1]), np.array([0.5]), occ, 0.0, 0.0, 0.05, 1.0)
