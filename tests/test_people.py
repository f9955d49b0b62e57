"""The moving-people effect: people are seen where they are, never inside walls, and they move; the
diagnosis's environment stage sees them, and "which" recovers their size, speed and count."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from smokenav.core.errors import UsageError
from smokenav.datasets.sim.effects import parse_effect
from smokenav.datasets.sim.people import draw_walkers, hit_distances
from smokenav.datasets.sim.robot import DriveParams
from smokenav.datasets.sim.sensors import RobotSensors
from smokenav.datasets.sim.simulate import simulate_trial, to_log
from smokenav.datasets.sim.worlds import scenario

coord = st.floats(-5.0, 5.0)


@given(ox=coord, oy=coord, ang=st.floats(-math.pi, math.pi), cx=coord, cy=coord, r=st.floats(0.05, 1.0))
def test_a_beam_returns_from_the_near_side_of_a_person(ox, oy, ang, cx, cy, r) -> None:
    d = hit_distances(np.array([[ox, oy]]), np.array([ang]), np.array([[cx, cy]]), r)[0]
    u = np.array([math.cos(ang), math.sin(ang)])
    f = np.array([ox - cx, oy - cy])
    inside = f @ f <= r * r  # an origin on the circle is in it (the hit would be at 0 m)
    # the exact answer: the smaller positive root of |f + d u| = r, for an origin outside the circle
    b, c = f @ u, f @ f - r * r
    disc = b * b - c
    if inside or disc < 0 or -b - math.sqrt(max(disc, 0.0)) <= 0:
        assert math.isinf(d)
    else:
        assert d == pytest.approx(-b - math.sqrt(disc), abs=1e-9)
        assert np.hypot(*(f + d * u)) == pytest.approx(r, abs=1e-6)


def test_walkers_keep_clear_of_walls_and_move() -> None:
    sc = scenario("gen-office-5")
    sim = simulate_trial("gen-office-5", "tour", [], seed=0, sensors=RobotSensors(sonar=None),
                         drive_params=DriveParams(max_duration_s=30.0))
    route = sim.gt_poses[:, :2]
    w = draw_walkers(sc.world, route, 6, 1.0, 0.2, np.random.default_rng(4))
    assert w.a.shape == (6, 2), "an office has room for six walkers"
    angles = np.linspace(-math.pi, math.pi, 32, endpoint=False)
    for t in np.linspace(0.0, 60.0, 25):
        for p in w.at(float(t)):
            d = sc.world.cast(np.repeat(p[None], angles.size, 0), angles, 10.0)[0]
            assert d.min() >= w.radius, (t, p, d.min())  # never inside or through a wall
    moved = np.hypot(*(w.at(0.0) - w.at(2.0)).T)
    assert np.allclose(moved[np.hypot(*(w.b - w.a).T) > 2.0], 2.0), "1 m/s for 2 s along lines over 2 m long"


def test_people_shorten_beams_only_where_they_are_and_not_in_the_same_place() -> None:
    spec = "moving-people:n=3,speed=1.0,radius=0.2"
    with_people = simulate_trial("mrl-arena", "1", [spec], seed=0, sensors=RobotSensors(sonar=None))
    without = simulate_trial("mrl-arena", "1", [], seed=0, sensors=RobotSensors(sonar=None))
    again = simulate_trial("mrl-arena", "1", [spec], seed=0, sensors=RobotSensors(sonar=None))
    assert all(np.array_equal(a.ranges, b.ranges) for a, b in zip(with_people.scans, again.scans, strict=True))
    ra = np.array([s.ranges for s in with_people.scans])
    rb = np.array([s.ranges for s in without.scans])
    assert not (ra > rb + 1e-6).any(), "a person only ever shortens a beam"
    short = ra < rb - 0.05
    assert 0.01 < short.mean() < 0.3
    # where the people were seen, in the world frame: not a fixed object (the hits spread over metres)
    geom = with_people.scans[0].geometry
    pts = []
    for k, s in enumerate(with_people.scans):
        sel = short[k]
        if sel.any():
            x, y, th = with_people.truth.poses[k]
            a = th + geom.angles()[sel]
            pts.append(np.column_stack((x + ra[k, sel] * np.cos(a), y + ra[k, sel] * np.sin(a))))
    pts = np.concatenate(pts)
    assert np.ptp(pts[:, 0]) > 1.0 and np.ptp(pts[:, 1]) > 1.0
    with pytest.raises(UsageError):
        parse_effect("moving-people:n=1.5")
    with pytest.raises(UsageError):
        parse_effect("moving-people:radius=0")


def test_the_diagnosis_names_the_environment_for_people() -> None:
    from smokenav.diagnose.where import where

    sim = simulate_trial("mrl-arena", "1", ["moving-people:n=2"], seed=3, sensors=RobotSensors(sonar=None),
                         drive_params=DriveParams(max_duration_s=60.0))
    w = where(to_log(sim), scenario("mrl-arena").world, sim.truth)
    top, _, significant = w.stage_scores()[0]
    assert top == "environment" and significant
    env = {s.name: s for s in w.statistics if s.stage == "environment"}
    assert env["unexpected obstacles"].significant and not env["missing surfaces"].significant


def test_which_recovers_the_size_speed_and_count_of_people() -> None:
    """A known radius and speed off the effect's defaults, read back from the shadows; the count within
    one walker of the truth (one draw of walkers varies the share of beams they shadow by about 13 %)."""
    from smokenav.diagnose.people import shadows
    from smokenav.diagnose.where import where
    from smokenav.diagnose.which import candidates, people_probe

    world = scenario("gen-office-5").world
    sim = simulate_trial("gen-office-5", "tour", ["moving-people:n=4,speed=0.7,radius=0.27"], seed=2,
                         sensors=RobotSensors(sonar=None), drive_params=DriveParams(max_duration_s=60.0))
    log = to_log(sim)
    w = where(log, world, sim.truth)
    sh = shadows(w.pair)
    assert sh.runs >= 20 and sh.matches >= 20
    assert sh.radius_m == pytest.approx(0.27, rel=0.1) and sh.radius_ci[0] <= sh.radius_m <= sh.radius_ci[1]
    assert sh.speed_mps == pytest.approx(0.7, rel=0.1)
    got = {c.name: c for c in candidates(w, people_probe(log, world, sim.truth, w))}
    assert "moving-people" not in {c.name for c in candidates(w)}, "no count without the calibration twins"
    c = got["moving-people"]
    assert abs(c.params["n"] - 4) <= 1, c.params
    assert c.ci["n"][0] < c.params["n"] < c.ci["n"][1]
    # a log without people has no person-like shadows to speak of
    clean = simulate_trial("gen-office-5", "tour", [], seed=2, sensors=RobotSensors(sonar=None),
                           drive_params=DriveParams(max_duration_s=60.0))
    assert shadows(where(to_log(clean), world, clean.truth).pair).runs < 10
