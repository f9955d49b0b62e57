"""coreslam's drawing order (``draw_order``): tinySLAM blends each ray into the cells it crosses in the scan's
own order, so its map, and the search's heading on it, lean one way whatever the world; mirrored orders do not."""

from __future__ import annotations

import numpy as np
from mirror import mirrored
from smokenav.algorithms.coreslam import CoreSlamMapper, CoreSlamParams, mirror_order
from smokenav.algorithms.runner import Stage, run_mapper
from smokenav.datasets.sim.sensors import LASER_MODELS, RobotSensors
from smokenav.datasets.sim.simulate import simulate_trial, to_log


def test_the_draw_order_of_a_scan_and_of_its_mirror_image_are_mirror_images() -> None:
    rng = np.random.default_rng(3)
    a = np.linspace(-2.0, 2.0, 101)  # symmetric beams: 50 mirror pairs and the one straight ahead
    r = rng.uniform(0.5, 5.0, a.size)
    pts = np.column_stack((r * np.cos(a), r * np.sin(a)))
    for outside_in in (False, True):
        order = mirror_order(pts, (0.0, 0.0), outside_in)
        mirror = mirror_order(pts[::-1] * np.array([1.0, -1.0]), (0.0, 0.0), outside_in)
        assert sorted(order) == list(range(a.size))
        ang = np.abs(a[order])
        assert (np.diff(ang) <= 1e-9).all() if outside_in else (np.diff(ang) >= -1e-9).all()
        # the mirror's k-th ray is the mirror of the k-th ray, except that each pair's two rays swap places
        mirrored_back = a.size - 1 - mirror
        np.testing.assert_allclose(np.abs(a[mirrored_back]), ang, atol=1e-9)
        sides = np.sign(a[order])[np.abs(a[order]) > 1e-9].reshape(-1, 2)
        assert (sides[:, 0] != sides[:, 1]).all(), "a pair's two rays are drawn one after the other"
        first = sides[:, 0]
        assert abs(int(first.sum())) <= 1, "the left and the right ray of a pair come first alike often"


def test_coreslam_has_no_handedness_a_mirrored_log_drifts_the_mirrored_way() -> None:
    """gen-office-0 (a development world), route ``tour``, URG-04LX, the catalogue's wheel noise, and the same
    log mirrored. The heading error's mean over the run, averaged over the two, is the part of the drift no
    world explains: with tinySLAM's beam order it is -0.055 rad (clockwise on both: 0.012 and -0.123), with the
    default order (outside-in) -0.011 (0.035 and -0.056), and the ATE falls 0.135 / 0.169 -> 0.126 / 0.109 m."""
    sim = simulate_trial("gen-office-0", "tour", ["odom-random"], seed=0,
                         sensors=RobotSensors(laser=LASER_MODELS["urg-240"]))
    drift = []
    for s in (sim, mirrored(sim)):
        out = run_mapper(to_log(s), Stage("coreslam", CoreSlamMapper, CoreSlamParams()), seed=0).output
        e = np.unwrap(out.trajectory.poses[:, 2]) - np.unwrap(s.truth.poses[:, 2])
        drift.append(float((e - e[0]).mean()))
    assert abs(drift[0] + drift[1]) / 2 < 0.02, drift
