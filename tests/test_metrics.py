"""Map registration and scores; trajectory metrics."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from hyp import examples
from smokenav.datasets.relations import Relations
from smokenav.datasets.sim.worlds import scenario
from smokenav.metrics.gridpoints import occupied_points
from smokenav.metrics.mapscore import knn_error_cells, score_map
from smokenav.metrics.registration import Alignment, align
from smokenav.metrics.relations import relations_error
from smokenav.metrics.trajectory import ate, match_stamps, rpe

from smokenav.core.geometry import Pose2D, se2_compose
from smokenav.core.grid import OccupancyGrid
from smokenav.core.trajectory import Trajectory2D

WORLD = scenario("r32-arena").world
GT = WORLD.ground_truth_map(0.05)
MAP_004 = WORLD.ground_truth_map(0.04)  # the same world drawn at another resolution


def degrade(grid: OccupancyGrid, rng: np.random.Generator, missing: float, spurious: float, jitter: float
            ) -> OccupancyGrid:
    p = grid.prob.copy()
    h, w = p.shape
    if missing > 0:  # a rectangle of the map was never seen
        mh, mw = int(h * math.sqrt(missing)), int(w * math.sqrt(missing))
        r0, c0 = rng.integers(0, h - mh + 1), rng.integers(0, w - mw + 1)
        p[r0:r0 + mh, c0:c0 + mw] = np.nan
    occ = np.argwhere(p >= 0.65)
    if jitter > 0:  # walls a cell off here and there
        move = occ[rng.random(len(occ)) < jitter]
        p[move[:, 0], move[:, 1]] = 0.0
        new = np.clip(move + rng.integers(-1, 2, move.shape), 0, [h - 1, w - 1])
        p[new[:, 0], new[:, 1]] = 1.0
    if spurious > 0:  # phantom obstacles in free space
        free = np.argwhere(p <= 0.196)
        pick = free[rng.random(len(free)) < spurious]
        p[pick[:, 0], pick[:, 1]] = 1.0
    return OccupancyGrid(p, grid.resolution, grid.origin)


def moved(grid: OccupancyGrid, T: Pose2D) -> OccupancyGrid:
    """The same grid placed elsewhere: an exact rigid motion of the map."""
    return OccupancyGrid(grid.prob, grid.resolution, T.compose(grid.origin))


def transform_error(est: Pose2D, truth: Pose2D, pts: np.ndarray) -> tuple[float, float]:
    d = est.transform_points(pts) - truth.transform_points(pts)
    return float(np.hypot(d[:, 0], d[:, 1]).max()), abs(math.remainder(est.theta - truth.theta, 2 * math.pi))


@settings(max_examples=examples(int(os.environ.get("REGISTRATION_EXAMPLES", "12"))), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(theta=st.floats(-math.pi, math.pi), tx=st.floats(-20, 20), ty=st.floats(-20, 20),
       missing=st.sampled_from([0.0, 0.15, 0.3]), spurious=st.sampled_from([0.0, 0.005, 0.02]),
       jitter=st.sampled_from([0.0, 0.1]), seed=st.integers(0, 2**16))
def test_registration_recovers_a_rigid_motion_of_a_degraded_map(theta, tx, ty, missing, spurious, jitter, seed):
    rng = np.random.default_rng(seed)
    T = Pose2D(tx, ty, theta)  # moves the map; the alignment must undo it
    m = moved(degrade(MAP_004, rng, missing, spurious, jitter), T)
    al = align(m, GT)
    probe = occupied_points(m)
    dist, ang = transform_error(al.transform, T.inverse(), probe)
    assert al.converged
    assert dist <= GT.resolution, (dist, ang)
    assert math.degrees(ang) < 0.25


def test_identical_maps_score_zero() -> None:
    s = score_map(GT, GT)
    assert s.knn_error_cells == 0.0 and s.reverse_error_cells == pytest.approx(0.0, abs=1e-6)
    assert s.precision == 1.0 and s.recall == 1.0 and s.coverage == 1.0 and s.converged


@settings(max_examples=examples(int(os.environ.get("REGISTRATION_EXAMPLES", "6"))), deadline=None)
@given(theta=st.floats(-math.pi, math.pi), tx=st.floats(-15, 15), ty=st.floats(-15, 15))
def test_score_is_invariant_under_rigid_motion_of_the_map(theta, tx, ty) -> None:
    m = degrade(MAP_004, np.random.default_rng(1), 0.15, 0.005, 0.1)
    a = score_map(m, GT)
    b = score_map(moved(m, Pose2D(tx, ty, theta)), GT)
    assert b.knn_error_cells == pytest.approx(a.knn_error_cells, abs=0.01)
    assert b.reverse_error_cells == pytest.approx(a.reverse_error_cells, abs=0.01)
    assert b.recall == pytest.approx(a.recall, abs=0.005)


def test_knn_toy_case_by_hand() -> None:
    # ground truth walls at cells (2,2) (2,3) (2,4); the map has (3,2) (3,3): one row off and one cell short
    g = np.zeros((10, 10), dtype=np.float32)
    g[2, 2:5] = 1.0
    m = np.zeros((10, 10), dtype=np.float32)
    m[3, 2:4] = 1.0
    gt = OccupancyGrid(g, 0.1)
    mp = OccupancyGrid(m, 0.1)
    assert knn_error_cells(np.argwhere(g > 0.5), np.argwhere(m > 0.5)) == pytest.approx((1 + 1 + math.sqrt(2)) / 3)
    ident = Alignment(Pose2D(), 1.0, 0.0, True, 0, 0.0)
    s = score_map(mp, gt, alignment=ident, tolerance_m=0.1)
    assert s.knn_error_cells == pytest.approx((2 + math.sqrt(2)) / 3)  # 1.1381 cells
    assert s.knn_error_m == pytest.approx(0.1 * (2 + math.sqrt(2)) / 3)
    assert s.reverse_error_cells == pytest.approx(1.0)
    assert s.precision == 1.0 and s.recall == pytest.approx(2 / 3)
    # the blind spot: a map that is all wall scores a perfect kNN error but a poor reverse error
    full = OccupancyGrid(np.ones((10, 10), dtype=np.float32), 0.1)
    s2 = score_map(full, gt, alignment=ident, tolerance_m=0.2)
    assert s2.knn_error_cells == 0.0 and s2.reverse_error_cells > 2.0
    assert s2.precision == pytest.approx(23 / 100)  # 7 + 2 x 5 + 2 x 3 cells lie within 2 cells of the wall
    assert s2.symmetric_error_cells == pytest.approx(s2.reverse_error_cells / 2)  # the mean of 0 and reverse
    s3 = score_map(full, gt, alignment=ident)  # default tolerance: one cell of the coarser grid, 0.1 m
    assert s3.tolerance_m == pytest.approx(0.1)
    assert s3.precision == pytest.approx(11 / 100)  # the wall, the rows either side, and one cell at each end


def test_empty_map_does_not_converge() -> None:
    empty = OccupancyGrid(np.zeros_like(GT.prob), GT.resolution)
    s = score_map(empty, GT)
    assert not s.converged and math.isinf(s.knn_error_cells)
    assert s.as_dict()["knn_error_cells"] is None  # JSON-safe


def _traj() -> Trajectory2D:
    rng = np.random.default_rng(3)
    steps = np.column_stack((rng.uniform(0, 0.3, 200), rng.normal(0, 0.02, 200), rng.normal(0, 0.1, 200)))
    poses = np.zeros((200, 3))
    for i in range(1, 200):
        poses[i] = se2_compose(poses[i - 1], steps[i])
    stamps = 1_000_000_000_000 + np.arange(200, dtype=np.int64) * 200_000_000
    return Trajectory2D(stamps, poses)


def _relations_from(tr: Trajectory2D, pairs: list[tuple[int, int]]) -> Relations:
    from smokenav.core.geometry import se2_between

    i = np.array([a for a, _ in pairs])
    j = np.array([b for _, b in pairs])
    return Relations(tr.stamps_ns[i], tr.stamps_ns[j], se2_between(tr.poses[i], tr.poses[j]))


def test_relations_of_a_trajectory_against_itself_are_zero() -> None:
    tr = _traj()
    rel = _relations_from(tr, [(k, k + 1) for k in range(199)] + [(k, k + 37) for k in range(0, 150, 7)])
    e = relations_error(tr, rel)
    assert e.matched == e.total == len(rel)
    assert e.trans_abs_mean < 1e-12 and e.rot_abs_mean_deg < 1e-9


def test_relations_error_by_hand() -> None:
    stamps = np.array([1, 2, 3], dtype=np.int64) * 1_000_000_000
    truth = Trajectory2D(stamps, np.array([[0, 0, 0], [1, 0, 0], [1, 1, math.pi / 2]], dtype=float))
    rel = _relations_from(truth, [(0, 1), (1, 2)])
    est = Trajectory2D(stamps, np.array([[0, 0, 0], [1.1, 0, 0.1], [1, 1, math.pi / 2]], dtype=float))
    e = relations_error(est, rel)
    # relation 1: estimated (1.1, 0, 0.1) against (1, 0, 0): 0.1 m and 0.1 rad
    # relation 2: estimated x1^-1 x2 = (R(-0.1) (-0.1, 1), pi/2 - 0.1) against (0, 1, pi/2)
    c, s = math.cos(0.1), math.sin(0.1)
    t2 = math.hypot(-0.1 * c + s, 0.1 * s + c - 1.0)
    assert e.matched == 2
    assert e.trans_abs_mean == pytest.approx((0.1 + t2) / 2, abs=1e-12)
    assert e.trans_abs_std == pytest.approx(abs(0.1 - t2) / 2, abs=1e-12)
    assert e.rot_abs_mean_deg == pytest.approx(math.degrees(0.1), abs=1e-9)
    assert e.trans_sq_mean == pytest.approx((0.01 + t2**2) / 2, abs=1e-12)


def test_relation_stamps_match_within_the_tolerance_only() -> None:
    tr = _traj()
    rel = _relations_from(tr, [(5, 9), (10, 20)])
    off = Relations(rel.t1_ns + 50_000, rel.t2_ns - 50_000, rel.delta)  # 50 µs off
    assert relations_error(tr, off, tolerance_s=1e-4).matched == 2
    e = relations_error(tr, off, tolerance_s=1e-5)
    assert e.matched == 0 and e.total == 2 and e.as_dict()["trans_abs_mean"] is None


def test_ate_after_alignment_and_rpe_under_rigid_motion() -> None:
    ref = _traj()
    T = Pose2D(5.0, -3.0, 1.0)
    est = Trajectory2D(ref.stamps_ns, se2_compose(np.broadcast_to(T.as_array(), ref.poses.shape), ref.poses))
    a = ate(est, ref)
    assert a.translation_m.rmse < 1e-9 and a.rotation_rad.max < 1e-9 and a.matched == len(ref)
    assert ate(est, ref, align=False).translation_m.mean > 1.0
    r = rpe(est, ref, delta=5)
    assert r.translation_m.max < 1e-9
    noisy = Trajectory2D(ref.stamps_ns, ref.poses + np.column_stack((np.full(len(ref), 0.1), np.zeros((len(ref), 2)))))
    assert ate(noisy, ref).translation_m.rmse < 1e-9  # a pure shift is removed by the alignment


def test_match_stamps() -> None:
    s = np.array([10, 20, 30], dtype=np.int64)
    assert match_stamps(np.array([9, 16, 26, 31, 45]), s, 4).tolist() == [0, 1, 2, 2, -1]


def test_a_coarser_perfect_map_converges_against_a_fine_ground_truth() -> None:
    """A 0.05 m raster holds walls up to 0.035 m from their line: fitness is judged in its cells."""
    from smokenav.datasets.sim.worlds import scenario

    w = scenario("mrl-arena").world
    s = score_map(w.ground_truth_map(0.05), w.ground_truth_map(0.01))
    assert s.converged and s.alignment.fitness > 0.95
    assert s.knn_error_cells <= 3.0


def _render(world, T: Pose2D, res: float) -> OccupancyGrid:
    """The world's walls drawn at ``res`` in a frame moved by ``T``: a map on its own, rotated cell lattice."""
    from skimage.draw import line as draw_line

    seg = np.asarray(world.segments, dtype=float)
    a, b = T.transform_points(seg[:, :2]), T.transform_points(seg[:, 2:])
    lo = np.minimum(a.min(axis=0), b.min(axis=0)) - 0.5
    hi = np.maximum(a.max(axis=0), b.max(axis=0)) + 0.5
    w, h = np.ceil((hi - lo) / res).astype(int)
    p = np.zeros((h, w), dtype=np.float32)
    for (x0, y0), (x1, y1) in zip((a - lo) / res, (b - lo) / res):
        rr, cc = draw_line(int(y0), int(x0), int(y1), int(x1))
        p[rr, cc] = 1.0
    return OccupancyGrid(p, res, Pose2D(float(lo[0]), float(lo[1]), 0.0))


def _nearest_cell_knn(m: OccupancyGrid, gt: OccupancyGrid, T: Pose2D) -> float:
    """An independent scorer: warp the map image onto the ground-truth grid by inverse nearest-neighbour
    sampling (as imwarp does), then read the Euclidean distance transform at the ground truth's walls."""
    from scipy import ndimage

    h, w = gt.prob.shape
    r, c = np.mgrid[0:h, 0:w]
    src = T.inverse().transform_points(gt.cell_centers(r.ravel(), c.ravel()))
    ij = np.floor(m.origin.inverse().transform_points(src) / m.resolution + 1e-6).astype(int)  # ties: the cell above
    occ = m.occupied()
    ok = (ij[:, 0] >= 0) & (ij[:, 0] < occ.shape[1]) & (ij[:, 1] >= 0) & (ij[:, 1] < occ.shape[0])
    warped = np.zeros(h * w, dtype=bool)
    warped[ok] = occ[ij[ok, 1], ij[ok, 0]]
    d = ndimage.distance_transform_edt(~warped.reshape(h, w))
    return float(d[gt.occupied()].mean())


@settings(max_examples=examples(int(os.environ.get("REGISTRATION_EXAMPLES", "6"))), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(world=st.sampled_from(["r32-arena", "mrl-arena"]), res=st.sampled_from([0.05, 0.02]),
       theta=st.floats(-math.pi, math.pi), tx=st.floats(-3, 3), ty=st.floats(-3, 3),
       jitter=st.sampled_from([0.0, 0.2, 0.5]), seed=st.integers(0, 2**16))
@example(world="r32-arena", res=0.02, theta=math.pi, tx=0.0, ty=-1.4781166068270069, jitter=0.0, seed=0)
def test_knn_agrees_with_an_independent_nearest_cell_scorer_at_equal_resolution(world, res, theta, tx, ty,
                                                                              jitter, seed) -> None:
    w = scenario(world).world
    gt = w.ground_truth_map(res)
    T = Pose2D(tx, ty, theta)
    m = degrade(_render(w, T, res), np.random.default_rng(seed), 0.0, 0.002, jitter)
    al = Alignment(T.inverse(), 1.0, 0.0, True, 0, 0.0)
    s = score_map(m, gt, alignment=al)
    assert s.knn_error_cells == pytest.approx(_nearest_cell_knn(m, gt, T.inverse()), abs=0.1)
    assert s.symmetric_error_cells == pytest.approx(0.5 * (s.knn_error_cells + s.reverse_error_cells))


def test_a_coarse_map_is_resampled_by_centres_not_smeared() -> None:
    """A perfect 0.05 m map on a 0.01 m ground truth keeps its one-cell walls: about 2.5 cells apart along
    a wall, so the kNN error is about a quarter of the ratio; the area variant thickens them to near 0."""
    w = scenario("mrl-arena").world
    fine, coarse = w.ground_truth_map(0.01), w.ground_truth_map(0.05)
    ident = Alignment(Pose2D(), 1.0, 0.0, True, 0, 0.0)
    centres = score_map(coarse, fine, alignment=ident)
    area = score_map(coarse, fine, alignment=ident, cells="area")
    assert 1.5 < centres.knn_error_cells < 3.5 and area.knn_error_cells < 0.5
    assert centres.cells == "centres" and area.cells == "area"
    assert centres.tolerance_m == pytest.approx(0.05)
    assert centres.recall > 0.99 and centres.precision > 0.99  # within one coarse cell, as it must be


def _smoke_clouds(grid: OccupancyGrid, rng: np.random.Generator, share: float, radius_m: float = 0.3
                  ) -> OccupancyGrid:
    """Spurious occupied cells in clouds in free space, until they are ``share`` of all occupied cells."""
    p = grid.prob.copy()
    h, w = p.shape
    target = int(share / (1.0 - share) * int((p >= 0.65).sum()))
    free = np.argwhere(p <= 0.196)
    r = max(1, int(radius_m / grid.resolution))
    dr, dc = np.mgrid[-r:r + 1, -r:r + 1]
    added = 0
    while added < target:
        c = free[rng.integers(len(free))]
        keep = rng.random(dr.shape) < 0.5
        ys, xs = np.clip(c[0] + dr[keep], 0, h - 1), np.clip(c[1] + dc[keep], 0, w - 1)
        new = p[ys, xs] <= 0.196
        p[ys[new], xs[new]] = 1.0
        added += int(new.sum())
    return OccupancyGrid(p, grid.resolution, grid.origin)


@settings(max_examples=examples(int(os.environ.get("REGISTRATION_EXAMPLES", "8"))), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(world=st.sampled_from(["mrl-arena", "r32-arena"]), share=st.sampled_from([0.5, 0.6, 0.7]),
       theta=st.floats(-math.pi, math.pi), tx=st.floats(-3, 3), ty=st.floats(-3, 3),
       off=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-0.15, 0.15)),
       seed=st.integers(0, 2**16))
def test_a_map_that_is_mostly_clutter_aligns_from_a_seeded_start(world, share, theta, tx, ty, off, seed) -> None:
    """Smoke, glass and people can make most occupied cells spurious: the walls that are there must still
    place the map, from a start that is off by up to 0.7 m and 8.6 degrees, and it must count as converged."""
    gt = scenario(world).world.ground_truth_map(0.05)
    T = Pose2D(tx, ty, theta)
    m = moved(_smoke_clouds(gt, np.random.default_rng(seed), share), T)
    guess = Pose2D(*off).compose(T.inverse())
    al = align(m, gt, guess)
    dist, ang = transform_error(al.transform, T.inverse(), occupied_points(m))
    assert dist <= gt.resolution, (dist, math.degrees(ang))
    assert al.converged and al.support > 0.95
    if share >= 0.7:  # at 0.6 clutter beside the walls can still lift the map's side over 0.5
        assert al.fitness < 0.5  # converged on the walls' side only: the map's side is mostly clutter


def test_a_misplaced_map_does_not_converge_however_many_walls_it_has() -> None:
    """Support is judged where the map is: a map left 0.37 m along r32-arena's long walls keeps those walls
    supported (about 0.6) but not the rest, and fails on both sides."""
    gt = scenario("r32-arena").world.ground_truth_map(0.05)
    m = _smoke_clouds(gt, np.random.default_rng(0), 0.6)
    from smokenav.metrics.registration import AlignOptions

    al = align(m, gt, Pose2D(0.35, 0.35, 0.0), AlignOptions(search=False, truncate_cells=2.0))
    # refinement alone cannot reach walls 7 cells away on a 2-cell field
    assert math.hypot(al.transform.x, al.transform.y) > 0.3
    assert not al.converged and al.support < 0.8 and al.fitness < 0.5


@pytest.mark.parametrize("shape, fill, needle", [((0, 0), 0.0, "empty (0 x 0 cells)"),
                                                 ((20, 30), 0.0, "no occupied cell"),
                                                 ((20, 30), float("nan"), "no occupied cell")])
def test_score_refuses_an_empty_or_blank_map(tmp_path, capsys, shape, fill, needle) -> None:
    from smokenav.cli.main import main
    from smokenav.core.grid import OccupancyGrid

    gt = np.zeros((40, 40), dtype=np.float32)
    gt[10, 5:35] = 1.0
    OccupancyGrid(gt, 0.05).save(tmp_path / "gt.yaml")
    OccupancyGrid(np.full(shape, fill, dtype=np.float32), 0.05).save(tmp_path / "m.yaml")
    assert main(["score", str(tmp_path / "m.yaml"), "--ground-truth", str(tmp_path / "gt.yaml")]) == 1
    err = capsys.readouterr().err.strip()
    assert needle in err and "m.yaml" in err and len(err.splitlines()) == 1
