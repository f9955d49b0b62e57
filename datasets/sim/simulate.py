"""Run the simulated robot through a world and write the log.

``simulate`` is the Python API: any true motion (a scripted trial, or a real
log's trajectory through :func:`~smokenav.datasets.sim.robot.motion_from_poses`)
through any world with any sensors and effects. ``write_simulation`` writes the
bag, the ground-truth map, the true trajectory and a manifest.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from smokenav.core.geometry import Pose2D, se2_between, se2_compose
from smokenav.core.io import sha256_file
from smokenav.core.manifest import write_manifest
from smokenav.core.scan import LaserScan, ScanGeometry
from smokenav.core.trajectory import Trajectory2D

if TYPE_CHECKING:
    from smokenav.core.log import Log

from ..bag_writer import BagWriter
from .effects import BeamState, Effect, SonarState, parse_effect
from .gridworld import GridWorld
from .robot import DriveParams, Motion, drive
from .sensors import RobotSensors
from .smoke import extinction_at
from .world import SmokeZone, World
from .worlds import scenario

START_NS = 1_700_000_000 * 1_000_000_000  # the simulated clock's epoch
NS = 1_000_000_000


@dataclass(frozen=True)
class SimConfig:
    """Sensors, effects and seed of one simulated run."""

    sensors: RobotSensors = RobotSensors()
    effects: tuple[Effect, ...] = ()
    seed: int = 0


@dataclass(frozen=True, eq=False)
class Schedule:
    """When each sensor samples (s after ``start_ns``), for replaying a real log's own stamps; without one the
    simulator samples at the sensors' rates from ``START_NS``. ``scan_t`` are the scans' header stamps (a
    latency effect measures each scan that much before its stamp)."""

    start_ns: int
    scan_t: NDArray[np.float64]
    odom_t: NDArray[np.float64]
    sonar_t: NDArray[np.float64] | None = None
    smoke_t: NDArray[np.float64] | None = None
    ground_truth_t: NDArray[np.float64] | None = None


@dataclass(eq=False)
class SimLog:
    """Everything a simulated run produced, in memory."""

    world: World | GridWorld
    geometry: ScanGeometry
    scans: list[LaserScan]
    odom_stamps: NDArray[np.int64]
    odom_poses: NDArray[np.float64]
    odom_twist: NDArray[np.float64]  # (N, 2) v, w as the odometer reports them
    gt_stamps: NDArray[np.int64]
    gt_poses: NDArray[np.float64]
    sonar_stamps: NDArray[np.int64]
    sonar_points: NDArray[np.float64]  # (N, K, 2) base frame
    smoke_stamps: NDArray[np.int64]
    smoke_values: NDArray[np.float64]
    mount: Pose2D  # published on /tf_static
    truth: Trajectory2D  # true base pose at every scan's header stamp, map frame
    config: SimConfig
    meta: dict[str, Any] = field(default_factory=dict)


class _Ctx:
    """World facts the laser effects look up."""

    def __init__(self, world: World | GridWorld, zones: tuple[SmokeZone, ...], route: NDArray[np.float64]) -> None:
        self.world = world
        self.transparent = world.transparent
        self.laser_dropout = world.laser_dropout
        self.smoke_zones = zones
        self.route = route  # (N, 2) positions the robot passes (free space, for effects that place things)
        self.state: dict[object, object] = {}  # what an effect draws once per simulation (e.g. walkers)

    def cos_of(self, angles: NDArray[np.float64], idx: NDArray[np.int64]) -> NDArray[np.float64]:
        return self.world.cos_incidence(angles, idx)


def _rng(seed: int, name: str) -> np.random.Generator:
    """One independent stream per effect, so adding an effect leaves the others' draws unchanged."""
    return np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(name.encode())]))


def _times(duration: float, rate: float, phase: float) -> NDArray[np.float64]:
    n = int(np.floor((duration - phase) * rate)) + 1
    return phase + np.arange(max(n, 0)) / rate


def simulate(world: World | GridWorld, motion: Motion, smoke: tuple[SmokeZone, ...] = (), config: SimConfig = SimConfig(),
             schedule: Schedule | None = None) -> SimLog:
    """Simulate the robot's sensors along ``motion`` through ``world``, at the sensors' rates or at the
    stamps of ``schedule`` (a scan's stamp is its first beam's time, plus any latency effect)."""
    t0_ns = START_NS if schedule is None else schedule.start_ns
    effects = tuple(sorted(config.effects, key=lambda e: e.STAGE))
    sensors = config.sensors
    lp = sensors.laser
    geom = lp.geometry()
    mount = lp.mount
    actual = mount
    latency = 0.0
    distort = False
    for e in effects:
        actual = e.actual_mount(actual)
        latency += e.latency_s()
        distort = distort or e.distorts_motion()
    ctx = _Ctx(world, smoke, motion.poses[:, :2])
    rngs = {e.NAME: _rng(config.seed, e.NAME) for e in effects}
    beam_angles = geom.angles()
    sweep = (geom.beams - 1) * geom.time_increment

    # --- laser -------------------------------------------------------------
    # a schedule gives the scans' header stamps; with latency (a time offset) they were measured that much earlier
    scan_t = (_times(motion.duration - sweep, lp.rate_hz, 0.05 + max(0.0, -latency)) if schedule is None
              else schedule.scan_t - latency)  # stamped early (a negative offset): start once stamps are >= 0
    stamp_off = np.zeros(scan_t.shape)
    for e in effects:  # lost scans and scattered stamps
        if e.changes_scan_clock():
            keep, off = e.scan_clock(scan_t, rngs[e.NAME])
            scan_t, stamp_off = scan_t[keep], (stamp_off + off)[keep]
    scans: list[LaserScan] = []
    beam_dt = np.arange(geom.beams) * geom.time_increment if distort else np.zeros(geom.beams)
    for tk, dk in zip(scan_t, stamp_off, strict=True):
        base = motion.pose_at(tk + beam_dt)
        laser = se2_compose(base, actual.as_array()[None])
        ang = laser[:, 2] + beam_angles
        d_all, i_all, d_op, i_op = world.cast(laser[:, :2], ang, 1e4)
        st = BeamState(ranges=d_all.copy(), segment=i_all, cos_incidence=world.cos_incidence(ang, i_all),
                       origin=laser[:, :2], angles=ang, d_opaque=d_op, seg_opaque=i_op, t=float(tk),
                       range_min=geom.range_min, range_max=geom.range_max)
        for e in effects:
            if e.STAGE >= 90:
                break
            e.laser(st, rngs[e.NAME], ctx)
        r = st.ranges
        r = np.where(np.isfinite(r) & (r >= geom.range_max), np.inf, r)  # out of range: no return (REP 117)
        r = np.where(np.isfinite(r) & (r < geom.range_min), -np.inf, r)  # too close (REP 117)
        st.ranges = r
        for e in effects:
            if e.STAGE >= 90:
                e.laser(st, rngs[e.NAME], ctx)
        stamp = t0_ns + int(round((tk + latency + dk) * NS))
        scans.append(LaserScan(stamp, st.ranges.astype(np.float32), geom))
    header_t = scan_t + latency + stamp_off
    truth = Trajectory2D(np.array([s.stamp_ns for s in scans], dtype=np.int64), motion.pose_at(header_t), "map")

    # --- odometry ----------------------------------------------------------
    dt = np.diff(motion.t)
    ds = motion.v[:-1] * dt
    dth = motion.w[:-1] * dt
    for e in effects:
        ds, dth = e.odometry_step(ds, dth)
    odo_motion = _integrate(motion.t, ds, dth)
    odom_t = _times(motion.duration, sensors.odom_rate_hz, 0.0) if schedule is None else schedule.odom_t
    odom = odo_motion.pose_at(odom_t)
    if any(type(e).odometry_noise is not Effect.odometry_noise for e in effects):
        odom = _noisy_chain(odom, effects, rngs)
    k = np.clip(np.searchsorted(odo_motion.t, odom_t, side="right") - 1, 0, odo_motion.t.size - 1)
    twist = np.column_stack((odo_motion.v[k], odo_motion.w[k]))
    gt_t = _times(motion.duration, sensors.ground_truth_rate_hz, 0.0)
    if schedule is not None and schedule.ground_truth_t is not None:
        gt_t = schedule.ground_truth_t

    # --- sonar and smoke sensor ----------------------------------------------
    if sensors.sonar is not None:
        sonar_t = _times(motion.duration, sensors.sonar.rate_hz, 0.025)
        if schedule is not None and schedule.sonar_t is not None:
            sonar_t = schedule.sonar_t
        sonar_pts = np.stack([_sonar_reading(world, motion.pose_at(np.array([t]))[0], sensors, effects, rngs)
                              for t in sonar_t]) if sonar_t.size else np.zeros((0, 8, 2))
    else:
        sonar_t, sonar_pts = np.zeros(0), np.zeros((0, 0, 2))
    if smoke:
        smoke_t = _times(motion.duration, sensors.smoke_rate_hz, 0.0)
        if schedule is not None and schedule.smoke_t is not None:
            smoke_t = schedule.smoke_t
        poses = motion.pose_at(smoke_t)
        vals = np.array([extinction_at(smoke, p[0], p[1], t) for p, t in zip(poses, smoke_t, strict=True)])
        for e in effects:
            vals = e.smoke_sensor(vals, 1.0 / sensors.smoke_rate_hz, rngs[e.NAME])
    else:
        smoke_t, vals = np.zeros(0), np.zeros(0)

    def ns(t: NDArray[np.float64]) -> NDArray[np.int64]:
        return t0_ns + np.round(t * NS).astype(np.int64)

    return SimLog(
        world=world, geometry=geom, scans=scans, odom_stamps=ns(odom_t), odom_poses=odom, odom_twist=twist,
        gt_stamps=ns(gt_t), gt_poses=motion.pose_at(gt_t), sonar_stamps=ns(sonar_t), sonar_points=sonar_pts,
        smoke_stamps=ns(smoke_t), smoke_values=vals, mount=mount, truth=truth, config=config,
        meta={"duration_s": motion.duration, "path_length_m": float(np.abs(motion.v[:-1] * dt).sum())},
    )


def _integrate(t: NDArray[np.float64], ds: NDArray[np.float64], dth: NDArray[np.float64]) -> Motion:
    """Odometry poses (from the identity) by exact arcs of the given per-step increments."""
    th0 = np.concatenate(([0.0], np.cumsum(dth)))
    half = dth / 2.0
    sinc = np.where(np.abs(half) > 1e-12, np.sin(half) / np.where(np.abs(half) > 1e-12, half, 1.0), 1.0)
    chord = ds * sinc
    mid = th0[:-1] + half
    x = np.concatenate(([0.0], np.cumsum(chord * np.cos(mid))))
    y = np.concatenate(([0.0], np.cumsum(chord * np.sin(mid))))
    poses = np.column_stack((x, y, (th0 + np.pi) % (2 * np.pi) - np.pi))
    step = np.diff(t)
    return Motion(t, poses, np.append(ds / step, 0.0), np.append(dth / step, 0.0))


def _noisy_chain(odom: NDArray[np.float64], effects: tuple[Effect, ...], rngs: dict[str, np.random.Generator]
                 ) -> NDArray[np.float64]:
    """Apply the random odometry model to each published increment and chain the results.

    The increment itself is decomposed exactly (rot1, trans, rot2; driving backwards keeps rot1 small), but the
    noise is that of the wheels: the model of Thrun et al. (2005, Table 5.6) sees a differential drive's arc,
    rot1 = rot2 = half the turn. A path with lateral motion (a twin replaying a scan-matched estimate, whose
    poses jitter sideways by millimetres) would otherwise give a near-still increment a bearing anywhere in
    (-pi/2, pi/2], and a1 rot1^2 a heading noise of tenths of a radian per increment that no odometer has
    (AMCL avoids the same by zeroing rot1 below 1 cm of travel)."""
    d = se2_between(odom[:-1], odom[1:])
    trans = np.hypot(d[:, 0], d[:, 1])
    rot1 = np.where(trans > 1e-9, np.arctan2(d[:, 1], d[:, 0]), 0.0)
    backwards = np.abs(rot1) > np.pi / 2  # driving backwards: keep rot1 small
    rot1 = np.where(backwards, (rot1 + np.pi + np.pi) % (2 * np.pi) - np.pi, rot1)
    trans = np.where(backwards, -trans, trans)
    rot2 = (d[:, 2] - rot1 + np.pi) % (2 * np.pi) - np.pi
    half = d[:, 2] / 2.0  # the arc's: what the wheels turned, however the path moved sideways
    n1, nt, n2 = half, trans, half.copy()
    for e in effects:
        n1, nt, n2 = e.odometry_noise(n1, nt, n2, rngs[e.NAME])
    rot1, trans, rot2 = rot1 + (n1 - half), nt, rot2 + (n2 - half)
    out = np.empty_like(odom)
    out[0] = odom[0]
    for i in range(d.shape[0]):
        th = out[i, 2] + rot1[i]
        out[i + 1, 0] = out[i, 0] + trans[i] * np.cos(th)
        out[i + 1, 1] = out[i, 1] + trans[i] * np.sin(th)
        out[i + 1, 2] = (th + rot2[i] + np.pi) % (2 * np.pi) - np.pi
    return out


def _sonar_reading(world: World | GridWorld, base: NDArray[np.float64], sensors: RobotSensors, effects: tuple[Effect, ...],
                   rngs: dict[str, np.random.Generator]) -> NDArray[np.float64]:
    sp = sensors.sonar
    assert sp is not None
    ring = sp.ring
    crit = world.critical_angle
    n = sp.rays_per_cone
    offsets = np.linspace(-ring.beam_width / 2, ring.beam_width / 2, n)
    tr = np.array([t.as_array() for t in ring.transducers])
    world_tr = se2_compose(np.broadcast_to(base, tr.shape), tr)
    ang = (world_tr[:, 2:3] + offsets[None, :]).ravel()
    orig = np.repeat(world_tr[:, :2], n, axis=0)
    d, idx, _, _ = world.cast(orig, ang, 1e4)  # the sonar sees glass
    cosi = world.cos_incidence(ang, idx)
    inc = np.arccos(np.clip(cosi, 0.0, 1.0))
    echo = (idx >= 0) & (inc <= crit[np.maximum(idx, 0)]) & (d < ring.max_range)
    dd = np.where(echo, d, np.inf).reshape(-1, n)
    ranges = np.minimum(dd.min(axis=1), ring.max_range)
    # the central ray's bounce path, for multipath
    centre = n // 2
    alt = np.full(ranges.shape, np.inf)
    for i in range(tr.shape[0]):
        j = i * n + centre
        if idx[j] < 0 or echo[j]:
            continue
        nx, ny = world.normals(idx[j:j + 1])[0]
        dx, dy = np.cos(ang[j]), np.sin(ang[j])
        dot = dx * nx + dy * ny
        rx, ry = dx - 2 * dot * nx, dy - 2 * dot * ny
        hit = orig[j] + d[j] * np.array([dx, dy])
        back = np.array([np.arctan2(ry, rx)])
        d2, i2, _, _ = world.cast(hit[None, :] + 1e-6 * np.array([[rx, ry]]), back, 1e4)
        if i2[0] >= 0:
            c2 = world.cos_incidence(back, i2)[0]
            if np.arccos(min(c2, 1.0)) <= crit[i2[0]]:
                alt[i] = d[j] + d2[0]
    state = SonarState(ranges=ranges, alternatives=alt, max_range=ring.max_range)
    for e in effects:
        e.sonar(state, rngs[e.NAME])
    r = np.minimum(state.ranges, ring.max_range)
    yaw = tr[:, 2]
    return np.column_stack((tr[:, 0] + r * np.cos(yaw), tr[:, 1] + r * np.sin(yaw)))


def simulate_trial(world_name: str, trial: str | None = None, effects: tuple[Effect, ...] | list[str] = (),
                   seed: int = 0, sensors: RobotSensors = RobotSensors(), drive_params: DriveParams = DriveParams(),
                   trial_effects: bool = True) -> SimLog:
    """Simulate one of the study's trials; the trial's own effects (smoke) are added unless told not to."""
    sc = scenario(world_name)
    tr = sc.trial(trial)
    eff = [parse_effect(e) if isinstance(e, str) else e for e in effects]
    if trial_effects:
        names = {e.NAME for e in eff}
        eff += [parse_effect(n) for n in tr.default_effects if n.partition(":")[0] not in names]
    motion = drive(tr.start, tr.waypoints, drive_params)
    log = simulate(sc.world, motion, tr.smoke, SimConfig(sensors, tuple(eff), seed))
    log.meta.update(world=world_name, trial=tr.name, trial_description=tr.description)
    return log


def write_simulation(log: SimLog, out: str | Path, fmt: str = "ros1") -> dict[str, Path]:
    """Write OUT.bag, OUT_map.{yaml,pgm}, OUT_truth.tum and OUT_manifest.json; returns their paths."""
    out = Path(out)
    stem = out.with_suffix("") if out.suffix == ".bag" else out
    bag = out if out.suffix == ".bag" or fmt == "ros2" else out.with_suffix(".bag")
    w = BagWriter(bag, fmt, compression="lz4")
    t0 = int(log.odom_stamps[0]) if log.odom_stamps.size else START_NS
    w.tf_static(t0, w.topics.base_frame, log.geometry.frame_id, log.mount)
    if log.config.sensors.sonar is not None:  # the transducer mounts, as sonar_0 ... sonar_7
        for k, tr in enumerate(log.config.sensors.sonar.ring.transducers):
            w.tf_static(t0, w.topics.base_frame, f"sonar_{k}", tr)
    for s in log.scans:
        w.scan(s)
    for t, p, tw in zip(log.odom_stamps.tolist(), log.odom_poses, log.odom_twist, strict=True):
        w.odometry(t, Pose2D.from_array(p), float(tw[0]), float(tw[1]))
    for t, p in zip(log.gt_stamps.tolist(), log.gt_poses, strict=True):
        w.ground_truth(t, Pose2D.from_array(p))
    for t, pts in zip(log.sonar_stamps.tolist(), log.sonar_points, strict=True):
        w.sonar(t, pts)
    for t, v in zip(log.smoke_stamps.tolist(), log.smoke_values.tolist(), strict=True):
        w.smoke(t, v)
    w.close()
    map_yaml = log.world.ground_truth_map().save(Path(f"{stem}_map.yaml"))
    tum = log.truth.to_tum(Path(f"{stem}_truth.tum"))
    manifest = write_manifest(Path(f"{stem}_manifest.json"), {
        "kind": "simulated-log",
        "world": log.world.name,
        "trial": log.meta.get("trial"),
        "seed": log.config.seed,
        "effects": [{"name": e.NAME, "params": e.resolved()} for e in log.config.effects],
        "sensors": _describe(log.config.sensors),
        "scans": len(log.scans),
        "duration_s": log.meta.get("duration_s"),
        "path_length_m": log.meta.get("path_length_m"),
        "files": {"bag": bag.name, "map": map_yaml.name, "truth": tum.name},
        "bag_sha256": sha256_file(bag),
    })
    return {"bag": bag, "map": map_yaml, "truth": tum, "manifest": manifest}


def _describe(obj: Any) -> Any:
    from dataclasses import fields, is_dataclass

    if is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: _describe(getattr(obj, f.name)) for f in fields(obj)}
    if isinstance(obj, tuple):
        return [_describe(v) for v in obj]
    return obj


def to_log(sim: SimLog, first_scans: int | None = None) -> Log:
    """The simulated run as an in-memory :class:`~smokenav.core.log.Log` (no bag written), optionally
    cut to its first scans; the same frames a bag of it would give."""
    from smokenav.core.log import ArrayScanSource, Log
    from smokenav.core.tracks import PoseTrack, ScalarTrack, SonarTrack

    scans = sim.scans if first_scans is None else sim.scans[:first_scans]
    ring = sim.config.sensors.sonar.ring if sim.config.sensors.sonar is not None else None
    sonar = SonarTrack(sim.sonar_stamps, sim.sonar_points, ring) if ring is not None and sim.sonar_stamps.size \
        else None
    smoke = ScalarTrack(sim.smoke_stamps, sim.smoke_values) if sim.smoke_stamps.size else None
    return Log(ArrayScanSource(tuple(scans)), format="simulated",
               odometry=PoseTrack(sim.odom_stamps, sim.odom_poses), odometry_source="/odom",
               ground_truth=PoseTrack(sim.gt_stamps, sim.gt_poses, "map"), sonar=sonar, smoke=smoke,
               laser_mount=sim.mount, laser_mount_source="/tf_static")
