"""Worlds: line-segment geometry with materials, smoke zones, and the ground-truth map."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from skimage.draw import line as draw_line

from smokenav.core.arrays import frozen_array
from smokenav.core.geometry import Pose2D
from smokenav.core.grid import OccupancyGrid


@dataclass(frozen=True, slots=True)
class Material:
    """How a surface looks to the laser and the sonar.

    ``sonar_critical_angle`` is the incidence angle (rad, from the normal)
    beyond which a smooth surface reflects the sonar pulse away (no echo);
    rough surfaces have a large one. ``transparent`` marks glass: ideal lasers
    still see it (as Stage does); the ``glass`` effect lets beams pass.
    """

    name: str
    sonar_critical_angle: float = math.radians(40.0)
    transparent: bool = False
    laser_dropout: float = 0.0  # base dropout probability used by the dropout effect


MATERIALS: dict[str, Material] = {
    "wall": Material("wall", math.radians(40.0)),  # painted plaster: fairly smooth
    "wood": Material("wood", math.radians(50.0)),
    "cardboard": Material("cardboard", math.radians(60.0), laser_dropout=0.005),
    "metal": Material("metal", math.radians(20.0), laser_dropout=0.02),
    "glass": Material("glass", math.radians(15.0), transparent=True, laser_dropout=0.05),
    "black": Material("black", math.radians(50.0), laser_dropout=0.2),  # dark, absorbing paint
}


@dataclass(frozen=True, slots=True)
class SmokeZone:
    """An axis-aligned region filled with smoke from ``t_on`` (s after the start), ramping over ``rise_s``,
    until ``t_off`` (the plume is switched off and the air clears at once).

    ``extinction`` is the laser extinction coefficient (1/m) once fully developed.
    """

    xmin: float
    ymin: float
    xmax: float
    ymax: float
    extinction: float
    t_on: float = 0.0
    rise_s: float = 20.0
    t_off: float = math.inf

    def level(self, t: float) -> float:
        if t < self.t_on or t >= self.t_off:
            return 0.0
        return self.extinction * (1.0 if self.rise_s <= 0 else min(1.0, (t - self.t_on) / self.rise_s))


def segment_distance(xy: NDArray[np.floating], segments: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance (m) from each (x, y) to the nearest of ``segments`` ((S, 4): x0 y0 x1 y1)."""
    p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    a = segments[:, :2]
    ab = segments[:, 2:4] - a
    out = np.empty(p.shape[0])
    for i0 in range(0, p.shape[0], 2048):  # bounded memory for long routes
        q = p[i0:i0 + 2048, None, :]
        t = np.clip(((q - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-18), 0.0, 1.0)
        d = q - (a + t[..., None] * ab)
        out[i0:i0 + 2048] = np.hypot(d[..., 0], d[..., 1]).min(axis=1)
    return out


@dataclass(frozen=True, eq=False)
class World:
    """Geometry (segments with a material each) plus the bounds of its ground-truth map."""

    name: str
    segments: NDArray[np.float64]  # (N, 4): x0 y0 x1 y1 in metres
    material_index: NDArray[np.int64]  # (N,)
    materials: tuple[Material, ...]
    bounds: tuple[float, float, float, float]  # xmin, ymin, xmax, ymax of the map
    description: str = ""
    resolution: float = 0.02  # m/cell of the ground-truth map
    free_regions: tuple[tuple[float, float, float, float], ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        s = frozen_array(self.segments, np.float64, (-1, 4))
        mi = frozen_array(self.material_index, np.int64, (-1,))
        if mi.shape[0] != s.shape[0]:
            raise ValueError(f"world {self.name}: {s.shape[0]} segments but {mi.shape[0]} materials")
        object.__setattr__(self, "segments", s)
        object.__setattr__(self, "material_index", mi)

    @property
    def transparent(self) -> NDArray[np.bool_]:
        return np.array([self.materials[i].transparent for i in self.material_index], dtype=bool)

    @property
    def critical_angle(self) -> NDArray[np.float64]:
        return np.array([self.materials[i].sonar_critical_angle for i in self.material_index])

    @property
    def laser_dropout(self) -> NDArray[np.float64]:
        return np.array([self.materials[i].laser_dropout for i in self.material_index])

    def cast(self, origins: NDArray[np.float64], angles: NDArray[np.float64], max_range: float = 1e4
             ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64], NDArray[np.int64]]:
        """Nearest hit (distance, segment) per ray over all segments and over the opaque ones."""
        from .raycast import cast_rays

        return cast_rays(origins, angles, self.segments, self.transparent, max_range)

    def cos_incidence(self, angles: NDArray[np.float64], idx: NDArray[np.int64]) -> NDArray[np.float64]:
        from .raycast import cos_incidence

        return cos_incidence(angles, idx, self.segments)

    def normals(self, idx: NDArray[np.int64]) -> NDArray[np.float64]:
        """(N, 2) unit normals of the segments hit (zeros where ``idx`` < 0)."""
        seg = self.segments[np.maximum(idx, 0)]
        n = np.column_stack((-(seg[:, 3] - seg[:, 1]), seg[:, 2] - seg[:, 0]))
        n /= np.maximum(np.hypot(n[:, 0], n[:, 1]), 1e-18)[:, None]
        return np.where((idx >= 0)[:, None], n, 0.0)

    def clearance(self, xy: NDArray[np.floating]) -> NDArray[np.float64]:
        """Distance (m) from each (x, y) to the nearest wall or obstacle segment."""
        return segment_distance(xy, self.segments)

    def ground_truth_map(self, resolution: float | None = None) -> OccupancyGrid:
        """Occupied cells under every segment, free inside ``free_regions`` (or the bounds), unknown elsewhere."""
        res = self.resolution if resolution is None else resolution
        xmin, ymin, xmax, ymax = self.bounds
        w = int(math.ceil((xmax - xmin) / res))
        h = int(math.ceil((ymax - ymin) / res))
        prob = np.full((h, w), np.nan, dtype=np.float32)
        regions = self.free_regions or (self.bounds,)
        for rx0, ry0, rx1, ry1 in regions:
            c0, c1 = int(math.floor((rx0 - xmin) / res)), int(math.ceil((rx1 - xmin) / res))
            r0, r1 = int(math.floor((ry0 - ymin) / res)), int(math.ceil((ry1 - ymin) / res))
            prob[max(r0, 0):min(r1, h), max(c0, 0):min(c1, w)] = 0.0
        for x0, y0, x1, y1 in self.segments:
            rr, cc = draw_line(int((y0 - ymin) / res), int((x0 - xmin) / res),
                               int((y1 - ymin) / res), int((x1 - xmin) / res))
            ok = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
            prob[rr[ok], cc[ok]] = 1.0
        return OccupancyGrid(prob, res, Pose2D(xmin, ymin, 0.0))


class WorldBuilder:
    """Collects walls, boxes and partitions; ``build`` makes the World."""

    def __init__(self, name: str, description: str = "") -> None:
        self.name = name
        self.description = description
        self._segs: list[tuple[float, float, float, float]] = []
        self._mat: list[int] = []
        self._materials: list[Material] = []
        self._free: list[tuple[float, float, float, float]] = []

    def _m(self, material: str) -> int:
        mat = MATERIALS[material]
        if mat not in self._materials:
            self._materials.append(mat)
        return self._materials.index(mat)

    def wall(self, x0: float, y0: float, x1: float, y1: float, material: str = "wall") -> WorldBuilder:
        self._segs.append((x0, y0, x1, y1))
        self._mat.append(self._m(material))
        return self

    def polyline(self, pts: list[tuple[float, float]], material: str = "wall", closed: bool = False) -> WorldBuilder:
        seq = pts + [pts[0]] if closed else pts
        for (a, b), (c, d) in zip(seq[:-1], seq[1:], strict=True):
            self.wall(a, b, c, d, material)
        return self

    def box(self, cx: float, cy: float, w: float, h: float, material: str = "cardboard",
            yaw: float = 0.0) -> WorldBuilder:
        c, s = math.cos(yaw), math.sin(yaw)
        corners = [(cx + c * dx - s * dy, cy + s * dx + c * dy)
                   for dx, dy in ((-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2))]
        return self.polyline(corners, material, closed=True)

    def room(self, x0: float, y0: float, x1: float, y1: float, material: str = "wall") -> WorldBuilder:
        self._free.append((x0, y0, x1, y1))
        return self.polyline([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], material, closed=True)

    def free(self, x0: float, y0: float, x1: float, y1: float) -> WorldBuilder:
        self._free.append((x0, y0, x1, y1))
        return self

    def build(self, margin: float = 0.5, resolution: float = 0.02) -> World:
        a = np.array(self._segs, dtype=np.float64)
        xs = np.concatenate((a[:, 0], a[:, 2]))
        ys = np.concatenate((a[:, 1], a[:, 3]))
        bounds = (float(xs.min() - margin), float(ys.min() - margin), float(xs.max() + margin),
                  float(ys.max() + margin))
        return World(self.name, a, np.array(self._mat), tuple(self._materials), bounds, self.description,
                     resolution, tuple(self._free))
