"""The SmokeNav layer: Algorithm 1's geometry, Algorithm 2's hysteresis and agreement rules, the
probabilistic variant, the frames' sensor streams, and the bag-to-bag round trip."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from smokenav.algorithms.api import SensorSetup, sensor_setup
from smokenav.algorithms.smokelayer.fusion import SmokeNavFilter, SmokeNavParams
from smokenav.algorithms.smokelayer.kernels import sonar_to_scan
from smokenav.algorithms.smokelayer.prob import SmokeNavProbFilter, SmokeNavProbParams
from smokenav.algorithms.smokelayer.sonarscan import SonarScanFilter, SonarScanParams

from smokenav.core.errors import UsageError
from smokenav.core.geometry import Pose2D
from smokenav.core.log import BeamSource, Frame
from smokenav.core.scan import LaserScan, ScanGeometry
from smokenav.core.tracks import SmokeSample, SonarReading, SonarRing
from smokenav.testing import FilterContract

GEOM = ScanGeometry(361, -math.pi / 2, math.pi / 360, 0.05, 8.0)  # 180 degrees in 0.5-degree steps
MOUNT = Pose2D(0.13, 0.0, 0.0)
RING = SonarRing.p3dx_front()


def _frame(ranges: np.ndarray, sonar_ranges: np.ndarray | None = None, smoke: tuple[SmokeSample, ...] = (),
           index: int = 0, stamp_ns: int = 1_000_000_000, odometry: Pose2D | None = Pose2D(),
           geometry: ScanGeometry = GEOM, ring: SonarRing = RING) -> Frame:
    reading = None
    if sonar_ranges is not None:
        tr = np.array([t.as_array() for t in ring.transducers])
        r = np.minimum(sonar_ranges, ring.max_range)
        pts = np.column_stack((tr[:, 0] + r * np.cos(tr[:, 2]), tr[:, 1] + r * np.sin(tr[:, 2])))
        reading = SonarReading(stamp_ns, pts, r, r < ring.max_range - 1e-3)
    return Frame(index, LaserScan(stamp_ns, np.asarray(ranges, dtype=np.float32), geometry), odometry, MOUNT,
                 sonar=reading, sonar_nearest=reading, smoke=smoke[-1] if smoke else None, smoke_new=smoke)


def _sensor(ring: SonarRing | None = RING, geometry: ScanGeometry = GEOM, mount: Pose2D = MOUNT) -> SensorSetup:
    return SensorSetup(geometry, mount, True, ring is not None, True, ring)


# --- Algorithm 1 -----------------------------------------------------------------------------------------------

def _cone_beams(ring: SonarRing, k: int, r: float, mount: Pose2D, g: ScanGeometry) -> dict[int, float]:
    """Brute force: sample the transducer's arc at range r densely; each beam whose direction meets the arc gets
    the distance from the laser to the arc along that direction."""
    t = mount.inverse().compose(ring.transducers[k])
    phi = t.theta + np.linspace(-ring.beam_width / 2, ring.beam_width / 2, 200001)
    pts = np.column_stack((t.x + r * np.cos(phi), t.y + r * np.sin(phi)))
    bearing = np.arctan2(pts[:, 1], pts[:, 0])
    dist = np.hypot(pts[:, 0], pts[:, 1])
    idx = np.round((bearing - g.angle_min) / g.angle_increment).astype(int)
    out: dict[int, float] = {}
    beam_angle = g.angle_min + idx * g.angle_increment
    close = np.abs(beam_angle - bearing) < 2e-5  # the arc passes (within sampling) through the beam direction
    for i, d in zip(idx[close], dist[close], strict=True):
        if 0 <= i < g.beams:
            out[int(i)] = float(d)
    return out


def test_sonar_scan_puts_each_reading_in_the_beams_its_cone_meets() -> None:
    readings = np.array([1.0, 2.0, np.inf, 1.5, 0.8, 6.0, 2.4, 1.2])  # 2.5 m cap: 6.0 is unavailable
    f = SonarScanFilter(SonarScanParams(), _sensor())
    out = f.apply(_frame(np.full(GEOM.beams, 3.0), readings))
    r = out.scan.ranges
    expected: dict[int, float] = {}
    for k, rk in enumerate(readings):
        if not (rk < 2.5):
            continue
        for i, d in _cone_beams(RING, k, rk, MOUNT, GEOM).items():
            expected[i] = min(expected.get(i, math.inf), d)
    filled = np.flatnonzero(np.isfinite(r))
    assert set(filled.tolist()) == set(expected), "filled beams are exactly the beams the cones meet"
    for i in filled:
        assert r[i] == pytest.approx(expected[int(i)], abs=1e-4)
    assert np.isnan(r[[i for i in range(GEOM.beams) if i not in expected]]).all(), "unfilled beams are invalid"
    assert (out.beam_source[filled] == BeamSource.SONAR).all()
    # every available reading fills beams (the 90-degree cones half past the laser's edge); none of the others
    got = {int(k) for k in np.unique(f.ring.scan(_frame(np.full(GEOM.beams, 3.0), readings)).filled) if k >= 0}
    assert got == {k for k, rk in enumerate(readings) if rk < 2.5}


def test_sonar_scan_cap_range_min_and_no_return_option() -> None:
    g = dataclasses.replace(GEOM, range_min=1.1)
    readings = np.full(8, np.inf)
    readings[3] = 1.0  # closer than range_min: skipped
    readings[4] = 2.49  # below the cap: written
    f = SonarScanFilter(SonarScanParams(unfilled="no-return"), _sensor(geometry=g))
    r = f.apply(_frame(np.full(g.beams, 3.0), readings, geometry=g)).scan.ranges
    assert np.isfinite(r).sum() > 0 and np.nanmax(r[np.isfinite(r)]) < 2.5 + 0.2
    assert not np.isnan(r).any(), "with unfilled=no-return every beam is a hit or +inf"
    near = _cone_beams(RING, 3, 1.0, MOUNT, g)
    assert all(not np.isfinite(r[i]) or r[i] >= 1.1 for i in near)
    capped = SonarScanFilter(SonarScanParams(usable_range=2.0), _sensor(geometry=g))
    assert not np.isfinite(capped.apply(_frame(np.full(g.beams, 3.0), readings, geometry=g)).scan.ranges).any()


@settings(deadline=None)
@given(beams=st.integers(3, 1200), fov=st.floats(0.2, 2 * math.pi - 1e-3), yaw=st.floats(-math.pi, math.pi),
       ox=st.floats(-0.3, 0.3), oy=st.floats(-0.3, 0.3), r=st.floats(0.06, 6.0), half=st.floats(0.01, 0.5))
def test_sonar_to_scan_writes_only_inside_the_cone_and_in_range(beams: int, fov: float, yaw: float, ox: float,
                                                                oy: float, r: float, half: float) -> None:
    inc = fov / (beams - 1)
    amin = -fov / 2
    ang = amin + inc * np.arange(beams)
    out, filled, cover = sonar_to_scan(amin, inc, beams, np.array([ox]), np.array([oy]), np.array([yaw]), half,
                                       np.array([r]), 10.0, 0.05, 30.0, np.cos(ang), np.sin(ang))
    idx = np.flatnonzero(filled == 0)
    a = amin + idx * inc
    pts = np.column_stack((out[idx] * np.cos(a), out[idx] * np.sin(a)))
    # every written point lies on the arc: at range r from the transducer, within the cone
    d = np.hypot(pts[:, 0] - ox, pts[:, 1] - oy)
    np.testing.assert_allclose(d, r, atol=1e-4)
    rel = (np.arctan2(pts[:, 1] - oy, pts[:, 0] - ox) - yaw + math.pi) % (2 * math.pi) - math.pi
    assert (np.abs(rel) <= half + 1e-6).all()
    assert (out[idx] >= 0.05).all() and np.isinf(out[filled < 0]).all()


# --- Algorithm 2 -----------------------------------------------------------------------------------------------

def _wall_scan(x: float = 2.0) -> np.ndarray:
    """A wall x metres ahead of the laser, perpendicular to its axis, seen by the 180-degree laser."""
    a = GEOM.angles()
    with np.errstate(divide="ignore"):
        r = np.where(np.cos(a) > 1e-6, x / np.cos(a), np.inf)
    return np.where(r < GEOM.range_max, r, np.inf).astype(np.float32)


def _sonar_of_wall(x: float = 2.0) -> np.ndarray:
    """What each P3-DX transducer reads from that wall: its nearest point within its cone, if any."""
    out = np.full(8, np.inf)
    for k, t in enumerate(RING.transducers):
        tl = MOUNT.inverse().compose(t)
        phi = tl.theta + np.linspace(-RING.beam_width / 2, RING.beam_width / 2, 2001)
        c = np.cos(phi)
        d = np.where(c > 1e-6, (x - tl.x) / np.maximum(c, 1e-9), np.inf)
        out[k] = d.min()
    return out


@pytest.mark.parametrize("cls", [SmokeNavFilter, SmokeNavProbFilter])
def test_no_smoke_and_agreeing_sensors_give_the_laser_scan(cls: type) -> None:
    f = cls(cls.Params(), _sensor())
    laser = _wall_scan()
    sonar = _sonar_of_wall()
    smoke = (SmokeSample(900_000_000, 0.0),)
    for k in range(3):  # the previous scan matters to the variant: the same wall again
        out = f.apply(_frame(laser, sonar, smoke, index=k, stamp_ns=1_000_000_000 + k * 100_000_000))
        np.testing.assert_array_equal(out.scan.ranges, laser)
        assert (out.beam_source == BeamSource.LASER).all()


def _fog_run(f: object) -> tuple[Frame, np.ndarray, np.ndarray]:
    """Six scans of a fog bank in front, redrawn every scan as Beer-Lambert returns are (0.25 m +
    Exp(0.3 m)), where the sonar sees the wall at 2 m; the density is above smoke_min."""
    laser = _wall_scan()
    sonar = _sonar_of_wall()
    fog = np.abs(GEOM.angles()) < math.radians(40)
    rng = np.random.default_rng(0)
    for k in range(6):
        t = 1_000_000_000 + k * 100_000_000
        smoky = np.where(fog, 0.25 + rng.exponential(0.3, GEOM.beams), laser).astype(np.float32)
        smoke = (SmokeSample(t - 50_000_000, 1.0),) if k % 5 == 0 else ()
        out = f.apply(_frame(smoky, sonar, smoke, index=k, stamp_ns=t))  # type: ignore[attr-defined]
    return out, fog, laser


def test_dense_smoke_in_front_is_replaced_by_the_sonar() -> None:
    for f in (SmokeNavFilter(SmokeNavParams(), _sensor()),
              SmokeNavProbFilter(SmokeNavProbParams(threshold=0.4, use_sonar=True), _sensor())):
        out, fog, laser = _fog_run(f)
        kept_fog = fog & (out.beam_source == BeamSource.LASER)
        assert kept_fog.sum() <= 0.1 * fog.sum(), f"{f.name} kept {kept_fog.sum()} of {fog.sum()} fog returns"
        assert (out.beam_source[fog] == BeamSource.SONAR).sum() > 0.3 * fog.sum()
        # what replaced the fog is the sonar's wall, not the fog; the wall outside the fog is the laser's
        rep = out.beam_source == BeamSource.SONAR
        assert (out.scan.ranges[rep] > 1.5).all()
        # outside the fog the wall stays laser (Algorithm 2 drops the beams between a smoky section and the next,
        # and sections whose sonar hears nothing within the usable range when the laser has no return there)
        kept = ~fog & (out.beam_source == BeamSource.LASER)
        assert kept.sum() > 0.3 * (~fog & np.isfinite(laser)).sum()
        np.testing.assert_array_equal(out.scan.ranges[kept], laser[kept])


def test_smokenav_prob_gives_fog_little_weight_and_the_wall_nearly_full_weight() -> None:
    """With its defaults the variant keeps a doubtful hit at its confidence: what a weighted mapper takes of
    the fog is under a tenth of the fog's returns, and the wall around it keeps nearly all of its weight
    (measured 0.06 and 0.97). The prior correction (``confidence_shift=-1.85``) raises the confidence of
    the hits kept, and only that (measured 0.15 and 0.99)."""
    out, fog, laser = _fog_run(SmokeNavProbFilter(SmokeNavProbParams(), _sensor()))
    assert out.beam_confidence is not None
    w = np.where(out.beam_source == BeamSource.LASER, out.beam_confidence, 0.0)
    wall = ~fog & np.isfinite(laser)
    assert w[fog].sum() <= 0.1 * fog.sum()
    assert w[wall].sum() >= 0.9 * wall.sum()
    shifted = _fog_run(SmokeNavProbFilter(SmokeNavProbParams(confidence_shift=-1.85), _sensor()))[0]
    raw = out
    out = shifted
    assert raw.beam_confidence is not None and out.beam_confidence is not None
    kept = out.beam_source == BeamSource.LASER
    assert np.array_equal(kept, raw.beam_source == BeamSource.LASER)
    assert (out.beam_confidence[kept] > raw.beam_confidence[kept]).any()
    assert (out.beam_confidence[kept] >= raw.beam_confidence[kept]).all()
    kept = out.beam_source == BeamSource.LASER
    np.testing.assert_array_equal(out.scan.ranges[kept], _fog_run(SmokeNavProbFilter(
        SmokeNavProbParams(), _sensor()))[0].scan.ranges[kept])  # and it is deterministic


def _density_run(values: list[float], params: SmokeNavParams) -> list[int]:
    f = SmokeNavFilter(params, _sensor())
    laser, sonar = _wall_scan(), _sonar_of_wall()
    out = []
    for k, v in enumerate(values):
        t = 1_000_000_000 + k * 500_000_000
        f.apply(_frame(laser, sonar, (SmokeSample(t, v),), index=k, stamp_ns=t))
        out.append(f.regime())
    return out


def test_hysteresis_switches_at_the_rising_and_the_falling_maximum() -> None:
    p = SmokeNavParams(smoke_min=0.5, smoke_max_up=3.0, smoke_max_down=5.0)
    up = list(np.linspace(0.0, 8.0, 81))
    regimes = _density_run(up, p)
    first = regimes.index(2)
    assert up[first] > 3.0 and up[first - 1] <= 3.0, "rising: sonar only once the reading passes smoke_max_up"
    assert regimes[:first].count(1) > 0 and regimes[0] == 0
    down = up[::-1]
    regimes = _density_run(up + down, p)[len(up):]
    last = max(i for i, g in enumerate(regimes) if g == 2)
    assert down[last] > 5.0 and down[last + 1] <= 5.0, "falling: the laser returns below smoke_max_down"
    assert all(g == 2 for g in regimes[:last + 1])
    assert regimes[-1] == 0


def test_sonar_only_and_a_log_without_sonar() -> None:
    out = SmokeNavFilter(SmokeNavParams(sonar_only=True), _sensor()).apply(_frame(_wall_scan(), _sonar_of_wall()))
    assert set(np.unique(out.beam_source)) <= {BeamSource.SONAR, BeamSource.DROPPED}
    with pytest.raises(UsageError, match="no sonar"):
        SmokeNavFilter(SmokeNavParams(), _sensor(ring=None))


# --- frames carry every sample ------------------------------------------------------------------------------

def test_frames_carry_every_sonar_and_smoke_sample_once_and_the_nearest_reading() -> None:
    from smokenav.datasets.sim.simulate import simulate_trial, to_log

    log = to_log(simulate_trial("r32-arena", "smoke-late-2"), 300)
    frames = list(log)
    smoke = [s for f in frames for s in f.smoke_new]
    last = frames[-1].stamp_ns
    assert log.smoke is not None and log.sonar is not None
    want = [int(t) for t in log.smoke.stamps_ns if t <= last]
    assert [s.stamp_ns for s in smoke] == want, "each smoke sample reaches exactly one frame, in stamp order"
    sonar = [r.stamp_ns for f in frames for r in f.sonar_new]
    assert sonar == [int(t) for t in log.sonar.stamps_ns if t <= last]
    for f in frames[::7]:
        prev = [r.stamp_ns for r in f.sonar_new]
        assert all(s <= f.stamp_ns for s in prev)
        near = f.sonar_nearest
        assert near is not None
        gaps = np.abs(log.sonar.stamps_ns - f.stamp_ns)
        assert abs(near.stamp_ns - f.stamp_ns) == gaps.min()


def test_ring_comes_from_tf_static_and_a_user_ring_passes_through(tmp_path: Path) -> None:
    from smokenav.datasets.open import open_log
    from smokenav.datasets.sim.simulate import simulate_trial, write_simulation

    bag = write_simulation(simulate_trial("mrl-arena", "1"), tmp_path / "a.bag")["bag"]
    log = open_log(bag)
    assert log.sonar is not None and log.sonar.ring.source == "tf_static:/tf_static"
    for a, b in zip(log.sonar.ring.transducers, RING.transducers, strict=True):
        np.testing.assert_allclose(a.as_array(), b.as_array(), atol=1e-6)
    mine = dataclasses.replace(RING, beam_width=math.radians(25.0), max_range=3.0, source="user")
    log2 = open_log(bag, sonar_ring=mine)
    assert sensor_setup(log2).sonar_ring == mine


# --- bag to bag ------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("fmt", ["ros1", "ros2"])
def test_filter_bag_round_trip_is_exact(tmp_path: Path, fmt: str) -> None:
    from rosbags.highlevel import AnyReader
    from smokenav.algorithms.filterbag import filter_bag
    from smokenav.algorithms.odometry import OdometryMapper
    from smokenav.algorithms.runner import Stage, run_mapper
    from smokenav.datasets.open import open_log
    from smokenav.datasets.sim.simulate import simulate_trial, write_simulation
    from smokenav.datasets.topics import TopicConfig

    sim = simulate_trial("r32-arena", "smoke-late-2")
    sim.scans = sim.scans[:250]
    src = write_simulation(sim, tmp_path / ("in.bag" if fmt == "ros1" else "in"), fmt=fmt)["bag"]
    stage = Stage("smokenav-prob", SmokeNavProbFilter, SmokeNavProbParams())
    dst = tmp_path / ("out.bag" if fmt == "ros1" else "out")
    res = filter_bag(src, dst, [stage])
    assert res.format == fmt and res.scans == 250 and res.beams[1] + res.beams[2] > 0

    def messages(p: Path) -> dict[str, list[tuple[int, bytes]]]:
        out: dict[str, list[tuple[int, bytes]]] = {}
        with AnyReader([p]) as r:
            for c, t, raw in r.messages():
                out.setdefault(c.topic, []).append((t, bytes(raw)))
        return out

    a, b = messages(src), messages(dst)
    assert set(b) == set(a) | {"/scan_raw", "/scan_confidence"}  # smokenav-prob gives per-beam confidences
    for topic in a:
        if topic != "/scan":
            assert b[topic] == a[topic], f"{topic} changed"
    assert b["/scan_raw"] == a["/scan"], "the original scans are kept byte for byte"
    assert [t for t, _ in b["/scan"]] == [t for t, _ in a["/scan"]]
    assert [t for t, _ in b["/scan_confidence"]] == [t for t, _ in a["/scan"]]
    assert b["/scan"] != a["/scan"]
    # a mapper on OUT gives the map of the mapper behind the filter on IN, bit for bit
    mapper = Stage("odometry", OdometryMapper, OdometryMapper.Params())
    direct = run_mapper(open_log(src), mapper, 0, [stage])
    via_bag = run_mapper(open_log(dst), mapper, 0)
    assert np.array_equal(direct.output.grid.prob, via_bag.output.grid.prob, equal_nan=True)
    assert np.array_equal(direct.output.trajectory.poses, via_bag.output.trajectory.poses)
    alone = run_mapper(open_log(src), mapper, 0)
    assert not np.array_equal(alone.output.grid.prob, via_bag.output.grid.prob, equal_nan=True)
    # the confidences are what the mapper weighted by: without them the same filtered ranges map differently
    unweighted = run_mapper(open_log(dst, topics=TopicConfig(confidence="/none")), mapper, 0)
    assert not np.array_equal(unweighted.output.grid.prob, via_bag.output.grid.prob, equal_nan=True)


def test_filter_command_refuses_to_write_over_its_input(tmp_path: Path) -> None:
    from smokenav.datasets.sim.simulate import simulate_trial, write_simulation

    from smokenav.cli.main import main

    sim = simulate_trial("mrl-arena", "1")
    sim.scans = sim.scans[:20]
    src = write_simulation(sim, tmp_path / "in.bag")["bag"]
    before = src.read_bytes()
    assert main(["filter", str(src), "-o", str(src), "--filter", "smokenav"]) == 2
    out = tmp_path / "out.bag"
    out.write_bytes(b"keep")
    assert main(["filter", str(src), "-o", str(out), "--filter", "smokenav"]) == 2
    assert out.read_bytes() == b"keep"
    assert main(["filter", str(src), "-o", str(out), "--filter", "smokenav", "--overwrite", "--json"]) == 0
    assert src.read_bytes() == before and out.stat().st_size > 1000
    assert (tmp_path / "out.bag.manifest.json").exists()
    assert main(["filter", str(src), "-o", str(tmp_path / "x.bag"), "--filter", "smokenav", "--set",
                 "smokenav.nope=1"]) == 2


# --- the contract and the simulated smoke ------------------------------------------------------------------

class TestSonarScanContract(FilterContract):
    filter = SonarScanFilter


class TestSmokeNavContract(FilterContract):
    filter = SmokeNavFilter


class TestSmokeNavProbContract(FilterContract):
    filter = SmokeNavProbFilter


def test_r32_smoke_trials_use_a_lagged_noisy_density_sensor_and_keep_an_ideal_variant() -> None:
    from smokenav.datasets.sim.simulate import simulate_trial
    from smokenav.datasets.sim.worlds import IDEAL_SMOKE_SENSOR

    study = simulate_trial("r32-arena", "smoke-late-1")
    ideal = simulate_trial("r32-arena", "smoke-late-1", [IDEAL_SMOKE_SENSOR])
    t = (study.smoke_stamps - study.smoke_stamps[0]) / 1e9
    on = np.flatnonzero(ideal.smoke_values > 0)
    assert on.size and ideal.smoke_values[: on[0]].max() == 0.0, "the ideal sensor reads 0 before the smoke"
    assert np.abs(study.smoke_values[: on[0]]).max() > 0, "the study's sensor is noisy"
    # fast rise: within 10 s of reaching the smoke the lagged sensor has caught most of it up
    k = on[0]
    j = int(np.searchsorted(t, t[k] + 10.0))
    assert study.smoke_values[k] < ideal.smoke_values[k]
    assert study.smoke_values[j] > 0.6 * ideal.smoke_values[j]
    # slow decay: after leaving the smoke the lagged reading stays high
    gone = np.flatnonzero((ideal.smoke_values == 0) & (np.arange(t.size) > k))
    if gone.size:
        assert study.smoke_values[gone[0] + 4] > 0.5 * ideal.smoke_values[gone[0] - 1]
    # the laser is the same in both: only the density sensor differs
    for a, b in zip(study.scans[::50], ideal.scans[::50], strict=True):
        np.testing.assert_array_equal(a.ranges, b.ranges)


def test_dense_smoke_is_an_almost_solid_obstacle_and_light_smoke_scatters() -> None:
    from smokenav.datasets.sim.simulate import simulate_trial
    from smokenav.datasets.sim.world import SmokeZone

    sim = simulate_trial("r32-arena", "smoke-early")
    inside = [s for s, p in zip(sim.scans, sim.truth.poses, strict=True)
              if 4.9 < p[0] < 8.8 and 3.2 < p[1] < 9.5 and (s.stamp_ns - sim.scans[0].stamp_ns) > 30e9]
    assert len(inside) > 50
    r = np.stack([s.ranges for s in inside]).astype(float)
    assert (np.isfinite(r) & (r < 1.0)).mean() > 0.6, "dense smoke: most beams return within a metre"
    # light smoke: fewer short returns, and the short ones scatter from scan to scan
    light = dataclasses.replace(SmokeZone(4.7, 3.0, 9.0, 9.7, extinction=0.4, rise_s=0.0))
    from smokenav.datasets.sim.effects import parse_effect
    from smokenav.datasets.sim.robot import drive
    from smokenav.datasets.sim.simulate import SimConfig, simulate
    from smokenav.datasets.sim.worlds import scenario

    sc = scenario("r32-arena")
    tr = sc.trial("smoke-early")
    lsim = simulate(sc.world, drive(tr.start, tr.waypoints), (light,), SimConfig(effects=(parse_effect("smoke"),)))
    lin = [s for s, p in zip(lsim.scans, lsim.truth.poses, strict=True) if 4.9 < p[0] < 8.8 and 3.2 < p[1] < 9.5]
    lr = np.stack([s.ranges for s in lin]).astype(float)
    short = np.isfinite(lr) & (lr < 1.0)
    assert 0.02 < short.mean() < 0.5
    assert (~np.isfinite(lr)).mean() > (~np.isfinite(r)).mean() * 0.0  # dropouts exist in light smoke too
    assert np.isposinf(lr).any()


@pytest.mark.slow
def test_gmapping_loses_its_pose_in_smoke_and_the_layer_keeps_it() -> None:
    """End to end on the r32 trial with smoke in the last zone: gmapping alone drifts by metres; behind the
    probabilistic layer it stays within a quarter of that. The odometry baseline would pass neither half:
    its ATE is zero here (ideal odometry), so this is a test of the layer, not of dead reckoning. gmapping takes
    every match here (``matchEvidence=0``, openslam_gmapping's rule): by default it finds these perfect wheels
    perfect and follows them (ATE 1e-9 m), smoke or not, and the trial would then test nothing of the layer."""
    from smokenav.algorithms.gmapping import GmappingMapper
    from smokenav.algorithms.runner import Stage, run_mapper
    from smokenav.datasets.open import open_log, simulated_log, simulation_truth
    from smokenav.datasets.registry import cache_dir
    from smokenav.metrics.trajectory import ate

    from smokenav.core.trajectory import Trajectory2D

    bag = simulated_log("sim:r32-arena:smoke-late-1", cache_dir())
    truth = Trajectory2D.from_tum(simulation_truth(bag)[1])
    mapper = Stage("gmapping", GmappingMapper, GmappingMapper.Params(matchEvidence=0.0))
    alone = ate(run_mapper(open_log(bag), mapper, 0).output.trajectory, truth).translation_m.rmse
    layer = Stage("smokenav-prob", SmokeNavProbFilter, SmokeNavProbParams())
    fused = ate(run_mapper(open_log(bag), mapper, 0, [layer]).output.trajectory, truth).translation_m.rmse
    assert alone > 0.5
    assert fused < 0.25 * alone
