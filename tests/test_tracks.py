import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from smokenav.core.tracks import PoseTrack, latest_index


def test_linear_motion_interpolates_exactly() -> None:
    s = np.array([0, 1_000, 2_000], dtype=np.int64)
    p = np.array([[0, 0, 0], [1, 2, 0.5], [2, 4, 1.0]], dtype=float)
    track = PoseTrack(s, p)
    q = np.array([250, 1_500], dtype=np.int64)
    out, ok, gap = track.interpolate(q)
    np.testing.assert_allclose(out, [[0.25, 0.5, 0.125], [1.5, 3.0, 0.75]])
    assert ok.all() and (gap == 1_000).all()


def test_heading_interpolates_across_pi() -> None:
    track = PoseTrack(np.array([0, 10]), np.array([[0, 0, math.pi - 0.1], [0, 0, -math.pi + 0.1]]))
    out, ok, _ = track.interpolate(np.array([5]))
    assert ok[0] and abs(abs(out[0, 2]) - math.pi) < 1e-9  # through ±pi, not through 0


def test_outside_the_track_is_invalid_beyond_the_margin() -> None:
    track = PoseTrack(np.array([100, 200]), np.array([[1, 0, 0], [2, 0, 0]], dtype=float))
    out, ok, _ = track.interpolate(np.array([95, 80, 205, 300]), max_extrapolation_ns=10)
    assert ok.tolist() == [True, False, True, False]
    assert out[0, 0] == 1 and out[2, 0] == 2 and np.isnan(out[1]).all()


def test_unsorted_input_is_sorted() -> None:
    track = PoseTrack(np.array([20, 10, 30]), np.array([[2, 0, 0], [1, 0, 0], [3, 0, 0]], dtype=float))
    assert track.stamps_ns.tolist() == [10, 20, 30]
    assert track.poses[:, 0].tolist() == [1, 2, 3]


@given(st.lists(st.integers(0, 10_000), min_size=1, max_size=30, unique=True), st.integers(-10, 10_010),
       st.integers(0, 500))
def test_latest_index_is_latest_fresh_sample(stamps: list[int], q: int, age: int) -> None:
    s = np.array(sorted(stamps), dtype=np.int64)
    i = int(latest_index(s, np.array([q]), age)[0])
    older = [k for k, v in enumerate(s) if v <= q]
    if older and q - s[older[-1]] <= age:
        assert i == older[-1]
    else:
        assert i == -1


def _array_log(n: int = 50):
    from smokenav.core.log import ArrayScanSource, Log
    from smokenav.core.scan import LaserScan, ScanGeometry
    from smokenav.core.tracks import ScalarTrack

    g = ScanGeometry(5, -1.0, 0.5, 0.1, 20.0)
    ns = 1_000_000_000
    scans = tuple(LaserScan(k * ns // 10, np.full(g.beams, 1.0 + k, dtype=np.float32), g) for k in range(n))
    odo = PoseTrack(np.arange(0, n * ns // 10, ns // 20, dtype=np.int64),
                    np.column_stack((np.arange(2 * n) * 0.05, np.zeros(2 * n), np.zeros(2 * n))))
    smoke = ScalarTrack(np.arange(0, n * ns // 10, ns // 10, dtype=np.int64), np.arange(n, dtype=float))
    return Log(ArrayScanSource(scans), odometry=odo, smoke=smoke)


def test_a_time_window_keeps_its_scans_and_the_tracks_around_them() -> None:
    log = _array_log()
    s = log.scan_stamps_ns
    half = log.time_window(int(s[10]), int(s[29]), margin_s=0.25)
    assert len(half) == 20 and (half.scan_stamps_ns == s[10:30]).all()
    frames = list(half)
    assert [f.index for f in frames] == list(range(20)) and frames[0].scan.ranges[0] == 11.0
    assert all(f.odometry is not None for f in frames), "the margin keeps odometry around the window's ends"
    assert half.odometry.stamps_ns[0] >= s[10] - 250_000_000 and half.smoke.stamps_ns[-1] <= s[29] + 250_000_000
    assert len(half.source.sample(5)) == 5 and all(s[10] <= x.stamp_ns <= s[29] for x in half.source.sample(5))
    assert len(log) == 50, "the log itself is unchanged"


def test_a_scan_time_shift_moves_scans_only() -> None:
    log = _array_log()
    moved = log.with_scan_time_shift(0.03)
    assert (moved.scan_stamps_ns == log.scan_stamps_ns - 30_000_000).all()
    assert (moved.odometry.stamps_ns == log.odometry.stamps_ns).all()
    odo_at = [f.odometry.x for f in moved][1:5]
    assert np.allclose(odo_at, [0.05 * (2 * k - 0.6) for k in range(1, 5)]), "odometry at stamp - 0.03 s"
    import pytest

    with pytest.raises(Exception, match="finite"):
        log.with_scan_time_shift(float("nan"))
