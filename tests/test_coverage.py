"""What reference scans observed (kernels/coverage.py) and hits joined into surfaces (kernels/surfaces.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hyp import examples
from smokenav.algorithms.graphslam import ScanView
from smokenav.algorithms.kernels.coverage import seen_points
from smokenav.algorithms.kernels.surfaces import join_surfaces


def _wall_scan(bearings: np.ndarray, wall_y: float = 1.0, max_range: float = 5.0) -> np.ndarray:
    """Hits of beams from the origin on the wall y = wall_y (beams that miss it or reach past max_range dropped)."""
    s = np.sin(bearings)
    ok = s > 1e-6
    r = np.where(ok, wall_y / np.where(ok, s, 1.0), np.inf)
    keep = r <= max_range
    return np.column_stack((r[keep] * np.cos(bearings[keep]), r[keep] * np.sin(bearings[keep])))


def _seen(world: np.ndarray, refs: list[tuple[np.ndarray, np.ndarray]], depth: float = 0.2) -> np.ndarray:
    """seen_points for reference scans given as (pose, base-frame hits), the sensor at the base origin."""
    views = [ScanView.of(h, np.zeros(2)) for _, h in refs]
    starts = np.zeros(len(views) + 1, dtype=np.int64)
    np.cumsum([v.bearings.shape[0] for v in views], out=starts[1:])
    return seen_points(np.asarray(world, dtype=np.float64), np.array([p for p, _ in refs], dtype=np.float64),
                       np.concatenate([v.bearings for v in views]), np.concatenate([v.ranges for v in views]),
                       starts, np.array([v.max_gap for v in views]), depth)


def test_a_point_is_seen_on_and_in_front_of_the_references_surface_and_not_beyond_its_reach() -> None:
    hits = _wall_scan(np.radians(np.arange(10.0, 170.5, 0.5)))  # wall y = 1, ranges up to 5 m: the last hits at |x| = 4.70 m
    ref = [(np.zeros(3), hits)]
    on_wall = np.array([[0.0, 1.0], [2.0, 1.0], [-3.0, 1.0], [4.6, 1.0]])
    in_front = np.array([[0.5, 0.5], [-2.0, 0.7]])
    beyond_reach = np.array([[6.0, 1.0], [-7.0, 1.0]])  # the wall continues, but no beam reached it there
    behind_wall = np.array([[0.0, 1.5], [1.0, 2.0]])  # occluded by the wall the reference saw
    behind_sensor = np.array([[0.0, -1.0]])  # outside the field of view
    assert _seen(on_wall, ref).all()
    assert _seen(in_front, ref).all()
    assert not _seen(beyond_reach, ref).any()
    assert not _seen(behind_wall, ref).any()
    assert not _seen(behind_sensor, ref).any()


def test_a_no_return_gap_is_unseen_and_another_reference_can_see_it() -> None:
    b = np.radians(np.arange(10.0, 170.5, 0.5))
    hits = _wall_scan(b[(np.degrees(b) < 80.0) | (np.degrees(b) > 100.0)])  # beams 80..100 degrees returned nothing
    gap_point = np.array([[0.0, 1.0]])
    assert not _seen(gap_point, [(np.zeros(3), hits)]).any()
    # a second reference 0.3 m along and turned by 0.2 rad, whose beams did return there
    pose = np.array([0.3, 0.0, 0.2])
    world = _wall_scan(np.radians(np.arange(10.0, 170.5, 0.5))) + pose[:2]  # beams from (0.3, 0), world bearings
    c, s = math.cos(pose[2]), math.sin(pose[2])
    d = world - pose[:2]
    local = np.column_stack((c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]))
    local = local[np.argsort(np.arctan2(local[:, 1], local[:, 0]))]
    assert _seen(gap_point, [(np.zeros(3), hits), (pose, local)]).all()


def test_a_full_circle_reference_sees_across_plus_minus_pi() -> None:
    b = -math.pi + np.radians(0.5) * np.arange(720)
    r = 2.0 * np.ones_like(b)  # a round room of radius 2 m
    hits = np.column_stack((r * np.cos(b), r * np.sin(b)))
    assert _seen(np.array([[-1.5, 0.0], [-1.9, 0.001], [-1.9, -0.001], [1.0, 1.0]]), [(np.zeros(3), hits)]).all()
    # with a 240 degree laser the back (bearing pi) is outside the field of view
    fov = np.abs(b) <= math.radians(120.0)
    assert not _seen(np.array([[-1.5, 0.0]]), [(np.zeros(3), hits[fov])]).any()


@settings(max_examples=examples(60), deadline=None)
@given(theta=st.floats(-math.pi, math.pi), tx=st.floats(-5, 5), ty=st.floats(-5, 5))
def test_seen_is_invariant_to_moving_reference_and_points_together(theta: float, tx: float, ty: float) -> None:
    hits = _wall_scan(np.radians(np.arange(10.0, 170.5, 0.5)))
    pts = np.array([[0.0, 1.0], [2.0, 1.0], [6.0, 1.0], [0.0, 1.5], [0.5, 0.5], [0.0, -1.0]])
    c, s = math.cos(theta), math.sin(theta)
    moved = np.column_stack((tx + c * pts[:, 0] - s * pts[:, 1], ty + s * pts[:, 0] + c * pts[:, 1]))
    assert (_seen(pts, [(np.zeros(3), hits)]) == _seen(moved, [(np.array([tx, ty, theta]), hits)])).all()


def _gaps(p: np.ndarray) -> np.ndarray:
    return np.hypot(*(p[1:] - p[:-1]).T)


def test_a_wall_is_joined_down_to_the_incidence_and_no_further() -> None:
    b = np.radians(np.arange(2.0, 178.5, 0.35))
    hits = _wall_scan(b, max_range=30.0)
    lam = math.radians(5.0)
    out = join_surfaces(hits, 0.0, 0.0, math.radians(0.35) * 1.5, lam, 0.03, 0.015)
    # hits where the wall is seen at 5 degrees or more are joined: no gap above the spacing there
    steep = np.abs(out[:, 0]) <= 1.0 / math.tan(lam) - 0.5
    g = _gaps(out)
    both = steep[1:] & steep[:-1]
    assert g[both].max() <= 0.015 + 1e-9
    # beyond it, the bare hits' gaps stay: at 30 m the wall is seen at about 2 degrees
    assert g.max() > 0.3
    # every hit is kept, in order, and every added point lies on the wall
    assert np.allclose(out[:, 1], 1.0)
    assert np.all(np.diff(np.arctan2(out[:, 1], out[:, 0])) > 0)
    assert {tuple(h) for h in hits.round(9)} <= {tuple(o) for o in out.round(9)}


def test_a_depth_jump_and_a_no_return_gap_are_not_joined() -> None:
    b = np.radians(np.arange(30.0, 150.5, 0.5))
    near = _wall_scan(b[np.degrees(b) < 90.0], wall_y=1.0)
    far = _wall_scan(b[np.degrees(b) >= 90.0], wall_y=2.0)  # a doorway: the far wall 1 m behind
    hits = np.vstack((near, far))
    out = join_surfaces(hits, 0.0, 0.0, math.radians(0.75), math.radians(5.0), 0.03, 0.015)
    assert not ((out[:, 1] > 1.05) & (out[:, 1] < 1.95)).any()  # nothing drawn across the jump
    gapped = np.vstack((near[:-20], near[-5:]))  # 15 beams without a return
    out = join_surfaces(gapped, 0.0, 0.0, math.radians(0.75), math.radians(5.0), 0.03, 0.015)
    assert _gaps(out).max() > 0.1


@pytest.mark.parametrize("origin", [(0.0, 0.0), (0.25, -0.1)])
def test_the_sensor_origin_is_where_the_beams_start(origin: tuple[float, float]) -> None:
    b = np.radians(np.arange(20.0, 160.5, 0.5))
    hits = _wall_scan(b) + np.array(origin)  # the base frame: the sensor mounted at ``origin``
    v = ScanView.of(hits, np.array(origin))
    assert v.max_gap == pytest.approx(1.5 * math.radians(0.5), rel=1e-6)
    out = join_surfaces(hits, origin[0], origin[1], v.max_gap, math.radians(5.0), 0.03, 0.015)
    assert out.shape[0] > hits.shape[0]
