"""Furniture moved since the map was made: the world as the robot found it, against the world as mapped.

A piece of furniture is a free-standing closed outline of the world (every corner shared by exactly two of
its segments) that is no larger than a size limit and not of the structural ``wall`` material (pillars stay
where they are). Pieces in view of the robot's route (a clear line from a route point within 4 m) are
picked at random; each is turned about its centre and
moved in a random direction until it stands clear of every other surface and of the route, as somebody
pushing it aside would leave it. The moved world keeps the segment order and materials, so segment
indices mean the same surface in both.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .world import World

NEAR_ROUTE_M = 4.0  # a piece further from every route point is seldom in the laser's view
ROUTE_CLEARANCE_M = 0.4  # between a moved piece and the robot's path (a 0.25 m robot, plus a margin)
SURFACE_CLEARANCE_M = 0.05  # between a moved piece and every other surface
SAMPLE_M = 0.05  # outline sampling for the clearance tests


def pieces(world: World, max_size: float) -> list[NDArray[np.int64]]:
    """Segment indices of each piece of furniture (see the module docstring)."""
    seg = world.segments
    if seg.shape[0] == 0:
        return []
    ends = np.round(seg.reshape(-1, 2), 6)
    _, vid = np.unique(ends, axis=0, return_inverse=True)
    vid = vid.reshape(-1, 2)
    parent = np.arange(int(vid.max()) + 1)

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = int(parent[a])
        return a

    for a, b in vid:
        ra, rb = find(int(a)), find(int(b))
        if ra != rb:
            parent[ra] = rb
    root = np.array([find(int(a)) for a in vid[:, 0]])
    degree = np.bincount(vid.ravel(), minlength=parent.size)
    wall = [i for i, m in enumerate(world.materials) if m.name == "wall"]
    out = []
    for r in np.unique(root):
        idx = np.nonzero(root == r)[0]
        pts = seg[idx].reshape(-1, 2)
        closed = bool(np.all(degree[np.unique(vid[idx])] == 2))
        size = float(np.hypot(*(pts.max(0) - pts.min(0))))
        if closed and idx.size >= 3 and size <= max_size and not np.isin(world.material_index[idx], wall).any():
            out.append(idx)
    return out


def placed(outline: NDArray[np.float64], centre: NDArray[np.float64], dx: float, dy: float, turn: float
           ) -> NDArray[np.float64]:
    """``outline`` ((S, 4) segments) turned by ``turn`` about ``centre`` and shifted by (dx, dy)."""
    cs, sn = math.cos(turn), math.sin(turn)
    p = outline.reshape(-1, 2) - centre
    q = np.column_stack((cs * p[:, 0] - sn * p[:, 1], sn * p[:, 0] + cs * p[:, 1])) + centre + (dx, dy)
    return q.reshape(-1, 4)


def _inside(points: NDArray[np.float64], outline: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether each point lies inside the closed outline (crossing number over its segments)."""
    x, y = points[:, 0:1], points[:, 1:2]
    x0, y0, x1, y1 = (outline[None, :, k] for k in range(4))
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return ((crosses & (x < xc)).sum(1) % 2) == 1


def _samples(outline: NDArray[np.float64]) -> NDArray[np.float64]:
    pts = []
    for x0, y0, x1, y1 in outline:
        k = max(int(math.ceil(math.hypot(x1 - x0, y1 - y0) / SAMPLE_M)), 1)
        f = np.linspace(0.0, 1.0, k + 1)[:, None]
        pts.append(np.array([x0, y0]) * (1 - f) + np.array([x1, y1]) * f)
    return np.concatenate(pts)


def _clear(others: World, outline: NDArray[np.float64], route: NDArray[np.float64]) -> bool:
    """Whether ``outline`` stands clear of the ``others``' surfaces and of the route."""
    s = _samples(outline)
    if others.segments.shape[0] and others.clearance(s).min() < SURFACE_CLEARANCE_M:
        return False
    if others.segments.shape[0] and _inside(others.segments.reshape(-1, 2), outline).any():
        return False  # it would swallow another piece
    lo, hi = outline.reshape(-1, 2).min(0) - 2.0, outline.reshape(-1, 2).max(0) + 2.0
    near = route[np.all((route >= lo) & (route <= hi), axis=1)]
    if near.size == 0:
        return True
    piece = World("piece", outline, np.zeros(outline.shape[0], dtype=np.int64), others.materials[:1], others.bounds)
    return bool(piece.clearance(near).min() >= ROUTE_CLEARANCE_M and not _inside(near, outline).any())


def place_furniture(world: World, moves: tuple[tuple[float, float, float, float, float], ...], max_size: float
                    ) -> tuple[World, tuple[int, ...]]:
    """``world`` with the pieces whose mapped centres are at each move's (x, y) (within 0.05 m) shifted by its
    (dx, dy) and turned by its turn about their centres; and the first segment index of each piece moved."""
    seg = world.segments.copy()
    found = pieces(world, max(max_size, 2.0))
    centres = np.array([world.segments[idx].reshape(-1, 2).mean(0) for idx in found]).reshape(-1, 2)
    moved = []
    for x, y, dx, dy, rot in moves:
        if not centres.size:
            break
        k = int(np.argmin(np.hypot(centres[:, 0] - x, centres[:, 1] - y)))
        if math.hypot(centres[k, 0] - x, centres[k, 1] - y) > 0.05:
            continue
        idx = found[k]
        seg[idx] = placed(seg[idx], centres[k], dx, dy, rot)
        moved.append(int(idx[0]))
    return (World(world.name, seg, world.material_index, world.materials, world.bounds, world.description,
                  world.resolution, world.free_regions), tuple(moved))


def _in_view(world: World, idx: NDArray[np.int64], route: NDArray[np.float64], looks: int = 24) -> bool:
    """Whether the piece's centre is in a clear line of sight from a route point within
    :data:`NEAR_ROUTE_M` (a piece behind a wall is no test of anything)."""
    c = world.segments[idx].reshape(-1, 2).mean(0)
    d = np.hypot(*(route - c).T) if route.size else np.zeros(0)
    near = route[d <= NEAR_ROUTE_M]
    if near.shape[0] == 0:
        return False
    near = near[np.linspace(0, near.shape[0] - 1, min(looks, near.shape[0])).astype(np.int64)]
    keep = np.ones(world.segments.shape[0], dtype=bool)
    keep[idx] = False
    others = World("others", world.segments[keep], world.material_index[keep], world.materials, world.bounds)
    to = c - near
    dist = np.hypot(to[:, 0], to[:, 1])
    got = others.cast(near, np.arctan2(to[:, 1], to[:, 0]), NEAR_ROUTE_M + 1.0)[0]
    return bool((got >= dist).any())


def move_furniture(world: World, route: NDArray[np.float64], count: int, shift: float, turn: float,
                   max_size: float, rng: np.random.Generator, tries: int = 200
                   ) -> tuple[World, tuple[int, ...]]:
    """``world`` with up to ``count`` pieces near ``route`` ((N, 2) positions the robot passes) moved by
    ``shift`` metres and turned by up to ``turn`` radians; and the first segment index of each piece moved
    (fewer than ``count`` where the world has no more pieces near the route, or no room to move them)."""
    seg = world.segments.copy()
    cands = [idx for idx in pieces(world, max_size) if _in_view(world, idx, route)]
    order = rng.permutation(len(cands))
    moved: list[int] = []
    for j in order:
        if len(moved) >= count:
            break
        idx = cands[int(j)]
        keep = np.ones(seg.shape[0], dtype=bool)
        keep[idx] = False
        others = World("others", seg[keep], world.material_index[keep], world.materials, world.bounds)
        c = seg[idx].reshape(-1, 2).mean(0)
        for _ in range(tries):
            a, rot = rng.uniform(-math.pi, math.pi), rng.uniform(-turn, turn)
            if others.segments.shape[0] and others.cast(c[None], np.array([a]), shift + 1.0)[0][0] <= shift:
                continue  # pushed, not carried through a wall
            outline = placed(seg[idx], c, shift * math.cos(a), shift * math.sin(a), rot)
            if _clear(others, outline, route):
                seg[idx] = outline
                moved.append(int(idx[0]))
                break
    return (World(world.name, seg, world.material_index, world.materials, world.bounds, world.description,
                  world.resolution, world.free_regions), tuple(moved))
