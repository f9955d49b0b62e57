"""The log and its twin side by side: scan k of one is scan k of the other.

Also what the twin's ideal ray cast knew about each beam (the surface it hit, the incidence, the surface
normal), cast once more from the same laser poses so the simulator need not keep it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from smokenav.datasets.sim.gridworld import GridWorld
from smokenav.datasets.sim.simulate import SimLog
from smokenav.datasets.sim.world import World

from smokenav.core.errors import UsageError
from smokenav.core.geometry import se2_compose
from smokenav.core.log import Log
from smokenav.core.trajectory import Trajectory2D


@dataclass(frozen=True, eq=False)
class Fidelity:
    """What the twin cannot resolve even with no effect: the tolerances of the statistics (SI units)."""

    range_m: float  # range bias the world's geometry cannot pin down
    noise_m: float  # range spread from the world's discretisation
    rate: float  # beam fractions (no-returns, dropouts, outliers) the discretisation changes
    edge_rate: float  # fraction of depth-edge beams whose edge moves by a beam
    cell_m: float = 0.0  # the world's cell (0: exact geometry)

    @staticmethod
    def of(world: World | GridWorld) -> Fidelity:
        if isinstance(world, GridWorld):
            r = world.resolution
            # a wall drawn into a cell lies anywhere in it: half a cell of bias, a uniform spread of one cell
            return Fidelity(range_m=r / 2, noise_m=r / 2, rate=0.02, edge_rate=0.15, cell_m=r)
        return Fidelity(range_m=0.002, noise_m=0.002, rate=0.002, edge_rate=0.01)


@dataclass(frozen=True, eq=False)
class Pair:
    """Ranges of the log and of its twin at the same stamps, and the twin's view of each beam."""

    stamps_ns: NDArray[np.int64]  # (N,)
    real: NDArray[np.float32]  # (N, B) REP 117
    twin: NDArray[np.float32]  # (N, B)
    angles: NDArray[np.float64]  # (B,) beam angles in the laser frame
    laser_poses: NDArray[np.float64]  # (N, 3) laser in the map frame, as the twin placed it
    cos_incidence: NDArray[np.float32]  # (N, B) of the twin's hit (0: no hit)
    normals: NDArray[np.float32]  # (N, B, 2) unit normal of the surface hit, map frame
    range_max: float
    range_min: float
    fidelity: Fidelity
    scan_period_s: float
    time_increment: float  # s between beams (0: unknown)
    laser_velocity: NDArray[np.float64]  # (N, 3) of the laser along the path, map frame (m/s, rad/s)
    _edges: dict[float, tuple[NDArray[np.bool_], NDArray[np.bool_]]] = field(default_factory=dict, repr=False)

    @property
    def scans(self) -> int:
        return int(self.stamps_ns.size)

    def usable(self) -> NDArray[np.bool_]:
        """Beams where both read a surface inside the laser's range."""
        r, t = self.real, self.twin
        with np.errstate(invalid="ignore"):
            return (np.isfinite(r) & np.isfinite(t) & (t < self.range_max) & (t >= self.range_min)
                    & (r < self.range_max))

    def depth_edges(self, jump_m: float) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """See :meth:`_depth_edges`; computed once per pair and jump (the laser and environment stages, the
        hotspots and the phantoms all ask)."""
        key = float(jump_m)
        if key not in self._edges:
            self._edges[key] = self._depth_edges(key)
        return self._edges[key]

    def _depth_edges(self, jump_m: float) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """Between neighbouring beams (N, B-1): occlusion edges of the twin (both hit, ranges ``jump_m`` apart,
        and the step from one hit point to the other leaves both surfaces, more than 30 degrees off each: so
        neither a smooth wall seen at grazing incidence, whose neighbouring ranges also differ a lot, nor a
        concave corner is an edge), and those plus the places where a hit meets a miss."""
        t = self.twin.astype(np.float64)
        fin = np.isfinite(t)
        a = self.laser_poses[:, 2:3] + self.angles[None, :]
        x = self.laser_poses[:, 0:1] + np.where(fin, t, 0.0) * np.cos(a)
        y = self.laser_poses[:, 1:2] + np.where(fin, t, 0.0) * np.sin(a)
        dx, dy = np.diff(x, axis=1), np.diff(y, axis=1)
        L = np.maximum(np.hypot(dx, dy), 1e-9)
        n = self.normals.astype(np.float64)
        off0 = np.abs(n[:, :-1, 0] * dx + n[:, :-1, 1] * dy) / L
        off1 = np.abs(n[:, 1:, 0] * dx + n[:, 1:, 1] * dy) / L
        both = fin[:, :-1] & fin[:, 1:]
        with np.errstate(invalid="ignore"):
            edge = both & (np.abs(np.diff(t, axis=1)) > jump_m) & (np.minimum(off0, off1) > 0.5)
        return edge, edge | (fin[:, :-1] != fin[:, 1:])

    def resolvable(self, gate_m: float) -> NDArray[np.bool_]:
        """Beams whose twin range the world's cell cannot move by ``gate_m``: a wall anywhere in its cell is up to
        a cell / cos(incidence) further along the ray, so beams more grazing than cos = cell / gate are not
        evidence of anything beyond the gate."""
        return self.cos_incidence > self.fidelity.cell_m / gate_m

    def twin_hit(self) -> NDArray[np.bool_]:
        with np.errstate(invalid="ignore"):
            return np.isfinite(self.twin) & (self.twin < self.range_max) & (self.twin >= self.range_min)


def pair(log: Log, twin: SimLog, world: World | GridWorld, path: Trajectory2D) -> Pair:
    """Pair ``log``'s scans with ``twin``'s (same stamps) and re-cast the twin's beams for their geometry."""
    stamps = np.array([s.stamp_ns for s in twin.scans], dtype=np.int64)
    want = {int(s): i for i, s in enumerate(stamps)}
    g = twin.geometry
    real = np.full((stamps.size, g.beams), np.nan, dtype=np.float32)
    for f in log:
        i = want.get(f.stamp_ns)
        if i is None:
            continue
        if f.scan.ranges.size != g.beams:
            raise UsageError(f"scan at {f.stamp_ns / 1e9:.3f} s has {f.scan.ranges.size} beams, the first "
                             f"{g.beams}: the diagnosis needs one laser geometry per log")
        real[i] = f.scan.ranges
    twin_r = np.stack([s.ranges for s in twin.scans]).astype(np.float32)
    base = twin.truth.poses  # base pose at each scan stamp
    laser = se2_compose(base, twin.mount.as_array()[None])
    ang = g.angles()
    n, b = twin_r.shape
    cosi = np.zeros((n, b), dtype=np.float32)
    nrm = np.zeros((n, b, 2), dtype=np.float32)
    for k in range(n):
        a = laser[k, 2] + ang
        _, idx, _, _ = world.cast(np.broadcast_to(laser[k, :2], (b, 2)), a, 1e4)
        cosi[k] = world.cos_incidence(a, idx)
        nrm[k] = world.normals(idx)
    period = float(np.median(np.diff(stamps)) / 1e9) if stamps.size > 1 else 0.1
    vel = np.zeros((n, 3))
    if n > 2:
        t = (stamps - stamps[0]) / 1e9
        un = np.column_stack((laser[:, 0], laser[:, 1], np.unwrap(laser[:, 2])))
        vel = np.gradient(un, t, axis=0)
    return Pair(stamps, real, twin_r, ang, laser, cosi, nrm, g.range_max, g.range_min, Fidelity.of(world), period,
                float(g.time_increment), vel)
