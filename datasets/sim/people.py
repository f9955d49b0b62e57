"""People walking through a simulated world, as the laser sees them: circles at the laser's height.

Each person walks back and forth at a constant speed along a straight line between two points near the
robot's route (both in free space, the line clear of walls), starting at a random phase. A beam that meets
a person before the mapped surface returns from the person. The robot's own position is never inside a
person (a ray that starts inside a circle ignores it), so a person walking through the robot's footprint
is seen as if it had stepped aside.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

LATERAL_SPREAD_M = 1.0  # the walkers' end points lie this far (1 sigma) to the side of route points
CLEARANCE_M = 0.1  # between a walker's circle and the nearest wall along its line


@dataclass(frozen=True, slots=True)
class Walkers:
    a: NDArray[np.float64]  # (P, 2) one end of each walker's line
    b: NDArray[np.float64]  # (P, 2) the other end
    phase_m: NDArray[np.float64]  # (P,) where along the out-and-back walk each starts
    speed: float  # m/s
    radius: float  # m

    def at(self, t: float) -> NDArray[np.float64]:
        """(P, 2) positions at ``t`` seconds."""
        d = self.b - self.a
        length = np.hypot(d[:, 0], d[:, 1])
        s = np.mod(self.phase_m + self.speed * t, 2.0 * np.maximum(length, 1e-9))
        f = np.where(s < length, s, 2.0 * length - s) / np.maximum(length, 1e-9)
        return self.a + d * f[:, None]


def draw_walkers(world: Any, route: NDArray[np.float64], count: int, speed: float, radius: float,
                 rng: np.random.Generator, tries: int = 200) -> Walkers:
    """``count`` walkers whose lines join points to the side of random route points (``route``: (N, 2)
    positions the robot passes), each point reachable from its route point and the line clear of walls by
    ``radius`` + :data:`CLEARANCE_M`; fewer if the world has no room for them within ``tries`` draws each."""
    ends: list[tuple[NDArray[np.float64], NDArray[np.float64]]] = []
    margin = radius + CLEARANCE_M

    def clear(p: NDArray[np.float64], q: NDArray[np.float64]) -> bool:
        d = q - p
        n = math.hypot(d[0], d[1])
        if n < 1e-6:
            return True
        ang = math.atan2(d[1], d[0])
        # the line and its two sides at the walker's radius must be free up to the far end plus the margin
        side = np.array([-d[1], d[0]]) / n * radius
        origins = np.array([p, p + side, p - side])
        dist = world.cast(origins, np.full(3, ang), n + margin + 1.0)[0]
        return bool(np.all(dist > n + margin))

    for _ in range(count):
        for _ in range(tries):
            i, j = rng.integers(route.shape[0], size=2)
            pa = route[i] + rng.normal(size=2) * LATERAL_SPREAD_M
            pb = route[j] + rng.normal(size=2) * LATERAL_SPREAD_M
            if math.hypot(*(pb - pa)) < 1.0:
                continue
            if clear(route[i], pa) and clear(route[j], pb) and clear(pa, pb):
                ends.append((pa, pb))
                break
    a = np.array([e[0] for e in ends]).reshape(-1, 2)
    b = np.array([e[1] for e in ends]).reshape(-1, 2)
    length = np.hypot(*(b - a).T) if len(ends) else np.zeros(0)
    return Walkers(a, b, rng.uniform(0.0, 2.0 * length) if len(ends) else np.zeros(0), speed, radius)


def hit_distances(origin: NDArray[np.float64], angles: NDArray[np.float64], centres: NDArray[np.float64],
                  radius: float) -> NDArray[np.float64]:
    """Per beam (``origin`` (N, 2), ``angles`` (N,)), the distance to the nearest circle it meets (inf for
    none); a circle that holds the beam's origin is ignored."""
    out = np.full(angles.shape, np.inf)
    ux, uy = np.cos(angles), np.sin(angles)
    for cx, cy in centres:
        fx, fy = origin[:, 0] - cx, origin[:, 1] - cy
        b = fx * ux + fy * uy
        c = fx * fx + fy * fy - radius * radius
        disc = b * b - c
        with np.errstate(invalid="ignore"):
            d = -b - np.sqrt(disc)
        ok = (c > 0) & (disc >= 0) & (d > 0)
        out = np.where(ok & (d < out), d, out)
    return out
