"""Generated worlds: deterministic in the seed, drivable, revisiting, and usable as ``sim:`` specs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from smokenav.datasets import open_log
from smokenav.datasets.open import simulated_log
from smokenav.datasets.sim.generate import KINDS, ROUTE_CLEARANCE, generated_scenario
from smokenav.datasets.sim.robot import drive
from smokenav.datasets.sim.sensors import LASER_MODELS
from smokenav.datasets.sim.worlds import scenario

from smokenav.core.errors import UsageError


@pytest.mark.parametrize("kind", KINDS)
def test_routes_are_drivable_and_revisit_places(kind: str) -> None:
    for seed in (0, 1, 2):
        sc = generated_scenario(f"gen-{kind}-{seed}")
        tr = sc.trials["tour"]
        m = drive(tr.start, tr.waypoints)
        # the robot reached the last waypoint rather than running out of time
        assert np.hypot(*(m.poses[-1, :2] - np.array(tr.waypoints[-1]))) < 0.2, (kind, seed)
        # a P3-DX is 0.46 m wide: the driven path (which cuts corners) keeps 0.3 m from everything
        d = sc.world.clearance(m.poses[:, :2])
        assert d.min() >= 0.3, f"gen-{kind}-{seed} passes {d.min():.2f} m from an obstacle"
        # a revisit: some pose comes within 0.5 m of one at least 15 m of travel earlier
        step = np.hypot(*np.diff(m.poses[:, :2], axis=0).T)
        s = np.concatenate(([0.0], np.cumsum(step)))
        idx = np.searchsorted(s, np.arange(0.0, s[-1], 0.25))
        p, si = m.poses[idx, :2], s[idx]
        close = np.hypot(*(p[:, None] - p[None]).transpose(2, 0, 1)) < 0.5
        assert (close & (si[:, None] - si[None] > 15.0)).any(), f"gen-{kind}-{seed} never revisits a place"
        assert m.duration < 900.0


def test_the_same_name_gives_the_same_world_and_seeds_differ() -> None:
    for kind in KINDS:
        a, b = generated_scenario(f"gen-{kind}-5"), generated_scenario(f"gen-{kind}-5")
        np.testing.assert_array_equal(a.world.segments, b.world.segments)
        assert a.trials["tour"].waypoints == b.trials["tour"].waypoints
        c = generated_scenario(f"gen-{kind}-6")
        assert c.world.segments.shape != a.world.segments.shape or not np.array_equal(c.world.segments,
                                                                                      a.world.segments)


def test_the_waypoint_polyline_keeps_the_route_clearance() -> None:
    from smokenav.datasets.sim.generate import _route_clearance

    for kind in KINDS:
        for seed in range(10):
            sc = generated_scenario(f"gen-{kind}-{seed}")
            tr = sc.trials["twice"]
            assert _route_clearance(sc.world, (tr.start.x, tr.start.y), list(tr.waypoints)) >= ROUTE_CLEARANCE


def test_repeated_rooms_are_identical() -> None:
    """Perceptual aliasing: every room on a side has the same width (partitions evenly spaced)."""
    w = generated_scenario("gen-repeated-rooms-3").world
    seg = w.segments
    vertical = np.isclose(seg[:, 0], seg[:, 2]) & (np.abs(seg[:, 3] - seg[:, 1]) > 2.5)
    xs = np.unique(np.round(seg[vertical, 0], 6))
    gaps = np.diff(xs)
    assert gaps.size >= 3
    # both sides share the spacing when they start at x = 0; any partition spacing is a multiple of one width
    width = gaps.min()
    np.testing.assert_allclose(gaps / width, np.round(gaps / width), atol=1e-6)


def test_bad_generated_names_are_explained() -> None:
    for bad in ("gen-office", "gen-foo-1", "gen-office-x", "gen--3"):
        with pytest.raises(UsageError, match="gen-KIND-SEED"):
            scenario(bad)


def test_sim_spec_takes_a_generated_world_and_a_laser(tmp_path) -> None:
    bag = simulated_log("sim:gen-corridor-1:tour@180-512", tmp_path)
    log = open_log(str(bag))
    g = log.sensor.geometry if hasattr(log, "sensor") else next(iter(log)).scan.geometry
    assert g.beams == 512 and g.range_max == pytest.approx(8.0)
    assert abs(g.angle_max - g.angle_min - np.pi) < 1e-6
    with pytest.raises(UsageError, match="unknown laser"):
        simulated_log("sim:gen-corridor-1:tour@nope", tmp_path)


@pytest.mark.parametrize("name", sorted(LASER_MODELS))
def test_laser_models_have_their_geometry(name: str) -> None:
    g = LASER_MODELS[name].geometry()
    fov = g.angle_increment * (g.beams - 1)
    expected = {"urg-240": (682, 240.0), "180-512": (512, 180.0), "utm-270": (1081, 270.0), "360": (720, 359.5)}
    beams, deg = expected[name]
    assert g.beams == beams
    assert np.degrees(fov) == pytest.approx(deg, abs=1.0)  # the URG-04LX spans 681 steps of 0.3516 deg
    assert g.time_increment * g.beams <= g.scan_time + 1e-12  # the sweep fits in the scan period


def _simulate_in(cache: str) -> str:
    from pathlib import Path

    return str(simulated_log("sim:gen-corridor-1:tour@180-512", Path(cache)))


def test_concurrent_callers_simulate_a_log_once_and_publish_it_complete(tmp_path) -> None:
    """Two processes asking for the same simulated log at once (bench workers, parallel tests) both get the
    same complete log: before, both wrote one partial file and one renamed the other's half-written bag."""
    import multiprocessing as mp

    from smokenav.datasets.open import simulation_truth

    with mp.get_context("spawn").Pool(2) as pool:
        a, b = pool.map(_simulate_in, [str(tmp_path), str(tmp_path)])
    assert a == b
    bag = Path(a)
    assert len(open_log(a)) > 100
    assert all(p.is_file() for p in simulation_truth(bag))
    assert sorted(p.name for p in (tmp_path / "sim").iterdir() if not p.name.startswith(".")) == sorted(
        {bag.name, *(p.name for p in simulation_truth(bag)), bag.stem + "_map.pgm", bag.stem + "_manifest.json"})
    assert not [p for p in (tmp_path / "sim").iterdir() if p.is_dir()]  # no private folder left behind
    # a log whose truth is missing (simulated by an older version, interrupted after the bag) is simulated again
    simulation_truth(bag)[1].unlink()
    before = bag.read_bytes()
    assert simulated_log("sim:gen-corridor-1:tour@180-512", tmp_path) == bag
    assert simulation_truth(bag)[1].is_file() and bag.read_bytes() == before  # deterministic
