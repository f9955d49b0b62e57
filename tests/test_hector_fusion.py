"""hector with odometry: along a featureless corridor, the odometry's position (weak-axis fusion)."""

from __future__ import annotations

from corridor import corridor_runner
from smokenav.algorithms.hector import HectorMapper
from smokenav.algorithms.odometry import OdometryMapper


def test_along_a_featureless_corridor_hector_with_odometry_keeps_the_odometric_position() -> None:
    """gen-corridor-2 (walls without features, URG-04LX, wheel noise at the catalogue's defaults): hector's
    Gauss-Newton match slides along the corridor even when the odometry seeds it, and ends far worse than
    the odometry. With ``weak_axis_fusion`` the position along the scan's weak axis is the variance-weighted
    mean of the match's and the odometric one, the odometry's noise learned from the matches at map updates
    (odometry 0.84 m, bare 7.94 m, fused 0.077 m)."""
    run = corridor_runner()
    odometry, _ = run(OdometryMapper)
    bare, info = run(HectorMapper, use_odometry=True, weak_axis_fusion=False)
    assert info["degenerate_scans"] == 0
    fused, info = run(HectorMapper, use_odometry=True, weak_axis_fusion=True)
    assert info["degenerate_scans"] > 0
    assert info["odometry_noise"]["samples"] >= 10, "the odometry's noise is learned, not left at its prior"
    assert fused < 0.25 * odometry and fused < 0.1 * bare, (fused, odometry, bare)
    _, info = run(HectorMapper, use_odometry=False, weak_axis_fusion=True)
    assert info["degenerate_scans"] == 0 and "odometry_noise" not in info, "no odometry: nothing to fuse"
