"""Scan degeneracy (algorithms/degeneracy.py): which way a scan cannot fix position."""

from __future__ import annotations

import math

import numpy as np
import pytest
from smokenav.algorithms.degeneracy import degeneracy

Segment = tuple[float, float, float, float]


def _scan(walls: list[Segment], fov: float, beams: int, max_range: float, noise: float = 0.0, seed: int = 0
          ) -> np.ndarray:
    """Points (beam order) of a laser at the origin facing +x against line segments."""
    rng = np.random.default_rng(seed)
    pts = []
    for a in np.linspace(-0.5 * fov, 0.5 * fov, beams):
        d = np.array([math.cos(a), math.sin(a)])
        best = math.inf
        for x0, y0, x1, y1 in walls:
            e = np.array([x1 - x0, y1 - y0])
            den = d[0] * (-e[1]) + d[1] * e[0]
            if abs(den) < 1e-12:
                continue
            # origin + t d = p0 + u e
            t = (x0 * (-e[1]) + y0 * e[0]) / den
            u = (d[0] * y0 - d[1] * x0) / den
            if t > 0.0 and 0.0 <= u <= 1.0:
                best = min(best, t)
        if best < max_range:
            r = best + (rng.normal(0.0, noise) if noise > 0 else 0.0)
            pts.append(r * d)
    return np.array(pts).reshape(-1, 2)


CORRIDOR: list[Segment] = [(-40.0, 1.0, 40.0, 1.0), (-40.0, -1.0, 40.0, -1.0)]
END_WALL: Segment = (3.0, -1.0, 3.0, 1.0)
ROOM: list[Segment] = [(-3.0, -2.0, 4.0, -2.0), (4.0, -2.0, 4.0, 2.5), (4.0, 2.5, -3.0, 2.5), (-3.0, 2.5, -3.0, -2.0)]


@pytest.mark.parametrize(("fov", "beams", "max_range", "noise"), [
    (math.radians(240), 682, 5.6, 0.0),  # URG-04LX
    (math.radians(270), 1081, 30.0, 0.01),  # UTM-30LX, 1 cm range noise
    (math.radians(180), 181, 30.0, 0.02),  # a SICK LMS at 1 degree, 2 cm noise
    (2.0 * math.pi, 720, 30.0, 0.01),  # 360 degrees
])
def test_a_featureless_corridor_is_degenerate_along_its_walls(fov: float, beams: int, max_range: float,
                                                              noise: float) -> None:
    d = degeneracy(_scan(CORRIDOR, fov, beams, max_range, noise))
    assert d.weak_points < 2.0, d
    assert d.strong_points > 50.0, d
    assert abs(d.weak_axis[0]) > 0.99, "the weak axis runs along the corridor"


@pytest.mark.parametrize(("fov", "beams", "noise"), [(math.radians(240), 682, 0.0), (math.radians(180), 181, 0.02)])
def test_an_end_wall_gives_the_corridor_its_information_back(fov: float, beams: int, noise: float) -> None:
    d = degeneracy(_scan([*CORRIDOR, END_WALL], fov, beams, 30.0, noise))
    assert d.weak_points > 10.0, d


@pytest.mark.parametrize("beams", [181, 1081])
def test_a_room_is_constrained_every_way(beams: int) -> None:
    d = degeneracy(_scan(ROOM, math.radians(270), beams, 30.0, 0.01))
    assert d.weak_points > 0.1 * d.strong_points, d


def test_the_weak_axis_turns_with_the_scan_and_its_information_does_not() -> None:
    pts = _scan(CORRIDOR, math.radians(270), 1081, 30.0, 0.01)
    a = 0.7
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    d0, d1 = degeneracy(pts), degeneracy(pts @ rot.T)
    assert d1.weak_points == pytest.approx(d0.weak_points, rel=0.05, abs=0.05)
    assert d1.strong_points == pytest.approx(d0.strong_points, rel=1e-6)
    assert abs(float(d1.weak_axis @ (rot @ d0.weak_axis))) > 0.999


def test_too_few_points_give_no_information() -> None:
    d = degeneracy(np.array([[1.0, 0.0], [1.0, 0.1]]))
    assert d.normals == 0 and d.weak_points == 0.0 and d.strong_points == 0.0


@pytest.mark.parametrize("sigma", [0.005, 0.02])
def test_the_range_noise_is_read_from_the_spread_across_the_lines(sigma: float) -> None:
    d = degeneracy(_scan(ROOM, math.radians(270), 1081, 30.0, sigma))
    assert 0.6 * sigma < d.noise < 1.2 * sigma, d.noise
    assert degeneracy(_scan(ROOM, math.radians(270), 1081, 30.0)).noise < 1e-6


def _moments_reference(x: np.ndarray, y: np.ndarray, radius: np.ndarray, half_window: int) -> np.ndarray:
    out = np.zeros((x.size, 6))
    for i in range(x.size):
        for j in range(max(0, i - half_window), min(x.size, i + half_window + 1)):
            dx, dy = x[j] - x[i], y[j] - y[i]
            if math.hypot(dx, dy) <= radius[i]:
                out[i] += [1.0, dx, dy, dx * dx, dx * dy, dy * dy]
    return out


def test_the_moments_kernel_matches_a_slow_reference() -> None:
    from smokenav.algorithms.kernels.normals import neighbourhood_moments

    rng = np.random.default_rng(5)
    pts = _scan(ROOM, math.radians(270), 300, 30.0, 0.01)
    pts[::17] += rng.normal(0.0, 0.5, (pts[::17].shape[0], 2))  # outliers off the walls
    radius = rng.uniform(0.05, 0.4, pts.shape[0])
    got = neighbourhood_moments(pts[:, 0].copy(), pts[:, 1].copy(), radius, 4)
    np.testing.assert_allclose(got, _moments_reference(pts[:, 0], pts[:, 1], radius, 4), atol=1e-12)


def _reference_normals(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The line normals and spreads written out in numpy, the way the kernel must compute them."""
    from smokenav.algorithms import degeneracy as dg

    x, y = points[:, 0], points[:, 1]
    n = x.shape[0]
    if n < dg.MIN_NEIGHBOURS:
        return np.zeros((0, 2)), np.zeros(0)
    step = float(np.median(np.abs(np.diff(np.arctan2(y, x)))))
    radius = np.maximum(dg.NEIGHBOUR_RADIUS, dg.SPACINGS * np.hypot(x, y) * step)
    rows = []
    for i in range(n):
        j = np.arange(max(0, i - dg.HALF_WINDOW), min(n, i + dg.HALF_WINDOW + 1))
        dx, dy = x[j] - x[i], y[j] - y[i]
        k = dx * dx + dy * dy <= radius[i] ** 2
        c = float(k.sum())
        if c < dg.MIN_NEIGHBOURS:
            continue
        mx, my = dx[k].sum() / c, dy[k].sum() / c
        cxx, cxy, cyy = (dx[k] ** 2).sum() / c - mx * mx, (dx[k] * dy[k]).sum() / c - mx * my, (dy[k] ** 2).sum() / c - my * my
        half, mean = 0.5 * (cxx - cyy), 0.5 * (cxx + cyy)
        root = math.hypot(half, cxy)
        major, minor = mean + root, max(mean - root, 0.0)
        if major > 0.0 and minor <= dg.MAX_THICKNESS ** 2 * major:
            th = 0.5 * math.atan2(2.0 * cxy, 2.0 * half) + 0.5 * math.pi
            rows.append((math.cos(th), math.sin(th), math.sqrt(minor)))
    a = np.array(rows).reshape(-1, 3)
    return a[:, :2], a[:, 2]


@pytest.mark.parametrize("seed", range(12))
def test_the_normals_kernel_matches_the_numpy_reference(seed) -> None:
    """Random scans, clutter and two noisy arcs: the same normals, spreads and count (to 1e-12)."""
    from smokenav.algorithms.degeneracy import surface_normals

    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 900))
    a = np.sort(rng.uniform(-2.3, 2.3, n))
    r = rng.uniform(0.3, 15.0, n) if seed % 2 else 2.0 + 0.02 * rng.standard_normal(n) + 1.5 * (a > 0)
    pts = np.column_stack((r * np.cos(a), r * np.sin(a)))
    got, spread, _ = surface_normals(pts)
    want, want_spread = _reference_normals(pts)
    assert got.shape == want.shape
    assert seed % 2 or got.shape[0] > 0, "the arcs' points have normals"
    np.testing.assert_allclose(got, want, atol=1e-12)
    np.testing.assert_allclose(spread, want_spread, atol=1e-12)


def test_only_the_counted_points_give_information() -> None:
    """A corridor with an end wall 3 m ahead: counted whole, the end wall fixes the axis along the corridor; with
    the end wall's points left out of the count (a wall the map does not hold yet), the axis is open again, and
    the normals of the points that are counted are the ones fitted over the whole scan."""
    pts = _scan(CORRIDOR + [END_WALL], math.radians(240), 682, 5.6)
    whole = degeneracy(pts)
    assert whole.weak_points > 20
    side = np.abs(pts[:, 1]) > 0.99  # the points on the side walls
    counted = degeneracy(pts, side)
    assert counted.weak_points < 0.05 * whole.weak_points and abs(counted.weak_axis[0]) > 0.99
    assert math.isclose(counted.strong_points, degeneracy(pts[side]).strong_points, rel_tol=0.05)
    every = degeneracy(pts, np.ones(pts.shape[0], dtype=bool))
    assert (every.weak_points, every.strong_points, every.normals) == (whole.weak_points, whole.strong_points,
                                                                      whole.normals)


def test_a_short_wall_fixes_the_heading_only_by_its_points_spread_along_it() -> None:
    """One wall 2 m ahead seen by 16 points over 1 m of it, off to the side (1 to 2 m along): a turn about the
    robot moves the points across the wall, but as much of that as a shift across the wall explains is no
    heading information. What is left is Σ (s − s̄)² over the points with a normal, s their position along the
    wall (Censi 2007's information with the position free); without the shift taken out it would be Σ s²."""
    from smokenav.algorithms.degeneracy import surface_normals

    pts = np.column_stack([np.linspace(1.0, 2.0, 16), np.full(16, 2.0)])
    d = degeneracy(pts, heading=True)
    s = pts[surface_normals(pts)[2], 0]
    assert s.shape[0] >= 10
    spread = float(((s - s.mean()) ** 2).sum())
    assert d.heading_points == pytest.approx(spread, rel=1e-6)
    assert float((s ** 2).sum()) > 10 * spread
    near = degeneracy(np.column_stack([np.linspace(1.0, 1.2, 16), np.full(16, 2.0)]), heading=True)
    assert near.heading_points < 0.05 * d.heading_points, "a shorter stretch of wall, less heading"


def test_a_round_room_fixes_position_and_not_the_heading() -> None:
    """Seen from its centre, a round wall's normals all point at the robot: every point fixes position, no turn
    moves one across its surface."""
    a = np.linspace(-math.pi, math.pi, 720, endpoint=False)
    d = degeneracy(3.0 * np.column_stack([np.cos(a), np.sin(a)]), heading=True)
    assert d.weak_points > 300 and d.heading_points < 1e-3 * d.weak_points, d
    room = degeneracy(_scan(ROOM, math.radians(270), 1081, 30.0, 0.01), heading=True)
    assert room.heading_points > 100.0, room


def test_only_the_counted_points_fix_the_heading() -> None:
    pts = _scan(ROOM, math.radians(270), 1081, 30.0, 0.01)
    whole = degeneracy(pts, heading=True)
    half = degeneracy(pts, pts[:, 1] > 0.0, heading=True)
    assert 0.0 < half.heading_points < 0.9 * whole.heading_points
    assert degeneracy(pts, np.zeros(pts.shape[0], dtype=bool), heading=True).heading_points == 0.0
    assert degeneracy(pts).heading_points == 0.0, "computed only when asked for"


def test_turn_levers_are_the_cross_products_of_points_and_their_normals() -> None:
    """The levers' kernel is p x n of the point each normal belongs to, the same bits as the numpy expression."""
    from smokenav.algorithms.degeneracy import _turn_levers

    rng = np.random.default_rng(3)
    pts = rng.normal(0.0, 3.0, (50, 2))
    idx = np.sort(rng.choice(50, 20, replace=False))
    nrm = rng.normal(size=(20, 2))
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    p = pts[idx]
    np.testing.assert_array_equal(_turn_levers(pts, nrm, idx), p[:, 0] * nrm[:, 1] - p[:, 1] * nrm[:, 0])
