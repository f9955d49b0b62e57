"""The odometry and a scan match fused by their covariances (:mod:`smokenav.algorithms.posefilter`), and
coreslam with it (``odometry_fusion``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from corridor import trial_runner
from hyp import examples
from hypothesis import given, settings
from hypothesis import strategies as st

from smokenav.algorithms.posefilter import LEARN_DISTANCE, PoseFilter, learn_noise, match_covariance
from smokenav.core.geometry import Pose2D


def _walls(segments: list[tuple[float, float, float, float]], n: int = 120) -> np.ndarray:
    """Points along line segments (x0, y0, x1, y1), segment after segment, as a scan gives them in beam order."""
    out = [np.column_stack((np.linspace(x0, x1, n), np.linspace(y0, y1, n))) for x0, y0, x1, y1 in segments]
    return np.concatenate(out)


# a corridor along x (walls at y = -1 and 1, the second in reverse, as a scan sweeps them) and a closed room
CORRIDOR = _walls([(-6.0, -1.0, 6.0, -1.0), (6.0, 1.0, -6.0, 1.0)])
ROOM = _walls([(-3.0, -2.0, 3.0, -2.0), (3.0, -2.0, 3.0, 2.0), (3.0, 2.0, -3.0, 2.0), (-3.0, 2.0, -3.0, -2.0)])


def test_a_match_in_a_corridor_is_unknown_along_it_and_precise_across() -> None:
    c = match_covariance(CORRIDOR, 0.05)
    assert c[0, 0] > 1e4 and c[1, 1] < 1e-3, np.diag(c)
    r = match_covariance(ROOM, 0.05)
    assert r[0, 0] < 1e-3 and r[1, 1] < 1e-3 and r[2, 2] < 1e-3, np.diag(r)
    # a grid matcher resolves no better than a cell, however many points it has
    assert min(r[0, 0], r[1, 1]) >= 0.05**2 / 12.0
    # the frame is the scan's: turned 90 degrees, the corridor is unknown along y
    turned = CORRIDOR[:, ::-1].copy()
    t = match_covariance(turned, 0.05)
    assert t[1, 1] > 1e4 and t[0, 0] < 1e-3


def _moved(f: PoseFilter, steps: int, step: float = 0.1) -> Pose2D:
    pose = Pose2D()
    for _ in range(steps):
        pose = f.predict(pose, Pose2D(step, 0.0, 0.0))
    return pose


def test_along_a_corridor_the_odometric_position_is_kept_and_across_it_the_match_is_taken() -> None:
    f = PoseFilter(0.05)
    predicted = _moved(f, 10)
    matched = Pose2D(predicted.x - 1.0, predicted.y + 0.05, 0.0)  # slid a metre back, 5 cm across
    out = f.update(predicted, matched, CORRIDOR)
    assert abs(out.x - predicted.x) < 0.01, out
    assert 0.04 < out.y - predicted.y <= 0.05, out
    # the same match in a room is taken in full where the odometry is the less precise (its prior, 5 % wheels)
    g = PoseFilter(0.05)
    predicted = _moved(g, 10)
    out = g.update(predicted, Pose2D(predicted.x - 0.05, predicted.y + 0.05, 0.0), ROOM)
    assert out.x - predicted.x < -0.04 and out.y - predicted.y > 0.04, out
    assert g.cov[0, 0] < 0.5 * (0.05**2 * 1.0), "the match made the pose more certain"


def test_good_wheels_learned_from_the_matches_damp_a_match_that_jumps() -> None:
    """Matches that agree with the odometry teach it is good (the learner's floors), after which a match 5 cm
    off the prediction moves the pose by less than half of it: the matcher's own error is damped, not taken."""
    f = PoseFilter(0.05)
    pose, odo = Pose2D(), Pose2D()
    f.learn(pose, odo)
    for _ in range(40):
        for _ in range(5):
            pose = f.predict(pose, Pose2D(0.1, 0.0, 0.0))
            pose = f.update(pose, pose, ROOM)
        odo = odo.compose(Pose2D(0.5, 0.0, 0.0))
        f.learn(pose, odo)
    assert f.noise is not None and f.noise.samples >= 10
    assert max(f.noise.t_per_m, f.noise.t_per_rad) <= 0.0051**2, f.noise.summary()
    assert max(f.noise.r_per_m, f.noise.r_per_rad) <= 0.0021**2, f.noise.summary()
    predicted = f.predict(pose, Pose2D(0.1, 0.0, 0.0))
    out = f.update(predicted, Pose2D(predicted.x, predicted.y + 0.05, predicted.theta), ROOM)
    assert 0.0 < out.y - predicted.y < 0.025, out


def test_a_drifting_matcher_does_not_bend_the_prediction() -> None:
    """Matches that turn 0.03 rad more than the odometry every 0.5 m: the learner takes it as heading noise, not
    as a bias taken out of the prediction (a search that drifts of itself would then be led further by it), so
    the prediction is the odometry's increment exactly, and the matches are trusted more."""
    f = PoseFilter(0.05)
    matched, odo = Pose2D(), Pose2D()
    f.learn(matched, odo)
    for _ in range(30):
        odo = odo.compose(Pose2D(0.5, 0.0, 0.0))
        matched = matched.compose(Pose2D(0.5, 0.0, -0.03))
        f.learn(matched, odo)
    assert f.noise is not None and f.noise.r_per_m > 0.03**2 / 0.5, f.noise.summary()
    last = Pose2D(1.0, 2.0, 0.3)
    got = f.predict(last, Pose2D(0.5, 0.1, 0.02))
    np.testing.assert_allclose(got.as_array(), last.compose(Pose2D(0.5, 0.1, 0.02)).as_array(), atol=1e-15)


def test_the_noise_per_metre_and_per_radian_are_learned_apart() -> None:
    """Stretches of a drive, most of them straight, a fifth of them turns: the heading noise per radian turned is
    ten times that per metre (poor wheels turn badly). A single rate per unit of motion, by its median, would
    be the straights' and miss the turns'; learned apart, each is found to within 20 %."""
    rng = np.random.default_rng(0)
    n = 400
    turning = np.arange(n) % 5 == 0
    travel = np.where(turning, 0.05, 0.4)
    turn = np.where(turning, 0.5, 0.01)
    sig_t = np.sqrt(4e-4 * travel)
    sig_r = np.sqrt(1e-4 * travel + 1e-3 * turn)
    r = np.column_stack((rng.normal(size=n) * sig_t, rng.normal(size=n) * sig_t, rng.normal(size=n) * sig_r))
    w = learn_noise(r, travel, turn)
    assert w is not None and w.samples == n
    assert w.r_per_m == pytest.approx(1e-4, rel=0.2) and w.r_per_rad == pytest.approx(1e-3, rel=0.2), w
    assert w.t_per_m == pytest.approx(4e-4, rel=0.2), w
    assert learn_noise(r[:5], travel[:5], turn[:5]) is None, "too few samples teach nothing"


def test_the_learner_reads_only_matches_far_enough_apart_and_restarts_without_one() -> None:
    f = PoseFilter(0.05)
    f.learn(Pose2D(), Pose2D())
    f.learn(Pose2D(0.5 * LEARN_DISTANCE, 0.0, 0.0), Pose2D(0.5 * LEARN_DISTANCE, 0.0, 0.0))
    assert not f._residuals, "too close to the anchor"
    f.learn(None, None)
    f.learn(Pose2D(1.5 * LEARN_DISTANCE, 0.0, 0.0), Pose2D(1.5 * LEARN_DISTANCE, 0.0, 0.0))
    assert not f._residuals, "a scan without a match restarted the anchor"
    f.learn(Pose2D(3.0 * LEARN_DISTANCE, 0.0, 0.0), Pose2D(3.0 * LEARN_DISTANCE, 0.0, 0.0))
    assert len(f._residuals) == 1


@pytest.mark.parametrize("bad", [np.zeros((0, 2)), np.array([[1.0, 0.0], [1.0, 0.1]])])
def test_a_scan_without_surfaces_leaves_the_odometric_pose(bad: np.ndarray) -> None:
    f = PoseFilter(0.05)
    predicted = _moved(f, 5)
    out = f.update(predicted, Pose2D(predicted.x + 0.3, predicted.y - 0.3, 0.2), bad)
    assert abs(out.x - predicted.x) < 1e-3 and abs(out.y - predicted.y) < 1e-3 and abs(out.theta) < 1e-3, out


def test_coreslam_with_mild_wheel_noise_ends_no_worse_than_dead_reckoning() -> None:
    """gen-office-0 (a development world, not the robustness suite's), the tour, URG-04LX, the catalogue's wheel
    noise: tinySLAM's search alone drifts of itself and ends 2.5x worse than the odometry; fused with the
    odometry by their covariances (without latency the fused path stays near dead reckoning, its learner blinded by
    a map drawn at the fused poses; with coreslam's latency of 8 scans) it halves dead reckoning's error (odometry
    0.267 m, fused 0.126 m, 0.135 with tinySLAM's beam draw order; search alone 0.675 m)."""
    from smokenav.algorithms.coreslam import CoreSlamMapper, CoreSlamParams
    from smokenav.algorithms.odometry import OdometryMapper

    err, scans = trial_runner("gen-office-0", "tour", ["odom-random"])
    odometry, _ = err(OdometryMapper, OdometryMapper.Params())
    bound = 1.1 * odometry + 0.01
    bare, info0 = err(CoreSlamMapper, CoreSlamParams(odometry_fusion=False, latency=0, draw_order="beam"))  # tinySLAM's
    assert "fused_matches" not in info0
    assert bare > bound, "the search alone must break the bound here, or the test shows nothing"
    fused, info = err(CoreSlamMapper, CoreSlamParams())
    assert info["fused_matches"] > 0.9 * scans and info["odometry_noise"]["samples"] >= 10, info
    assert fused < 0.75 * odometry, (fused, odometry, bare)


_step = st.tuples(st.floats(-0.2, 0.3), st.floats(-0.05, 0.05), st.floats(-0.4, 0.4),  # odometry increment
                  st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-0.3, 0.3),  # the match's offset
                  st.sampled_from(["corridor", "room", "none"]), st.floats(-math.pi, math.pi))


@given(steps=st.lists(_step, min_size=1, max_size=40))
@settings(max_examples=examples(60), deadline=None)
def test_the_fused_covariance_stays_a_covariance_and_never_grows_at_an_update(steps) -> None:
    """Whatever the increments, matches and scans (a corridor turned any way, a room, none): the covariance stays
    symmetric and positive semi-definite, an update never makes it larger in any direction (Loewner order), and
    the fused pose is finite with its heading wrapped."""
    f = PoseFilter(0.05)
    pose = odo = Pose2D()
    f.learn(pose, odo)
    for dx, dy, dth, mx, my, mth, scan, turn in steps:
        inc = Pose2D(dx, dy, dth)
        odo = odo.compose(inc)
        predicted = f.predict(pose, inc)
        before = f.cov.copy()
        pts = {"corridor": Pose2D(0.0, 0.0, turn).transform_points(CORRIDOR), "room": ROOM,
               "none": np.zeros((0, 2))}[scan]
        matched = Pose2D(predicted.x + mx, predicted.y + my, predicted.theta + mth)
        f.learn(matched, odo)
        pose = f.update(predicted, matched, pts)
        c = f.cov
        scale = max(1.0, float(np.abs(before).max()))
        assert np.abs(c - c.T).max() <= 1e-9 * scale
        assert np.linalg.eigvalsh(c).min() >= -1e-9 * scale
        assert np.linalg.eigvalsh(before - c).min() >= -1e-9 * scale, "an update made the pose less certain"
        assert np.isfinite(pose.as_array()).all() and -math.pi <= pose.theta <= math.pi
