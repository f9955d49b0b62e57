"""Seeded procedural indoor worlds, with routes that revisit places.

A generated world is named ``gen-KIND-SEED`` (``sim:gen-office-7:tour``) and is the same for a seed on
every machine. The kinds cover the layouts on which 2D laser SLAM is known to differ:

- ``office``: rooms of random sizes off a corridor, each with a door and some furniture;
- ``repeated-rooms``: identical rooms with identical furniture along a corridor (perceptual aliasing);
- ``corridor``: a long corridor with a few shallow niches (degenerate along its axis);
- ``loop``: a ring of corridors round one or two blocks (loop closure);
- ``clutter``: a room full of boxes and pillars of random size and yaw;
- ``hall``: an open hall whose walls are mostly beyond a short-range laser, with sparse pillars.

Every world has the trials ``tour`` (visit the places, come back past the start: at least one revisit)
and ``twice`` (the tour driven twice). Routes are built with the layout, keep at least
:data:`ROUTE_CLEARANCE` from every wall and obstacle (checked on the waypoint polyline; a layout that
fails is redrawn from the same seed stream), and stay under about ten minutes at the study's speeds.
"""

from __future__ import annotations

import itertools
import math
import re
import zlib
from collections.abc import Callable

import numpy as np

from smokenav.core.errors import UsageError
from smokenav.core.geometry import Pose2D

from .world import World, WorldBuilder
from .worlds import Scenario, Trial

ROUTE_CLEARANCE = 0.45  # m from the route polyline to any segment (a P3-DX is 0.46 m wide)
KINDS = ("office", "repeated-rooms", "corridor", "loop", "clutter", "hall")
_NAME = re.compile(r"^gen-(?P<kind>[a-z-]+?)-(?P<seed>\d+)$")
Route = list[tuple[float, float]]


def is_generated(name: str) -> bool:
    return name.startswith("gen-")


def generated_scenario(name: str) -> Scenario:
    """The world ``gen-KIND-SEED`` with its trials ``tour`` and ``twice``."""
    m = _NAME.match(name)
    if not m or m["kind"] not in KINDS:
        raise UsageError(f"unknown generated world {name!r}: use gen-KIND-SEED with KIND one of {', '.join(KINDS)}")
    kind, seed = m["kind"], int(m["seed"])
    rng = np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(kind.encode())]))
    for _attempt in range(50):
        world, start, route = _KIND[kind](name, rng)
        if _route_clearance(world, start, route) >= ROUTE_CLEARANCE:
            break
    else:  # pragma: no cover - the layouts leave room by construction
        raise RuntimeError(f"{name}: no layout with a clear route after 50 draws")
    wp = tuple((round(x, 3), round(y, 3)) for x, y in route)
    pose = Pose2D(start[0], start[1], math.atan2(route[0][1] - start[1], route[0][0] - start[0]))
    back = ((start[0], start[1]),)
    trials = {
        "tour": Trial("tour", pose, wp, description=f"{kind}: visit the places and come back past the start"),
        "twice": Trial("twice", pose, wp + back + wp, description=f"{kind}: the tour, driven twice"),
    }
    return Scenario(world, trials)


def _route_clearance(world: World, start: tuple[float, float], route: Route) -> float:
    pts = np.array([start, *route], dtype=np.float64)
    dense = [pts[:1]]
    for a, b in itertools.pairwise(pts):
        n = max(2, math.ceil(float(np.hypot(*(b - a))) / 0.05) + 1)
        dense.append(a + (b - a) * np.linspace(0.0, 1.0, n)[1:, None])
    return float(world.clearance(np.concatenate(dense)).min())


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


# --- corridors with rooms ------------------------------------------------------------------------------
def _rooms_along(rng: np.random.Generator, length: float, door: float,
                 template: tuple[float, float, int] | None) -> list[tuple[float, float, float, int]]:
    """(x0, x1, door centre, furniture seed) for the rooms along one side of a corridor; every room is
    ``template`` (width, door position as a fraction, furniture seed) when one is given."""
    out = []
    jamb = door / 2 + 0.2  # the door stays 0.2 m clear of the partitions
    x = 0.0
    while True:
        w, frac, furn = template or (_u(rng, 3.0, 5.5), _u(rng, 0.1, 0.9), int(rng.integers(2**31)))
        if x + w > length:
            break
        out.append((x, x + w, x + jamb + frac * (w - 2 * jamb), furn))
        x += w
    return out


def _office(name: str, rng: np.random.Generator, same: bool = False) -> tuple[World, tuple[float, float], Route]:
    length = _u(rng, 18.0, 30.0)
    cw = _u(rng, 1.6, 2.6)
    depth = _u(rng, 3.0, 4.5)
    door = _u(rng, 1.0, 1.3)
    kind = "repeated-rooms" if same else "office"
    b = WorldBuilder(name, f"generated {kind}: a {length:.1f} m corridor {cw:.1f} m wide, rooms {depth:.1f} m deep")
    b.free(0.0, 0.0, length, cw)
    b.wall(0.0, 0.0, 0.0, cw).wall(length, 0.0, length, cw)
    route: Route = []
    visits: list[list[tuple[float, float]]] = []
    template = (_u(rng, 3.0, 5.0), _u(rng, 0.1, 0.9), int(rng.integers(2**31))) if same else None
    for side in (-1, 1):  # south rooms below y = 0, north rooms above y = cw
        rooms = _rooms_along(rng, length, door, template)
        wall_y = 0.0 if side < 0 else cw
        far_y = wall_y + side * depth
        gaps = []
        last_x1 = math.nan
        for x0, x1, dc, fseed in rooms:
            if not same and rng.random() < 0.15:  # no door: a closed room is just wall
                continue
            gaps.append((dc - door / 2, dc + door / 2))
            lo, hi = sorted((wall_y, far_y))
            b.free(x0, lo, x1, hi)
            if x0 != last_x1:
                b.wall(x0, wall_y, x0, far_y)
            b.wall(x1, wall_y, x1, far_y)
            b.wall(x0, far_y, x1, far_y)
            last_x1 = x1
            visit = [(dc, cw / 2), (dc, wall_y + side * 0.9), ((x0 + x1) / 2, wall_y + side * depth / 2)]
            _furnish(b, np.random.default_rng(fseed), x0, x1, wall_y, far_y, np.array(visit))
            visits.append(visit + visit[-2::-1])
        x = 0.0
        for g0, g1 in sorted(gaps):
            b.wall(x, wall_y, g0, wall_y)
            x = g1
        b.wall(x, wall_y, length, wall_y)
    visits.sort(key=lambda v: v[0][0])
    chosen = [v for v in visits if rng.random() < 0.4][:5] or visits[:1]
    start = (0.8, cw / 2)
    for v in chosen:
        route += v
    route += [(length - 0.8, cw / 2), (0.8, cw / 2), (length / 2, cw / 2)]
    return b.build(resolution=0.02), start, route


def _furnish(b: WorldBuilder, rng: np.random.Generator, x0: float, x1: float, y_door: float, y_far: float,
             route: np.ndarray) -> None:
    """Up to three boxes against the room's walls, clear of the route through the room."""
    lo, hi = sorted((y_door, y_far))
    for _ in range(int(rng.integers(0, 4))):
        w, h = _u(rng, 0.4, 1.2), _u(rng, 0.3, 0.8)
        if rng.random() < 0.5:  # against the far wall
            cx = _u(rng, x0 + 0.2 + w / 2, x1 - 0.2 - w / 2)
            cy = y_far - math.copysign(0.15 + h / 2, y_far - y_door)
        else:  # against a partition
            cx = x0 + 0.15 + w / 2 if rng.random() < 0.5 else x1 - 0.15 - w / 2
            cy = _u(rng, lo + 0.2 + h / 2, hi - 0.2 - h / 2)
        if _dist_to_polyline(cx, cy, route) > ROUTE_CLEARANCE + 0.1 + math.hypot(w, h) / 2:
            b.box(cx, cy, w, h, str(rng.choice(["wood", "cardboard", "metal"])))


def _repeated(name: str, rng: np.random.Generator) -> tuple[World, tuple[float, float], Route]:
    return _office(name, rng, same=True)


def _corridor(name: str, rng: np.random.Generator) -> tuple[World, tuple[float, float], Route]:
    length = _u(rng, 30.0, 55.0)
    cw = _u(rng, 1.5, 2.4)
    b = WorldBuilder(name, f"generated corridor: {length:.1f} m long, {cw:.1f} m wide, a few niches")
    b.free(0.0, 0.0, length, cw)
    b.wall(0.0, 0.0, 0.0, cw).wall(length, 0.0, length, cw)
    for y, side in ((0.0, -1.0), (cw, 1.0)):
        x = 0.0
        for nx in sorted(rng.uniform(2.0, length - 3.0, size=int(rng.integers(0, 4)))):
            if nx < x + 0.5:
                continue
            nw, nd = _u(rng, 0.8, 1.6), _u(rng, 0.1, 0.4)
            b.wall(x, y, nx, y).polyline([(nx, y), (nx, y + side * nd), (nx + nw, y + side * nd), (nx + nw, y)])
            x = nx + nw
        b.wall(x, y, length, y)
    start = (0.8, cw / 2)
    return b.build(resolution=0.02), start, [(length - 0.8, cw / 2), (0.8, cw / 2), (length / 2, cw / 2)]


def _loop(name: str, rng: np.random.Generator) -> tuple[World, tuple[float, float], Route]:
    W, H = _u(rng, 14.0, 26.0), _u(rng, 9.0, 18.0)
    cw = _u(rng, 1.6, 2.5)
    cross = rng.random() < 0.5
    b = WorldBuilder(name, f"generated loop: a ring of {cw:.1f} m corridors round a {W:.1f} m x {H:.1f} m floor"
                     + (" with a cross corridor" if cross else ""))
    b.polyline([(0, 0), (W, 0), (W, H), (0, H)], closed=True)
    c = cw / 2
    if cross:
        xm = _u(rng, 0.35, 0.65) * W
        b.polyline([(cw, cw), (xm - c, cw), (xm - c, H - cw), (cw, H - cw)], closed=True)
        b.polyline([(xm + c, cw), (W - cw, cw), (W - cw, H - cw), (xm + c, H - cw)], closed=True)
        for x0, y0, x1, y1 in ((0, 0, W, cw), (0, H - cw, W, H), (0, 0, cw, H), (W - cw, 0, W, H),
                               (xm - c, 0, xm + c, H)):
            b.free(x0, y0, x1, y1)
        route: Route = [(W - c, c), (W - c, H - c), (c, H - c), (c, c), (xm, c), (xm, H - c), (W - c, H - c),
                        (W - c, c), (xm, c)]
    else:
        b.polyline([(cw, cw), (W - cw, cw), (W - cw, H - cw), (cw, H - cw)], closed=True)
        for x0, y0, x1, y1 in ((0, 0, W, cw), (0, H - cw, W, H), (0, 0, cw, H), (W - cw, 0, W, H)):
            b.free(x0, y0, x1, y1)
        route = [(W - c, c), (W - c, H - c), (c, H - c), (c, c), (W / 2, c)]
    for _ in range(int(rng.integers(0, 4))):  # a few cabinets against the outer walls
        x, y = _u(rng, 2.5, W - 2.5), (0.1 if rng.random() < 0.5 else H - 0.1)
        b.box(x, y, _u(rng, 0.4, 1.2), 0.2, "wood")
    return b.build(resolution=0.02), (c, c), route


def _clutter(name: str, rng: np.random.Generator) -> tuple[World, tuple[float, float], Route]:
    W, H = _u(rng, 10.0, 18.0), _u(rng, 8.0, 13.0)
    m = _u(rng, 1.2, 2.0)
    b = WorldBuilder(name, f"generated clutter: a {W:.1f} m x {H:.1f} m room full of boxes and pillars")
    b.room(0.0, 0.0, W, H)
    route: Route = [(W - m, m), (W - m, H - m), (m, H - m), (m, m), (W / 2, m), (W / 2, H - m), (W / 2, H / 2),
                    (m, H / 2)]
    start = (m, m)
    path = np.array([start, *route])
    placed = 0
    for _ in range(400):
        if placed >= int(rng.integers(20, 45)):
            break
        pillar = rng.random() < 0.3
        size = _u(rng, 0.1, 0.3) if pillar else _u(rng, 0.2, 0.9)
        other = _u(rng, 0.2, 0.9)
        reach = size if pillar else math.hypot(size, other) / 2
        cx, cy = _u(rng, reach + 0.1, W - reach - 0.1), _u(rng, reach + 0.1, H - reach - 0.1)
        if _dist_to_polyline(cx, cy, path) < ROUTE_CLEARANCE + reach + 0.05:
            continue
        if pillar:
            k = 8
            b.polyline([(cx + size * math.cos(2 * math.pi * i / k), cy + size * math.sin(2 * math.pi * i / k))
                        for i in range(k)], "metal", closed=True)
        else:
            b.box(cx, cy, size, other, str(rng.choice(["wood", "cardboard"])), yaw=_u(rng, 0.0, math.pi))
        placed += 1
    return b.build(resolution=0.02), start, route


def _hall(name: str, rng: np.random.Generator) -> tuple[World, tuple[float, float], Route]:
    W, H = _u(rng, 16.0, 28.0), _u(rng, 12.0, 20.0)
    inset = _u(rng, 2.5, 5.0)
    b = WorldBuilder(name, f"generated hall: {W:.1f} m x {H:.1f} m, open, sparse pillars")
    b.room(0.0, 0.0, W, H)
    route: Route = [(W - inset, inset), (W - inset, H - inset), (inset, H - inset), (inset, inset),
                    (inset, H / 2), (W - inset, H / 2), (W - inset, inset)]
    start = (inset, inset)
    path = np.array([start, *route])
    pillars: list[tuple[float, float]] = []
    for _ in range(int(W * H / 8)):  # sparse pillars, at least 3 m apart, clear of the route
        r = _u(rng, 0.2, 0.4)
        x, y = _u(rng, 1.0, W - 1.0), _u(rng, 1.0, H - 1.0)
        if (_dist_to_polyline(x, y, path) > ROUTE_CLEARANCE + r * math.sqrt(2) + 0.3
                and all(math.hypot(x - px, y - py) > 3.0 for px, py in pillars)):
            pillars.append((x, y))
            b.box(x, y, 2 * r, 2 * r, "wall")
        if len(pillars) >= int(W * H / 40):
            break
    return b.build(resolution=0.02), start, route


def _dist_to_polyline(x: float, y: float, pts: np.ndarray) -> float:
    a, ab = pts[:-1], pts[1:] - pts[:-1]
    t = np.clip(((np.array([x, y]) - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-18), 0.0, 1.0)
    d = np.array([x, y]) - (a + t[:, None] * ab)
    return float(np.hypot(d[:, 0], d[:, 1]).min())


_KIND: dict[str, Callable[[str, np.random.Generator], tuple[World, tuple[float, float], Route]]] = {
    "office": _office,
    "repeated-rooms": _repeated,
    "corridor": _corridor,
    "loop": _loop,
    "clutter": _clutter,
    "hall": _hall,
}
