"""The beam projection and the pose bookkeeping shared by the scan-matching mappers, against plain
references: the projection against a per-beam loop, the map-frame transform against
``Pose2D.transform_points`` bit for bit, and the lazy odometry increment against ``OdometryDelta``."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hyp import examples

from smokenav.algorithms.beams import BeamProjector
from smokenav.algorithms.poses import KeyedTracker, OdometryDelta
from smokenav.core.geometry import Pose2D
from smokenav.core.scan import LaserScan, ScanGeometry

_range = st.one_of(st.floats(0.0, 40.0), st.just(np.inf), st.just(np.nan), st.just(-np.inf))
_pose = st.builds(Pose2D, st.floats(-50, 50), st.floats(-50, 50), st.floats(-math.pi, math.pi))


@given(ranges=st.lists(_range, min_size=1, max_size=60), mount=_pose, pose=_pose,
       lo=st.floats(0.0, 1.0), hi=st.floats(1.0, 30.0), clear=st.sampled_from([0.0, 5.0, 100.0]),
       with_confidence=st.booleans())
@settings(max_examples=examples(200), deadline=None)
def test_projection_and_map_frame_match_per_beam_references(ranges, mount, pose, lo, hi, clear,
                                                            with_confidence) -> None:
    g = ScanGeometry(len(ranges), -1.2, 0.04, 0.05, 25.0)
    r = np.array(ranges, dtype=np.float32)
    conf = np.linspace(-0.5, 1.5, len(ranges)).astype(np.float32) if with_confidence else None
    p = BeamProjector(mount, lo, hi, clear)
    b = p.project(LaserScan(0, r, g), conf)
    # the reference: each beam in turn, hits in [max(lo, range_min), hi], +inf clearing to min(clear, range_max, hi)
    a = g.angles() + mount.theta
    lim = max(lo, g.range_min)
    reach = min(clear, g.range_max, hi) if clear > 0 else 0.0
    hits, clears, kept = [], [], []
    for i, v in enumerate(r.astype(np.float64)):
        if math.isfinite(v) and lim <= v <= hi:
            hits.append((mount.x + math.cos(a[i]) * v, mount.y + math.sin(a[i]) * v))
            kept.append(i)
        elif v == np.inf and reach > 0:
            clears.append((mount.x + math.cos(a[i]) * reach, mount.y + math.sin(a[i]) * reach))
    assert np.array_equal(b.hits, np.array(hits).reshape(-1, 2))
    assert np.array_equal(b.clears, np.array(clears).reshape(-1, 2))
    if with_confidence:
        assert np.array_equal(b.hit_weights, np.clip(conf[kept], 0.0, 1.0))
    else:
        assert b.hit_weights is None
    # in the map frame: hits then clearing rays, the same bits as Pose2D.transform_points
    (sx, sy), world, hit = b.in_map(pose)
    ends = np.vstack((b.hits, b.clears))
    assert np.array_equal(world, pose.transform_points(ends) if len(ends) else ends)
    assert hit.tolist() == [True] * len(hits) + [False] * len(clears)
    assert (sx, sy) == tuple(pose.transform_points(np.array([mount.x, mount.y]))[0])


def test_projection_follows_a_change_of_scan_geometry() -> None:
    p = BeamProjector(Pose2D(), 0.0, 30.0)
    one = p.project(LaserScan(0, np.full(3, 2.0, np.float32), ScanGeometry(3, -0.5, 0.5, 0.0, 30.0)))
    two = p.project(LaserScan(1, np.full(4, 2.0, np.float32), ScanGeometry(4, 0.0, 0.5, 0.0, 30.0)))
    assert one.hits.shape == (3, 2) and two.hits.shape == (4, 2)
    assert np.allclose(two.hits[0], (2.0, 0.0)) and np.allclose(one.hits[0], (2 * math.cos(-0.5), 2 * math.sin(-0.5)))
    # a range_min that changes alone moves the hit limit
    near = LaserScan(2, np.array([0.3, 2.0, 2.0, 2.0], np.float32), ScanGeometry(4, 0.0, 0.5, 0.5, 30.0))
    assert p.project(near).hits.shape == (3, 2)


@given(odometry=st.lists(st.one_of(st.none(), _pose), min_size=1, max_size=30),
       matched=st.lists(st.booleans(), min_size=30, max_size=30), use_odometry=st.booleans())
@settings(max_examples=examples(150), deadline=None)
def test_tracker_predicts_and_skips_as_the_eager_odometry_increment(odometry, matched, use_odometry) -> None:
    t = KeyedTracker(use_odometry)
    ref = OdometryDelta()
    pose = Pose2D()
    for k, odom in enumerate(odometry):
        delta, from_odom = ref.step(odom)
        expected = pose.compose(delta) if (use_odometry and from_odom) else pose
        got = t.predict(odom)
        assert got == expected
        if matched[k]:
            est = Pose2D(got.x + 0.01, got.y, got.theta)
            t.key(k, est)
            pose = est
        else:
            pose = pose.compose(delta)
            assert t.skip(k) == pose
    assert len(t.trajectory().stamps_ns) == len(odometry)
