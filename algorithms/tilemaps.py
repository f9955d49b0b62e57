"""gmapping's maps as Python sees them: a scan's beams, and tile tables that grow and take scans.

The tiles themselves (hit counts and sub-cell hit means, shared copy-on-write) are
:mod:`~smokenav.algorithms.kernels.sharedgrid`'s; a table row maps a region of the plane onto them. Used by
gmapping's particles and by the likelihood witness (:mod:`.gridwitness`) any mapper with odometry can keep.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smokenav.core.geometry import se2_compose
from smokenav.core.log import Frame

from .kernels.sharedgrid import TILE, UNIT, TilePool, register_scan

# how far beyond the reads a grown table reaches, so that it grows rarely
GROW_MARGIN = 20.0


@dataclass(frozen=True, slots=True, eq=False)
class TileBeams:
    """One scan, laser frame: the matching beams and the registration beams."""

    ranges: NDArray[np.float64]  # matching beams
    angles: NDArray[np.float64]
    weights: NDArray[np.float64]
    reg: NDArray[np.float64]  # (N, 2) registration beams: range (cut to the usable range), angle
    reg_hit: NDArray[np.bool_]
    reg_weight: NDArray[np.int32]  # fixed point, UNIT = 1


def tile_beams(frame: Frame, usable: float, max_range: float, clear_no_returns: bool, lskip: int) -> TileBeams:
    """Matching beams (hits under ``usable``, every ``lskip + 1``-th) and registration beams (hits, and the
    beams beyond ``usable`` up to ``max_range`` cut there to clear only; REP 117 no-returns too with
    ``clear_no_returns``). Weights are the frame's per-beam confidence, 1 without one."""
    g = frame.scan.geometry
    r = frame.scan.ranges.astype(np.float64)
    a = g.angles()
    with np.errstate(invalid="ignore"):
        hit = np.isfinite(r) & (r >= g.range_min) & (r < usable)
        clear = np.isfinite(r) & (r >= usable) & (r <= max_range)
        if clear_no_returns:
            clear |= np.isposinf(r)
    use = hit.copy()
    if lskip > 0:
        use &= (np.arange(r.size) % (lskip + 1)) == 0
    c = (np.ones(r.size) if frame.beam_confidence is None
         else np.clip(np.nan_to_num(frame.beam_confidence.astype(np.float64), nan=1.0), 0.0, 1.0))
    reg = hit | clear
    reg_r = np.where(hit, r, usable)[reg]
    return TileBeams(r[use], a[use], np.ascontiguousarray(c[use]), np.column_stack((reg_r, a[reg])), hit[reg],
                     np.rint(c[reg] * UNIT).astype(np.int32))


def base_points(b: TileBeams, mount: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, 2) the matching beams' ends in the robot's base frame, in beam order."""
    c, s = np.cos(b.angles), np.sin(b.angles)
    return se2_compose(np.broadcast_to(mount, (b.ranges.shape[0], 3)),
                       np.column_stack((b.ranges * c, b.ranges * s, np.zeros_like(c))))[:, :2]


def scan_ends(pose: NDArray[np.float64], mount: NDArray[np.float64], reg: NDArray[np.float64]
              ) -> tuple[tuple[float, float], NDArray[np.float64]]:
    """The laser's origin and the registration beams' ends in the map frame, for a base pose."""
    lp = se2_compose(pose, mount)
    ang = lp[2] + reg[:, 1]
    ends = np.column_stack((lp[0] + reg[:, 0] * np.cos(ang), lp[1] + reg[:, 0] * np.sin(ang)))
    return (float(lp[0]), float(lp[1])), ends


def grow_tables(tables: NDArray[np.int32], origin: tuple[float, float], res: float,
                box: tuple[float, float, float, float]
                ) -> tuple[NDArray[np.int32], tuple[float, float]] | None:
    """Tables (R, TH, TW) grown to hold ``box`` (xmin, ymin, xmax, ymax) a tile inside their edge, with their new
    origin; None where they hold it already."""
    xmin, ymin, xmax, ymax = box
    side = TILE * res
    ox, oy = origin
    th, tw = tables.shape[1:]
    x1, y1 = ox + tw * side, oy + th * side
    if xmin >= ox + side and ymin >= oy + side and xmax <= x1 - side and ymax <= y1 - side:
        return None
    nox = ox if xmin >= ox + side else math.floor((xmin - GROW_MARGIN) / side) * side
    noy = oy if ymin >= oy + side else math.floor((ymin - GROW_MARGIN) / side) * side
    nx1 = x1 if xmax <= x1 - side else math.ceil((xmax + GROW_MARGIN) / side) * side
    ny1 = y1 if ymax <= y1 - side else math.ceil((ymax + GROW_MARGIN) / side) * side
    dx, dy = int(round((ox - nox) / side)), int(round((oy - noy) / side))
    ntw, nth = int(round((nx1 - nox) / side)), int(round((ny1 - noy) / side))
    new = np.full((tables.shape[0], nth, ntw), -1, np.int32)
    new[:, dy:dy + th, dx:dx + tw] = tables
    return new, (nox, noy)


def register_tiles(table: NDArray[np.int32], pool: TilePool, origin: tuple[float, float], res: float,
                   sensor: tuple[float, float], ends: NDArray[np.float64], b: TileBeams, shared: bool) -> None:
    """A scan's registration beams (``ends``, from ``sensor``) into one table row, the pool grown as it runs
    short of free tiles."""
    if ends.shape[0] == 0:
        return
    done = 0
    while done < ends.shape[0]:
        done = register_scan(table, pool.vh, pool.sxy, pool.ref, pool.free, pool.top, origin[0], origin[1], res,
                             sensor[0], sensor[1], ends, b.reg_hit, b.reg_weight, done, shared)
        if done < ends.shape[0]:
            pool.reserve(int(pool.top[0]) + 4096)
