"""Which pieces of furniture moved since the map was made, and where to.

The twin's world knows its pieces (:func:`smokenav.datasets.sim.furniture.pieces`). A piece the log reads
past, on at least :data:`GONE` of the beams the twin ended on its outline, has moved from where the map has
it. The log's returns short of the map, grouped into objects (touching cells), are where pieces may have
gone: each gone piece's outline is fitted, turned and shifted, to each object within reach of it
(:data:`REACH_M`; a truncated least-squares fit, Nelder-Mead from several turns within ±45 degrees: a
rectangle turned by a right angle has the same outline on another footprint). A piece seen from one
side only would fit that side with any of its own, so every beam of the log that went on through the
placed outline costs as much as a return off it: the free space the laser saw pins the hidden sides. Pieces are matched one to one with objects so that the most returns
lie on the outlines (the Hungarian method, Kuhn 1955). A piece matched with fewer than :data:`MIN_SUPPORT`
returns on its outline left the robot's view; it still counts as moved.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize
from smokenav.datasets.sim.furniture import pieces, placed
from smokenav.datasets.sim.world import World
from smokenav.datasets.sim.world import segment_distance as _dist

from .laser import GATE_M
from .pairing import Pair

# share of a piece's beams read past it that makes it gone: a piece pushed by a third of its size along a face
# uncovers about that share of it; pieces left in place read past on a few per cent at most (dropouts)
GONE = 0.2
MIN_AIMED = 20  # beams the twin must have ended on a piece to judge it
MAX_SIZE_M = 2.0  # largest piece considered (the effect's default moves up to 1.5 m)
REACH_M = 3.0  # from the piece's mapped centre to the returns that may be it, moved
ON_OUTLINE_M = 0.05  # a return this close to the fitted outline is on it
TRUNCATE_M = 0.2  # residuals beyond this count as this (returns of something else)
MIN_SUPPORT = 10
MAX_TURN_RAD = math.pi / 4  # a rectangle turned further fits its other side as well: the turns told apart
CLUSTER_CELL_M = 0.1  # returns short of the map in touching cells of this size are one object


@dataclass(frozen=True, slots=True)
class Move:
    centre: tuple[float, float]  # where the map has the piece (m, map frame)
    shift: tuple[float, float]  # where its centre was found, relative (nan: not seen again)
    turn: float  # rad about its centre (nan: not seen again)
    gone: float  # share of the twin's beams on its outline the log read past
    aimed: int
    support: int  # returns on the fitted outline

    @property
    def distance(self) -> float:
        return math.hypot(*self.shift)

    def as_dict(self) -> dict[str, object]:
        return {"centre": list(self.centre), "shift": list(self.shift), "turn": self.turn, "gone": self.gone,
                "aimed": self.aimed, "support": self.support}


def _placed(outline: NDArray[np.float64], c: NDArray[np.float64], x: NDArray[np.float64]) -> NDArray[np.float64]:
    return placed(outline, c, float(x[0]), float(x[1]), float(x[2]))


def _endpoints(p: Pair, ranges: NDArray[np.float64], sel: NDArray[np.bool_]) -> NDArray[np.float64]:
    a = p.laser_poses[:, 2:3] + p.angles[None, :]
    x = p.laser_poses[:, 0:1] + ranges * np.cos(a)
    y = p.laser_poses[:, 1:2] + ranges * np.sin(a)
    return np.column_stack((x[sel], y[sel]))


def _clusters(points: NDArray[np.float64]) -> list[NDArray[np.float64]]:
    """The points grouped by 8-connectivity on a :data:`CLUSTER_CELL_M` grid."""
    from scipy.ndimage import label

    if points.shape[0] == 0:
        return []
    ij = np.floor((points - points.min(0)) / CLUSTER_CELL_M).astype(np.int64)
    grid = np.zeros(ij.max(0) + 1, dtype=bool)
    grid[ij[:, 0], ij[:, 1]] = True
    lab, n = label(grid, structure=np.ones((3, 3), dtype=bool))
    which = lab[ij[:, 0], ij[:, 1]]
    return [points[which == k] for k in range(1, n + 1) if (which == k).sum() >= MIN_SUPPORT]


def _first_hit(o: NDArray[np.float64], u: NDArray[np.float64], outline: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per ray (origins ``o``, unit directions ``u``), the distance to the first segment of ``outline`` it meets."""
    a, b = outline[None, :, :2], outline[None, :, 2:]
    e = b - a
    w = a - o[:, None, :]
    den = u[:, None, 0] * e[..., 1] - u[:, None, 1] * e[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[..., 0] * e[..., 1] - w[..., 1] * e[..., 0]) / den
        s = (w[..., 0] * u[:, None, 1] - w[..., 1] * u[:, None, 0]) / den
    ok = np.isfinite(t) & (t > 0) & (s >= 0) & (s <= 1)
    return np.where(ok, t, np.inf).min(axis=1)


class _Rays:
    """The log's beams that pass near a piece: where they start, where they point, how far they went."""

    def __init__(self, p: Pair, c: NDArray[np.float64], reach: float, max_rays: int = 20_000) -> None:
        real = p.real.astype(np.float64)
        went = np.where(np.isfinite(real) & (real < p.range_max), real, p.range_max)
        a = p.laser_poses[:, 2:3] + p.angles[None, :]
        o = np.broadcast_to(p.laser_poses[:, None, :2], (*a.shape, 2))
        u = np.stack((np.cos(a), np.sin(a)), axis=-1)
        # distance from c to each beam's segment, origin to where it went
        t = np.clip(((c - o) * u).sum(-1), 0.0, went)
        near = np.hypot(*(o + t[..., None] * u - c).transpose(2, 0, 1)) < reach
        idx = np.flatnonzero(near)
        if idx.size > max_rays:  # evenly thinned: a fit needs thousands, not every beam
            idx = idx[np.linspace(0, idx.size - 1, max_rays).astype(np.int64)]
        self.o, self.u, self.went = o.reshape(-1, 2)[idx], u.reshape(-1, 2)[idx], went.ravel()[idx]

    def through(self, outline: NDArray[np.float64]) -> int:
        """Beams that went on past ``outline``: a piece there would have stopped them."""
        return int((_first_hit(self.o, self.u, outline) < self.went - ON_OUTLINE_M).sum())


def _fit(outline: NDArray[np.float64], c: NDArray[np.float64], pts: NDArray[np.float64], rays: _Rays
         ) -> tuple[NDArray[np.float64], int]:
    """The shift and turn that put the most of ``pts`` on ``outline`` without standing where the log's beams
    went through, and how many of ``pts`` it puts there."""
    def cost(x: NDArray[np.float64]) -> float:
        there = _placed(outline, c, x)
        over = max(abs(x[2]) - MAX_TURN_RAD, 0.0) / 0.01  # outside the turns told apart: a steep wall
        return float((np.minimum(_dist(pts, there), TRUNCATE_M) ** 2).sum()
                     + TRUNCATE_M**2 * (rays.through(there) + pts.shape[0] * over))

    t0 = pts.mean(0) - c
    starts = [np.array([t0[0], t0[1], r]) for r in np.linspace(-MAX_TURN_RAD, MAX_TURN_RAD, 5)]
    best = min(starts, key=cost)
    res = minimize(cost, best, method="Nelder-Mead",
                   options={"xatol": 1e-3, "fatol": 1e-6, "maxiter": 600,
                            "initial_simplex": best + np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.2]])})
    return res.x, int((_dist(pts, _placed(outline, c, res.x)) < ON_OUTLINE_M).sum())


def moved_pieces(p: Pair, world: World) -> list[Move]:
    """The pieces of ``world`` the log of ``p`` found moved (see the module docstring)."""
    from scipy.optimize import linear_sum_assignment

    found = pieces(world, MAX_SIZE_M)
    if not found:
        return []
    real = p.real.astype(np.float64)
    hit = p.twin_hit()
    with np.errstate(invalid="ignore"):
        e = real - p.twin
        past = hit & ((e > GATE_M) | ~np.isfinite(real) | (real >= p.range_max))
        short = np.isfinite(real) & (real >= p.range_min) & (real < p.range_max) & ~np.isnan(p.twin) & (e < -GATE_M)
    ends = _endpoints(p, np.where(hit, p.twin, 0.0), hit)
    was_past = past[hit]
    gone: list[tuple[NDArray[np.float64], NDArray[np.float64], float, int]] = []
    for idx in found:
        outline = world.segments[idx]
        lo, hi = outline.reshape(-1, 2).min(0) - ON_OUTLINE_M, outline.reshape(-1, 2).max(0) + ON_OUTLINE_M
        box = np.all((ends >= lo) & (ends <= hi), axis=1)
        on = np.zeros(ends.shape[0], dtype=bool)
        on[box] = _dist(ends[box], outline) < ON_OUTLINE_M
        aimed = int(on.sum())
        if aimed >= MIN_AIMED and float(was_past[on].mean()) >= GONE:
            gone.append((outline, outline.reshape(-1, 2).mean(0), float(was_past[on].mean()), aimed))
    if not gone:
        return []
    groups = _clusters(_endpoints(p, real, short))
    support = np.zeros((len(gone), len(groups)), dtype=np.int64)
    fits: dict[tuple[int, int], NDArray[np.float64]] = {}
    for i, (outline, c, _, _) in enumerate(gone):
        rays = _Rays(p, c, REACH_M + float(np.ptp(outline.reshape(-1, 2), axis=0).max()))
        for j, g in enumerate(groups):
            if math.hypot(*(g.mean(0) - c)) < REACH_M:
                fits[i, j], support[i, j] = _fit(outline, c, g, rays)
    rows, cols = linear_sum_assignment(-support) if groups else (np.zeros(0, int), np.zeros(0, int))
    placed = {int(i): int(j) for i, j in zip(rows, cols, strict=True) if support[i, j] >= MIN_SUPPORT}
    out = []
    for i, (_, c, share, aimed) in enumerate(gone):
        if i in placed:
            x = fits[i, placed[i]]
            shift, turn, sup = (float(x[0]), float(x[1])), float(math.remainder(x[2], 2 * math.pi)), int(support[i, placed[i]])
        else:
            shift, turn, sup = (math.nan, math.nan), math.nan, 0
        out.append(Move((float(c[0]), float(c[1])), shift, turn, share, aimed, sup))
    return out
