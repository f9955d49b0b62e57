"""Without ground truth, a laser mounted elsewhere than the log says shows as the estimated path's hand-eye
offset against the odometry; the path is corrected by it, and the offset names the mount error."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from smokenav.diagnose.handeye import NAMES, hand_eye
from smokenav.diagnose.which import _hand_eye_mount

from smokenav.core.geometry import Pose2D, se2_compose


def _drive(seed: int, n: int = 1500) -> np.ndarray:
    """A differential-drive base path: 150 s at 10 Hz, 0.3-0.5 m/s, smooth turns both ways."""
    rng = np.random.default_rng(seed)
    v = 0.3 + 0.2 * rng.random(n)
    w = np.convolve(rng.normal(0.0, 0.6, n), np.ones(20) / 20, "same")
    b = np.zeros((n, 3))
    for k in range(1, n):
        th = b[k - 1, 2]
        b[k] = b[k - 1] + [0.1 * v[k] * np.cos(th), 0.1 * v[k] * np.sin(th), 0.1 * w[k]]
    return b


def _noisy(p: np.ndarray, seed: int) -> np.ndarray:
    return p + np.random.default_rng(seed).normal(0.0, 0.005, p.shape) * [1.0, 1.0, 0.2]  # a mapper's 5 mm


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_estimates_frame_offset_is_found_and_taken_out(seed: int) -> None:
    base = _drive(seed)
    x = np.array([0.03, -0.01, 0.02])
    est = _noisy(se2_compose(base, np.broadcast_to(x, base.shape)), seed + 10)  # base frame at X on the true one
    wheels = base * [1.01, 1.01, 1.0]  # a 1 % wheel scale does not pass for an offset
    he = hand_eye(est, wheels, np.ones(len(base), bool), 0)
    assert he is not None and he.significant
    for s, want in zip(he.statistics, x, strict=True):
        assert s.ci_low - 0.003 <= want <= s.ci_high + 0.003, (s.name, s.real, s.ci_low, s.ci_high)
    fixed = he.corrected(est)
    # increments of the corrected path are the base's again (to the estimate's noise)
    assert np.abs(hand_eye(fixed, base, np.ones(len(base), bool), 0).offset.as_array()).max() < 0.004
    assert float(np.median(np.hypot(*(fixed[:, :2] - base[:, :2]).T))) < 0.01 < \
        float(np.median(np.hypot(*(est[:, :2] - base[:, :2]).T)))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_an_estimate_in_the_bases_frame_shows_no_offset(seed: int) -> None:
    base = _drive(seed)
    he = hand_eye(_noisy(base, seed + 10), base * [1.01, 1.01, 1.0], np.ones(len(base), bool), 0)
    assert he is not None and not he.significant
    assert [s.name for s in he.statistics] == list(NAMES) and all(s.twin == 0.0 for s in he.statistics)


def test_too_short_a_path_gives_no_fit() -> None:
    base = _drive(0, n=60)
    assert hand_eye(base, base, np.ones(len(base), bool), 0) is None


def test_the_candidate_is_the_mount_error_behind_the_offset() -> None:
    m0 = Pose2D(0.13, 0.0, 0.0)
    delta = Pose2D(-0.029, -0.011, 0.018)  # stop 35's blind mount-offset case
    x = m0.compose(delta).compose(m0.inverse())  # where the estimate's base frame sits
    base = _drive(4)
    he = hand_eye(se2_compose(base, np.broadcast_to(x.as_array(), base.shape)), base, np.ones(len(base), bool), 0)
    assert he is not None
    c = _hand_eye_mount(SimpleNamespace(twin=SimpleNamespace(mount=m0)), list(he.statistics))  # type: ignore[arg-type]
    assert c.name == "mount-offset" and c.source == NAMES
    # the lever arm of m0 under the yaw error is 2.3 mm in y: taking X for δ would miss it
    assert c.params["x"] == pytest.approx(delta.x, abs=5e-4) and c.params["y"] == pytest.approx(delta.y, abs=5e-4)
    assert c.params["yaw"] == pytest.approx(delta.theta, abs=5e-4)
    for k in ("x", "y", "yaw"):
        assert c.ci[k][0] <= c.params[k] <= c.ci[k][1]


def test_a_route_that_hardly_turns_leaves_the_lever_arm_out_and_keeps_the_crab_angle() -> None:
    rng = np.random.default_rng(5)
    n = 1500
    base = np.zeros((n, 3))
    for k in range(1, n):  # a corridor: straight at 0.4 m/s, the heading wandering by milliradians
        th = base[k - 1, 2]
        base[k] = base[k - 1] + [0.04 * np.cos(th), 0.04 * np.sin(th), rng.normal(0.0, 0.002)]
    x = np.array([0.03, -0.01, 0.02])
    est = _noisy(se2_compose(base, np.broadcast_to(x, base.shape)), 6)
    he = hand_eye(est, base, np.ones(n, bool), 0)
    assert he is not None and [s.name for s in he.statistics] == ["hand-eye yaw offset"]
    assert he.offset.x == 0.0 and he.offset.y == 0.0 and he.offset.theta == pytest.approx(0.02, abs=0.002)


def test_on_a_simulated_log_the_estimate_of_a_mis_mounted_laser_is_put_back_on_the_base() -> None:
    """The diagnosis's step on a simulated log: the path a mapper would estimate with the published mount
    (the laser's true poses taken back by it) is corrected onto the base by the odometry the simulator's wheels
    gave; a correctly mounted one is left as it is."""
    from dataclasses import replace

    from smokenav.datasets.sim.effects import parse_effect
    from smokenav.datasets.sim.robot import DriveParams, drive
    from smokenav.datasets.sim.sensors import LASER_MODELS, RobotSensors
    from smokenav.datasets.sim.simulate import SimConfig, simulate, to_log
    from smokenav.datasets.sim.worlds import scenario
    from smokenav.diagnose.diagnosis import _without_hand_eye

    from smokenav.core.trajectory import Trajectory2D

    sc = scenario("gen-office-3")
    tr = sc.trial("tour")
    sensors = replace(RobotSensors(sonar=None), laser=LASER_MODELS["urg-240"])
    mount = parse_effect("mount-offset:x=0.02,y=-0.015,yaw=0.02")
    sim = simulate(sc.world, drive(tr.start, tr.waypoints, DriveParams(max_duration_s=90.0)), (),
                   SimConfig(sensors, (mount,), 1))
    log = to_log(sim)
    m0 = log.laser_mount
    laser = se2_compose(sim.truth.poses, np.broadcast_to(mount.actual_mount(m0).as_array(), sim.truth.poses.shape))
    seen = Trajectory2D(sim.truth.stamps_ns, se2_compose(laser, np.broadcast_to(m0.inverse().as_array(), laser.shape)))
    fixed, he = _without_hand_eye(log, seen, 0)
    assert he is not None and he.significant and fixed is not seen
    off = np.hypot(*(seen.poses[:, :2] - sim.truth.poses[:, :2]).T)
    back = np.hypot(*(fixed.poses[:, :2] - sim.truth.poses[:, :2]).T)
    assert np.median(back) < 0.25 * np.median(off)
    same, he2 = _without_hand_eye(log, sim.truth, 0)
    assert he2 is not None and not he2.significant and same is sim.truth
