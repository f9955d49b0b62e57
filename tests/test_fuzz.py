"""Broken bags and odd messages: nothing escapes but smokenav's own error type."""

import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hyp import examples
from synth import T0, write_synth_bag

from smokenav.core.errors import SmokenavError
from smokenav.core.geometry import Pose2D
from smokenav.core.scan import LaserScan, ScanGeometry
from smokenav.datasets import BagWriter, open_log

_SEEDS: dict[str, bytes] = {}


def _seed_bag(tmp: Path, compression: str) -> bytes:
    if compression not in _SEEDS:
        p = tmp / f"seed-{compression}.bag"
        write_synth_bag(p, scans=4, beams=11, compression=compression)
        _SEEDS[compression] = p.read_bytes()
    return _SEEDS[compression]


def _consume(path: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            log = open_log(path)
            for f in log:
                assert f.scan.ranges.dtype == np.float32
        except SmokenavError as exc:
            assert "\n" not in str(exc)


mutations = st.lists(st.tuples(st.integers(0, 10**7), st.integers(0, 255)), min_size=1, max_size=8)


@pytest.mark.parametrize("compression", ["none", "bz2"])
@settings(max_examples=examples(int(__import__("os").environ.get("FUZZ_EXAMPLES", "60"))), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(muts=mutations, cut=st.one_of(st.none(), st.integers(0, 10**7)))
def test_mutated_bags_fail_cleanly(tmp_path, compression, muts, cut) -> None:
    data = bytearray(_seed_bag(tmp_path, compression))
    for pos, val in muts:
        data[pos % len(data)] = val
    if cut is not None:
        data = data[: cut % (len(data) + 1)]
    p = tmp_path / "m.bag"
    p.write_bytes(bytes(data))
    _consume(p)


floats = st.floats(allow_nan=True, allow_infinity=True, width=32)


@settings(max_examples=examples(40), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    ranges=st.lists(floats, min_size=0, max_size=20),
    amin=floats, amax=floats, inc=floats, rmin=floats, rmax=floats, ti=floats, st_=floats,
    stamps=st.lists(st.integers(0, 2**31 - 1), min_size=1, max_size=4),
)
def test_random_message_contents_fail_cleanly(tmp_path, ranges, amin, amax, inc, rmin, rmax, ti, st_, stamps):
    w = BagWriter(tmp_path / "r.bag", compression="none")
    w.tf_static(T0, "base_link", "laser", Pose2D())
    g = ScanGeometry(1, 0.0, 0.1, 0.1, 1.0)
    for k, s in enumerate(stamps):
        msg = w.make.laser_scan(LaserScan(s * 10**9, np.ones(1, dtype=np.float32), g))
        msg.ranges = np.array(ranges, dtype=np.float32)
        msg.angle_min, msg.angle_max, msg.angle_increment = amin, amax, inc
        msg.range_min, msg.range_max, msg.time_increment, msg.scan_time = rmin, rmax, ti, st_
        w.message("scan", T0 + k, "sensor_msgs/msg/LaserScan", msg)
        w.odometry(T0 + k, Pose2D(float(k), 0.0, 0.0))
    w.close()
    _consume(tmp_path / "r.bag")
