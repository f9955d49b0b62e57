"""The witness's test (:mod:`smokenav.algorithms.gridwitness`): a match's lead along a direction the scan cannot
fix is not counted against the odometry."""

from __future__ import annotations

import numpy as np
from smokenav.algorithms.evidence import EvidenceRule
from smokenav.algorithms.gridwitness import LikelihoodWitness
from smokenav.algorithms.tilemaps import TileBeams


def _beams(ranges: np.ndarray, angles: np.ndarray) -> TileBeams:
    n = ranges.shape[0]
    return TileBeams(ranges, angles, np.ones(n), np.column_stack((ranges, angles)), np.ones(n, bool),
                     np.ones(n, np.int32))


def _walls(angles: np.ndarray, half_width: float, half_length: float) -> np.ndarray:
    """Ranges from the centre of a box 2 half_length long along x and 2 half_width wide (a corridor when long)."""
    c, s = np.abs(np.cos(angles)), np.abs(np.sin(angles))
    with np.errstate(divide="ignore"):
        return np.minimum(half_width / s, half_length / c)


def test_a_lead_along_a_corridor_is_cut_and_one_across_it_or_in_a_room_is_kept() -> None:
    angles = np.linspace(-2.0, 2.0, 400)  # 229 deg, the beams ahead and to the sides
    w = LikelihoodWitness(EvidenceRule(1.0), np.zeros(3))
    w.lin = 1.0  # one metre since the last update: the prior's odometric variance is 0.05^2
    pose = np.array([2.0, 1.0, 0.5])
    c, s = np.cos(pose[2]), np.sin(pose[2])
    lead = np.array([0.4 * c - 0.03 * s, 0.4 * s + 0.03 * c, 0.02])  # 0.4 m ahead, 3 cm left, 0.02 rad
    corridor = _beams(_walls(angles, 1.0, 1e3), angles)  # beyond any laser: no end wall in view
    match = pose + lead
    cm, sm = np.cos(match[2]), np.sin(match[2])  # the scan's axes are the match's

    def split(p: np.ndarray) -> tuple[float, float]:
        d = p[:2] - pose[:2]
        return float(d[0] * cm + d[1] * sm), float(-d[0] * sm + d[1] * cm)

    along = w._along(corridor, match, pose)
    assert abs(split(along)[0]) < 0.01 < 0.3 < split(match)[0], "the lead along the corridor is no evidence"
    assert abs(split(along)[1] - split(match)[1]) < 1e-12
    assert along[2] == match[2], "across it and in heading, the match as it is"
    room = _beams(_walls(angles, 1.0, 2.0), angles)  # the end wall fixes the axis
    np.testing.assert_array_equal(w._along(room, pose + lead, pose), pose + lead)
