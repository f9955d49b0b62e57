"""From a normalised LaserScan to base-frame beam end points, shared by every mapper.

Hits are finite ranges in [max(range_min, min_range), max_range]; other finite ranges are dropped.
No-return beams (REP 117 ``+inf``) become clearing rays of ``no_return_clear`` metres when that is
positive, and are dropped otherwise. NaN (invalid) beams are always dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from smokenav.core.geometry import Pose2D
from smokenav.core.scan import LaserScan, ScanGeometry


@dataclass(frozen=True, slots=True, eq=False)
class Beams:
    """One scan in the base frame."""

    hits: NDArray[np.float64]  # (N, 2) obstacle points
    clears: NDArray[np.float64]  # (M, 2) ends of no-return clearing rays
    sensor: tuple[float, float]  # laser origin in the base frame
    hit_weights: NDArray[np.float32] | None = None  # per hit: the filter's confidence in it (None: all 1)

    def weights(self) -> NDArray[np.float32] | None:
        """Per beam end of :meth:`in_map` (hits, then clearing rays at 1), or None when every weight is 1."""
        if self.hit_weights is None:
            return None
        return np.concatenate((self.hit_weights, np.ones(self.clears.shape[0], np.float32)))

    def in_map(self, pose: Pose2D) -> tuple[tuple[float, float], NDArray[np.float64], NDArray[np.bool_]]:
        """Sensor origin, beam ends and hit flags in the map frame for a base pose."""
        # cos and sin from Python's math, as Pose2D.transform_points, so that the points are the same bits
        sx, sy, world, hit = _to_map(self.hits, self.clears, pose.x, pose.y, math.cos(pose.theta),
                                     math.sin(pose.theta), self.sensor[0], self.sensor[1])
        return (sx, sy), world, hit


@njit(cache=True)
def _to_map(hits: NDArray[np.float64], clears: NDArray[np.float64], x: float, y: float, c: float, s: float,
            sx: float, sy: float) -> tuple[float, float, NDArray[np.float64], NDArray[np.bool_]]:
    # Pose2D.transform_points term by term (no fused multiply-add), hits then clearing rays
    n = hits.shape[0]
    world = np.empty((n + clears.shape[0], 2))
    hit = np.zeros(n + clears.shape[0], np.bool_)
    for i in range(world.shape[0]):
        px = hits[i, 0] if i < n else clears[i - n, 0]
        py = hits[i, 1] if i < n else clears[i - n, 1]
        world[i, 0] = x + c * px - s * py
        world[i, 1] = y + s * px + c * py
        hit[i] = i < n
    return x + c * sx - s * sy, y + s * sx + c * sy, world, hit


@njit(cache=True)
def _project(r: NDArray[np.float32], d: NDArray[np.float64], ox: float, oy: float, lo: float, hi: float,
             clear: float, idx: NDArray[np.int64]) -> tuple[NDArray[np.float64], int]:
    # hits, then clearing-ray ends, in one array of exactly their number (a caller keeps only views of it);
    # idx[:hits] receives each hit's beam index
    n = r.shape[0]
    nh = 0
    nc = 0
    for i in range(n):
        v = float(r[i])
        if math.isfinite(v):
            nh += v >= lo and v <= hi
        elif v > 0 and clear > 0:  # +inf: no return
            nc += 1
    out = np.empty((nh + nc, 2))
    h = 0
    k = nh
    for i in range(n):
        v = float(r[i])
        if math.isfinite(v):
            if v >= lo and v <= hi:
                out[h, 0] = ox + d[i, 0] * v
                out[h, 1] = oy + d[i, 1] * v
                idx[h] = i
                h += 1
        elif v > 0 and clear > 0:
            out[k, 0] = ox + d[i, 0] * clear
            out[k, 1] = oy + d[i, 1] * clear
            k += 1
    return out, nh


class BeamProjector:
    """Caches the beam directions per scan geometry."""

    def __init__(self, mount: Pose2D, min_range: float = 0.0, max_range: float = float("inf"),
                 no_return_clear: float = 0.0) -> None:
        self.mount = mount
        self.min_range = float(min_range)
        self.max_range = float(max_range)
        self.no_return_clear = float(no_return_clear)
        self._geom: ScanGeometry | None = None
        self._dirs = np.zeros((0, 2))
        self._idx = np.zeros(0, np.int64)
        self._sensor = (self.mount.x, self.mount.y)
        # the geometry last seen, exactly (beams, angles, ranges), and the range limits derived from it
        self._seen: tuple[int, float, float, float, float] | None = None
        self._limits = (0.0, 0.0)

    def _directions(self, g: ScanGeometry) -> NDArray[np.float64]:
        seen = (g.beams, g.angle_min, g.angle_increment, g.range_min, g.range_max)
        if seen == self._seen:
            return self._dirs
        if self._geom is None or not self._geom.same_layout(g):
            a = g.angles() + self.mount.theta
            self._dirs = np.column_stack((np.cos(a), np.sin(a)))
            self._idx = np.empty(g.beams, np.int64)
            self._geom = g
        self._seen = seen
        self._limits = (max(self.min_range, g.range_min),
                        min(self.no_return_clear, g.range_max, self.max_range) if self.no_return_clear > 0 else 0.0)
        return self._dirs

    def project(self, scan: LaserScan, confidence: NDArray[np.float32] | None = None) -> Beams:
        """The scan's beams in the base frame; ``confidence`` (per beam, a filter's P(real surface)) weights
        the hits' occupied updates and matching, where a mapper uses it."""
        d = self._directions(scan.geometry)
        lo, clear = self._limits
        ends, nh = _project(scan.ranges, d, self.mount.x, self.mount.y, lo, self.max_range, clear, self._idx)
        # a confidence outside [0, 1] is clipped, a NaN one (unknown) counts fully
        w = None if confidence is None else np.ascontiguousarray(
            np.clip(np.nan_to_num(confidence[self._idx[:nh]], nan=1.0), 0.0, 1.0), dtype=np.float32)
        return Beams(ends[:nh], ends[nh:], self._sensor, w)
