"""A log's simulated twin: the same run as an ideal simulator says it should have looked.

The twin replays the true (or estimated) base path through the world (a segment world, or an occupancy
grid: a map_server map or a map estimated from the log) at the log's own scan, odometry and sonar stamps,
with the log's laser geometry and mount. Lateral motion in the path is kept (the path passes through every
given pose exactly); the twin's odometry integrates the path's forward and turning motion, as wheel encoders
would. With no effect added, every difference between the log and its twin is something the simulator did
not model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from smokenav.datasets.sim.effects import Effect
from smokenav.datasets.sim.gridworld import GridWorld
from smokenav.datasets.sim.robot import motion_from_poses
from smokenav.datasets.sim.sensors import LaserParams, RobotSensors, SonarParams
from smokenav.datasets.sim.simulate import Schedule, SimConfig, SimLog, simulate
from smokenav.datasets.sim.world import World

from smokenav.core.errors import UsageError
from smokenav.core.geometry import Pose2D
from smokenav.core.log import Log
from smokenav.core.trajectory import Trajectory2D

NS = 1_000_000_000


@dataclass(frozen=True, slots=True)
class TwinCoverage:
    """Which of the log's samples the twin could replay (the path must cover them)."""

    scans: int  # log scans inside the path's time span
    scans_outside: int  # log scans before the path starts or after it ends (not replayed)
    first_ns: int
    last_ns: int


def _rate(stamps_ns: np.ndarray, default: float) -> float:
    d = np.diff(stamps_ns)
    d = d[d > 0]
    return float(NS / np.median(d)) if d.size else default


def twin_sensors(log: Log, mount: Pose2D | None = None) -> RobotSensors:
    """The log's sensors as simulator parameters: laser geometry, mount (or ``mount``) and rate; the sonar ring
    if it has one."""
    g = log.geometry
    laser = LaserParams.like(g, log.laser_mount if mount is None else mount, _rate(log.scan_stamps_ns, 10.0))
    sonar = SonarParams(ring=log.sonar.ring, rate_hz=_rate(log.sonar.stamps_ns, 10.0)) \
        if log.sonar is not None and log.sonar.ring is not None else None
    odom_rate = _rate(log.odometry.stamps_ns, 20.0) if log.odometry is not None else 20.0
    return RobotSensors(laser=laser, sonar=sonar, odom_rate_hz=odom_rate)


def build_twin(log: Log, world: World | GridWorld, path: Trajectory2D, effects: tuple[Effect, ...] = (),
               seed: int = 0, mount: Pose2D | None = None) -> tuple[SimLog, TwinCoverage]:
    """Simulate ``log``'s run through ``world`` along ``path`` (base_link in the map frame) at the log's stamps.

    ``effects`` are added to the ideal twin (the diagnosis adds candidate effects one at a time); ``mount``
    replaces the log's laser mount (to compensate an estimated mount error).
    """
    if len(path) < 2:
        raise UsageError(f"the path has {len(path)} poses; a twin needs at least 2")
    keep = np.concatenate(([True], np.diff(path.stamps_ns) > 0))  # repeated stamps: keep the first
    ps, pp = path.stamps_ns[keep], path.poses[keep]
    t0, t1 = int(ps[0]), int(ps[-1])
    motion = motion_from_poses((ps - t0) / NS, pp, lateral=True)
    scans = log.scan_stamps_ns
    inside = (scans >= t0) & (scans <= t1)
    if inside.sum() < 2:
        raise UsageError(f"the path ({t0 / NS:.3f}-{t1 / NS:.3f} s) covers {int(inside.sum())} of the log's "
                         f"{scans.size} scans ({scans[0] / NS:.3f}-{scans[-1] / NS:.3f} s): are the stamps "
                         "of the same clock?")

    def window(stamps: np.ndarray | None) -> np.ndarray | None:
        if stamps is None:
            return None
        s = stamps[(stamps >= t0) & (stamps <= t1)]
        return (s - t0) / NS

    sensors = twin_sensors(log, mount)
    scan_t = window(scans)
    if any(e.changes_scan_clock() for e in effects) and scan_t is not None and scan_t.size > 2:
        # an effect on the scan clock acts on the nominal clock, not on the log's stamps that already carry one
        period = 1.0 / sensors.laser.rate_hz
        scan_t = scan_t[0] + np.arange(int(np.floor((scan_t[-1] - scan_t[0]) / period)) + 1) * period
    odom_t = window(log.odometry.stamps_ns) if log.odometry is not None else None
    if odom_t is None or odom_t.size < 2:
        odom_t = window(scans)
    schedule = Schedule(t0, scan_t, odom_t,
                        sonar_t=window(log.sonar.stamps_ns) if log.sonar is not None else None,
                        ground_truth_t=window(ps))
    sim = simulate(world, motion, (), SimConfig(sensors, tuple(effects), seed), schedule)
    sim.meta.update(twin_of=str(log.path) if log.path else "memory", path_frame=path.frame_id)
    return sim, TwinCoverage(int(inside.sum()), int((~inside).sum()), t0, t1)


def encode_like(twin: SimLog, log: Log) -> SimLog:
    """The twin with no-returns written as the log writes them (its detected convention), for a bag of it."""
    from dataclasses import replace

    from smokenav.core.scan import LaserScan

    rep = log.no_return
    value = {"nan": np.nan, "zero": 0.0,
             "max-range": rep.encoded_value if rep.encoded_value is not None else twin.geometry.range_max
             }.get(rep.convention)
    if value is None:  # inf, or no no-return seen: REP 117 as it is
        return twin
    scans = [LaserScan(s.stamp_ns, np.where(np.isposinf(s.ranges), np.float32(value), s.ranges).astype(np.float32),
                       s.geometry) for s in twin.scans]
    return replace(twin, scans=scans)
