"""Sim-to-real diagnosis: the twin is faithful, "where" names the stage of a withheld effect, and says nothing
of an effect-free log."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
from smokenav.datasets import open_log
from smokenav.datasets.sim.gridworld import GridWorld
from smokenav.datasets.sim.robot import DriveParams, drive, motion_from_poses
from smokenav.datasets.sim.sensors import LASER_MODELS, RobotSensors
from smokenav.datasets.sim.simulate import (
    SimConfig,
    simulate,
    simulate_trial,
    to_log,
    write_simulation,
)
from smokenav.datasets.sim.worlds import scenario
from smokenav.diagnose.compare import Statistic, block_indices, measure
from smokenav.diagnose.twin import build_twin
from smokenav.diagnose.where import where

from smokenav.core.grid import OccupancyGrid
from smokenav.core.log import Log
from smokenav.core.trajectory import Trajectory2D


def _sim(world: str, effects: list[str], seconds: float = 40.0, laser: str = "urg-240", seed: int = 3,
         trial: str | None = None):
    from dataclasses import replace

    sc = scenario(world)
    tr = sc.trial(trial)
    m = drive(tr.start, tr.waypoints, DriveParams(max_duration_s=seconds))
    sensors = replace(RobotSensors(sonar=None), laser=LASER_MODELS[laser])
    from smokenav.datasets.sim.effects import parse_effect

    return sc, simulate(sc.world, m, tr.smoke if "smoke" in effects else (),
                        SimConfig(sensors, tuple(parse_effect(e) for e in effects), seed))


@pytest.mark.parametrize("truth_at", ["scans", "20 Hz"])
def test_the_twin_of_an_ideal_log_reproduces_its_ranges_within_the_grid_resolution(tmp_path, truth_at: str) -> None:
    """The twin built from the written PGM map and a truth (all a user has) matches the ideal log's ranges, whether
    the truth is stamped at the scans (TUM) or at its own 20 Hz (interpolated)."""
    sim = simulate_trial("gen-office-2", "tour", drive_params=DriveParams(max_duration_s=40.0),
                         sensors=RobotSensors(sonar=None))
    paths = write_simulation(sim, tmp_path / "ideal.bag")
    log = open_log(str(paths["bag"]))
    grid = OccupancyGrid.load(paths["map"])
    if truth_at == "scans":
        truth = Trajectory2D.from_tum(paths["truth"])
    else:  # 20 Hz, 7 ms off every scan stamp
        stamps = sim.gt_stamps[:-1] + 7_000_000
        truth = Trajectory2D(stamps, _poses_at(sim, stamps))
    assert truth_at == "scans" or not np.isin(truth.stamps_ns, log.scan_stamps_ns).any()
    twin, cov = build_twin(log, GridWorld("office", grid), truth)
    keep = np.isin(log.scan_stamps_ns, [s.stamp_ns for s in twin.scans])
    assert cov.scans_outside <= 2 and keep.sum() == len(twin.scans)
    log_scans = [f for f, k in zip(log, keep, strict=True) if k]
    real = np.stack([f.scan.ranges for f in log_scans])
    tw = np.stack([s.ranges for s in twin.scans])
    assert np.mean(np.isfinite(real) == np.isfinite(tw)) > 0.99
    both = np.isfinite(real) & np.isfinite(tw)
    err = np.abs(real[both] - tw[both])
    res = grid.resolution
    assert np.median(err) <= res
    assert np.mean(err <= res) > 0.85  # the rest graze corners and depth edges a cell away
    assert np.mean(err <= 3 * res) > 0.97


def _poses_at(sim, stamps_ns):
    from smokenav.core.tracks import PoseTrack

    return PoseTrack(sim.gt_stamps, sim.gt_poses, "map").interpolate(stamps_ns)[0]


def test_a_twin_replays_a_path_with_lateral_motion_exactly() -> None:
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.05, 0.2, 40))
    p = np.cumsum(rng.normal(0, 0.1, (40, 3)), axis=0)
    m = motion_from_poses(t, p, lateral=True)
    q = m.pose_at(t[1:] - t[0] - 1e-9)
    d = q - p[1:]
    d[:, 2] = (d[:, 2] + np.pi) % (2 * np.pi) - np.pi
    assert np.abs(d).max() < 1e-6
    unicycle = motion_from_poses(t, p).pose_at(t[1:] - t[0] - 1e-9)
    assert np.abs(unicycle[:, :2] - p[1:, :2]).max() > 0.05  # without lateral motion it cannot


@pytest.mark.parametrize("world", ["mrl-arena", "gen-loop-4"])
def test_an_effect_free_log_has_no_significant_stage(world: str) -> None:
    sc, sim = _sim(world, [], trial="tour" if world.startswith("gen") else None)
    r = where(to_log(sim), sc.world, sim.truth)
    assert not any(sig for _, _, sig in r.stage_scores()), r.stage_scores()


def test_an_effect_free_log_against_its_grid_map_has_no_significant_stage() -> None:
    sc, sim = _sim("r32-arena", [], trial="clean", seconds=60.0)
    r = where(to_log(sim), GridWorld("r32", sc.world.ground_truth_map(0.05)), sim.truth)
    assert not any(sig for _, _, sig in r.stage_scores()), [s.as_dict() for s in r.statistics if s.significant]


@pytest.mark.parametrize(("effect", "stage", "world", "laser"), [
    ("latency:s=0.08", "timing", "mrl-arena", "urg-240"),
    ("motion-distortion", "timing", "gen-clutter-1", "360"),
    ("odom-systematic:Ed=1.006,Eb=1.02", "odometry", "gen-office-3", "180-512"),
    ("odom-random", "odometry", "mrl-arena", "urg-240"),
    ("mount-offset:x=0.02,y=-0.01,yaw=0.015", "laser", "gen-clutter-1", "utm-270"),
    ("range-noise:sigma0=0.015,sigma1=0.002", "laser", "gen-loop-4", "180-512"),
    ("dropout:p=0.005,p_grazing=0.9", "laser", "mrl-arena", "360"),
    ("glass:p_pass=0.8", "environment", "glass-corridor", "urg-240"),
    ("smoke", "environment", "r32-arena", "urg-240"),
])
def test_where_names_the_stage_of_a_withheld_effect(effect: str, stage: str, world: str, laser: str) -> None:
    trial = "smoke-early" if effect == "smoke" else ("tour" if world.startswith("gen") else None)
    sc, sim = _sim(world, [effect], laser=laser, trial=trial)
    r = where(to_log(sim), sc.world, sim.truth)
    ranked = r.stage_scores()
    assert ranked[0][0] == stage and ranked[0][2], ranked


def test_the_mount_and_the_lag_are_measured_not_just_flagged() -> None:
    sc, sim = _sim("mrl-arena", ["mount-offset:x=0.02,y=-0.01,yaw=0.015", "latency:s=0.06"], laser="360")
    r = where(to_log(sim), sc.world, sim.truth)
    by = {s.name: s for s in r.statistics}
    assert by["mount x offset"].real == pytest.approx(0.02, abs=0.004)
    assert by["mount y offset"].real == pytest.approx(-0.01, abs=0.004)
    assert by["mount yaw offset"].real == pytest.approx(0.015, abs=0.003)
    assert by["scan-odometry lag"].difference == pytest.approx(0.06, abs=0.015)


def test_block_bootstrap_is_seeded_and_covers_the_units() -> None:
    a = block_indices(100, np.random.default_rng(1))
    b = block_indices(100, np.random.default_rng(1))
    np.testing.assert_array_equal(a, b)
    assert a.size == 100 and a.min() >= 0 and a.max() < 100
    x = np.random.default_rng(2).normal(1.0, 1.0, 400)
    s = measure("odometry", "mean", "1", x.size, lambda i: (float(x[i].mean()), 0.0), 0.0, seed=0)
    assert s.ci_low < 1.0 < s.ci_high  # covers the true mean
    assert s.se == pytest.approx(1 / np.sqrt(400), rel=0.5)
    assert s.significant


def test_a_difference_within_the_tolerance_is_not_significant() -> None:
    s = Statistic("laser", "x", "m", real=0.0015, twin=0.0, ci_low=0.0014, ci_high=0.0016, se=1e-5, tolerance=0.002)
    assert s.score == 0.0 and not s.significant
    s2 = Statistic("laser", "x", "m", real=0.01, twin=0.0, ci_low=0.0099, ci_high=0.0101, se=1e-5, tolerance=0.002)
    assert s2.significant and np.isfinite(s2.score)


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "smokenav.cli.main", *args], capture_output=True, text=True,
                          check=False)


def test_cli_json_is_one_line_with_the_contract(tmp_path) -> None:
    sim = simulate_trial("mrl-arena", None, ["latency:s=0.1"], drive_params=DriveParams(max_duration_s=30.0),
                         sensors=RobotSensors(sonar=None))
    bag = write_simulation(sim, tmp_path / "lat.bag")["bag"]
    out = tmp_path / "diag"
    # --refine 0: the direct estimates (the refinement is tested below, on the statistic that needs it)
    p = _cli("diagnose", str(bag), "--world", "mrl-arena", "--mappers", "odometry", "--refine", "0", "-o", str(out),
             "--json")
    assert p.returncode == 0, p.stderr
    lines = [x for x in p.stdout.splitlines() if x.strip()]
    assert len(lines) == 1
    d = json.loads(lines[0])
    assert d == json.loads((out / "diagnosis.json").read_text())
    assert d["schema"] == "smokenav.diagnosis" and d["version"] == 1
    assert next(s["name"] for s in d["stages"]) == "timing"
    for s in d["stages"]:
        assert set(s) >= {"name", "significant", "score"}
        assert s["name"] in ("odometry", "timing", "laser", "environment")
    assert d["gap"]["odometry"]["metric"] in ("ate_m", "knn_cells", "relations_m")
    assert {"log", "twin"} <= set(d["gap"]["odometry"])
    for f in ("report.md", "index.html", "heatmap.png", "lag.png", "distributions.png", "manifest.json", "twin.bag",
              "twin_map.yaml", "twin_truth.tum"):
        assert (out / f).is_file(), f
    # the twin bag reads back with the log's stamps
    tw = open_log(str(out / "twin.bag"))
    np.testing.assert_array_equal(tw.scan_stamps_ns[:5], open_log(str(bag)).scan_stamps_ns[:5])
    # the same inputs and seed give the same diagnosis
    assert d["effects"] and all(e["refinement"] is None for e in d["effects"])
    p2 = _cli("diagnose", str(bag), "--world", "mrl-arena", "--mappers", "odometry", "--refine", "0", "-o",
              str(tmp_path / "d2"), "--json")
    assert json.loads(p2.stdout) == d


def test_cli_refuses_bad_inputs_before_work(tmp_path) -> None:
    full = tmp_path / "full"
    full.mkdir()
    (full / "x").write_text("keep me")
    cases = [  # usage errors exit 2; an unknown plugin exits 1, as `smokenav run` does
        (["sim:mrl-arena", "--world", "mrl-arena", "-o", str(full)], "not empty", 2),
        (["sim:mrl-arena", "--map", str(tmp_path / "nope.yaml"), "-o", str(tmp_path / "o1")], "nope.yaml", 2),
        (["sim:mrl-arena", "--mappers", "no-such-mapper", "-o", str(tmp_path / "o2")], "no-such-mapper", 1),
        (["sim:mrl-arena", "--world", "atlantis", "-o", str(tmp_path / "o3")], "atlantis", 2),
        (["sim:mrl-arena", "--world", "mrl-arena", "--refine", "-1", "-o", str(tmp_path / "o4")], "--refine", 2),
    ]
    for args, needle, code in cases:
        p = _cli("diagnose", *args)
        assert p.returncode == code, (args, p.stderr)
        assert needle in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert (full / "x").read_text() == "keep me"


def test_grid_rays_hit_a_wall_within_a_cell() -> None:
    """Property (Hypothesis): from anywhere in a walled grid room, any ray ends within one cell of the wall."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from smokenav.core.geometry import Pose2D

    res = 0.05
    n = 80  # a 4 m room, walls one cell thick
    prob = np.zeros((n, n), dtype=np.float32)
    prob[0, :] = prob[-1, :] = prob[:, 0] = prob[:, -1] = 1.0
    gw = GridWorld("box", OccupancyGrid(prob, res, Pose2D(0.0, 0.0, 0.0)))

    @settings(deadline=None)  # the first call compiles the traversal
    @given(st.floats(0.3, 3.7), st.floats(0.3, 3.7), st.floats(-np.pi, np.pi))
    def check(x: float, y: float, a: float) -> None:
        d, idx, _, _ = gw.cast(np.array([[x, y]]), np.array([a]))
        # the inner faces of the walls are at res and 4 - res
        c, s = np.cos(a), np.sin(a)
        tx = ((n - 1) * res - x) / c if c > 1e-9 else (res - x) / c if c < -1e-9 else np.inf
        ty = ((n - 1) * res - y) / s if s > 1e-9 else (res - y) / s if s < -1e-9 else np.inf
        exact = min(tx, ty)
        assert idx[0] >= 0
        assert exact - 1e-9 <= d[0] <= exact + res * np.sqrt(2) + 1e-9

    check()


def test_without_ground_truth_the_estimate_is_named_and_its_uncertainty_given() -> None:
    from smokenav.diagnose.diagnosis import diagnose

    sim = simulate_trial("mrl-arena", None, ["latency:s=0.12"], drive_params=DriveParams(max_duration_s=40.0),
                         sensors=RobotSensors(sonar=None))
    full = to_log(sim)
    log = Log(full.source, format="memory", odometry=full.odometry, odometry_source="/odom",
              laser_mount=full.laser_mount, laser_mount_source="/tf_static")  # no ground truth at all
    d = diagnose(log, mappers=("hector",), candidates=("hector", "karto"), refine_top=0)  # asserts no refined figure
    obj = d.as_dict()
    est = obj["reference"]["estimate"]
    assert obj["reference"]["path"] == f"estimate:{est['mapper']}"
    assert obj["reference"]["world_kind"] == "grid"
    assert set(est["consistency"]) == {"hector", "karto"} and est["disagreement_m"] is not None
    assert obj["stages"][0]["name"] == "timing" and obj["stages"][0]["significant"]
    lag = next(s for s in obj["stages"][0]["statistics"] if s["name"] == "scan-odometry lag")
    assert lag["difference"] == pytest.approx(0.12, abs=0.03)
    assert lag["reference_spread"] is not None
    # the estimate is on the scans' clock: read against it without taking the lag out, the odometry (ideal here)
    # led it by 0.12 s of motion, which scored as rotation noise (8.3 for a 0.05 s lag) and named odom-random
    odo = next(st for st in obj["stages"] if st["name"] == "odometry")
    assert not odo["significant"], [(s["name"], s["score"]) for s in odo["statistics"]]
    assert obj["effects"][0]["name"] == "time-offset"


def test_a_ros2_log_gets_a_ros2_twin(tmp_path) -> None:
    from smokenav.diagnose.diagnosis import diagnose
    from smokenav.diagnose.report import write_report

    sim = simulate_trial("mrl-arena", None, ["range-bias:bias=0.03"], drive_params=DriveParams(max_duration_s=20.0),
                         sensors=RobotSensors(sonar=None))
    bag = write_simulation(sim, tmp_path / "r2", "ros2")["bag"]
    log = open_log(str(bag))
    assert log.format == "ros2"
    d = diagnose(log, world="mrl-arena", mappers=())
    assert d.as_dict()["stages"][0]["name"] == "laser"
    paths = write_report(d, tmp_path / "out")
    tw = open_log(str(paths["twin"]))
    assert tw.format == "ros2" and len(tw) == len(d.where.twin.scans)


@pytest.mark.parametrize(("effect", "name", "expect", "refine"), [
    ("latency:s=0.08", "time-offset", {"s": 0.08}, False),  # latency is the positive time offset
    # scans stamped before they were measured: the direct estimate is 11 % short (ICP's own lag bias), the
    # refinement by simulation has to bring it in
    ("time-offset:s=-0.08", "time-offset", {"s": -0.08}, True),
    ("odom-systematic:Ed=1.006,Eb=1.02", "odom-systematic", {"Ed": 1.006, "Eb": 1.02}, False),
    ("range-noise:sigma0=0.015,sigma1=0.003", "range-noise", {"sigma0": 0.015, "sigma1": 0.003}, False),
    ("stamp-jitter:sigma=0.015", "stamp-jitter", {"sigma": 0.015}, False),  # on the nominal clock in the twin
])
def test_which_recovers_a_known_effect_and_its_parameters(effect: str, name: str, expect: dict[str, float],
                                                          refine: bool) -> None:
    """The withheld effect is the top candidate, its parameters are recovered (within 10 % of the effect's size,
    half the 20 % the issue asks as a median; sigma1 within 40 %: a slope over a few metres of range), and
    simulating it removes most of the discrepancy. The direct estimates are checked as they are (the refinement
    costs minutes per case); the refinement where the direct estimate misses, and it must do better."""
    from smokenav.diagnose.which import rank

    sc, sim = _sim("mrl-arena", [effect], seconds=60.0)
    log = to_log(sim)
    w = where(log, sc.world, sim.truth)
    ranked = rank(log, sc.world, sim.truth, w, refine_top=1 if refine else 0)
    top = ranked[0]
    assert top.candidate.name == name
    for k, v in expect.items():
        size = abs(v - 1.0) if k in ("Ed", "Eb") else abs(v)
        tol = 0.4 if k == "sigma1" else 0.1
        assert abs(top.candidate.params[k] - v) <= tol * size, (k, top.candidate.params)
        lo, hi = top.candidate.ci[k]
        assert lo <= top.candidate.params[k] <= hi
        if refine:
            assert top.refinement is not None and top.refinement.evaluations > 0
            assert abs(top.candidate.params[k] - v) < abs(top.refinement.direct.params[k] - v), top.refinement
    assert (top.refinement is not None) == refine
    assert top.share > 0.8


def test_the_fitted_time_offset_applied_to_the_log_sharpens_the_map_it_smeared() -> None:
    """A scan clock 0.15 s behind the odometry's smears the dead-reckoned map (each scan drawn where the robot
    was 0.15 s later); shifting the stamps by the offset the diagnosis fits restores the ideal log's map.
    The shift is the diagnosis's own figure, not the simulated one."""
    from smokenav.algorithms.odometry import OdometryMapper, OdometryParams
    from smokenav.algorithms.runner import Stage, run_mapper
    from smokenav.diagnose.which import candidates
    from smokenav.metrics.mapscore import score_map

    sc, sim = _sim("mrl-arena", ["time-offset:s=-0.15"], seconds=60.0)
    _, ideal = _sim("mrl-arena", [], seconds=60.0)
    log = to_log(sim)
    fitted = next(c for c in candidates(where(log, sc.world, sim.truth)) if c.name == "time-offset").params["s"]
    assert -0.2 < fitted < -0.1
    gt = sc.world.ground_truth_map()

    def spurious(lg) -> float:
        out = run_mapper(lg, Stage("odometry", OdometryMapper, OdometryParams()), 0).output
        return score_map(out.grid, gt).reverse_error_cells  # map to ground truth: smear is spurious cells

    smeared, corrected, clean = spurious(log), spurious(log.with_scan_time_shift(fitted)), spurious(to_log(ideal))
    assert smeared > 1.5 * clean and corrected < smeared / 1.3
    assert abs(corrected - clean) < 0.35 * (smeared - clean), (smeared, corrected, clean)
    assert log.with_scan_time_shift(0.0) is log
    shifted = log.with_scan_time_shift(0.1)
    assert (shifted.scan_stamps_ns == log.scan_stamps_ns - 100_000_000).all() and len(shifted) == len(log)
    assert [f.scan.stamp_ns for f in shifted][:3] == list(shifted.scan_stamps_ns[:3])


def test_shapley_shares_what_effects_explain_and_shows_redundancy() -> None:
    from smokenav.diagnose.select import shapley

    additive = {"a": 3.0, "b": 1.0, "c": 0.5}
    phi, inter = shapley(list(additive), lambda s: sum(additive[n] for n in s))
    assert phi == pytest.approx((3.0, 1.0, 0.5)) and all(v == pytest.approx(0.0) for *_, v in inter)
    # a and b explain the same statistics (either alone explains 4, both 4); c needs a (alone 0, with a +2)
    table = {frozenset(): 0.0, frozenset("a"): 4.0, frozenset("b"): 4.0, frozenset("c"): 0.0,
             frozenset("ab"): 4.0, frozenset("ac"): 6.0, frozenset("bc"): 4.0, frozenset("abc"): 6.0}
    phi, inter = shapley(["a", "b", "c"], lambda s: table[s])
    assert sum(phi) == pytest.approx(6.0), "efficiency: the shares add up to what the set explains"
    assert phi[0] > phi[1] > phi[2] > 0
    pairs = {(a, b): v for a, b, v in inter}
    assert pairs[("a", "b")] == pytest.approx(-4.0) and pairs[("a", "c")] == pytest.approx(2.0)


def test_two_withheld_effects_are_both_selected_and_share_the_gap() -> None:
    """A log with odometry error and a scan time offset: stepwise selection keeps both, the set explains more
    than either alone, and their Shapley values add up to what the set explains."""
    from smokenav.diagnose.select import select
    from smokenav.diagnose.which import rank

    sc, sim = _sim("mrl-arena", ["odom-systematic:Ed=1.006,Eb=1.02", "time-offset:s=-0.1"], seconds=60.0)
    log = to_log(sim)
    w = where(log, sc.world, sim.truth)
    ranked = rank(log, sc.world, sim.truth, w, refine_top=0)  # the direct estimates; refinement is tested above
    es = select(log, sc.world, sim.truth, w, ranked)
    assert {c.name for c in es.members} == {"odom-systematic", "time-offset"}, es.steps
    assert es.discrepancy_after < min(r.discrepancy_after for r in ranked)
    assert sum(es.shapley) == pytest.approx(es.discrepancy_before - es.discrepancy_after)
    assert all(v > 0 for v in es.shapley) and es.share > 0.8


def test_without_ground_truth_an_effected_twin_is_scored_against_the_mappers_path_on_it(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Without ground truth the log's odometry is scored against karto's path on it; a range-noise twin scored
    against its true path has perfect odometry, and would leave the noise karto's path takes from the ranges to an
    odometry effect. Scored as the log was (``_as_the_log``), it shows the log's figure. karto matches every node
    here (``match_evidence`` 0, open_karto's): by default, on these perfect wheels its witness finds that no match
    beats the odometry and its path is the odometry's, so its path takes no range noise to restate. The drive is
    80 s (28 samples of the statistic): at 40 s (13) the restated/real ratio ranged 0.60-2.53 over two seeds and
    two versions of karto's odometry-noise learner, the factor-2 window deciding by chance; at 80 s, 0.69-0.87."""
    from smokenav.algorithms.params import base_params
    from smokenav.algorithms.plugins import default_registry
    from smokenav.algorithms.runner import RunResult, Stage, run_mapper
    from smokenav.diagnose import diagnosis
    from smokenav.diagnose.diagnosis import _as_the_log
    from smokenav.diagnose.where import odometry_against
    from smokenav.datasets.sim.effects import parse_effect

    def run(log: Log, mapper: str, seed: int = 0) -> RunResult:
        cls = default_registry().load("mapper", mapper)
        params = dataclasses.replace(base_params(cls, None, mapper), match_evidence=0.0)
        return run_mapper(log, Stage(mapper, cls, params), seed)

    monkeypatch.setattr(diagnosis, "run", run)

    spec = "range-noise:sigma0=0.03,sigma1=0.0"
    sim = simulate_trial("mrl-arena", None, [spec], drive_params=DriveParams(max_duration_s=80.0),
                         sensors=RobotSensors(sonar=None), seed=4)
    log = to_log(sim)
    est = run(log, "karto", 0)
    world = GridWorld("estimate-karto", est.output.grid)
    path = est.output.trajectory
    w = where(log, world, path, seed=0, calibrate=False)
    on_twin = run(to_log(w.twin), "karto", 0).output.trajectory
    real = {s.name: s for s in odometry_against(log, w.twin, on_twin, 0)[0]}
    effected, _ = build_twin(log, world, path, (parse_effect(spec),), seed=1)
    w2 = where(to_log(effected), world, path, seed=0, calibrate=False)
    plain = {s.name: s for s in w2.statistics if s.stage == "odometry"}
    restated = {s.name: s for s in _as_the_log("karto", on_twin, 0)(effected, w2).statistics if s.stage == "odometry"}
    name = "rotation noise"
    assert plain[name].real < 0.2 * real[name].real, (plain[name].real, real[name].real)
    assert 0.5 * real[name].real < restated[name].real < 2.0 * real[name].real, (restated[name].real, real[name].real)
