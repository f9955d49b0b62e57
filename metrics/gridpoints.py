"""Occupied cells as points, and carrying a map's cells into another grid."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from smokenav.core.geometry import Pose2D
from smokenav.core.grid import OCCUPIED_THRESH, OccupancyGrid

FREE, OCCUPIED, UNKNOWN = 0, 1, 2


def occupied_points(grid: OccupancyGrid, thresh: float = OCCUPIED_THRESH) -> NDArray[np.float64]:
    """World (x, y) of the centres of occupied cells."""
    rows, cols = np.nonzero(grid.occupied(thresh))
    return grid.cell_centers(rows, cols)


def classes(grid: OccupancyGrid, thresh: float = OCCUPIED_THRESH) -> NDArray[np.uint8]:
    """0 free, 1 occupied, 2 unknown, per cell."""
    out = np.full(grid.prob.shape, UNKNOWN, dtype=np.uint8)
    out[grid.free()] = FREE
    out[grid.occupied(thresh)] = OCCUPIED
    return out


def splat_into(grid: OccupancyGrid, target: OccupancyGrid, transform: Pose2D, mask: NDArray[np.bool_]
               ) -> NDArray[np.bool_]:
    """Mark the ``target`` cells covered by the ``mask`` cells of ``grid`` once moved by ``transform``.

    Each source cell is sampled on a sub-grid fine enough for the target's
    resolution, so a thin wall stays unbroken whichever grid is finer and
    however the two are rotated (nearest-neighbour resampling would break it).
    """
    h, w = target.prob.shape
    out = np.zeros((h, w), dtype=bool)
    rows, cols = np.nonzero(mask)
    if rows.size == 0:
        return out
    k = max(1, int(np.ceil(2.0 * grid.resolution / target.resolution)))
    sub = (np.arange(k) + 0.5) / k - 0.5
    dr, dc = np.meshgrid(sub, sub, indexing="ij")
    rr = (rows[:, None] + dr.ravel()[None, :]).ravel()
    cc = (cols[:, None] + dc.ravel()[None, :]).ravel()
    world = grid.origin.transform_points(np.column_stack(((cc + 0.5) * grid.resolution, (rr + 0.5) * grid.resolution)))
    rc = np.floor(cells_of(transform.transform_points(world), target) + 0.5).astype(np.int64)
    ok = (rc[:, 0] >= 0) & (rc[:, 0] < h) & (rc[:, 1] >= 0) & (rc[:, 1] < w)
    out[rc[ok, 0], rc[ok, 1]] = True
    return out


TIE_NUDGE = 1e-6  # cells: far above float noise in the transformed coordinates, far below any real offset


def carried_cells(grid: OccupancyGrid, target: OccupancyGrid, transform: Pose2D, mask: NDArray[np.bool_],
                  mode: str = "centres") -> NDArray[np.int64]:
    """Unique integer (row, col) cells of ``target`` that the ``mask`` cells of ``grid`` fall in once moved.

    ``centres`` (the default): each source cell's centre picks the one target cell it lies in, so walls
    keep their thickness; a coarser map becomes a sparser set of cells, as resampling an image to a finer
    grid by its pixel centres would. ``area``: every target cell a source cell covers is marked (see
    ``splat_into``), which thickens a coarse map's walls. Cells outside the target's bounds are kept, so
    spurious walls beyond the ground truth still count.
    """
    rows, cols = np.nonzero(mask)
    if rows.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    if mode == "centres":
        rr, cc = rows.astype(np.float64), cols.astype(np.float64)
    elif mode == "area":
        k = max(1, int(np.ceil(2.0 * grid.resolution / target.resolution)))
        sub = (np.arange(k) + 0.5) / k - 0.5
        dr, dc = np.meshgrid(sub, sub, indexing="ij")
        rr = (rows[:, None] + dr.ravel()[None, :]).ravel()
        cc = (cols[:, None] + dc.ravel()[None, :]).ravel()
    else:
        raise ValueError(f"cell mode must be 'centres' or 'area', not {mode!r}")
    world = grid.origin.transform_points(np.column_stack(((cc + 0.5) * grid.resolution, (rr + 0.5) * grid.resolution)))
    # a centre that lands on a cell boundary (an alignment that puts the two lattices half a cell apart, as an
    # exact half turn of a map on round coordinates does) goes to the cell above it, whatever the rounding noise
    rc = np.floor(cells_of(transform.transform_points(world), target) + 0.5 + TIE_NUDGE).astype(np.int64)
    return np.unique(rc, axis=0)


def cells_of(points: NDArray[np.float64], grid: OccupancyGrid) -> NDArray[np.float64]:
    """Continuous (row, col) coordinates of world points in ``grid``, cell centres at integers."""
    local = grid.origin.inverse().transform_points(points) / grid.resolution - 0.5
    return np.column_stack((local[:, 1], local[:, 0]))
