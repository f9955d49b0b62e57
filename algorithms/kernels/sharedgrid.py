"""Copy-on-write tiled grids: many particles' maps that share their unchanged parts.

A Rao-Blackwellized particle filter keeps a map per particle, and after resampling most particles
are copies of a few. Here every particle's map is a table of tile indices into one pool of
``TILE × TILE`` tiles with reference counts. Resampling copies tables (cheap); a particle that
writes into a tile shared with others first takes a private copy. Tile -1 is the empty tile (never
observed), read as zeros. This plays the role of openslam_gmapping's reference-counted trajectory
tree with map rebuilding, at the cost of copying touched tiles once per update.

Each cell is a gmapping ``PointAccumulator``: the number of visits, the number of hits and the sum of
the hit points (metres, map frame), so that occupancy = hits / visits and the mean hit point gives
the cell's sub-cell wall position. Counts are fixed point, ``UNIT`` per observation, so that a hit can
count for a fraction (a filter's confidence that it is a real surface): its end cell gains w·UNIT
visits and hits and w·UNIT times the hit point, and the cells it crosses one UNIT of visits each. With
every weight 1 the ratios, and so the maps and matches, are exactly those of whole counts (UNIT is a
power of two, so the scaled float sums round as the unscaled ones).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from .raytrace import minor_step

TILE_SHIFT = 3
TILE = 1 << TILE_SHIFT  # cells per tile side: 8 (thin beams touch few cells of each tile they cross)
TILE_MASK = TILE - 1
UNIT = 1024  # one observation in the fixed-point counts


class TilePool:
    """The shared tiles: (visits, hits) and (sum of hit x, sum of hit y) interleaved per cell, so one
    cache line serves a lookup; reference counts; a free list."""

    def __init__(self, capacity: int = 1024) -> None:
        self.vh = np.zeros((capacity, TILE, TILE, 2), np.int32)
        self.sxy = np.zeros((capacity, TILE, TILE, 2), np.float32)
        self.ref = np.zeros(capacity, np.int32)
        self.free = np.arange(capacity - 1, -1, -1, dtype=np.int32)  # a stack
        self.top = np.array([capacity], np.int64)  # number of free entries

    @property
    def capacity(self) -> int:
        return int(self.ref.shape[0])

    def reserve(self, n: int) -> None:
        """Make sure at least ``n`` tiles are free, growing the pool if needed."""
        if int(self.top[0]) >= n:
            return
        old = self.capacity
        new = max(old + old // 2, old + n)
        for name in ("vh", "sxy"):
            a = getattr(self, name)
            b = np.zeros((new, TILE, TILE, 2), a.dtype)
            b[:old] = a
            setattr(self, name, b)
        ref = np.zeros(new, np.int32)
        ref[:old] = self.ref
        self.ref = ref
        top = int(self.top[0])
        free = np.empty(new, np.int32)
        free[:top] = self.free[:top]
        free[top:top + new - old] = np.arange(new - 1, old - 1, -1, dtype=np.int32)
        self.free = free
        self.top[0] = top + new - old

    def recount(self, tables: NDArray[np.int32]) -> None:
        """Reference counts from all particles' tables; tiles nobody uses return to the free list."""
        used = tables[tables >= 0]
        self.ref[:] = np.bincount(used, minlength=self.capacity).astype(np.int32)[: self.capacity]
        idle = np.flatnonzero(self.ref == 0).astype(np.int32)
        self.free[: idle.size] = idle[::-1]
        self.top[0] = idle.size
        # idle tiles are cleared lazily when they are handed out again

    def bytes(self) -> int:
        return self.vh.nbytes + self.sxy.nbytes


@njit(cache=True, inline="always")
def _tile_for_write(table: NDArray[np.int32], ty: int, tx: int, vh: NDArray[np.int32], sxy: NDArray[np.float32],
                    ref: NDArray[np.int32], free: NDArray[np.int32], top: NDArray[np.int64], share: bool) -> int:
    t = table[ty, tx]
    if t >= 0 and (ref[t] == 1 or share):
        return t
    if top[0] <= 0:
        return -1  # pool exhausted (the caller reserves enough; never expected)
    top[0] -= 1
    n = free[top[0]]
    if t >= 0:  # private copy of a shared tile
        vh[n] = vh[t]
        sxy[n] = sxy[t]
        ref[t] -= 1
    else:
        vh[n] = 0
        sxy[n] = 0.0
    ref[n] = 1
    table[ty, tx] = n
    return n


@njit(cache=True)
def register_scan(table: NDArray[np.int32], vh: NDArray[np.int32], sxy: NDArray[np.float32],
                  ref: NDArray[np.int32], free: NDArray[np.int32], top: NDArray[np.int64], ox: float, oy: float,
                  res: float, px: float, py: float, ends: NDArray[np.float64], hit: NDArray[np.bool_],
                  weight: NDArray[np.int32], first: int = 0, share: bool = False) -> int:
    """gmapping's registerScan on one particle's map: every cell on a beam but the last is visited;
    the end cell of a hit is visited and accumulates the hit point. Beams are traversed from the laser
    cell to the end cell (both in map cells) as in :func:`~smokenav.algorithms.kernels.raytrace.line_cells`,
    incrementally (its rounded minor coordinate kept as quotient and remainder, no division per cell), and a
    tile is looked up once per run of cells inside it: the same cells and counts, about half the time.

    ``weight`` is each hit's fixed-point weight (``UNIT`` = 1); crossed cells gain one ``UNIT``.
    With ``share`` a tile shared with other particles is written in place rather than copied first, so every
    particle holding it sees the write: openslam_gmapping's maps, whose copies share their patches
    (HierarchicalArray2D's copy constructor copies the patch pointers, and ``cell()`` writes through them).
    Starts at beam ``first``; returns the number of beams done. A beam is begun only when the pool
    has enough free tiles for it (every tile it crosses new), so if fewer beams than given are done,
    the caller grows the pool and calls again from the returned index."""
    th, tw = table.shape
    h = th * TILE
    w = tw * TILE
    inv = 1.0 / res
    c0 = int(math.floor((px - ox) * inv))
    r0 = int(math.floor((py - oy) * inv))
    for i in range(first, ends.shape[0]):
        c1 = int(math.floor((ends[i, 0] - ox) * inv))
        r1 = int(math.floor((ends[i, 1] - oy) * inv))
        dr = r1 - r0
        dc = c1 - c0
        adr = abs(dr)
        adc = abs(dc)
        steps = max(adr, adc)
        if top[0] < 2 * (steps // TILE) + 4:
            return i
        # the traversal of line_cells, its minor coordinate floor((2k·d + a) / 2a) kept as quotient and remainder
        major_c = adc >= adr
        a2 = 2 * (adc if major_c else adr)
        d2 = 2 * (dr if major_c else dc)
        step = (1 if dc >= 0 else -1) if major_c else (1 if dr >= 0 else -1)
        q = 0
        rem = a2 // 2
        last_ty = -1
        last_tx = -1
        t = -1
        hit_i = hit[i]
        for k in range(steps + 1):
            if k > 0:
                rem, q = minor_step(rem, q, d2, a2)
            if major_c:
                c = c0 + k * step
                r = r0 + q
            else:
                r = r0 + k * step
                c = c0 + q
            if r < 0 or r >= h or c < 0 or c >= w:
                continue
            last = k == steps
            if last and not hit_i:
                continue  # a cleared beam's end cell is left alone, as in gmapping
            ty = r >> TILE_SHIFT
            tx = c >> TILE_SHIFT
            if ty != last_ty or tx != last_tx:
                t = _tile_for_write(table, ty, tx, vh, sxy, ref, free, top, share)
                last_ty = ty
                last_tx = tx
            if t < 0:
                continue
            rr = r & TILE_MASK
            cc = c & TILE_MASK
            if last:
                wi = weight[i]
                vh[t, rr, cc, 0] += wi
                vh[t, rr, cc, 1] += wi
                sxy[t, rr, cc, 0] += ends[i, 0] * wi
                sxy[t, rr, cc, 1] += ends[i, 1] * wi
            else:
                vh[t, rr, cc, 0] += UNIT
    return ends.shape[0]


@njit(cache=True)
def occupancy_image(table: NDArray[np.int32], vh: NDArray[np.int32]) -> NDArray[np.float32]:
    """Occupancy (hits / visits, NaN where never visited) of one particle's map, as an (H, W) image."""
    th, tw = table.shape
    out = np.full((th * TILE, tw * TILE), np.nan, np.float32)
    for ty in range(th):
        for tx in range(tw):
            t = table[ty, tx]
            if t < 0:
                continue
            for r in range(TILE):
                for c in range(TILE):
                    v = vh[t, r, c, 0]
                    if v > 0:
                        out[ty * TILE + r, tx * TILE + c] = vh[t, r, c, 1] / v
    return out
