"""Bags written by BagWriter read back into exactly what went in."""

import math
import warnings

import numpy as np
import pytest
from synth import T0, raycast_room, true_pose, write_synth_bag

from smokenav.core.errors import LogError, LogWarning
from smokenav.core.geometry import Pose2D
from smokenav.core.log import LogOptions
from smokenav.core.scan import LaserScan, NoReturnPolicy, ScanGeometry
from smokenav.datasets import BagWriter, TopicConfig, log_info, open_log


@pytest.mark.parametrize("fmt", ["ros1", "ros2"])
def test_round_trip_frames(tmp_path, fmt) -> None:
    path = tmp_path / ("log.bag" if fmt == "ros1" else "log_ros2")
    syn = write_synth_bag(path, fmt=fmt)
    log = open_log(path)
    assert log.format == fmt and len(log) == len(syn.scan_stamps)
    frames = list(log)
    assert [f.scan.stamp_ns for f in frames] == syn.scan_stamps
    for f, raw in zip(frames, syn.scan_ranges, strict=True):
        hit = np.isfinite(raw)
        np.testing.assert_array_equal(f.scan.ranges[hit], raw[hit])
        assert np.isposinf(f.scan.ranges[~hit]).all()  # +inf stays "no return"
        # odometry at the scan stamp (7 ms after a 50 Hz sample) matches the true path to interpolation error
        truth = true_pose((f.stamp_ns - T0) / 1e9)
        assert f.odometry is not None
        assert math.hypot(f.odometry.x - truth.x, f.odometry.y - truth.y) < 1e-4
        assert f.ground_truth is not None and abs(f.ground_truth.x - truth.x) < 1e-4
        assert f.sonar is not None and f.sonar.points.shape == (8, 2)
        assert f.stamp_ns - f.sonar.stamp_ns <= 100_000_000
        assert f.smoke is not None and f.smoke.stamp_ns <= f.stamp_ns
    m = log.laser_mount
    assert (m.x, m.y) == pytest.approx((syn.mount.x, syn.mount.y)) and m.theta == pytest.approx(syn.mount.theta)
    # the ranges are the ray-cast distances from the laser's true pose
    f = frames[7]
    laser = true_pose((f.stamp_ns - T0) / 1e9).compose(syn.mount)
    r = raycast_room(laser, f.scan.geometry.angles())
    ok = r < syn.geometry.range_max
    np.testing.assert_allclose(f.scan.ranges[ok], r[ok], rtol=1e-6)


def test_arrays_match_iteration(tmp_path) -> None:
    write_synth_bag(tmp_path / "a.bag")
    log = open_log(tmp_path / "a.bag")
    arr = log.arrays()
    frames = list(log)
    assert arr.ranges.shape == (len(frames), 91)
    np.testing.assert_array_equal(arr.ranges[5], frames[5].scan.ranges)
    assert arr.odometry_valid.all()
    np.testing.assert_allclose(arr.odometry[5], frames[5].odometry.as_array())


def test_odometry_from_tf_when_no_odom_topic(tmp_path) -> None:
    write_synth_bag(tmp_path / "tf.bag", odom="tf")
    log = open_log(tmp_path / "tf.bag")
    assert log.odometry_source == "tf:/tf"
    f = list(log)[10]
    truth = true_pose((f.stamp_ns - T0) / 1e9)
    assert math.hypot(f.odometry.x - truth.x, f.odometry.y - truth.y) < 1e-4


def test_no_odometry_warns_and_frames_carry_none(tmp_path) -> None:
    write_synth_bag(tmp_path / "n.bag", odom="none", ground_truth=False)
    with pytest.warns(LogWarning, match=r"n.bag \(topic /odom\): no odometry"):
        log = open_log(tmp_path / "n.bag")
    assert all(f.odometry is None for f in log)


def test_missing_tf_static_warns_identity(tmp_path) -> None:
    write_synth_bag(tmp_path / "s.bag", tf_static=False)
    with pytest.warns(LogWarning, match=r"topic /tf_static, field transforms\): no transform base_link->laser"):
        log = open_log(tmp_path / "s.bag")
    assert log.laser_mount == Pose2D() and log.laser_mount_source == "assumed identity"


@pytest.mark.parametrize(("enc", "convention"), [("inf", "inf"), ("max", "max-range"), ("above", "max-range"),
                                                 ("zero", "zero")])
def test_no_return_convention_is_detected_and_normalised(tmp_path, enc, convention) -> None:
    syn = write_synth_bag(tmp_path / "nr.bag", no_return=enc, range_max=4.5, sonar=False, smoke=False)
    log = open_log(tmp_path / "nr.bag")
    assert log.no_return.convention == convention
    for f, raw in zip(log, syn.scan_ranges, strict=True):
        far = ~np.isfinite(raw) | (raw >= 4.5) | (raw == 0)
        assert np.isposinf(f.scan.ranges[far]).all()
        np.testing.assert_array_equal(f.scan.ranges[~far], raw[~far])
    # the user may say otherwise: with "none", nothing is a no-return
    log2 = open_log(tmp_path / "nr.bag", options=LogOptions(no_return=NoReturnPolicy.parse("none")))
    f = next(iter(log2))
    assert not np.isposinf(f.scan.ranges).any() or enc == "inf"


def test_unsorted_stamps_are_sorted_with_a_warning(tmp_path) -> None:
    g = ScanGeometry(5, -0.4, 0.2, 0.1, 20.0)
    order = [0, 3, 1, 2, 6, 4, 5, 9, 7, 8]
    w = BagWriter(tmp_path / "u.bag")
    w.tf_static(0, "base_link", "laser", Pose2D())
    for k, i in enumerate(order):
        # bag time increases while header stamps jump back and forth
        scan = LaserScan(T0 + i * 100_000_000, np.full(5, 1.0 + i, dtype=np.float32), g)
        w.scan(scan, receive_ns=T0 + k * 100_000_000)
    for k in range(12):
        w.odometry(T0 + k * 100_000_000 - 50_000_000, Pose2D(0.1 * k, 0, 0))
    w.close()
    with pytest.warns(LogWarning, match=r"topic /scan, field header.stamp\): 3 scan stamps go backwards"):
        log = open_log(tmp_path / "u.bag")
    frames = list(log)
    assert [f.stamp_ns for f in frames] == sorted(f.stamp_ns for f in frames)
    assert [float(f.scan.ranges[0]) for f in frames] == [1.0 + i for i in range(10)]


def _single_scan_bag(path, **overrides):
    w = BagWriter(path)
    g = ScanGeometry(5, -0.4, 0.2, 0.1, 10.0)
    msg = w.make.laser_scan(LaserScan(T0, np.full(5, 2.0, dtype=np.float32), g))
    for k, v in overrides.items():
        setattr(msg, k, v)
    w.tf_static(T0, "base_link", "laser", Pose2D())
    w.odometry(T0, Pose2D())
    w.message("scan", T0, "sensor_msgs/msg/LaserScan", msg)
    w.close()


def test_zero_angle_increment_is_an_error_naming_the_field(tmp_path) -> None:
    _single_scan_bag(tmp_path / "z.bag", angle_increment=0.0)
    with pytest.raises(LogError, match=r"z.bag \(topic /scan, field angle_increment\): scan 0"):
        open_log(tmp_path / "z.bag")


def test_negative_angle_increment_is_flipped(tmp_path) -> None:
    w = BagWriter(tmp_path / "neg.bag")
    g = ScanGeometry(5, -0.4, 0.2, 0.1, 10.0)
    msg = w.make.laser_scan(LaserScan(T0, np.arange(1, 6, dtype=np.float32), g))
    msg.angle_min, msg.angle_max, msg.angle_increment = 0.4, -0.4, -0.2
    w.message("scan", T0, "sensor_msgs/msg/LaserScan", msg)
    w.close()
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        f = next(iter(open_log(tmp_path / "neg.bag")))
    assert any("negative angle_increment" in str(r.message) for r in rec)
    assert f.scan.angle_min == pytest.approx(-0.4) and f.scan.angle_increment == pytest.approx(0.2)
    assert f.scan.ranges.tolist() == [5, 4, 3, 2, 1]  # the beam at -0.4 rad was the last one


def test_length_disagreeing_with_angles_warns(tmp_path) -> None:
    _single_scan_bag(tmp_path / "l.bag", angle_max=0.6)  # implies 6 beams, 5 present
    with pytest.warns(LogWarning, match=r"field ranges\): scan 0 has 5 ranges but .* imply 6"):
        list(open_log(tmp_path / "l.bag"))


def test_all_nan_scan_warns(tmp_path) -> None:
    _single_scan_bag(tmp_path / "n.bag", ranges=np.full(5, np.nan, dtype=np.float32))
    with pytest.warns(LogWarning, match=r"field ranges\): scan 0 has no valid range \(all NaN\)"):
        list(open_log(tmp_path / "n.bag"))


def test_bad_range_limits_are_an_error(tmp_path) -> None:
    _single_scan_bag(tmp_path / "r.bag", range_max=0.05)
    with pytest.raises(LogError, match=r"field range_min/range_max"):
        open_log(tmp_path / "r.bag")


def test_missing_laser_topic_names_topic_and_lists_others(tmp_path) -> None:
    write_synth_bag(tmp_path / "m.bag")
    with pytest.raises(LogError, match=r"m.bag \(topic /base_scan\): laser topic not in bag \(topics: "):
        open_log(tmp_path / "m.bag", topics=TopicConfig(scan="/base_scan"))


def test_empty_log(tmp_path) -> None:
    w = BagWriter(tmp_path / "e.bag")
    w.odometry(T0, Pose2D())
    w.close()
    with pytest.raises(LogError, match=r"e.bag \(topic /scan\): laser topic not in bag"):
        open_log(tmp_path / "e.bag")


def test_truncated_bag_is_a_one_line_error(tmp_path) -> None:
    write_synth_bag(tmp_path / "t.bag")
    data = (tmp_path / "t.bag").read_bytes()
    (tmp_path / "cut.bag").write_bytes(data[: len(data) // 2])
    with pytest.raises(LogError) as exc:
        log = open_log(tmp_path / "cut.bag")
        list(log)
    assert "cut.bag" in str(exc.value) and "\n" not in str(exc.value)


def test_not_a_bag(tmp_path) -> None:
    (tmp_path / "x.bag").write_text("hello")
    with pytest.raises(LogError, match=r"x.bag: not a readable ROS bag"):
        open_log(tmp_path / "x.bag")


def test_same_input_same_bytes(tmp_path) -> None:
    write_synth_bag(tmp_path / "a.bag")
    write_synth_bag(tmp_path / "b.bag")
    assert (tmp_path / "a.bag").read_bytes() == (tmp_path / "b.bag").read_bytes()


def test_info_fields(tmp_path) -> None:
    write_synth_bag(tmp_path / "i.bag")
    info = log_info(open_log(tmp_path / "i.bag")).as_dict()
    for key in ("scans", "odometry", "duration_s", "beams", "fov_deg", "no_return"):
        assert key in info
    assert info["scans"] == 40 and info["beams"] == 91 and info["fov_deg"] == pytest.approx(180.0)
    assert info["odometry"] == 200 and info["no_return"] == "inf" and info["sonar"] == 40


def test_odometry_gap_is_reported_and_interpolated(tmp_path) -> None:
    g = ScanGeometry(5, -0.4, 0.2, 0.1, 20.0)
    w = BagWriter(tmp_path / "gap.bag")
    w.tf_static(T0, "base_link", "laser", Pose2D())
    for k in range(30):
        w.scan(LaserScan(T0 + k * 100_000_000, np.full(5, 3.0, dtype=np.float32), g))
    for k in list(range(0, 10)) + list(range(25, 31)):  # nothing between 0.9 s and 2.5 s
        w.odometry(T0 + k * 100_000_000, Pose2D(0.1 * k, 0.0, 0.0))
    w.close()
    with pytest.warns(LogWarning, match=r"gap.bag \(topic /odom, field header.stamp\): odometry missing for "
                                        r"stretches: 15 of 30 scans lie in gaps longer than 1 s \(longest 1.60 s"):
        log = open_log(tmp_path / "gap.bag")
    f = list(log)[17]
    assert f.odometry_gap_s == pytest.approx(1.6) and f.odometry.x == pytest.approx(1.7)
    assert any("odometry missing" in w for w in log.warnings)


def test_scan_warnings_are_kept_once_in_the_log(tmp_path) -> None:
    _single_scan_bag(tmp_path / "n.bag", ranges=np.full(5, np.nan, dtype=np.float32))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = open_log(tmp_path / "n.bag")
        list(log)
        list(log)
    assert sum("all NaN" in w for w in log.warnings) == 1


def test_ros2_bag_opened_by_its_db3_file(tmp_path) -> None:
    write_synth_bag(tmp_path / "r2", fmt="ros2", scans=5)
    (db3,) = (tmp_path / "r2").glob("*.db3")
    assert len(open_log(db3)) == 5


def test_a_ros2_bags_data_file_carries_the_bags_name_and_no_staging_is_left(tmp_path) -> None:
    """It was named ``.r2.partial.db3`` (the staging folder's name) inside ``r2/``."""
    write_synth_bag(tmp_path / "r2", fmt="ros2", scans=5)
    assert sorted(p.name for p in (tmp_path / "r2").iterdir()) == ["metadata.yaml", "r2.db3"]
    assert "r2.db3" in (tmp_path / "r2" / "metadata.yaml").read_text()
    assert [p.name for p in tmp_path.iterdir()] == ["r2"]
    assert len(open_log(tmp_path / "r2")) == 5
