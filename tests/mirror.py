"""A simulated log's mirror image (y -> -y in every frame), to test a mapper for chirality: on the mirrored
log a mapper without one gives the mirrored result."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from smokenav.core.geometry import Pose2D
from smokenav.core.scan import LaserScan
from smokenav.core.trajectory import Trajectory2D
from smokenav.datasets.sim.simulate import SimLog

_FLIP = np.array([1.0, -1.0, -1.0])


def mirrored(sim: SimLog) -> SimLog:
    """``sim`` reflected in its map frame's x axis: poses (x, -y, -θ), each scan's beams in reverse order (the
    laser's field of view must be symmetric about its x axis), the mount reflected. Sonar and smoke dropped."""
    g = sim.geometry
    assert abs(g.angle_min + g.angle_max) < 1e-9, "a mirror needs a field of view symmetric about the laser's x axis"
    scans = [LaserScan(s.stamp_ns, np.ascontiguousarray(s.ranges[::-1]), s.geometry,
                       None if s.intensities is None else np.ascontiguousarray(s.intensities[::-1]))
             for s in sim.scans]
    m = sim.mount
    empty = np.zeros(0, np.int64)
    return replace(sim, scans=scans, odom_poses=sim.odom_poses * _FLIP, gt_poses=sim.gt_poses * _FLIP,
                   odom_twist=sim.odom_twist * np.array([1.0, -1.0]), mount=Pose2D(m.x, -m.y, -m.theta),
                   truth=Trajectory2D(sim.truth.stamps_ns, sim.truth.poses * _FLIP, sim.truth.frame_id),
                   sonar_stamps=empty, sonar_points=np.zeros((0, 0, 2)), smoke_stamps=empty,
                   smoke_values=np.zeros(0))
