"""The shared grid kernels against slow, independent references."""

from __future__ import annotations

import math
from pathlib import Path
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hyp import examples
from scipy import ndimage

from smokenav.algorithms.kernels import (
    GridMap,
    MapPyramid,
    UpdateModel,
    bilinear_prob,
    distance_map,
    gauss_newton_match,
    gauss_newton_pyramid,
    likelihood_field,
    line_cells,
    update_rays,
)
from smokenav.algorithms.kernels.holes import NO_OBSTACLE, draw_rays, pattern_search, rmhc_search, scan_score
from smokenav.core.geometry import Pose2D


def ref_line(r0: int, c0: int, r1: int, c1: int) -> list[tuple[int, int]]:
    """For each major-axis step, the minor cell nearest the ideal line (floor(x + 1/2)), in rationals."""
    dr, dc = r1 - r0, c1 - c0
    n = max(abs(dr), abs(dc))
    if n == 0:
        return [(r0, c0)]
    out = []
    for k in range(n + 1):
        t = Fraction(k, n)
        out.append((math.floor(r0 + t * dr + Fraction(1, 2)), math.floor(c0 + t * dc + Fraction(1, 2))))
    return out


@settings(max_examples=examples(300), deadline=None)
@given(st.integers(-40, 40), st.integers(-40, 40), st.integers(-40, 40), st.integers(-40, 40))
def test_line_cells_match_the_rational_reference(r0, c0, r1, c1) -> None:
    got = [tuple(x) for x in line_cells(r0, c0, r1, c1).tolist()]
    assert got == ref_line(r0, c0, r1, c1)
    assert got[0] == (r0, c0) and got[-1] == (r1, c1)
    steps = np.abs(np.diff(np.array(got), axis=0))
    assert (steps <= 1).all()  # 8-connected


def ref_update(lo, mark, scan_id, ox, oy, res, sx, sy, ends, hit, l_free, l_occ, l_min, l_max) -> None:
    """Slow reference of the documented semantics: occupied first, each cell once per scan."""
    h, w = lo.shape
    cell = lambda x, y: (math.floor((y - oy) / res), math.floor((x - ox) / res))  # noqa: E731
    r0, c0 = cell(sx, sy)
    touched: dict[tuple[int, int], str] = {}
    for (x, y), is_hit in zip(ends, hit, strict=True):
        rc = cell(x, y)
        if is_hit and 0 <= rc[0] < h and 0 <= rc[1] < w and rc not in touched:
            lo[rc] = min(lo[rc] + l_occ, l_max)
            touched[rc] = "occ"
    for (x, y), is_hit in zip(ends, hit, strict=True):
        r1, c1 = cell(x, y)
        cells = ref_line(r0, c0, r1, c1)
        if is_hit:
            cells = cells[:-1]
        for rc in cells:
            if 0 <= rc[0] < h and 0 <= rc[1] < w and rc not in touched:
                lo[rc] = max(lo[rc] + l_free, l_min)
                touched[rc] = "free"
    for rc, kind in touched.items():
        mark[rc] = 2 * scan_id + (1 if kind == "occ" else 0)


@pytest.mark.parametrize("seed", range(6))
def test_update_rays_matches_the_reference(seed) -> None:
    rng = np.random.default_rng(seed)
    shape = (60, 80)
    lo_a = np.zeros(shape, np.float32)
    prob_a = np.full(shape, 0.5, np.float32)
    mark_a = np.zeros(shape, np.int32)
    lo_b = np.zeros(shape, np.float64)
    mark_b = np.zeros(shape, np.int32)
    ox, oy, res = -1.0, -0.5, 0.05
    for scan_id in range(1, 6):
        sx, sy = rng.uniform(0.2, 2.5), rng.uniform(0.2, 2.0)
        n = 90
        ang = rng.uniform(-math.pi, math.pi, n)
        r = rng.uniform(0.0, 4.0, n)  # some beams leave the grid
        ends = np.column_stack((sx + r * np.cos(ang), sy + r * np.sin(ang)))
        hit = rng.random(n) < 0.7
        args = (scan_id, ox, oy, res, sx, sy, ends, hit, -0.4, 2.2, -3.0, 3.5)
        update_rays(lo_a, prob_a, mark_a, *args, np.ones(0, np.float32))
        ref_update(lo_b, mark_b, *args)
    np.testing.assert_allclose(lo_a, lo_b, atol=1e-5)
    np.testing.assert_array_equal(mark_a, mark_b)
    np.testing.assert_allclose(prob_a, prob(lo_b), atol=1e-6)  # the probability layer is kept in step


def test_a_hit_frees_the_ray_and_marks_its_end_and_a_no_return_marks_nothing() -> None:
    lo = np.zeros((20, 40), np.float32)
    mark = np.zeros((20, 40), np.int32)
    n_occ = update_rays(lo, np.full((20, 40), 0.5, np.float32), mark, 1, 0.0, 0.0, 0.1, 0.05, 1.05, np.array([[3.05, 1.05], [0.05, 0.05]]),
                        np.array([True, False]), -0.4, 0.9, -50.0, 50.0, np.ones(0, np.float32))
    assert n_occ == 1
    assert lo[10, 30] == pytest.approx(0.9)
    assert (lo[10, 0:30] == pytest.approx(-0.4))
    assert (lo[0:10, 0] == pytest.approx(-0.4)) and lo[0, 0] == pytest.approx(-0.4)  # no-return: end cell freed
    assert (lo > 0).sum() == 1


def prob(lo: np.ndarray) -> np.ndarray:
    return 1.0 - 1.0 / (1.0 + np.exp(lo.astype(np.float64)))


def test_bilinear_lookup_matches_scipy_and_its_gradient_is_the_derivative() -> None:
    rng = np.random.default_rng(3)
    lo = prob(rng.normal(0, 2, (30, 40))).astype(np.float32)  # a probability grid
    ox, oy, res = 0.3, -0.2, 0.05
    pts = np.column_stack((rng.uniform(ox + 0.05, ox + 1.9, 200), rng.uniform(oy + 0.05, oy + 1.4, 200)))
    out = bilinear_prob(lo, ox, oy, res, pts)
    coords = np.vstack(((pts[:, 1] - oy) / res - 0.5, (pts[:, 0] - ox) / res - 0.5))
    ref = ndimage.map_coordinates(lo.astype(np.float64), coords, order=1)
    np.testing.assert_allclose(out[:, 0], ref, atol=1e-9)
    h = 1e-6  # central differences inside a cell (the interpolant is smooth there)
    fx = (bilinear_prob(lo, ox, oy, res, pts + [h, 0])[:, 0] - bilinear_prob(lo, ox, oy, res, pts - [h, 0])[:, 0]) / (2 * h)
    fy = (bilinear_prob(lo, ox, oy, res, pts + [0, h])[:, 0] - bilinear_prob(lo, ox, oy, res, pts - [0, h])[:, 0]) / (2 * h)
    np.testing.assert_allclose(out[:, 1], fx, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(out[:, 2], fy, rtol=1e-4, atol=1e-4)
    # outside the grid: unknown (0.5), no gradient
    far = bilinear_prob(lo, ox, oy, res, np.array([[50.0, 50.0]]))
    assert far[0].tolist() == [0.5, 0.0, 0.0]


def room_scan(pose: Pose2D, n: int = 360) -> np.ndarray:
    """Base-frame hits of a 360-degree scan of the synthetic rectangular room, seen from ``pose``."""
    from synth import raycast_room

    a = np.linspace(-math.pi, math.pi, n, endpoint=False)
    r = raycast_room(pose, a)
    return np.column_stack((r * np.cos(a), r * np.sin(a)))


def test_gauss_newton_recovers_a_known_offset_on_a_pyramid() -> None:
    true = Pose2D(2.013, 1.537, 0.3)  # walls at arbitrary sub-cell offsets
    pts = room_scan(true)
    maps = MapPyramid(0.05, 3, (2.0, 1.5), size_m=12.0)
    ends = true.transform_points(pts)
    maps.integrate((true.x, true.y), ends, np.ones(len(ends), bool), UpdateModel())
    g = maps[0]
    optimum, _ = gauss_newton_match(g.prob, g.origin_x, g.origin_y, g.resolution, pts, np.ones(0), true.as_array(), 100, 0.2,
                                    True)
    # the optimum of a one-scan map lies within a cell of the truth; it is pulled outwards, towards the
    # unknown side of the walls (free 0.4 in front, unknown 0.5 behind), more by the nearer, denser walls
    assert math.hypot(optimum[0] - true.x, optimum[1] - true.y) < 0.05 and abs(optimum[2] - true.theta) < 0.005
    xi = np.array([true.x + 0.12, true.y - 0.09, true.theta + 0.06])
    for k in (2, 1, 0):
        g = maps[k]
        xi, H = gauss_newton_match(g.prob, g.origin_x, g.origin_y, g.resolution, pts, np.ones(0), xi, 30 if k == 0 else 5, 0.2,
                                   True)
    # from 15 cm and 3.4 degrees off, coarse to fine reaches the same optimum
    assert math.hypot(xi[0] - optimum[0], xi[1] - optimum[1]) < 0.002 and abs(xi[2] - optimum[2]) < 0.001
    assert np.all(np.linalg.eigvalsh(H) > 0)
    # the paper's plain steps (hector_mapping's 3 + 5 iterations) land within a cell of that optimum
    xi = np.array([true.x + 0.12, true.y - 0.09, true.theta + 0.06])
    for k in (2, 1, 0):
        g = maps[k]
        xi, _ = gauss_newton_match(g.prob, g.origin_x, g.origin_y, g.resolution, pts, np.ones(0), xi, 5 if k == 0 else 3, 0.2)
    assert math.hypot(xi[0] - optimum[0], xi[1] - optimum[1]) < 0.05 and abs(xi[2] - optimum[2]) < 0.01
    # the pyramid in one call is those level-by-level calls (each step clamped to a cell of its level, as hector)
    for backtrack in (False, True):
        start = np.array([true.x + 0.12, true.y - 0.09, true.theta + 0.06])
        xi = start.copy()
        for k in (2, 1, 0):
            g = maps[k]
            xi, _ = gauss_newton_match(g.prob, g.origin_x, g.origin_y, g.resolution, pts, np.ones(0), xi,
                                       5 if k == 0 else 3, 0.2, backtrack, g.resolution)
        one = gauss_newton_pyramid(tuple(g.prob for g in maps.levels),
                                   np.array([(g.origin_x, g.origin_y) for g in maps.levels]),
                                   np.array([g.resolution for g in maps.levels]), pts, np.ones(0), *start, 3, 5, 0.2,
                                   backtrack)
        assert np.array_equal(one, xi) and not np.array_equal(one, start)


def test_distance_map_is_the_brute_force_distance() -> None:
    rng = np.random.default_rng(0)
    occ = rng.random((25, 30)) < 0.03
    d = distance_map(occ, 0.1, 1.0)
    rr, cc = np.nonzero(occ)
    for r in range(0, 25, 3):
        for c in range(0, 30, 4):
            ref = np.hypot(rr - r, cc - c).min() * 0.1
            assert d[r, c] == pytest.approx(min(ref, 1.0), abs=1e-6)
    lf = likelihood_field(d, 0.2)
    assert lf[occ].min() == pytest.approx(1.0)
    assert lf[0, 0] == pytest.approx(math.exp(-0.5 * (d[0, 0] / 0.2) ** 2), rel=1e-6)
    assert distance_map(np.zeros((3, 3), bool), 0.1, 2.0).max() == pytest.approx(2.0)


def test_growing_keeps_the_map_in_place_and_levels_nested() -> None:
    maps = MapPyramid(0.05, 3, (0.0, 0.0), size_m=4.0)
    true = Pose2D(0.0, 0.0, 0.0)
    pts = room_scan(true)
    maps.integrate((0.0, 0.0), true.transform_points(pts), np.ones(len(pts), bool), UpdateModel())
    before = maps[0].to_occupancy(crop=False)
    probe = np.array([[1.0, 0.7], [-2.0, 1.2], [0.4, -1.3]])
    p_before = bilinear_prob(maps[0].prob, maps[0].origin_x, maps[0].origin_y, 0.05, probe)
    assert maps[0].ensure(-30.0, -2.0, 25.0, 40.0)
    p_after = bilinear_prob(maps[0].prob, maps[0].origin_x, maps[0].origin_y, 0.05, probe)
    np.testing.assert_array_equal(p_before, p_after)
    assert maps[0].shape[0] > before.height and maps[0].shape[1] > before.width
    for g in maps.levels:  # every origin sits on the coarsest cell grid
        assert g.origin_x / 0.2 == pytest.approx(round(g.origin_x / 0.2))
        assert g.origin_y / 0.2 == pytest.approx(round(g.origin_y / 0.2))


def test_hole_ray_draws_free_then_a_hole_centred_on_the_hit() -> None:
    m = np.full((10, 60), 32750, np.uint16)
    seen = np.zeros((10, 60), bool)
    # laser in cell (5, 0), hit in cell (5, 40), hole 0.6 m = 6 cells wide at 0.1 m
    draw_rays(m, seen, 0.0, 0.0, 0.1, 0.05, 0.55, np.array([[4.05, 0.55]]), np.array([True]), 0.6, 128)
    row = m[5].astype(int)
    assert row[40] == row[:45].min() and row[40] < 32750 // 2 + 10  # darkest at the hit
    assert (row[1:36] > 32750).all()  # free before the hole
    assert (np.diff(row[37:41]) < 0).all() and (np.diff(row[40:44]) > 0).all()  # falls to the hit, rises after
    assert seen[5, :44].all() and not seen[5, 45:].any() and not seen[4].any()
    # a no-return ray only frees, at a quarter of the weight
    m2 = np.full((10, 60), 32750, np.uint16)
    draw_rays(m2, seen, 0.0, 0.0, 0.1, 0.05, 0.55, np.array([[4.05, 0.55]]), np.array([False]), 0.6, 128)
    assert (m2[5, :41] == (32750 * 224 + NO_OBSTACLE * 32) >> 8).all()


def hole_map(true: Pose2D, pts: np.ndarray) -> tuple[np.ndarray, float, float, float]:
    g = GridMap(0.05, (2.0, 1.5), 10.0)
    m = np.full(g.shape, 32750, np.uint16)
    seen = np.zeros(g.shape, bool)
    ends = true.transform_points(pts)
    for _ in range(4):
        draw_rays(m, seen, g.origin_x, g.origin_y, 0.05, true.x, true.y, ends, np.ones(len(ends), bool), 0.3, 60)
    return m, g.origin_x, g.origin_y, 0.05


@pytest.mark.parametrize("search", ["rmhc", "pattern"])
def test_tinyslam_search_recovers_a_known_offset(search) -> None:
    true = Pose2D(2.0, 1.5, 0.3)
    pts = room_scan(true)
    m, ox, oy, res = hole_map(true, pts)
    start = np.array([true.x + 0.08, true.y - 0.06, true.theta + 0.04])
    if search == "rmhc":
        best, d, _ = rmhc_search(m, ox, oy, res, pts, start, 0.1, 0.1, 1000, np.uint64(12345))
        again, d2, _ = rmhc_search(m, ox, oy, res, pts, start, 0.1, 0.1, 1000, np.uint64(12345))
        assert np.array_equal(best, again) and d == d2  # same seed, same search
    else:
        best, d, _ = pattern_search(m, ox, oy, res, pts, start, 0.1, 0.1, 5000)
    assert d <= scan_score(m, ox, oy, res, pts, start)
    assert abs(best[0] - true.x) < 0.05 and abs(best[1] - true.y) < 0.05 and abs(best[2] - true.theta) < 0.02


def test_a_cold_numba_cache_is_detected(tmp_path, monkeypatch) -> None:
    """`smokenav run` says it is compiling when the cache is cold (a first run was 37 s of silence)."""
    import shutil

    import smokenav.algorithms.kernels as kernels
    from smokenav.algorithms.kernels import cache_is_warm, warmup

    warmup()
    assert cache_is_warm()
    copy = tmp_path / "kernels"
    shutil.copytree(Path(kernels.__file__).parent, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(kernels, "__file__", str(copy / "__init__.py"))
    assert not cache_is_warm()  # no cache beside these sources
    # numba stamps its cache with the source's content: a newer file of the same text is warm, an edit is not
    shutil.copytree(Path(kernels.warmup.__code__.co_filename).parent / "__pycache__", copy / "__pycache__")
    for src in copy.glob("*.py"):
        src.touch()
    assert cache_is_warm()
    src = copy / "raytrace.py"
    src.write_text(src.read_text() + "\n# edited\n")
    assert not cache_is_warm()


@given(seed=st.integers(0, 2**16), weighted=st.booleans())
@settings(max_examples=examples(60), deadline=None)
def test_one_gauss_newton_step_solves_the_normal_equations(seed, weighted) -> None:
    """One step is ξ + H⁻¹ Σ w Jᵀ(1 − M) with H = Σ w JᵀJ (Kohlbrecher et al. 2011, eq. 12), J from the
    bilinear interpolant's gradient (``bilinear_prob``), computed here with numpy on a random map."""
    rng = np.random.default_rng(seed)
    prob = rng.uniform(0.05, 0.95, (48, 48)).astype(np.float32)
    pts = rng.uniform(-0.8, 0.8, (60, 2))
    pose = np.array([1.2 + rng.uniform(-0.1, 0.1), 1.2 + rng.uniform(-0.1, 0.1), rng.uniform(-1.0, 1.0)])
    w = rng.uniform(0.2, 1.0, 60) if weighted else np.ones(0)
    xi, H = gauss_newton_match(prob, 0.0, 0.0, 0.05, pts, w, pose, 1, 10.0)  # no clamp on the step
    c, s = math.cos(pose[2]), math.sin(pose[2])
    world = np.column_stack((pose[0] + c * pts[:, 0] - s * pts[:, 1], pose[1] + s * pts[:, 0] + c * pts[:, 1]))
    m = bilinear_prob(prob, 0.0, 0.0, 0.05, world)
    J = np.column_stack((m[:, 1], m[:, 2], m[:, 1] * (-s * pts[:, 0] - c * pts[:, 1])
                         + m[:, 2] * (c * pts[:, 0] - s * pts[:, 1])))
    ww = w if weighted else np.ones(60)
    H_ref = (J * ww[:, None]).T @ J
    step = np.linalg.solve(H_ref, J.T @ (ww * (1.0 - m[:, 0])))
    assert np.allclose(H, H_ref, rtol=1e-9, atol=1e-9)
    expected = pose + step
    expected[2] = math.atan2(math.sin(expected[2]), math.cos(expected[2]))
    assert np.allclose(xi, expected, rtol=1e-7, atol=1e-9)


def test_a_point_is_supported_only_near_a_surface_the_map_holds() -> None:
    """:meth:`MapPyramid.supported`: a scan's own points are supported where its walls were drawn; points a few
    cells beyond them, in front of them in the cleared space, or where no beam went are not."""
    true = Pose2D(2.013, 1.537, 0.3)
    pts = room_scan(true)
    maps = MapPyramid(0.05, 3, (2.0, 1.5), size_m=12.0)
    ends = true.transform_points(pts)
    maps.integrate((true.x, true.y), ends, np.ones(len(ends), bool), UpdateModel())
    assert maps.supported(ends).all()
    sensor = np.array([true.x, true.y])
    toward = sensor + 0.5 * (ends - sensor)  # halfway along each beam: free space
    beyond = sensor + (ends - sensor) * (1.0 + 1.0 / np.linalg.norm(ends - sensor, axis=1))[:, None]  # 1 m behind
    assert not maps.supported(toward).any() and not maps.supported(beyond).any()
    assert not maps.supported(np.array([[500.0, -500.0]])).any(), "off the grid"


def _supported_reference(g: GridMap, xy: np.ndarray) -> np.ndarray:
    # the four cells of the bilinear lookup on the level, in numpy (MapPyramid.supported before its kernel)
    fx = (xy[:, 0] - g.origin_x) / g.resolution - 0.5
    fy = (xy[:, 1] - g.origin_y) / g.resolution - 0.5
    i0 = np.floor(fx).astype(np.int64)
    j0 = np.floor(fy).astype(np.int64)
    rows, cols = g.prob.shape
    out = np.zeros(xy.shape[0], dtype=bool)
    for dj in (0, 1):
        for di in (0, 1):
            j, i = j0 + dj, i0 + di
            ok = (j >= 0) & (j < rows) & (i >= 0) & (i < cols)
            out[ok] |= g.prob[j[ok], i[ok]] > 0.5
    return out


@settings(max_examples=examples(25), deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_supported_matches_the_four_cells_of_the_lookup(seed) -> None:
    """The kernel of :meth:`MapPyramid.supported` and :meth:`~MapPyramid.supported_at` give exactly the numpy
    reference on a random coarse level, for points across its edges and outside it, and ``supported_at`` is
    ``supported`` of the transformed points."""
    rng = np.random.default_rng(seed)
    maps = MapPyramid(0.05, 2, (0.0, 0.0), size_m=4.0)
    g = maps[-1]
    g.prob[:] = rng.choice(np.array([0.3, 0.5, 0.51, 0.9], np.float32), size=g.prob.shape)
    pose = Pose2D(*rng.uniform(-1.0, 1.0, 2), rng.uniform(-math.pi, math.pi))
    pts = rng.uniform(-3.5, 3.5, (300, 2))  # the level spans about 4 m: many points off it
    xy = pose.transform_points(pts)
    want = _supported_reference(g, xy)
    assert 0 < want.sum() < len(want)
    np.testing.assert_array_equal(maps.supported(xy), want)
    np.testing.assert_array_equal(maps.supported_at(pose, pts), want)


def test_a_grid_that_keeps_exploring_grows_a_logarithmic_number_of_times() -> None:
    """A robot driving 1 km east: each growth adds at least half the grid's span, so the grid re-allocates about
    log_1.5(1000 / 20) times, not 1000 / 10 (a fixed 10 m margin), and spans at most 1.5 times what it needs plus
    the margin on each side; northwards, where nothing was seen, it never grows."""
    g = GridMap(0.1, (0.0, 0.0), 20.0)
    grew = 0
    h0 = g.shape[0]
    for x in np.arange(0.0, 1000.0, 0.5):
        grew += g.ensure(x - 5.0, -5.0, x + 5.0, 5.0)
    x0, _, x1, _ = g.extent
    assert grew <= 12, grew
    assert x1 - x0 <= 1.5 * 1005.0 + 2 * g.margin
    assert g.shape[0] == h0
