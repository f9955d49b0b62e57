"""Log-odds occupancy update by ray traversal (Moravec & Elfes 1985; the inverse sensor model of
Thrun, Burgard & Fox, *Probabilistic Robotics*, ch. 9).

A beam from the sensor cell to its end cell lowers the log-odds of every cell it crosses by
``l_free`` and raises the end cell by ``l_occ``; a no-return beam (REP 117 ``+inf``) is cast to a
given clearing range and only frees. Within one scan a cell is updated at most once, and an
occupied update wins over a free one from another beam (as hector_mapping's update indices do), so
the result does not depend on the beam order.

Per-beam weights (a filter's confidence that a hit is a real surface, e.g. ``smokenav-prob``) scale
the occupied update: a hit of weight w raises its cell by ``w · l_occ``, the expected log-odds step
when the return is a surface with probability w and says nothing otherwise. A cell hit by several
beams of one scan takes the largest weight. The cells a beam crosses are freed at full weight: a
short return from smoke or the first echo of a sonar cone still passed through them.

The traversal visits, for each step along the major axis, the cell whose centre is nearest the
segment between the cell centres (``floor(minor + 1/2)``, exact integer arithmetic).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True, inline="always")
def _minor(m0: int, dm: int, big: int, k: int) -> int:
    # floor(m0 + k * dm / big + 1/2) with integers only; big > 0
    num = 2 * k * dm + big
    den = 2 * big
    q = num // den  # Python floor division semantics in numba
    return m0 + q


@njit(cache=True, inline="always")
def minor_step(rem: int, q: int, two_dm: int, den: int) -> tuple[int, int]:
    # one major-axis step of the incremental walk: the minor coordinate's quotient q and remainder rem of
    # 2 * big (den), the numerator growing by 2 * dm (|2 dm| <= den, so at most one carry)
    rem += two_dm
    if rem >= den:
        return rem - den, q + 1
    if rem < 0:
        return rem + den, q - 1
    return rem, q


_ONE = np.float32(1.0)


@njit(cache=True, inline="always")
def _set(lo: NDArray[np.float32], prob: NDArray[np.float32], r: int, c: int, v: float) -> None:
    f = np.float32(v)
    lo[r, c] = f
    if prob.shape[0] > 0:  # an empty layer means "no probability layer kept"
        prob[r, c] = _ONE - _ONE / (_ONE + math.exp(f))


@njit(cache=True)
def _ray(lo: NDArray[np.float32], prob: NDArray[np.float32], mark: NDArray[np.int32], free_tag: int,
         r0: int, c0: int, r1: int, c1: int, include_end: bool,
         l_free: float, l_min: float) -> None:
    # the cells of line_cells, walked incrementally: along the major axis one cell a step, the minor
    # coordinate floor(m0 + k * dm / big + 1/2) kept as a quotient and a remainder of 2 * big (no division)
    h, w = lo.shape
    dr = r1 - r0
    dc = c1 - c0
    adr = abs(dr)
    adc = abs(dc)
    steps = max(adr, adc)
    last = steps if include_end else steps - 1
    if last < 0:
        return
    col_major = adc >= adr
    big = adc if col_major else adr
    dm = dr if col_major else dc
    step = (1 if dc >= 0 else -1) if col_major else (1 if dr >= 0 else -1)
    den = 2 * big
    rem = big  # the numerator 2 * k * dm + big at k = 0, less q * den
    q = 0
    if den > 0 and rem >= den:  # big = 0 only for a ray of one cell
        q = 1
        rem -= den
    two_dm = 2 * dm
    a = c0 if col_major else r0  # major coordinate
    m0 = r0 if col_major else c0
    for _k in range(last + 1):
        if col_major:
            c = a
            r = m0 + q
        else:
            r = a
            c = m0 + q
        a += step
        rem, q = minor_step(rem, q, two_dm, den)
        if r < 0 or r >= h or c < 0 or c >= w:
            continue
        if mark[r, c] >= free_tag:
            continue  # already updated in this scan
        mark[r, c] = free_tag
        v = lo[r, c] + l_free
        _set(lo, prob, r, c, l_min if v < l_min else v)


@njit(cache=True)
def update_rays(lo: NDArray[np.float32], prob: NDArray[np.float32], mark: NDArray[np.int32], scan_id: int,
                origin_x: float, origin_y: float, resolution: float,
                sensor_x: float, sensor_y: float, ends: NDArray[np.float64], hit: NDArray[np.bool_],
                l_free: float, l_occ: float, l_min: float, l_max: float, weights: NDArray[np.float32]) -> int:
    """Update ``lo`` (and its probability layer ``prob``, unless that is empty) in place with one scan;
    returns the number of cells marked occupied.

    ``ends`` (N, 2) are beam end points in the map frame, ``hit[i]`` says whether beam i ended on an
    obstacle (else it only clears). ``mark`` holds per-cell update tags; ``scan_id`` must grow by
    one per scan (>= 1). ``l_free`` < 0 < ``l_occ``; values are clamped to [l_min, l_max].
    ``weights`` (per end, or empty for all 1) scale the occupied updates.
    """
    free_tag = 2 * scan_id
    occ_tag = free_tag + 1
    h, w = lo.shape
    inv = 1.0 / resolution
    r0 = int(np.floor((sensor_y - origin_y) * inv))
    c0 = int(np.floor((sensor_x - origin_x) * inv))
    n = ends.shape[0]
    rows = np.empty(n, dtype=np.int64)
    cols = np.empty(n, dtype=np.int64)
    occupied = 0
    weighted = weights.shape[0] == n
    for i in range(n):
        rows[i] = int(np.floor((ends[i, 1] - origin_y) * inv))
        cols[i] = int(np.floor((ends[i, 0] - origin_x) * inv))
    # occupied first: a cell hit by any beam of the scan is not freed by another; heaviest hit first
    order = np.argsort(-weights, kind="mergesort") if weighted else np.arange(n)
    for j in range(n):
        i = order[j]
        if not hit[i]:
            continue
        r = rows[i]
        c = cols[i]
        if r < 0 or r >= h or c < 0 or c >= w or mark[r, c] == occ_tag:
            continue
        v = lo[r, c] + (l_occ * weights[i] if weighted else l_occ)
        _set(lo, prob, r, c, l_max if v > l_max else v)
        mark[r, c] = occ_tag
        occupied += 1
    for i in range(n):
        _ray(lo, prob, mark, free_tag, r0, c0, rows[i], cols[i], not hit[i], l_free, l_min)
    return occupied


@njit(cache=True)
def line_cells(r0: int, c0: int, r1: int, c1: int) -> NDArray[np.int64]:
    """(K, 2) cells (row, col) the traversal visits from (r0, c0) to (r1, c1), both included."""
    dr = r1 - r0
    dc = c1 - c0
    adr = abs(dr)
    adc = abs(dc)
    steps = max(adr, adc)
    out = np.empty((steps + 1, 2), dtype=np.int64)
    for k in range(steps + 1):
        if adc >= adr:
            out[k, 1] = c0 + (k if dc >= 0 else -k)
            out[k, 0] = _minor(r0, dr, adc, k) if adc > 0 else r0
        else:
            out[k, 0] = r0 + (k if dr >= 0 else -k)
            out[k, 1] = _minor(c0, dc, adr, k)
    return out
