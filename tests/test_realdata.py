"""Facts about the shared real logs (skipped when ../shared/datasets/real is absent)."""

import math
import warnings

import numpy as np
import pytest

from smokenav.datasets import import_carmen, import_tinyslam, log_info, open_log, read_relations

pytestmark = pytest.mark.realdata


def _open(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return open_log(path)


def test_intel_info(real_data) -> None:
    info = log_info(_open(real_data / "intel" / "intel.bag"))
    assert info.scans == 13631 and info.odometry == 26915
    assert info.duration_s == pytest.approx(2691.3, abs=0.05)
    assert info.beams == 180 and info.fov_deg == pytest.approx(180.0)
    assert info.no_return == "max-range" and info.no_return_detail["encoded_value"] == pytest.approx(81.83)


def test_aces_and_mit_counts(real_data) -> None:
    assert log_info(_open(real_data / "aces" / "aces.bag")).scans == 7374
    mit = log_info(_open(real_data / "mit-csail" / "mit-csail.bag"))
    assert (mit.scans, mit.beams) == (1988, 361)


def test_carmen_import_reproduces_the_mit_bag(real_data, tmp_path) -> None:
    out = import_carmen(real_data / "mit-csail" / "mit-csail.clf.gz", tmp_path / "mit.bag")
    a, b = _open(real_data / "mit-csail" / "mit-csail.bag"), _open(out)
    A, B = a.arrays(), b.arrays()
    assert A.ranges.shape == B.ranges.shape
    np.testing.assert_array_equal(A.ranges, B.ranges)  # identical, no-return readings included
    assert np.abs(A.stamps_ns - B.stamps_ns).max() < 1000  # within 1 µs
    assert A.geometry.same_layout(B.geometry, tol=0.0)
    assert len(a.odometry) == len(b.odometry)
    dp = np.abs(a.odometry.poses - b.odometry.poses)
    dp[:, 2] = np.abs(np.angle(np.exp(1j * (a.odometry.poses[:, 2] - b.odometry.poses[:, 2]))))
    assert dp.max() < 1e-6


def test_tinyslam_exp2_import(real_data, tmp_path) -> None:
    out = import_tinyslam(real_data / "tinyslam" / "exp2.dat.gz", tmp_path / "exp2.bag")
    log = _open(out)
    info = log_info(log)
    assert (info.scans, info.beams) == (641, 682) and info.fov_deg == pytest.approx(240.0)
    assert info.no_return == "zero" and info.odometry == 641
    # the wheel counts move the robot: it covers tens of metres and turns several times
    xy = log.odometry.poses[:, :2]
    path = np.hypot(*np.diff(xy, axis=0).T).sum()
    turned = np.abs(np.diff(np.unwrap(log.odometry.poses[:, 2]))).sum()
    assert 20.0 < path < 200.0 and turned > math.pi


def test_relations_files_parse(real_data) -> None:
    rel = read_relations(real_data / "intel" / "intel.relations")
    assert len(rel) == 2984
    log = _open(real_data / "intel" / "intel.bag")
    s = log.scan_stamps_ns
    # every relation stamp is a scan stamp (to the file's 6 decimals)
    idx = np.clip(np.searchsorted(s, rel.t1_ns), 1, len(s) - 1)
    near = np.minimum(np.abs(s[idx] - rel.t1_ns), np.abs(s[idx - 1] - rel.t1_ns))
    assert near.max() < 1_000


def test_named_datasets_resolve(real_data) -> None:
    log = _open("mit-csail-clf")  # imported once into the cache
    assert len(log) == 1988


@pytest.mark.parametrize(("name", "total"), [("intel", 2984), ("aces", 1279), ("mit-csail", 1172)])
def test_every_relation_matches_a_scan_stamp(real_data, name, total) -> None:
    from smokenav.core.trajectory import Trajectory2D
    from smokenav.metrics.relations import relations_error

    log = _open(real_data / name / f"{name}.bag")
    odom, ok, _ = log.odometry_at_scans()
    traj = Trajectory2D(log.scan_stamps_ns[ok], odom[ok])
    rel = read_relations(real_data / name / f"{name}.relations")
    e = relations_error(traj, rel)
    assert (e.matched, e.total) == (total, total)
    assert e.trans_abs_mean > 0.05  # raw odometry is far from the relations: the baseline a mapper must beat
    if name == "mit-csail":  # its relation stamps have 5 decimals: a 1 µs tolerance misses most of them
        assert relations_error(traj, rel, tolerance_s=1e-6).matched < total / 2


def _run_real(name: str, mapper: str, sets: list[str]):
    from smokenav.algorithms.params import with_overrides
    from smokenav.algorithms.plugins import default_registry
    from smokenav.algorithms.runner import Stage, run_mapper

    cls = default_registry().load("mapper", mapper)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = open_log(name)
        return log, run_mapper(log, Stage(mapper, cls, with_overrides(cls.Params(), sets, mapper)))


@pytest.mark.slow
def test_hector_with_odometry_maps_intel_within_the_published_range(real_data) -> None:
    """hector_mapping seeded with odometry reaches 0.09-0.24 m on Intel; we hold ours to 0.1 m and check
    that without odometry it fails as the original does (> 1 m)."""
    from smokenav.metrics.relations import relations_error

    rel = read_relations(real_data / "intel" / "intel.relations")
    log, res = _run_real("intel", "hector", ["use_odometry=true"])
    e = relations_error(res.output.trajectory, rel)
    assert e.matched == e.total == 2984
    assert e.trans_abs_mean < 0.1 and e.rot_abs_mean_deg < 1.0
    _, res = _run_real("intel", "hector", [])
    assert relations_error(res.output.trajectory, rel).trans_abs_mean > 1.0


@pytest.mark.slow
def test_coreslam_maps_the_tinyslam_log_with_a_pose_per_scan(real_data) -> None:
    log, res = _run_real("tinyslam-exp2", "coreslam", [])
    assert res.scans == len(log) == 641 and res.output.scans_processed > 600
    assert res.output.grid.occupied().sum() > 1000
    path = res.output.trajectory.path_length()
    assert 20.0 < path < 200.0  # the robot's odometry path is within this range


@pytest.mark.slow
@pytest.mark.parametrize("mapper", ["karto", "lago"])
def test_graph_mappers_on_mit_csail_are_within_a_fifth_of_open_karto(real_data, mapper) -> None:
    """open_karto (with slam_karto's SPA) reaches 0.038 m on MIT CSAIL; we hold both graph mappers to
    1.2 times that, on every relation, and check that loops were closed."""
    from smokenav.metrics.relations import relations_error

    rel = read_relations(real_data / "mit-csail" / "mit-csail.relations")
    log, res = _run_real("mit-csail", mapper, [])
    e = relations_error(res.output.trajectory, rel)
    assert e.matched == e.total
    assert e.trans_abs_mean < 1.2 * 0.038 and e.rot_abs_mean_deg < 1.5
    assert res.output.info["loops_closed"] >= 1
