"""Where the log and its twin diverge: every stage's statistics, in causal order.

Timing comes first: a lag between scan and odometry stamps puts every scan where the robot was a moment
earlier, which would otherwise show as laser noise and environment clutter. When the lag is significant the
twin is rebuilt along the path shifted by it, and the laser and environment are measured on that
compensated twin (the report says so). Likewise a significant mount error (fitted with the laser
statistics) is compensated before the environment is measured, so that a mis-mounted laser is not reported as
a changed world. Odometry is measured against the reference path, which is not
built from the scans' stamps.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray
from smokenav.datasets.sim.effects import Effect
from smokenav.datasets.sim.gridworld import GridWorld
from smokenav.datasets.sim.simulate import SimLog, to_log
from smokenav.datasets.sim.world import World

from smokenav.core.geometry import Pose2D, se2_compose
from smokenav.core.grid import OccupancyGrid
from smokenav.core.log import Log
from smokenav.core.tracks import PoseTrack
from smokenav.core.trajectory import Trajectory2D

from .compare import Statistic
from .environment import Heatmap, environment_statistics, hot_beams, phantom_beams
from .laser import LaserDetail, laser_statistics, robust_fit
from .odometry import OdometryDetail, odometry_statistics
from .pairing import Pair, pair
from .timing import TimingDetail, timing_statistics
from .twin import TwinCoverage, build_twin

REFINE_MAX_M = 0.3
REFINE_MAX_RAD = 0.1
MOUNT_LEVER_M = 2.0  # a yaw error is compensated when it moves a point this far by more than the fidelity
STAMP_STATISTICS = frozenset({"scan stamp jitter", "bunched scans", "dropped scans"})
STAGES = ("odometry", "timing", "laser", "environment")
Progress = Callable[[str], None]


@dataclass(frozen=True, eq=False)
class Where:
    statistics: tuple[Statistic, ...]
    twin: SimLog
    coverage: TwinCoverage
    pair: Pair
    lag_compensated_s: float  # the lag the laser and environment statistics were measured after (0: none)
    mount_compensated: Pose2D | None  # the mount the environment statistics were measured with (None: the log's)
    laser: LaserDetail
    odometry: OdometryDetail | None
    timing: TimingDetail
    heatmap: Heatmap
    refinement: tuple[float, float] | None = None  # RMS of the per-scan pose corrections (m, rad), if refined

    def stage_scores(self) -> list[tuple[str, float, bool]]:
        """(stage, score, significant), most discrepant first; a stage's score is its largest statistic's."""
        out = []
        for st in STAGES:
            ss = [s for s in self.statistics if s.stage == st]
            if ss:
                out.append((st, max(s.score for s in ss), any(s.significant for s in ss)))
        return sorted(out, key=lambda t: (-t[1], STAGES.index(t[0])))


def shifted(path: Trajectory2D, lag_s: float) -> Trajectory2D:
    """The path as scans stamped ``lag_s`` late see it: the pose at stamp t is the path's at t - lag."""
    return Trajectory2D(path.stamps_ns + round(lag_s * 1e9), path.poses, path.frame_id)


# an effected twin's statistics, measured as the log's were (without ground truth: the odometry against the
# estimating mapper's path on that twin); given the effected twin and its statistics as :func:`where` measured them
Restate = Callable[[SimLog, Where], Where]


def odometry_against(log: Log, twin: SimLog, twin_reference: Trajectory2D | None, seed: int,
                     twin_log: Log | None = None, lag_s: float = 0.0, reference: Trajectory2D | None = None
                     ) -> tuple[list[Statistic], OdometryDetail | None]:
    """Odometry of the log against the reference path, and of the twin against ``twin_reference``: the twin's
    true path (None) when the reference is a truth, or the estimating mapper's path on the twin when the
    reference is itself an estimate, so that both carry the same mapper's errors. Segment increments do not
    depend on the frame, so the paths need no alignment.

    ``lag_s`` is how late the reference's clock runs behind the odometry's: a path estimated from the scans is
    on the scan clock, so with scans stamped ``lag_s`` late its pose at stamp t is the odometry's at t - lag_s,
    and the log's odometry is read there. Uncompensated, the lag reads as odometry noise (the odometry leads
    the path by the distance and turn of lag_s, which vary with the speed) that no odometry effect is.

    ``reference`` is the log's reference path when it is not the path the twin was built along (None): an
    effected twin, measured as the log was, is compared with the estimating mapper's path on it."""
    if lag_s != 0.0 and log.odometry is not None:
        odo_r, ok_r, _ = log.odometry.interpolate(
            log.scan_stamps_ns - round(lag_s * 1e9),
            max_extrapolation_ns=int(log.options.max_odom_extrapolation_s * 1e9))
    else:
        odo_r, ok_r, _ = log.odometry_at_scans()
    tlog = twin_log if twin_log is not None else to_log(twin)
    odo_t, ok_t, _ = tlog.odometry_at_scans()
    stamps = np.array([s.stamp_ns for s in twin.scans], dtype=np.int64)
    ref = twin.truth.poses
    ok_ref = np.ones(stamps.size, dtype=bool)
    if reference is not None:
        ref, ok_ref, _ = PoseTrack(reference.stamps_ns, reference.poses, "map").interpolate(stamps)
    ref_t = twin.truth.poses
    if twin_reference is not None:
        ref_t, ok_t_ref, _ = PoseTrack(twin_reference.stamps_ns, twin_reference.poses, "map").interpolate(stamps)
        ok_ref = ok_ref & ok_t_ref
    # the log's odometry at the twin's scans (the twin covers a subset of the log's scans)
    idx = np.searchsorted(log.scan_stamps_ns, stamps)
    return odometry_statistics(ref, odo_r[idx], ref_t, odo_t, ok_r[idx] & ok_t & ok_ref, seed)


def where(log: Log, world: World | GridWorld, path: Trajectory2D, seed: int = 0,
          progress: Progress | None = None, calibrate: bool = True, refine: bool = False,
          effects: tuple[Effect, ...] = ()) -> Where:
    """Every stage's statistics of ``log`` against its twin through ``world`` along ``path``.

    With a grid world (and ``calibrate``), each statistic's ``spread`` is what the grid's own discretisation
    can make of it: the same statistics between the twin and a twin through the map moved by half a cell
    (where in its cell a wall is, a map cannot say).

    With ``refine`` (for an estimated path, whose scans sit a few centimetres off), each scan's pose is
    refined against its twin (ICP of the log's scan onto the twin's, environment beams left out) before
    the laser and environment are measured, after the mount has been fitted from the unrefined poses."""
    say = progress or (lambda _s: None)
    result = _where(log, world, path, seed, say, refine, effects)
    if calibrate and isinstance(world, GridWorld):
        say("twin (half a cell over)")
        g = world.grid
        h = world.resolution / 2
        moved = GridWorld(f"{world.name}-half-cell", OccupancyGrid(g.prob, g.resolution,
                                                                  Pose2D(g.origin.x + h, g.origin.y + h, 0.0)),
                          world.material)
        null_sim, _ = build_twin(log, moved, path, effects, seed=seed)
        null = _where(to_log(null_sim), world, path, seed, lambda _s: None, refine, effects)
        # statistics of the stamps alone do not involve the world (the null log replays the log's stamps)
        other = {(s.stage, s.name): s.difference for s in null.statistics if s.name not in STAMP_STATISTICS}
        stats = tuple(replace(s, spread=math.hypot(s.spread, abs(other[(s.stage, s.name)])))
                      if math.isfinite(other.get((s.stage, s.name), math.nan)) else s for s in result.statistics)
        result = replace(result, statistics=stats)
    return result


def refine_poses(p: Pair, exclude: NDArray[np.bool_], mount: Pose2D) -> tuple[Trajectory2D, float, float]:
    """Base poses at ``p``'s scans with each laser pose corrected by ICP of the log's scan onto the twin's
    (corrections over :data:`REFINE_MAX_M` or :data:`REFINE_MAX_RAD` are taken for failures and not applied),
    and the RMS of the corrections applied (m, rad)."""
    from .timing import icp, scan_points

    laser = p.laser_poses.copy()
    applied = []
    for k in range(p.scans):
        a = scan_points(p.twin[k], p.angles, p.range_max)
        b = scan_points(np.where(exclude[k], np.nan, p.real[k]).astype(np.float32), p.angles, p.range_max)
        d = icp(a, b, 0.2)
        if d is None or math.hypot(d[0], d[1]) > REFINE_MAX_M or abs(d[2]) > REFINE_MAX_RAD:
            continue
        laser[k] = se2_compose(laser[k], np.array(d))
        applied.append(d)
    base = se2_compose(laser, np.broadcast_to(mount.inverse().as_array(), laser.shape))
    c = np.array(applied) if applied else np.zeros((1, 3))
    return (Trajectory2D(p.stamps_ns, base, "map"), float(np.sqrt(np.mean(c[:, 0] ** 2 + c[:, 1] ** 2))),
            float(np.sqrt(np.mean(c[:, 2] ** 2))))


def _where(log: Log, world: World | GridWorld, path: Trajectory2D, seed: int, say: Progress,
           refine: bool = False, effects: tuple[Effect, ...] = ()) -> Where:
    say("twin")
    twin, cov = build_twin(log, world, path, effects, seed=seed)
    p = pair(log, twin, world, path)
    tlog = to_log(twin)
    say("timing")
    t_stats, t_detail = timing_statistics(p.stamps_ns, p.real, p.twin, p.angles, p.range_max, log.odometry,
                                          tlog.odometry, seed)
    lag = next((s for s in t_stats if s.name == "scan-odometry lag"), None)
    comp = 0.0
    lp = p
    if lag is not None and lag.significant and math.isfinite(lag.difference):
        comp = lag.difference
        say("twin (lag-compensated)")
        ctwin, _ = build_twin(log, world, shifted(path, comp), effects, seed=seed)
        lp = pair(log, ctwin, world, shifted(path, comp))
    say("laser")
    # a mis-mounted laser disturbs every beam: fit it robustly first and compensate, so that its far
    # residuals are not taken for the environment
    dx, dy, dyaw = (float(v) for v in robust_fit(lp)[2:5])
    fid = lp.fidelity
    mount_fix = None
    prior = (0.0, 0.0, 0.0)
    if math.hypot(dx, dy) > fid.range_m or abs(dyaw) * MOUNT_LEVER_M > fid.range_m:
        mount_fix = log.laser_mount.compose(Pose2D(dx, dy, dyaw))
        prior = (dx, dy, dyaw)
        say("twin (mount-compensated)")
        cpath = shifted(path, comp)
        mtwin, _ = build_twin(log, world, cpath, effects, seed=seed, mount=mount_fix)
        lp = pair(log, mtwin, world, cpath)
    hot = hot_beams(lp)
    refinement = None
    if refine:
        say("twin (scan poses refined)")
        rpath, rms_m, rms_rad = refine_poses(lp, hot | phantom_beams(lp), mount_fix or log.laser_mount)
        rtwin, _ = build_twin(log, world, rpath, effects, seed=seed, mount=mount_fix)
        lp = pair(log, rtwin, world, rpath)
        hot = hot_beams(lp)
        refinement = (rms_m, rms_rad)
    # what the environment did is not the laser's: hotspots, and returns where the map has nothing
    l_stats, l_detail = laser_statistics(lp, seed, hot | phantom_beams(lp), prior)
    say("environment")
    e_stats, heat = environment_statistics(lp, seed, hot)
    say("odometry")
    o_stats, o_detail = odometry_against(log, twin, None, seed, tlog)
    stats = tuple(o_stats + t_stats + l_stats + e_stats)
    return Where(stats, twin, cov, p, comp, mount_fix, l_detail, o_detail, t_detail, heat, refinement)
