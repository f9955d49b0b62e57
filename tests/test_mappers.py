"""Built-in mappers: contract, accuracy on an ideal known world, determinism, per-scan poses."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from smokenav.algorithms.api import sensor_setup
from smokenav.algorithms.coreslam import CoreSlamMapper, CoreSlamParams
from smokenav.algorithms.filters import RangeLimitFilter
from smokenav.algorithms.hector import HectorMapper, HectorParams
from smokenav.algorithms.odometry import OdometryMapper, OdometryParams
from smokenav.algorithms.runner import Stage, run_mapper
from smokenav.cli.main import main
from smokenav.core.log import ArrayScanSource
from smokenav.core.scan import LaserScan
from smokenav.core.trajectory import Trajectory2D
from smokenav.datasets.sim.simulate import simulate_trial, to_log
from smokenav.metrics.mapscore import score_map
from smokenav.metrics.trajectory import ate
from smokenav.testing import FilterContract, MapperContract


class TestHectorContract(MapperContract):
    mapper = HectorMapper


class TestCoreSlamContract(MapperContract):
    mapper = CoreSlamMapper


class TestCoreSlamDeterministicContract(MapperContract):
    mapper = CoreSlamMapper
    params = CoreSlamParams(search="pattern")


class TestOdometryContract(MapperContract):
    mapper = OdometryMapper


class TestRangeLimitContract(FilterContract):
    filter = RangeLimitFilter


@pytest.fixture(scope="module")
def arena():
    sim = simulate_trial("mrl-arena", "1", seed=0)
    return sim, to_log(sim)


def run(log, cls, params, seed=0):
    return run_mapper(log, Stage(cls.name, cls, params), seed)


@pytest.fixture(scope="module", params=["1", "2", "3"])
def arena_trial(request):
    sim = simulate_trial("mrl-arena", request.param, seed=0)
    return sim, to_log(sim)


# Bounds on every ideal mrl-arena trial: kNN error <= 6 ground-truth cells (0.06 m at 0.01 m/cell). The
# score resamples the 0.05 m map by its cell centres, so a perfect 0.05 m rendering already scores 2.6 cells;
# this is the earlier bound of 4 cells under area carrying (where the perfect rendering scored 0.23), moved
# by that difference, not widened. The kNN metric never penalises spurious walls, so the reverse error is
# bounded too: by 2 cells for hector, and by one map cell (5) for coreslam, whose hole map draws every
# wall as a valley hole_width wide. The trajectory is held to an ATE bound. coreslam runs as tinySLAM, every scan
# searched and taken as it is (match_evidence=0, odometry_fusion off, latency 0, beam order; fused, perfect wheels
# would leave the searches nothing to show): by default, with these perfect wheels, it takes the odometry's path
# (ATE 0, see test_coreslam_keeps_perfect_wheels_...), and its hole map drawn at the true poses scores 4.27 /
# 4.82 / 6.05 cells on trials 1-3, against 3.78 / 5.35 / 4.97 searched: the renderer's error, not the poses'.
@pytest.mark.parametrize("cls,params,reverse_cells,ate_m", [
    (HectorMapper, HectorParams(), 2.0, 0.02),
    (CoreSlamMapper, CoreSlamParams(match_evidence=0.0, odometry_fusion=False, latency=0, draw_order="beam"), 5.0,
     0.05),
    (CoreSlamMapper, CoreSlamParams(search="pattern", match_evidence=0.0, odometry_fusion=False, latency=0,
                                    draw_order="beam"), 5.0, 0.05),
])
def test_map_of_the_ideal_arena_scores_within_bounds(arena_trial, cls, params, reverse_cells, ate_m) -> None:
    sim, log = arena_trial
    r = run(log, cls, params)
    s = score_map(r.output.grid, sim.world.ground_truth_map())
    assert s.converged
    assert s.knn_error_cells <= 6.0 and s.reverse_error_cells <= reverse_cells, s.as_dict()
    e = ate(r.output.trajectory, sim.truth)
    assert e.matched == len(log)
    assert e.translation_m.rmse <= ate_m


def test_hector_map_is_within_a_cell_both_ways_on_the_ideal_arena(arena) -> None:
    sim, log = arena
    s = score_map(run(log, HectorMapper, HectorParams()).output.grid, sim.world.ground_truth_map())
    # hector's walls are two 0.05 m cells thick, so it scores below a perfect one-cell rendering (2.6 cells)
    assert s.knn_error_cells <= 2.5 and s.reverse_error_cells <= 2.0 and s.precision >= 0.8


def test_odometry_baseline_follows_ideal_odometry_exactly(arena) -> None:
    sim, log = arena
    r = run(log, OdometryMapper, OdometryParams())
    e = ate(r.output.trajectory, sim.truth)
    assert e.translation_m.max <= 1e-9 and e.rotation_rad.max <= 1e-9


def test_unprocessed_scans_get_the_last_pose_plus_the_odometry_increment(arena) -> None:
    _, log = arena
    raw = list(log.source.iter_scans())[:120]
    g = raw[0].geometry
    for k in range(60, 66):  # six scans with nothing usable
        raw[k] = LaserScan(raw[k].stamp_ns, np.full(g.beams, np.nan, np.float32), g)
    cut = dataclasses.replace(log, source=ArrayScanSource(tuple(raw)))
    r = run(cut, HectorMapper, HectorParams(use_odometry=True))
    t = r.output.trajectory
    assert r.output.scans_processed == 114 and len(t) == 120
    odom, _, _ = cut.odometry_at_scans()
    from smokenav.core.geometry import se2_between, se2_compose

    for k in range(60, 66):
        expect = se2_compose(t.poses[59], se2_between(odom[59], odom[k]))
        np.testing.assert_allclose(t.poses[k], expect, atol=1e-12)


def test_rmhc_depends_on_the_seed_and_the_deterministic_search_does_not(arena) -> None:
    _, log = arena
    cut = dataclasses.replace(log, source=ArrayScanSource(tuple(list(log.source.iter_scans())[:150])))
    a = run(cut, CoreSlamMapper, CoreSlamParams(), seed=1).output.trajectory.poses
    b = run(cut, CoreSlamMapper, CoreSlamParams(), seed=2).output.trajectory.poses
    assert not np.array_equal(a, b)
    p = CoreSlamParams(search="pattern")
    c = run(cut, CoreSlamMapper, p, seed=1).output.trajectory.poses
    d = run(cut, CoreSlamMapper, p, seed=2).output.trajectory.poses
    assert np.array_equal(c, d)


def test_coreslam_keeps_perfect_wheels_and_its_searches_past_noisy_ones() -> None:
    """``match_evidence`` (gmapping's witness, :mod:`smokenav.algorithms.pathwitness`). On the ideal mrl-arena
    the witness trusts the odometry at its first judgement: coreslam takes the odometry's path and hole map, and
    searches no more (ATE under 1 mm where every scan searched leaves 23 mm). With the catalogue's default wheel
    noise no update is on the odometry, and the run is the one without the witness, bit for bit."""
    from smokenav.algorithms.evidence import EvidenceRule

    warmup = EvidenceRule(CoreSlamParams().match_evidence).warmup
    for effects in ([], ["odom-random"]):
        sim = simulate_trial("mrl-arena", "1", effects, seed=0)
        log = to_log(sim)
        out = run(log, CoreSlamMapper, CoreSlamParams()).output
        bare = run(log, CoreSlamMapper, CoreSlamParams(match_evidence=0.0)).output
        assert "match_evidence" not in bare.info
        info = out.info
        if not effects:
            assert info["witness_adopted"], info
            assert info["odometric_updates"] == info["evidence_updates"] - (warmup - 1) > 5, info
            assert info["score_evaluations"] < 0.5 * bare.info["score_evaluations"], "no search once trusted"
            assert ate(out.trajectory, sim.truth).translation_m.rmse < 1e-3
            assert ate(bare.trajectory, sim.truth).translation_m.rmse > 0.01, "the test must fail without it"
        else:
            assert info["odometric_updates"] == 0 and not info["witness_adopted"], info
            np.testing.assert_array_equal(out.trajectory.poses, bare.trajectory.poses)


def test_latency_delays_map_integration(arena) -> None:
    _, log = arena
    frames = list(log)[:30]
    m0 = CoreSlamMapper(CoreSlamParams(latency=0), sensor_setup(log), 0)
    m5 = CoreSlamMapper(CoreSlamParams(latency=5), sensor_setup(log), 0)
    for f in frames[:4]:
        m0.process(f)
        m5.process(f)
    assert m0.map is not None and m0.map.seen.any()
    assert m5.map is not None and not m5.map.seen.any()  # nothing drawn before the 6th scan
    assert len(m5.pending) == 4


def _expected_revision() -> str:
    """What the manifest must say: this checkout's HEAD (and whether it is dirty), or "unknown" outside git."""
    import subprocess
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True)
    if head.returncode != 0:
        return "unknown"
    dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                           capture_output=True, text=True).stdout.strip()
    return head.stdout.strip() + ("-dirty" if dirty else "")


def test_same_seed_gives_identical_files_through_the_cli(tmp_path) -> None:
    outs = []
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        d = tmp_path / name
        # wheel noise: with perfect wheels coreslam takes the odometry (match_evidence) whatever the seed
        assert main(["run", "coreslam", "sim:mrl-arena+odom-random", "--seed", str(seed), "-o", str(d)]) == 0
        outs.append(d)
    a, b, c = outs
    for f in ("map.pgm", "map.yaml", "trajectory.tum"):
        assert (a / f).read_bytes() == (b / f).read_bytes(), f
    assert (a / "trajectory.tum").read_bytes() != (c / "trajectory.tum").read_bytes()
    run_json = json.loads((a / "run.json").read_text())
    for key in ("cpu_s", "peak_rss_mb", "scans", "scans_processed", "seed", "environment"):
        assert key in run_json
    assert run_json["seed"] == 3 and run_json["mapper"]["params"]["hole_width"] == 0.6
    assert run_json["log"]["sha256"] and len(run_json["log"]["sha256"]) == 64
    assert run_json["environment"]["git_revision"] == _expected_revision()
    assert run_json["scans"] == len(Trajectory2D.from_tum(a / "trajectory.tum"))
    assert run_json["cpu_s"] > 0 and run_json["peak_rss_mb"] > 0
    timing = (a / "timing.csv").read_text().splitlines()
    assert timing[0] == "stamp_ns,cpu_us" and len(timing) == run_json["scans"] + 1


def test_run_help_lists_the_mapper_parameters_with_units(capsys) -> None:
    assert main(["run", "hector", "--help"]) == 0
    out = capsys.readouterr().out
    assert "map_resolution" in out and "0.05 m" in out and "use_odometry" in out and "False" in out
    assert main(["run", "--help"]) == 0


@pytest.mark.parametrize("args,needle", [
    (["--set", "no_such=1"], "no parameter 'no_such'"),
    (["--set", "map_levels=two"], "map_levels is an integer"),
    (["--set", "map_resolution=-1"], "below its minimum"),
    (["--set", "range-limit.max_range=2"], "not one of the --filter names"),
])
def test_bad_settings_are_one_line_usage_errors(tmp_path, capsys, args, needle) -> None:
    assert main(["run", "hector", "sim:mrl-arena", "-o", str(tmp_path / "x"), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1


def test_unknown_mapper_is_named(tmp_path, capsys) -> None:
    assert main(["run", "slam9000", "sim:mrl-arena", "-o", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "no mapper named 'slam9000'" in err and "hector" in err


def test_filters_run_before_the_mapper_and_are_recorded(tmp_path) -> None:
    d = tmp_path / "r"
    assert main(["run", "odometry", "sim:mrl-arena", "--filter", "range-limit", "--set", "range-limit.max_range=1.5",
                 "--set", "no_return_clear=1.5", "-o", str(d)]) == 0
    rj = json.loads((d / "run.json").read_text())
    assert rj["filters"] == [{"name": "range-limit", "params": {"max_range": 1.5}}]
    from smokenav.core.grid import OccupancyGrid

    full = tmp_path / "full"
    assert main(["run", "odometry", "sim:mrl-arena", "-o", str(full)]) == 0
    # a 1.5 m laser sees less of the arena than a 5.6 m one
    assert OccupancyGrid.load(d / "map.yaml").occupied().sum() < OccupancyGrid.load(full / "map.yaml").occupied().sum()


def test_coreslam_without_search_keeps_the_odometry_poses(arena) -> None:
    sim, log = arena
    r = run(log, CoreSlamMapper, CoreSlamParams(search="none"))
    e = ate(r.output.trajectory, sim.truth, align=False)
    first = sim.truth.poses[0]
    # poses start at the origin; relative to the first they equal the (ideal) odometry
    from smokenav.core.geometry import se2_between

    rel = se2_between(np.repeat(first[None], len(sim.truth), 0), sim.truth.poses)
    np.testing.assert_allclose(r.output.trajectory.poses, rel, atol=1e-9)
    assert e.matched == len(log)


def test_a_mapper_that_raises_becomes_one_error_naming_scan_and_call(arena) -> None:
    from smokenav.core.errors import MapperError

    class Exploding(OdometryMapper):
        name = "exploding"

        def process(self, frame):
            if frame.index == 7:
                raise ZeroDivisionError("division by zero\nsecond line")
            return super().process(frame)

    _, log = arena
    with pytest.raises(MapperError) as info:
        run(log, Exploding, OdometryParams())
    text = str(info.value)
    assert "exploding" in text and "process() on scan 7" in text and "ZeroDivisionError: division by zero" in text
    assert "\n" not in text


@pytest.mark.parametrize("cls", [HectorMapper, CoreSlamMapper, OdometryMapper])
def test_intermediate_state_is_the_current_pose_and_map(arena, cls) -> None:
    from smokenav.algorithms.api import Inspectable

    from smokenav.core.grid import OccupancyGrid

    _, log = arena
    m = cls(cls.Params(), sensor_setup(log), 0)
    assert isinstance(m, Inspectable)
    last = None
    for f in list(log)[:40]:
        last = m.process(f)
    st = m.state()
    assert st["pose"] == last and isinstance(st["grid"], OccupancyGrid) and st["grid"].occupied().any()


def test_hector_with_the_studys_five_levels_tracks_the_ideal_arena(arena) -> None:
    """Five levels over hector_mapping's default 0.025 m cells (coarsest 0.4 m), as the study ran it."""
    sim, log = arena
    r = run(log, HectorMapper, HectorParams(map_levels=5, map_resolution=0.025))
    assert ate(r.output.trajectory, sim.truth).translation_m.max <= 0.05


def test_realtime_playback_follows_the_log_clock(arena) -> None:
    _, log = arena
    cut = dataclasses.replace(log, source=ArrayScanSource(tuple(list(log.source.iter_scans())[:16])))
    r = run_mapper(cut, Stage("odometry", OdometryMapper, OdometryParams()), 0, realtime=True)
    fast = run_mapper(cut, Stage("odometry", OdometryMapper, OdometryParams()), 0)
    assert r.wall_s >= cut.duration_s * 0.98 > 1.0 > fast.wall_s
    assert np.array_equal(r.output.trajectory.poses, fast.output.trajectory.poses)


def test_peak_memory_is_the_workers_high_water_and_the_mappers_share_is_what_it_added() -> None:
    """ru_maxrss sees every allocation, however short-lived; the share is the high-water mark above what the
    process held when mapping started (the parent's polling missed short peaks)."""
    import numpy as np
    from smokenav.algorithms.odometry import OdometryMapper
    from smokenav.algorithms.params import base_params
    from smokenav.algorithms.runner import Stage, run_mapper
    from smokenav.datasets.open import open_log

    class Spiky(OdometryMapper):
        name = "spiky"

        def process(self, frame):
            if frame.index == 3:
                a = np.ones(40_000_000)  # 320 MB, touched, freed at once
                a[::512] += 1.0
                del a
            return super().process(frame)

    log = open_log("sim:mrl-arena")
    spiky = run_mapper(log, Stage("spiky", Spiky, base_params(Spiky, None, "spiky")), 0).summary()
    assert spiky["mapper_rss_mb"] >= 300, spiky
    assert spiky["peak_rss_mb"] >= spiky["mapper_rss_mb"]


@pytest.mark.parametrize("ahead", [1, 6])
def test_read_ahead_hands_every_frame_over_in_order(arena, monkeypatch, ahead) -> None:
    """Frames are decoded in chunks before they are mapped (runner.READ_AHEAD); any chunk size, one that
    does not divide the log included, gives the mapper every frame in order and the same map."""
    from smokenav.algorithms import runner

    _, log = arena
    params = HectorMapper.Params()
    default = run(log, HectorMapper, params)
    monkeypatch.setattr(runner, "READ_AHEAD", ahead)
    res = run(log, HectorMapper, params)
    assert len(log) % 6 != 0 and res.scans == len(log)
    assert np.array_equal(res.scan_stamps_ns, np.array([f.stamp_ns for f in log]))
    assert np.array_equal(res.output.trajectory.poses, default.output.trajectory.poses)
    assert np.array_equal(res.output.grid.prob, default.output.grid.prob, equal_nan=True)
