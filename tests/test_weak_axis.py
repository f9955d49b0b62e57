"""The graph front end's weak-axis fusion: along a direction the scan cannot fix, the odometry's position."""

from __future__ import annotations

import math

import numpy as np
from smokenav.algorithms.degeneracy import Degeneracy, weak_axis_variance
from smokenav.algorithms.graphslam import _odometry_along
from smokenav.algorithms.scanmatch import Match


def test_along_the_weak_axis_the_weights_split_the_difference_and_across_it_the_match_stays() -> None:
    """The scan's weak axis is its base-frame x; the robot heads 90 degrees, so that is the map's y."""
    odometric = np.array([1.0, 2.0, 0.5 * math.pi])
    match = Match(np.array([1.03, 1.8, 0.5 * math.pi]), np.eye(3) * 1e-4, 0.8)
    for w in (0.0, 0.25, 1.0):
        out = _odometry_along(match, odometric, np.array([1.0, 0.0]), w)
        assert math.isclose(out.pose[0], 1.03, abs_tol=1e-12), "across the axis: the match's"
        assert math.isclose(out.pose[1], 2.0 + w * (1.8 - 2.0), abs_tol=1e-12)
        assert out.pose[2] == match.pose[2], "heading: the match's"


def test_the_match_variance_along_the_weak_axis_is_its_noise_over_its_information() -> None:
    d = Degeneracy(np.array([1.0, 0.0]), 4.0, 400.0, 500, 0.02)
    assert math.isclose(weak_axis_variance(d, 0.01), 0.02**2 / 4.0)
    ideal = Degeneracy(np.array([1.0, 0.0]), 4.0, 400.0, 500, 0.0)
    assert math.isclose(weak_axis_variance(ideal, 0.01), 0.01**2 / 4.0), "the matcher's resolution floors the noise"
    flat = Degeneracy(np.array([1.0, 0.0]), 0.0, 400.0, 500, 0.01)
    assert weak_axis_variance(flat, 0.01) > 1e6, "no information: no weight for the match"
