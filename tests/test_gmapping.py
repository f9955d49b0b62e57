"""Gmapping-style mapper: shared copy-on-write maps, the scan matcher, the filter on a known world."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smokenav.algorithms.gmapping import PRESETS, GmappingMapper, GmappingParams, _motion_sigmas
from hypothesis import given, settings
from hypothesis import strategies as st
from hyp import examples

from smokenav.algorithms.kernels.gmatch import beam_likelihoods, likelihood_and_score, match_particles, optimize
from smokenav.algorithms.kernels.significance import gain_z
from smokenav.algorithms.kernels.raytrace import line_cells
from smokenav.algorithms.kernels.sharedgrid import TILE, UNIT, TilePool, occupancy_image, register_scan
from smokenav.algorithms.runner import Stage, run_mapper
from smokenav.core.geometry import Pose2D
from smokenav.datasets.sim.simulate import simulate_trial, to_log
from smokenav.metrics.mapscore import score_map
from smokenav.metrics.trajectory import ate
from smokenav.testing import MapperContract


class TestGmappingContract(MapperContract):
    mapper = GmappingMapper
    params = GmappingParams(particles=8)


def _register(table, pool, pose_xy, ends, hit, res=0.05, share=False):
    done = 0
    while done < len(ends):
        done = register_scan(table, pool.vh, pool.sxy, pool.ref, pool.free, pool.top, 0.0, 0.0, res, pose_xy[0],
                             pose_xy[1], ends, hit, np.full(len(ends), UNIT, np.int32), done, share)
        pool.reserve(int(pool.top[0]) + 64)


def test_a_particle_writing_a_shared_tile_takes_a_private_copy() -> None:
    pool = TilePool(16)
    tables = np.full((2, 8, 8), -1, np.int32)
    ends = np.array([[2.0, 1.0]])
    _register(tables[0], pool, (0.5, 1.0), ends, np.array([True]))
    tables[1] = tables[0]  # particle 1 is a copy of particle 0
    pool.recount(tables)
    shared = tables[0][tables[0] >= 0]
    assert (pool.ref[shared] == 2).all()
    _register(tables[1], pool, (0.5, 1.0), np.array([[2.0, 2.0]]), np.array([True]))  # particle 1 sees more
    a = occupancy_image(tables[0], pool.vh)
    b = occupancy_image(tables[1], pool.vh)
    assert np.nansum(a) == pytest.approx(1.0)  # particle 0's map did not change: one hit cell
    assert np.nansum(b) == pytest.approx(2.0)
    assert a[int(1.0 / 0.05), int(2.0 / 0.05)] == 1.0 and b[int(2.0 / 0.05), int(2.0 / 0.05)] == 1.0
    tables[0] = tables[1]  # resampling keeps only particle 1's map
    pool.recount(tables)
    assert int(pool.top[0]) == pool.capacity - len(np.unique(tables[tables >= 0]))


def test_shared_maps_write_a_shared_tile_in_place_as_openslam_gmapping_does() -> None:
    """``maps="shared"``: a copy shares its parent's tiles and writes into them, so both particles see the
    write and no tile is copied; a tile the copy is first to touch is its own."""
    pool = TilePool(16)
    tables = np.full((2, 8, 8), -1, np.int32)
    _register(tables[0], pool, (0.5, 1.0), np.array([[2.0, 1.0]]), np.array([True]), share=True)
    tables[1] = tables[0]
    pool.recount(tables)
    used = int(pool.capacity - pool.top[0])
    _register(tables[1], pool, (0.5, 1.0), np.array([[2.0, 1.05]]), np.array([True]), share=True)
    assert int(pool.capacity - pool.top[0]) == used  # the beam stays in the shared tiles: none copied
    np.testing.assert_array_equal(occupancy_image(tables[0], pool.vh), occupancy_image(tables[1], pool.vh))
    assert np.nansum(occupancy_image(tables[0], pool.vh)) == pytest.approx(2.0)  # both hits, in both maps
    _register(tables[1], pool, (0.5, 1.0), np.array([[0.5, 3.0]]), np.array([True]), share=True)  # new tiles
    assert np.nansum(occupancy_image(tables[1], pool.vh)) == pytest.approx(3.0)
    assert np.nansum(occupancy_image(tables[0], pool.vh)) == pytest.approx(2.0)


def test_shared_maps_keep_gmappings_memory_to_about_one_map() -> None:
    """Thirty particles on the arena with odometry noise: with shared tiles the pool holds a few maps' worth of
    tiles; copy-on-write, one map per particle that has written since the start, several times more. Both map
    the arena."""
    sim = simulate_trial("mrl-arena", "1", ["odom-random"])
    log = to_log(sim)
    pool, err = {}, {}
    for maps in ("shared", "copy-on-write"):
        r = run_mapper(log, Stage("gmapping", GmappingMapper, GmappingParams(maps=maps)), 0)
        pool[maps] = r.output.info["tiles_peak"]
        err[maps] = ate(r.output.trajectory, sim.truth).translation_m.rmse
    assert pool["copy-on-write"] > 3 * pool["shared"], pool  # 3900 against 913 tiles when written
    assert max(err.values()) < 0.05, err  # 0.012 m either way when written


@pytest.mark.parametrize("clear", [False, True])
def test_no_returns_clear_free_space_only_when_asked(clear: bool) -> None:
    """openslam_gmapping (as slam_gmapping drives it) skips a reading beyond maxRange, so a beam with no return
    registers nothing; with ``clearNoReturns`` it clears cells up to maxUrange. A return beyond maxUrange is cut
    there and clears in both."""
    from smokenav.algorithms.api import SensorSetup
    from smokenav.core.log import Frame
    from smokenav.core.scan import LaserScan, ScanGeometry

    geo = ScanGeometry(4, -0.3, 0.2, 0.1, 30.0)
    ranges = np.array([2.0, np.inf, 25.0, 0.05], np.float32)  # a hit, no return, beyond maxUrange, too short
    m = GmappingMapper(GmappingParams(maxUrange=10.0, clearNoReturns=clear), SensorSetup(geo))
    b = m._beams(Frame(0, LaserScan(0, ranges, geo), Pose2D(), Pose2D()))
    np.testing.assert_array_equal(b.ranges, [2.0])  # only the hit is matched
    expect = [2.0, 10.0, 10.0] if clear else [2.0, 10.0]
    np.testing.assert_allclose(b.reg[:, 0], expect)
    np.testing.assert_allclose(b.reg[:, 1], [-0.3, -0.1, 0.1] if clear else [-0.3, 0.1])
    np.testing.assert_array_equal(b.reg_hit, [True] + [False] * (len(expect) - 1))


def test_a_short_pool_is_grown_and_the_scan_resumed_where_it_stopped() -> None:
    pool = TilePool(4)  # far too small for a 4 m fan of beams
    table = np.full((16, 16), -1, np.int32)
    a = np.linspace(0, 1.5, 40)
    ends = np.column_stack((0.1 + 4 * np.cos(a), 0.1 + 4 * np.sin(a)))
    _register(table, pool, (0.1, 0.1), ends, np.ones(40, bool))
    big = TilePool(4096)
    ref = np.full((16, 16), -1, np.int32)
    _register(ref, big, (0.1, 0.1), ends, np.ones(40, bool))
    np.testing.assert_array_equal(occupancy_image(table, pool.vh), occupancy_image(ref, big.vh))
    assert pool.capacity > 4


def test_register_scan_visits_the_ray_and_accumulates_the_hit_point() -> None:
    pool = TilePool(8)
    table = np.full((4, 8), -1, np.int32)
    hit = np.array([[1.523, 0.512]])
    _register(table, pool, (0.025, 0.525), hit, np.array([True]))
    occ = occupancy_image(table, pool.vh)
    r, c = int(0.512 / 0.05), int(1.523 / 0.05)
    assert occ[r, c] == 1.0 and (occ[r, :c] == 0.0).all() and np.isnan(occ[r, c + 1:]).all()
    t = table[r // TILE, c // TILE]
    assert (pool.sxy[t, r % TILE, c % TILE] / UNIT).tolist() == pytest.approx([1.523, 0.512], abs=1e-6)
    # a cleared beam visits its cells but not its end
    _register(table, pool, (0.025, 0.525), np.array([[0.025, 1.525]]), np.array([False]))
    occ = occupancy_image(table, pool.vh)
    assert np.isnan(occ[30, 0]) and (occ[11:30, 0] == 0.0).all()


@settings(max_examples=examples(200), deadline=None)
@given(st.lists(st.tuples(st.integers(0, 63), st.integers(0, 63), st.booleans(), st.integers(1, 3 * UNIT)),
                min_size=1, max_size=6),
       st.integers(0, 63), st.integers(0, 63))
def test_register_scan_counts_exactly_the_cells_of_the_reference_traversal(beams, r0, c0) -> None:
    """Beams from the sensor's cell to any end cells of a 64 x 64-cell map (8 x 8 tiles, so rays cross tile
    borders in every direction): every cell of ``line_cells`` but the end gains one UNIT of visits, a hit's end
    cell its weight in visits and hits, a cleared beam's end nothing; no other cell changes. The incremental
    traversal must agree with the rational reference cell for cell."""
    res = 0.05
    pool = TilePool(64)
    table = np.full((8, 8), -1, np.int32)
    ends = np.array([((c + 0.5) * res, (r + 0.5) * res) for r, c, _, _ in beams])
    hit = np.array([h for _, _, h, _ in beams])
    weight = np.array([w for _, _, _, w in beams], np.int32)
    assert register_scan(table, pool.vh, pool.sxy, pool.ref, pool.free, pool.top, 0.0, 0.0, res,
                         (c0 + 0.5) * res, (r0 + 0.5) * res, ends, hit, weight) == len(beams)
    visits = np.zeros((64, 64), np.int64)
    hits = np.zeros((64, 64), np.int64)
    for (r1, c1, h, w) in beams:
        cells = line_cells(r0, c0, r1, c1)
        for r, c in cells[:-1]:
            visits[r, c] += UNIT
        if h:
            visits[r1, c1] += w
            hits[r1, c1] += w
    got_v = np.zeros((64, 64), np.int64)
    got_h = np.zeros((64, 64), np.int64)
    for ty in range(8):
        for tx in range(8):
            t = table[ty, tx]
            if t >= 0:
                got_v[ty * TILE:(ty + 1) * TILE, tx * TILE:(tx + 1) * TILE] = pool.vh[t, :, :, 0]
                got_h[ty * TILE:(ty + 1) * TILE, tx * TILE:(tx + 1) * TILE] = pool.vh[t, :, :, 1]
    assert np.array_equal(got_v, visits) and np.array_equal(got_h, hits)


def _room_map():
    from synth import raycast_room

    true = Pose2D(1.013, 0.537, 0.2)
    a = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    r = raycast_room(true, a)
    pool = TilePool(64)
    table = np.full((40, 40), -1, np.int32)
    ox = oy = -6.0
    for dx in (0.0, 0.3):  # two views of the room, so walls are mapped from both sides of the free space
        p = Pose2D(true.x + dx, true.y, true.theta)
        rr = raycast_room(p, a)
        ends = np.column_stack((p.x + rr * np.cos(a + p.theta), p.y + rr * np.sin(a + p.theta)))
        pool.reserve(8192)
        assert register_scan(table, pool.vh, pool.sxy, pool.ref, pool.free, pool.top, ox, oy, 0.05, p.x, p.y, ends,
                             np.ones(len(a), bool), np.full(len(a), UNIT, np.int32)) == len(a)
    return true, a, r, pool, table, ox, oy


def test_the_matcher_scores_the_true_pose_best_and_optimize_recovers_an_offset() -> None:
    true, a, r, pool, table, ox, oy = _room_map()
    mount = np.zeros(3)
    args = (table, pool.vh, pool.sxy, ox, oy, 0.05, r, a, np.ones(len(a)), mount)
    s0, l0, n0 = likelihood_and_score(*args, true.as_array(), 0.05, 0.075, 1, 0.05 * math.sqrt(2))
    assert n0 >= 0.9 * len(a)
    for off in ([0.04, 0, 0], [0, -0.04, 0], [0, 0, 0.03]):
        s1, l1, _ = likelihood_and_score(*args, true.as_array() + off, 0.05, 0.075, 1, 0.05 * math.sqrt(2))
        assert s1 < s0 and l1 < l0
    best, score = optimize(*args, true.as_array() + [0.06, -0.04, 0.03], 0.05, 0.075, 1, 0.05 * math.sqrt(2),
                           0.05, 0.05, 5)
    assert abs(best[0] - true.x) < 0.01 and abs(best[1] - true.y) < 0.01 and abs(best[2] - true.theta) < 0.01
    assert score >= 0.9 * s0


def _reference_match(table, pool, ox, oy, res, r, a, pose, sigma, lsigma, kernel, free_delta):
    """gmapping's score and likelihoodAndScore, cell by cell in Python (no tiles' shortcuts)."""
    def cell(row, col):
        th, tw = table.shape
        if row < 0 or col < 0 or row // TILE >= th or col // TILE >= tw or table[row // TILE, col // TILE] < 0:
            return 0, 0, 0.0, 0.0
        t = table[row // TILE, col // TILE]
        v, n = pool.vh[t, row % TILE, col % TILE]
        sx, sy = pool.sxy[t, row % TILE, col % TILE]
        return int(v), int(n), float(sx), float(sy)
    score, like, matched = 0.0, 0.0, 0
    inv = 1.0 / res  # the kernel's arithmetic, so that beams ending on a cell border fall in the same cell
    cl, sl = math.cos(pose[2]), math.sin(pose[2])
    for rng, ang in zip(r, a):
        ca, sa = cl * math.cos(ang) - sl * math.sin(ang), sl * math.cos(ang) + cl * math.sin(ang)
        hx, hy = pose[0] + rng * ca, pose[1] + rng * sa
        hc, hr = math.floor((hx - ox) * inv), math.floor((hy - oy) * inv)
        fc = math.floor((pose[0] + (rng - free_delta) * ca - ox) * inv) - hc
        fr = math.floor((pose[1] + (rng - free_delta) * sa - oy) * inv) - hr
        best = None
        for dy in range(-kernel, kernel + 1):
            for dx in range(-kernel, kernel + 1):
                v, n, sx, sy = cell(hr + dy, hc + dx)
                if not (v > 0 and n / v > 0.1):
                    continue
                if free_delta > 0:
                    fv, fn, _, _ = cell(hr + dy + fr, hc + dx + fc)
                    if fv > 0 and fn / fv >= 0.1:
                        continue
                d2 = (sx / n - hx) ** 2 + (sy / n - hy) ** 2
                best = d2 if best is None else min(best, d2)
        if best is None:
            like += -0.5 / lsigma
        else:
            score += math.exp(-best / sigma)
            like += -best / lsigma
            matched += 1
    return score, like, matched


@settings(max_examples=examples(60), deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from([0, 1, 2]), st.sampled_from([0.0, 0.05 * math.sqrt(2)]))
def test_the_scan_score_agrees_with_a_cell_by_cell_reference(seed, kernel, free_delta) -> None:
    """The kernel's score, likelihood and matched count (its one-tile shortcut for the 3 x 3 kernel included)
    equal a plain cell-by-cell evaluation of gmapping's score on a map of random cells (every cell's counts and
    mean hit point differ, some tiles never allocated), for beams ending anywhere in their tiles and beyond
    the map, kernel sizes 0-2, and the free-cell test on and off: reading any wrong cell changes the sums."""
    rng = np.random.default_rng(seed)
    res, ox, oy = 0.05, -0.8, -0.8
    pool = TilePool(64)
    table = rng.integers(-1, 40, (4, 4)).astype(np.int32)  # -1: never observed
    v = rng.integers(0, 8, (64, TILE, TILE)) * UNIT
    pool.vh[:, :, :, 0] = v
    pool.vh[:, :, :, 1] = (rng.random((64, TILE, TILE)) * (v + 1)).astype(np.int32) // UNIT * UNIT
    pool.sxy[:] = (rng.random((64, TILE, TILE, 2)) * 1.6 - 0.8).astype(np.float32) * pool.vh[:, :, :, 1:2]
    n = 200
    pose = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-math.pi, math.pi)])
    r = rng.uniform(0.05, 1.4, n)
    a = np.sort(rng.uniform(-math.pi, math.pi, n))
    got = likelihood_and_score(table, pool.vh, pool.sxy, ox, oy, res, r, a, np.ones(n), np.zeros(3), pose, 0.05, 0.075,
                               kernel, free_delta)
    want = _reference_match(table, pool, ox, oy, res, r, a, pose, 0.05, 0.075, kernel, free_delta)
    assert got[2] == want[2] and got[0] == pytest.approx(want[0], rel=1e-9) and got[1] == pytest.approx(want[1], rel=1e-9)


def _full_climb(args, start, sigma, lsigma, kernel, free_delta, lstep, astep, iterations):
    """openslam_gmapping's ScanMatcher::optimize as written: all six moves scored in every round."""
    def score(p):
        return likelihood_and_score(*args, p, sigma, lsigma, kernel, free_delta)[0]
    current = np.array(start, float)
    cur = score(current)
    best_score, ld, ad, refinement = -1.0, lstep, astep, 0
    while True:
        if best_score >= cur:
            refinement += 1
            ld *= 0.5
            ad *= 0.5
        best_score = cur
        best_local = current.copy()
        for k, d in enumerate(([ld, 0, 0], [-ld, 0, 0], [0, -ld, 0], [0, ld, 0], [0, 0, -ad], [0, 0, ad])):
            cand = current.copy()
            cand[k // 2] += d[k // 2]
            sc = score(cand)
            if sc > cur:
                cur, best_local = sc, cand
        current = best_local
        if not (cur > best_score or refinement < iterations):
            return current, best_score


@settings(max_examples=examples(25), deadline=None)
@given(st.floats(-0.12, 0.12), st.floats(-0.12, 0.12), st.floats(-0.08, 0.08), st.sampled_from([0.0, 0.05 * math.sqrt(2)]))
def test_the_climb_that_skips_the_pose_it_left_ends_where_gmappings_full_climb_does(dx, dy, dt, free_delta) -> None:
    """``optimize`` does not score again the pose its last move left; it must end on the same pose with the same
    score as gmapping's climb that scores all six moves each round, and ``match_particles`` must give every
    particle what ``optimize`` and ``likelihood_and_score`` give it one by one."""
    true, a, r, pool, table, ox, oy = _room_map()
    args = (table, pool.vh, pool.sxy, ox, oy, 0.05, r, a, np.ones(len(a)), np.zeros(3))
    start = true.as_array() + [dx, dy, dt]
    ref_pose, ref_score = _full_climb(args, start, 0.05, 0.075, 1, free_delta, 0.05, 0.05, 5)
    pose, score = optimize(*args, start, 0.05, 0.075, 1, free_delta, 0.05, 0.05, 5)
    assert np.array_equal(pose, ref_pose) and score == ref_score
    starts = np.array([start, true.as_array(), start[::-1] * [1, 1, 0.01] + [0, 0, true.theta]])
    tables = np.stack([table] * 3)
    for minimum in (0.0, 1e9):  # the match kept, or (no match scores that much) the start
        poses, scores, likes, raw, zs, likes_o = match_particles(tables, *args[1:], starts, 0.05, 0.075, 1, free_delta,
                                                                 0.05, 0.05, 5, minimum, starts, 1.0, 0.0, 1.0, starts,
                                                                 0)
        assert np.isnan(zs).all() and np.isnan(likes_o).all()  # not compared with the odometry without batches
        for i in range(3):
            p, sc = optimize(*args, starts[i], 0.05, 0.075, 1, free_delta, 0.05, 0.05, 5)
            kept = p if sc > minimum else starts[i]
            assert np.array_equal(poses[i], kept) and np.array_equal(raw[i], kept) and scores[i] == sc
            assert likes[i] == likelihood_and_score(*args, kept, 0.05, 0.075, 1, free_delta)[1]
    # fused along a weak axis (base frame): along it the pose keeps a quarter of the match's lead on the target,
    # across it the match, and the likelihood is the fused pose's
    axis = np.array([math.cos(0.4), math.sin(0.4)])
    targets = starts + [0.03, -0.02, 0.0]
    poses, scores, likes, raw, _, _ = match_particles(tables, *args[1:], starts, 0.05, 0.075, 1, free_delta, 0.05,
                                                      0.05, 5, 0.0, targets, axis[0], axis[1], 0.25, targets, 0)
    for i in range(3):
        p, _ = optimize(*args, starts[i], 0.05, 0.075, 1, free_delta, 0.05, 0.05, 5)
        assert np.array_equal(raw[i], p) and poses[i, 2] == p[2]
        c, s = math.cos(p[2]), math.sin(p[2])
        w = np.array([c * axis[0] - s * axis[1], s * axis[0] + c * axis[1]])  # the axis in the world
        across = np.array([-w[1], w[0]])
        assert w @ (poses[i, :2] - targets[i, :2]) == pytest.approx(0.25 * (w @ (p[:2] - targets[i, :2])), abs=1e-12)
        assert across @ poses[i, :2] == pytest.approx(across @ p[:2], abs=1e-12)
        assert likes[i] == likelihood_and_score(*args, poses[i], 0.05, 0.075, 1, free_delta)[1]


def _runs(rng: np.random.Generator, n: int, run: int, mean: float) -> np.ndarray:
    """Per-beam gains that err together in runs of ``run`` beams (one surface's), around ``mean``."""
    return mean + np.repeat(rng.standard_normal(-(-n // run)), run)[:n] + 0.1 * rng.standard_normal(n)


def test_a_gain_of_correlated_noise_is_rarely_called_significant() -> None:
    """Beams on one surface err together. Without a real gain, a gain made of such runs (32 or 20 beams of a
    512-beam scan) passes z = 3 about as often as Student's t with 15 degrees of freedom says (0.45 %), not as
    often as the beams' own spread would claim (the iid standard error: a quarter of the draws or more)."""
    rng = np.random.default_rng(5)
    for run in (32, 20):
        z = np.array([gain_z(_runs(rng, 512, run, 0.0), 16) for _ in range(400)])
        iid = np.array([g.sum() / (g.std(ddof=1) * math.sqrt(g.size))
                        for g in (_runs(rng, 512, run, 0.0) for _ in range(400))])
        assert (z >= 3.0).mean() <= 0.02 and (iid >= 3.0).mean() >= 0.2, ((z >= 3).mean(), (iid >= 3).mean())


def test_a_real_gain_is_significant_and_the_statistic_is_scale_free() -> None:
    """A gain of 1.5 runs' spread on every beam (z about 6 with 16 runs) is found; z does not change with the
    likelihood's scale, nothing gained is 0, and a gain with no spread between the runs is infinitely
    significant."""
    rng = np.random.default_rng(6)
    z = np.array([gain_z(_runs(rng, 512, 32, 1.5), 16) for _ in range(100)])
    assert (z >= 3.0).mean() >= 0.9
    g = _runs(rng, 361, 25, 0.3)
    assert gain_z(7.0 * g, 16) == pytest.approx(gain_z(g, 16), rel=1e-12)
    assert gain_z(np.zeros(100), 16) == 0.0 and gain_z(-np.abs(g), 16) == 0.0
    assert gain_z(np.full(64, 0.25), 16) == math.inf and gain_z(np.full(64, 0.2), 16) > 1e12


def test_each_particle_s_match_is_set_against_its_odometric_pose() -> None:
    """In the room map, a match from near a true odometric pose gains nothing over it the scan can tell from
    noise (z under ``matchEvidence``'s default, 1), one whose odometric pose is 8 cm and 30 mrad off gains
    clearly (z over 3); each odometric pose's log-likelihood is the scorer's, and the poses are the matches."""
    true, a, r, pool, table, ox, oy = _room_map()
    args = (table, pool.vh, pool.sxy, ox, oy, 0.05, r, a, np.ones(len(a)), np.zeros(3))
    odometric = np.array([true.as_array(), true.as_array() + [0.08, -0.05, 0.03]])
    starts = odometric + [[0.012, -0.01, 0.004], [0.0, 0.0, 0.0]]  # the first drawn a little off by the motion noise
    tables = np.stack([table] * 2)
    call = (tables, *args[1:], starts, 0.05, 0.075, 1, 0.0, 0.05, 0.05, 5, 0.0, starts, 1.0, 0.0, 1.0, odometric)
    poses, _, likes, raw, zs, likes_o = match_particles(*call, 16)
    assert zs[0] < GmappingParams().matchEvidence and zs[1] > 3.0, zs
    for i in range(2):
        assert likes_o[i] == likelihood_and_score(*args, odometric[i], 0.05, 0.075, 1, 0.0)[1]
        assert likes_o[i] == pytest.approx(beam_likelihoods(*args, odometric[i], 0.05, 0.075, 1, 0.0).sum(), abs=1e-12)
    assert np.array_equal(poses, raw) and np.hypot(*(poses[1] - true.as_array())[:2]) < 0.02
    poses0, _, likes0, _, _, _ = match_particles(*call, 0)
    assert np.array_equal(poses0, poses) and np.array_equal(likes0, likes)  # the comparison changes nothing


def test_beam_terms_mark_the_beams_no_map_cell_explains() -> None:
    """With ``nan_unmatched`` a beam whose end no mapped cell near it matches is NaN (its plain term is the fixed
    no-hit one, -0.5 / lsigma) and every other beam's term is the plain one: the witness's test of the odometry
    compares only the beams both poses' scans lay on the map."""
    true, a, r, pool, table, ox, oy = _room_map()
    args = (table, pool.vh, pool.sxy, ox, oy, 0.05, r, a, np.ones(len(a)), np.zeros(3))
    pose = true.as_array() + [0.0, 0.0, 0.6]  # turned: the ends fall off the walls where the room's corners are
    plain = beam_likelihoods(*args, pose, 0.05, 0.075, 1, 0.0)
    marked = beam_likelihoods(*args, pose, 0.05, 0.075, 1, 0.0, True)
    off = np.isnan(marked)
    assert 0 < off.sum() < len(a), off.sum()
    assert np.all(plain[off] == -0.5 / 0.075) and np.array_equal(marked[~off], plain[~off])
    assert not np.any(plain[~off] == -0.5 / 0.075)
    assert np.isnan(beam_likelihoods(*args, true.as_array(), 0.05, 0.075, 1, 0.0, True)).sum() < 0.1 * len(a)


def test_motion_noise_grows_with_motion_as_gmapping_draws_it() -> None:
    assert _motion_sigmas(np.zeros(3), 0.1, 0.2, 0.1, 0.2).tolist() == [0.0, 0.0, 0.0]
    sx, sy, st = _motion_sigmas(np.array([1.0, 0.0, 0.5]), 0.1, 0.2, 0.1, 0.2)
    assert sx == pytest.approx(0.1 * 1.0 + 0.1 * 0.5) and sy == pytest.approx(0.1 * 0.5 + 0.03 * 1.0)
    assert st == pytest.approx(0.2 * 0.5 + 0.2 * 1.0)


def test_the_studys_sonar_preset() -> None:
    s = PRESETS["sonar"]
    assert (s.maxUrange, s.linearUpdate, s.angularUpdate, s.temporalUpdate, s.particles) == (16.0, 0.5, 0.8, 3.0, 30)
    assert s.delta == 0.025  # the study's 1 cm cells claim an accuracy sonar maps do not have (see PRESETS)
    assert not s.weakAxisFusion and not PRESETS["slam-gmapping"].weakAxisFusion, "both as measured: without the fusion"
    assert GmappingParams().weakAxisFusion


def test_sonar_only_gmapping_corrects_odometry_error_in_the_arena() -> None:
    """The study's Table 5.1 case: the P3-DX ring through sonar-scan into the sonar preset, on an mrl-arena
    trial with the catalogue's odometry error. The map registers (converged) and the path is better than dead
    reckoning's (0.115 m here; gmapping 0.045-0.070 m over seeds 0-2). Fails at the study's 1 cm cells (the
    registration does not converge) and for the odometry baseline fed the same scans."""
    from smokenav.algorithms.odometry import OdometryMapper, OdometryParams
    from smokenav.algorithms.smokelayer.sonarscan import SonarScanFilter, SonarScanParams
    sim = simulate_trial("mrl-arena", "1", effects=["odom-systematic", "odom-random"], seed=0)
    log = to_log(sim)
    gt = sim.world.ground_truth_map()
    sonar = (Stage("sonar-scan", SonarScanFilter, SonarScanParams()),)
    res = run_mapper(log, Stage("gmapping", GmappingMapper, PRESETS["sonar"]), seed=0, filters=sonar)
    odo = run_mapper(log, Stage("odometry", OdometryMapper, OdometryParams(map_resolution=0.025)), seed=0,
                     filters=sonar)
    e_g = ate(res.output.trajectory, sim.truth).translation_m.rmse
    e_o = ate(odo.output.trajectory, sim.truth).translation_m.rmse
    s = score_map(res.output.grid, gt, initial=sim.truth[0][1])
    assert s.converged, s.as_dict()
    assert e_g < 0.8 * e_o, (e_g, e_o)


def test_gmapping_keeps_perfect_wheels_and_takes_its_matches_past_noisy_ones() -> None:
    """``matchEvidence``. On the ideal mrl-arena a match on the odometry's own recent map gains over the
    odometric pose no more than fitting noise does, so at the evidence's first judgement every particle becomes
    the witness (the warm-up's matches leave no error: the path is the odometry's, ATE under 1 mm where
    openslam_gmapping's matches leave 7 mm) and every later update takes the odometric pose. The witness never
    looks at the particles, so its evidence is the same bit for bit whatever the filter's seed. With the
    catalogue's default wheel noise the matches keep proving better, every update takes them, and they correct
    the wheels (ATE under 0.6 x dead reckoning's, which the odometry baseline cannot pass)."""
    from smokenav.algorithms.gmapping import EVIDENCE_WARMUP

    from smokenav.algorithms.odometry import OdometryMapper

    for effects in ([], ["odom-random"]):
        sim = simulate_trial("mrl-arena", "1", effects, seed=0)
        log = to_log(sim)
        res = run_mapper(log, Stage("gmapping", GmappingMapper, GmappingParams()), seed=0)
        info = res.output.info
        if not effects:
            assert info["odometric_updates"] == info["updates"] - EVIDENCE_WARMUP > 20, info
            assert info["match_evidence"] < GmappingParams().matchEvidence and info["witness_adopted"], info
            assert ate(res.output.trajectory, sim.truth).translation_m.rmse < 1e-3
            other = run_mapper(log, Stage("gmapping", GmappingMapper, GmappingParams()), seed=1).output.info
            assert other["match_evidence"] == info["match_evidence"], (other, info)
        else:
            assert info["odometric_updates"] == 0 and info["match_evidence"] > GmappingParams().matchEvidence, info
            odo = run_mapper(log, Stage("odometry", OdometryMapper, OdometryMapper.Params()), seed=0)
            dead = ate(odo.output.trajectory, sim.truth).translation_m.rmse
            assert ate(res.output.trajectory, sim.truth).translation_m.rmse < 0.6 * dead


@pytest.mark.parametrize("proposal", ["optimum", "gaussian"])
def test_gmapping_maps_the_ideal_arena_within_bounds(proposal) -> None:
    """kNN <= 6 ground-truth cells (as hector and coreslam: 4 under area carrying, moved by a perfect 0.05 m
    rendering's 2.4-cell difference between area and centres), reverse <= one 0.05 m map cell (5), ATE <= 0.05 m,
    with openslam's proposal (the default) and with the paper's Gaussian one."""
    sim = simulate_trial("mrl-arena", "1", seed=0)
    log = to_log(sim)
    res = run_mapper(log, Stage("gmapping", GmappingMapper, GmappingParams(proposal=proposal)), seed=0)
    s = score_map(res.output.grid, sim.world.ground_truth_map())
    assert s.converged and s.knn_error_cells <= 6.0 and s.reverse_error_cells <= 5.0, s.as_dict()
    assert ate(res.output.trajectory, sim.truth).translation_m.rmse <= 0.05
    online = res.output.extra_trajectories["online"]
    assert np.array_equal(online.stamps_ns, log.scan_stamps_ns)
    assert res.output.info["updates"] == res.output.scans_processed > 10


def test_along_a_featureless_corridor_each_particle_keeps_its_odometric_position() -> None:
    """gen-corridor-2 (walls without features, URG-04LX, wheel noise at the catalogue's defaults): each
    particle's match slides along the corridor (more of the scan laid on walls already mapped as it shifts
    back), and gmapping ends far worse than its odometry. With ``weakAxisFusion`` the position along the scan's
    weak axis is the variance-weighted mean of the match's and the particle's odometric pose, and there the
    match has almost no information: far better than the bare filter or the odometry alone."""
    from corridor import corridor_runner
    from smokenav.algorithms.odometry import OdometryMapper

    run = corridor_runner()
    odometry, _ = run(OdometryMapper)
    bare, info = run(GmappingMapper, weakAxisFusion=False)
    assert info["degenerate_updates"] == 0
    fused, info = run(GmappingMapper, weakAxisFusion=True)
    assert info["degenerate_updates"] > 0
    assert fused < 0.25 * odometry and fused < 0.25 * bare, (fused, odometry, bare)
