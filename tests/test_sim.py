"""Simulator physics: the ideal mode is exact, and each effect changes the statistic it claims, and only that."""

from __future__ import annotations

import math

import numpy as np
import pytest
from synth import raycast_room

from smokenav.core.geometry import Pose2D, se2_between, se2_compose, wrap_angles
from smokenav.datasets import open_log
from smokenav.datasets.sim.effects import parse_effect
from smokenav.datasets.sim.raycast import cast_rays, cos_incidence
from smokenav.datasets.sim.robot import Motion, _advance, drive
from smokenav.datasets.sim.sensors import RobotSensors
from smokenav.datasets.sim.simulate import START_NS, SimConfig, simulate, simulate_trial, write_simulation
from smokenav.datasets.sim.world import SmokeZone, WorldBuilder

ROOM = (-5.0, 5.0, -4.0, 4.0)


def room_world(glass_north: bool = False):
    b = WorldBuilder("room")
    xmin, xmax, ymin, ymax = ROOM
    b.wall(xmin, ymin, xmax, ymin).wall(xmax, ymin, xmax, ymax).wall(xmin, ymax, xmin, ymin)
    if glass_north:
        b.wall(xmax, 2.0, xmin, 2.0, "glass")
    b.wall(xmax, ymax, xmin, ymax)
    b.free(xmin, ymin, xmax, ymax)
    return b.build(resolution=0.02)


def const_motion(v: float, w: float, duration: float, start: Pose2D = Pose2D(), rate: float = 100.0) -> Motion:
    t = np.arange(int(duration * rate) + 1) / rate
    p = np.empty((t.size, 3))
    p[0] = start.as_array()
    for k in range(1, t.size):
        p[k] = _advance(p[k - 1], np.float64(v), np.float64(w), np.float64(1 / rate))
    return Motion(t, p, np.full(t.size, v), np.full(t.size, w))


def sim(world, motion, effects=(), seed=0, smoke=(), sensors=RobotSensors()):
    return simulate(world, motion, smoke, SimConfig(sensors, tuple(parse_effect(e) for e in effects), seed))


@pytest.fixture(scope="module")
def arena_ideal():
    return simulate_trial("mrl-arena", "1", seed=0)


def _grazes_a_corner(laser, a, r, segments, tol) -> bool:
    """Whether the beam passes within ``tol`` of a segment end before range ``r``: there the
    rasterised corner cell sticks out of the true geometry and the comparison is ill-defined."""
    ends = np.vstack((segments[:, :2], segments[:, 2:4])) - np.array([laser.x, laser.y])
    u = np.array([math.cos(a), math.sin(a)])
    t = np.clip(ends @ u, 0.0, r)
    d = np.hypot(*(ends - t[:, None] * u).T)
    return bool((d < tol).any())


def test_ideal_ranges_equal_the_distance_to_the_ground_truth_map(arena_ideal) -> None:
    log = arena_ideal
    grid = log.world.ground_truth_map()
    occ = grid.occupied()
    res = grid.resolution
    angles = log.geometry.angles()
    checked = 0
    for k in range(0, len(log.scans), 75):
        scan = log.scans[k]
        laser = Pose2D.from_array(log.truth.poses[k]).compose(log.mount)
        for i in range(0, log.geometry.beams, 31):
            r = float(scan.ranges[i])
            a = laser.theta + angles[i]
            steps = np.arange(0.0, 6.0, res / 4)
            xy = np.column_stack((laser.x + steps * np.cos(a), laser.y + steps * np.sin(a)))
            rc = grid.world_to_cell(xy)
            inside = (rc[:, 0] >= 0) & (rc[:, 0] < grid.height) & (rc[:, 1] >= 0) & (rc[:, 1] < grid.width)
            hit = np.flatnonzero(inside & occ[np.clip(rc[:, 0], 0, grid.height - 1), np.clip(rc[:, 1], 0, grid.width - 1)])
            if not hit.size:
                assert np.isposinf(r)
                continue
            d_map = steps[hit[0]]
            # a rasterised wall is within about a cell of the true line, measured along its normal
            _, idx, _, _ = cast_rays(np.array([laser.x, laser.y]), np.array([a]), log.world.segments)
            cos_i = float(cos_incidence(np.array([a]), idx, log.world.segments)[0])
            if cos_i < 0.2 or _grazes_a_corner(laser, a, max(r, d_map), log.world.segments, 1.5 * res):
                continue
            assert abs(r - d_map) * cos_i <= 1.5 * res, (k, i, r, d_map, cos_i)
            checked += 1
    assert checked > 100


def test_ideal_ranges_equal_the_analytic_ray_cast() -> None:
    w = room_world()
    log = sim(w, const_motion(0.3, 0.2, 5.0, Pose2D(0.5, -0.5, 0.3)))
    for k in (0, 20, 45):
        laser = Pose2D.from_array(log.truth.poses[k]).compose(log.mount)
        exact = raycast_room(laser, log.geometry.angles(), ROOM)
        r = log.scans[k].ranges.astype(np.float64)
        ok = exact < log.geometry.range_max
        np.testing.assert_allclose(r[ok], exact[ok], rtol=1e-6, atol=1e-6)
        assert np.isposinf(r[~ok]).all()


def test_ideal_odometry_equals_ground_truth(arena_ideal) -> None:
    log = arena_ideal
    assert np.array_equal(log.odom_stamps, log.gt_stamps)
    start = log.gt_poses[0]
    rel = se2_between(np.broadcast_to(start, log.gt_poses.shape), log.gt_poses)
    np.testing.assert_allclose(log.odom_poses[:, :2], rel[:, :2], atol=1e-6)
    np.testing.assert_allclose(wrap_angles(log.odom_poses[:, 2] - rel[:, 2]), 0.0, atol=1e-9)


def test_same_seed_same_bytes_and_the_bag_reads_back(tmp_path) -> None:
    eff = ("range-noise", "odom-random", "dropout")
    a = write_simulation(simulate_trial("glass-corridor", "2", eff, seed=7), tmp_path / "a.bag")
    b = write_simulation(simulate_trial("glass-corridor", "2", eff, seed=7), tmp_path / "b.bag")
    c = write_simulation(simulate_trial("glass-corridor", "2", eff, seed=8), tmp_path / "c.bag")
    assert a["bag"].read_bytes() == b["bag"].read_bytes()
    assert a["bag"].read_bytes() != c["bag"].read_bytes()
    log = open_log(a["bag"])
    assert len(log) > 500 and log.ground_truth is not None and log.sonar is not None
    assert log.laser_mount == Pose2D(0.13, 0.0, 0.0)


def _heading_from_scan(ranges: np.ndarray, angles: np.ndarray) -> float:
    """Orientation of axis-aligned walls in the laser frame (mod 90 degrees), from neighbouring points."""
    ok = np.isfinite(ranges)
    r = np.where(ok, ranges, 0.0)
    x, y = r * np.cos(angles), r * np.sin(angles)
    dx, dy = np.diff(x), np.diff(y)
    good = ok[1:] & ok[:-1] & (np.hypot(dx, dy) < 0.1)
    phi = np.arctan2(dy[good], dx[good])
    return float(np.angle(np.exp(4j * phi).mean()) / 4.0)


def _lag(log) -> float:
    """Lag (s) of the scan-derived turn rate behind the odometry turn rate, by least squares over shifts."""
    stamps = np.array([s.stamp_ns for s in log.scans], dtype=np.int64)
    ang = log.geometry.angles()
    alpha = np.unwrap(np.array([_heading_from_scan(s.ranges, ang) for s in log.scans]) * 4) / 4
    t = (stamps - START_NS) / 1e9
    scan_rate = -np.diff(alpha) / np.diff(t)
    tm = 0.5 * (t[1:] + t[:-1])
    ot = (log.odom_stamps - START_NS) / 1e9
    odom_th = np.unwrap(log.odom_poses[:, 2])
    shifts = np.arange(-0.15, 0.15, 0.0025)
    cost = []
    for sft in shifts:
        a = np.interp(tm - sft + 0.05, ot, odom_th) - np.interp(tm - sft - 0.05, ot, odom_th)
        cost.append(np.mean((scan_rate - a / 0.1) ** 2))
    return float(shifts[int(np.argmin(cost))])


def test_latency_shifts_the_scan_turn_rate_behind_odometry() -> None:
    w = room_world()
    wps = ((2.0, 1.0), (2.0, -2.0), (-2.0, -2.0), (-2.0, 2.0), (1.0, 2.0))
    motion = drive(Pose2D(0.0, 0.0, 0.0), wps)
    lag0 = _lag(sim(w, motion))
    lag5 = _lag(sim(w, motion, ["latency:s=0.05"]))
    assert abs(lag0) <= 0.01
    assert lag5 - lag0 == pytest.approx(0.05, abs=0.0101)


def test_wheel_diameter_error_makes_heading_drift_grow_with_distance() -> None:
    w = room_world()
    m = const_motion(0.3, 0.0, 20.0, Pose2D(-4.0, 0.0, 0.0))  # 6 m straight
    ideal = sim(w, m)
    bent = sim(w, m, ["odom-systematic:Ed=1.01,Eb=1.0"])
    err = wrap_angles(bent.odom_poses[:, 2] - ideal.odom_poses[:, 2])
    dist = np.abs(ideal.odom_poses[:, 0])
    per_m = (2.01 / 2) * (1 / 1.01 - 1) / (2 * 0.1905)
    np.testing.assert_allclose(err[10:], per_m * dist[10:], rtol=1e-3)
    assert abs(err[-1]) > 0.15
    # only the odometry changes
    for a, b in zip(ideal.scans, bent.scans, strict=True):
        np.testing.assert_array_equal(a.ranges, b.ranges)
    np.testing.assert_array_equal(ideal.gt_poses, bent.gt_poses)


def test_wheelbase_error_scales_rotation() -> None:
    w = room_world()
    m = const_motion(0.0, 0.5, 4 * math.pi, Pose2D(0, 0, 0))  # two full turns in place
    ideal = sim(w, m)
    bent = sim(w, m, ["odom-systematic:Ed=1.0,Eb=1.02"])
    turn_i = np.unwrap(ideal.odom_poses[:, 2])[-1]
    turn_b = np.unwrap(bent.odom_poses[:, 2])[-1]
    assert turn_b / turn_i == pytest.approx(1.02, rel=1e-6)


def test_odometry_noise_is_zero_mean_and_grows_with_distance() -> None:
    w = room_world()
    m = const_motion(0.3, 0.0, 10.0, Pose2D(-2.0, 0.0, 0.0))
    ends = []
    for seed in range(12):
        log = sim(w, m, ["odom-random:a1=0.0,a2=0.0,a3=0.01,a4=0.0"], seed=seed)
        ends.append(log.odom_poses[-1, 0])
    ends = np.array(ends)
    # translation variance a3 * trans^2 per 0.05 s step: sum over 200 steps of (0.1 * 0.015)^2
    expected_sd = math.sqrt(200 * 0.01 * 0.015**2)
    assert abs(ends.mean() - 3.0) < 4 * expected_sd / math.sqrt(12)
    assert 0.4 * expected_sd < ends.std() < 2.0 * expected_sd


def test_odometry_noise_is_the_wheels_not_the_paths_sideways_jitter() -> None:
    """A twin replays a scan-matched path, whose poses jitter sideways by millimetres; the odometry noise drawn
    on it must be what the model gives the wheels' arc. Drawn on the jittery increments' own bearing (a near-still
    increment pointing anywhere), a1 rot1^2 would make the heading noise hundreds of times the model's."""
    from smokenav.datasets.sim.effects import parse_effect
    from smokenav.datasets.sim.simulate import _noisy_chain

    n = 4000
    t = np.arange(n) * 0.05
    v, w = np.where((t // 5) % 2 == 0, 0.3, 0.0), np.where((t // 5) % 2 == 0, 0.1, 0.6)  # arcs, turns in place
    th = np.concatenate(([0.0], np.cumsum(w[:-1] * 0.05)))
    x = np.concatenate(([0.0], np.cumsum(v[:-1] * 0.05 * np.cos(th[:-1]))))
    y = np.concatenate(([0.0], np.cumsum(v[:-1] * 0.05 * np.sin(th[:-1]))))
    clean = np.column_stack((x, y, th))
    rng = np.random.default_rng(1)
    jitter = clean + np.column_stack((rng.normal(0, 0.003, (n, 2)), np.zeros(n)))
    eff = (parse_effect("odom-random"),)

    def heading_error_var(path: np.ndarray) -> float:
        errs = []
        for seed in range(8):
            noisy = _noisy_chain(path, eff, {"odom-random": np.random.default_rng(seed)})
            d_true = np.diff(np.unwrap(path[:, 2]))
            d_noisy = np.diff(np.unwrap(noisy[:, 2]))
            errs.append(d_noisy - d_true)
        return float(np.var(np.concatenate(errs)))

    # the model on the arc: per increment, a1 theta^2 / 2 + 2 a2 delta^2
    e = eff[0]
    step = np.hypot(*np.diff(clean[:, :2], axis=0).T)
    turn = np.diff(clean[:, 2])
    expected = float(np.mean(e.a1 * turn**2 / 2 + 2 * e.a2 * step**2))
    assert heading_error_var(clean) == pytest.approx(expected, rel=0.1)
    assert heading_error_var(jitter) == pytest.approx(expected, rel=0.1)


def _sonar_world(angle_deg: float):
    """A single long wall; the robot faces it with its forward transducers at the given incidence."""
    b = WorldBuilder("wall")
    a = math.radians(angle_deg)
    # wall through (1.5, 0) whose normal makes angle a with the robot's x axis
    d = np.array([-math.sin(a), math.cos(a)])
    p = np.array([1.5 * math.cos(a), 1.5 * math.sin(a)])
    b.wall(*(p - 20 * d), *(p + 20 * d))
    return b.build()


def test_sonar_gets_no_echo_beyond_the_critical_angle() -> None:
    m = const_motion(0.0, 0.0, 1.0, Pose2D(0.0, 0.0, 0.0))
    near = sim(_sonar_world(0.0), m)
    far = sim(_sonar_world(70.0), m)
    ring = RobotSensors().sonar.ring
    # transducers 3 and 4 point at +-10 degrees: head-on wall gives echoes, a 70-degree wall none
    pts_near = near.sonar_points[0]
    r_near = np.hypot(*(pts_near - ring.origins()).T)
    assert (r_near[3:5] < 1.6).all()
    pts_far = far.sonar_points[0]
    r_far = np.hypot(*(pts_far - ring.origins()).T)
    assert (r_far[3:6] >= ring.max_range - 1e-6).all()  # 60-80 degrees incidence: beyond the wall's 40
    assert r_far[2] < 1.7  # at 30 degrees the 40-degree incidence edge of its cone still echoes
    # while the laser still sees that wall
    assert np.isfinite(far.scans[0].ranges).sum() > 100


def test_smoke_makes_most_beams_return_early_and_follows_beer_lambert() -> None:
    w = room_world()
    m = const_motion(0.0, 0.0, 3.0, Pose2D(0.0, 0.0, 0.0))
    clear = sim(w, m)
    zone = (SmokeZone(-5, -4, 5, 4, extinction=3.0, t_on=0.0, rise_s=0.0),)
    dense = sim(w, m, ["smoke:p_return=1.0"], smoke=zone)
    r0 = np.concatenate([s.ranges for s in clear.scans]).astype(float)
    r1 = np.concatenate([s.ranges for s in dense.scans]).astype(float)
    hit = np.isfinite(r0)
    early = np.isfinite(r1) & (r1 < r0 - 0.05)
    assert early[hit].mean() > 0.9
    # survival to 0.5 m: exp(-3 * 0.5) = 0.223 of the beams that had a wall beyond it (range_min 0.02)
    far = hit & (r0 > 1.0)
    surv = (r1[far] > 0.5).mean()
    n = far.sum()
    assert abs(surv - math.exp(-1.5)) < 4 * math.sqrt(0.22 * 0.78 / n)
    # the sonar is immune
    np.testing.assert_array_equal(clear.sonar_points, dense.sonar_points)
    # light smoke barely matters
    light = sim(w, m, ["smoke"], smoke=(SmokeZone(-5, -4, 5, 4, extinction=0.005, rise_s=0.0),))
    r2 = np.concatenate([s.ranges for s in light.scans]).astype(float)
    assert (np.isfinite(r2) & (r2 < r0 - 0.05))[hit].mean() < 0.05


def test_smoke_sensor_step_response_has_the_set_time_constants() -> None:
    w = room_world()
    m = const_motion(0.0, 0.0, 300.0, Pose2D(0.0, 0.0, 0.0))
    zone = (SmokeZone(-1, -1, 1, 1, extinction=2.0, t_on=10.0, rise_s=0.0, t_off=100.0),)
    sensors = RobotSensors(sonar=None, smoke_rate_hz=10.0)
    ideal = sim(w, m, smoke=zone, sensors=sensors)
    lag = sim(w, m, ["smoke-sensor-lag:tau_up=4.0,tau_down=60.0"], smoke=zone, sensors=sensors)
    t = (lag.smoke_stamps - START_NS) / 1e9
    assert ideal.smoke_values[np.searchsorted(t, 10.05)] == pytest.approx(2.0)
    y = lag.smoke_values
    up = np.interp(2.0 * (1 - math.exp(-1)), y[(t >= 10) & (t < 100)], t[(t >= 10) & (t < 100)]) - 10.0
    assert up == pytest.approx(4.0, abs=0.15)
    fall = t >= 100
    down = np.interp(-2.0 * math.exp(-1) * y[fall][0] / 2.0, -y[fall], t[fall]) - 100.0
    assert down == pytest.approx(60.0, rel=0.02)


def test_range_noise_has_the_set_spread_and_nothing_else_changes() -> None:
    w = room_world()
    m = const_motion(0.2, 0.1, 10.0, Pose2D(0.0, 0.0, 0.0))
    ideal = sim(w, m)
    noisy = sim(w, m, ["range-noise:sigma0=0.01,sigma1=0.01"], seed=3)
    r0 = np.concatenate([s.ranges for s in ideal.scans]).astype(float)
    r1 = np.concatenate([s.ranges for s in noisy.scans]).astype(float)
    ok = np.isfinite(r0) & np.isfinite(r1)
    z = (r1[ok] - r0[ok]) / (0.01 + 0.01 * r0[ok])
    assert abs(z.mean()) < 0.02 and z.std() == pytest.approx(1.0, abs=0.02)
    np.testing.assert_array_equal(ideal.odom_poses, noisy.odom_poses)
    np.testing.assert_array_equal(ideal.sonar_points, noisy.sonar_points)


def test_mount_offset_moves_the_laser_but_not_tf_static() -> None:
    w = room_world()
    m = const_motion(0.0, 0.0, 1.0, Pose2D(0.5, 0.2, 0.1))
    log = sim(w, m, ["mount-offset:x=0.05,y=-0.02,yaw=0.03"])
    assert log.mount == Pose2D(0.13, 0.0, 0.0)
    actual = Pose2D(0.5, 0.2, 0.1).compose(Pose2D(0.13, 0, 0)).compose(Pose2D(0.05, -0.02, 0.03))
    exact = raycast_room(actual, log.geometry.angles(), ROOM)
    ok = exact < 5.6
    np.testing.assert_allclose(log.scans[0].ranges[ok], exact[ok], rtol=1e-6)


@pytest.mark.parametrize(("encoding", "convention"), [("above", "max-range"), ("zero", "zero"), ("max", "max-range")])
def test_no_return_encoding_is_what_the_reader_detects(tmp_path, encoding, convention) -> None:
    log = simulate_trial("1r5map", "1", [f"no-return:encoding={encoding}"], sensors=RobotSensors(sonar=None),
                         drive_params=__import__("smokenav.datasets.sim.robot", fromlist=["DriveParams"]).DriveParams(
                             max_duration_s=20.0))
    raw = np.concatenate([s.ranges for s in log.scans])
    assert not np.isinf(raw).any()
    p = write_simulation(log, tmp_path / "e.bag")
    read = open_log(p["bag"])
    assert read.no_return.convention == convention
    ideal = simulate_trial("1r5map", "1", sensors=RobotSensors(sonar=None),
                           drive_params=__import__("smokenav.datasets.sim.robot", fromlist=["DriveParams"]).DriveParams(
                               max_duration_s=20.0))
    f = next(iter(read))
    np.testing.assert_array_equal(np.isposinf(f.scan.ranges), np.isposinf(ideal.scans[0].ranges))


def test_motion_distortion_measures_each_beam_at_its_own_time() -> None:
    w = room_world()
    m = const_motion(0.0, 1.0, 2.0, Pose2D(0.3, 0.1, 0.0))
    log = sim(w, m, ["motion-distortion"])
    g = log.geometry
    k = 5
    t0 = 0.05 + k * 0.1
    ti = t0 + np.arange(g.beams) * g.time_increment
    base = m.pose_at(ti)
    laser = se2_compose(base, log.mount.as_array()[None])
    ang = laser[:, 2] + g.angles()
    d, *_ = cast_rays(laser[:, :2], ang, w.segments)
    ok = d < g.range_max
    np.testing.assert_allclose(log.scans[k].ranges[ok], d[ok], rtol=1e-6)
    # the sweep turns the robot by 1 rad/s x 67 ms: about 4 degrees between first and last beam
    assert math.degrees(base[-1, 2] - base[0, 2]) == pytest.approx(3.83, abs=0.05)
    ideal = sim(w, m)
    assert not np.allclose(ideal.scans[k].ranges, log.scans[k].ranges)


def test_glass_lets_the_laser_through_and_still_reflects_the_sonar() -> None:
    w = room_world(glass_north=True)
    m = const_motion(0.0, 0.0, 10.0, Pose2D(0.0, 0.0, math.pi / 2))
    ideal = sim(w, m)
    glass = sim(w, m, ["glass:p_pass=0.7"], seed=2)
    angles = ideal.geometry.angles()
    up = np.abs(angles) < 0.4  # beams that meet the pane at y = 2 first
    r0 = np.stack([s.ranges for s in ideal.scans])[:, up]
    r1 = np.stack([s.ranges for s in glass.scans])[:, up]
    assert (r0 < 2.2).all()  # the ideal laser sees the pane, as Stage does
    passed = r1 > 2.5
    assert passed.mean() == pytest.approx(0.7, abs=0.03)
    np.testing.assert_array_equal(ideal.sonar_points, glass.sonar_points)


def test_dropout_grows_at_grazing_incidence() -> None:
    w = room_world()
    m = const_motion(0.0, 0.0, 10.0, Pose2D(0.0, -3.9, 0.0))
    log = sim(w, m, ["dropout:p=0.01,grazing=1.2,p_grazing=0.9"], seed=1)
    ideal = sim(w, m)
    r0 = np.stack([s.ranges for s in ideal.scans])
    r1 = np.stack([s.ranges for s in log.scans])
    ang = ideal.geometry.angles()
    lost = np.isposinf(r1) & np.isfinite(r0)
    head_on = np.abs(ang + math.pi / 2) < 0.05  # straight down at the south wall, 0.1 m away
    grazing = (ang > -0.2) & (ang < -0.02) & np.isfinite(r0).all(axis=0)  # along it: 78-89 degrees incidence
    assert lost[:, head_on].mean() == pytest.approx(0.01, abs=0.01)
    assert lost[:, grazing].mean() > 0.3


def test_sonar_effects_touch_only_the_sonar() -> None:
    w = WorldBuilder("small").room(-1.5, -1.2, 1.5, 1.2).build()
    m = const_motion(0.05, 0.3, 20.0, Pose2D(-0.5, 0.0, 0.0))
    ideal = sim(w, m)
    for eff in ("sonar-crosstalk:p=0.5", "sonar-specular:p=0.5", "sonar-multipath:p=1.0"):
        log = sim(w, m, [eff], seed=4)
        assert not np.array_equal(log.sonar_points, ideal.sonar_points), eff
        for a, b in zip(ideal.scans, log.scans, strict=True):
            np.testing.assert_array_equal(a.ranges, b.ranges)


def test_every_world_and_trial_simulates(tmp_path) -> None:
    from smokenav.datasets.sim.robot import DriveParams
    from smokenav.datasets.sim.worlds import BUILDERS, scenario

    for name in BUILDERS:
        for trial in scenario(name).trials:
            log = simulate_trial(name, trial, drive_params=DriveParams(max_duration_s=15.0),
                                 sensors=RobotSensors(sonar=None))
            assert len(log.scans) >= 100, (name, trial)
            # the route stays inside the world: the laser always sees some wall
            assert all(np.isfinite(s.ranges).any() for s in log.scans)


@pytest.mark.parametrize("world", ["mrl-arena", "1r5map", "r32-arena", "glass-corridor"])
def test_every_route_keeps_a_robot_width_from_obstacles(world) -> None:
    """A P3-DX is 0.46 m wide: a route closer than 0.3 m to a wall would drive the laser into it."""
    from smokenav.datasets.sim.worlds import scenario

    sc = scenario(world)
    for name, tr in sc.trials.items():
        m = drive(tr.start, tr.waypoints)
        d = sc.world.clearance(m.poses[:, :2])
        i = int(np.argmin(d))
        assert d[i] >= 0.3, f"{world} trial {name} passes {d[i]:.3f} m from an obstacle at {m.poses[i, :2]}"


def test_clearance_is_the_distance_to_the_nearest_segment() -> None:
    from smokenav.datasets.sim.worlds import scenario

    w = scenario("mrl-arena").world
    d = w.clearance(np.array([[0.5, 1.8], [2.4, 1.5], [-1.0, 1.8]]))
    assert d[0] == pytest.approx(0.5)  # west wall at x = 0
    assert d[1] == pytest.approx(0.3)  # the partition ends at (2.4, 1.2)
    assert d[2] == pytest.approx(1.0)


def test_list_effects_prints_defaults_rounded_with_units(capsys) -> None:
    import re

    from smokenav.cli.main import main

    assert main(["simulate", "--list-effects"]) == 0
    out = capsys.readouterr().out
    values = re.findall(r"^    \w+ = (\S+)", out, flags=re.M)
    assert len(values) > 20
    for v in values:
        if re.fullmatch(r"[-+0-9.e]+", v):
            digits = re.sub(r"e.*$", "", v).replace("-", "").replace(".", "").lstrip("0")
            assert len(digits) <= 4, v  # 1.2217304763960306 was printed in full
    assert "grazing = 1.222 rad (70.0 deg)" in out
    assert not re.search(r"= \S+ 1  ", out)  # a ratio's unit "1" is not printed


def test_simulate_all_shows_its_progress_with_an_eta(tmp_path, capsys) -> None:
    from smokenav.cli.main import main
    from smokenav.datasets.sim.worlds import scenario

    n = len(scenario("mrl-arena").trials)
    assert n >= 2
    assert main(["simulate", "mrl-arena", "--all", "-o", str(tmp_path / "all")]) == 0
    out = capsys.readouterr().out
    assert f"[1/{n}] mrl-arena" in out and f"[{n}/{n}] mrl-arena" in out and "ETA" in out
    assert len(list((tmp_path / "all").glob("*.bag"))) == n
