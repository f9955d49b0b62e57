"""Sensor parameters of the simulated robot (ideal by default)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from smokenav.core.geometry import Pose2D
from smokenav.core.scan import ScanGeometry
from smokenav.core.tracks import SonarRing

URG_STEP = 2.0 * math.pi / 1024.0  # 0.3516 degrees


@dataclass(frozen=True, slots=True)
class LaserParams:
    """A Hokuyo URG-04LX: 0.3516-degree steps, up to 682 beams over 240 degrees, 0.02–5.6 m, 10 Hz."""

    fov: float = math.radians(240.0)  # rad; the study used 180 degrees
    step: float = URG_STEP  # rad
    max_beams: int = 682
    range_min: float = 0.02  # m
    range_max: float = 5.6  # m
    rate_hz: float = 10.0
    time_increment: float = 1.0 / (10.0 * 1024.0)  # s per step
    mount: Pose2D = Pose2D(0.13, 0.0, 0.0)  # base_link -> laser, as published on /tf_static
    frame_id: str = "laser"
    angle_min: float | None = None  # rad; None: the field of view centred on the laser's x axis

    @staticmethod
    def like(g: ScanGeometry, mount: Pose2D, rate_hz: float) -> LaserParams:
        """The laser that produced scans of geometry ``g`` (a real log's), mounted at ``mount``."""
        return LaserParams(fov=g.angle_increment * (g.beams - 1), step=g.angle_increment, max_beams=g.beams,
                           range_min=g.range_min, range_max=g.range_max, rate_hz=rate_hz,
                           time_increment=g.time_increment, mount=mount, frame_id=g.frame_id, angle_min=g.angle_min)

    def geometry(self) -> ScanGeometry:
        beams = min(self.max_beams, int(round(self.fov / self.step)) + 1)
        return ScanGeometry(
            beams=beams,
            angle_min=-(beams - 1) * self.step / 2.0 if self.angle_min is None else self.angle_min,
            angle_increment=self.step,
            range_min=self.range_min,
            range_max=self.range_max,
            time_increment=self.time_increment,
            scan_time=1.0 / self.rate_hz,
            frame_id=self.frame_id,
        )


LASER_MODELS: dict[str, LaserParams] = {
    "urg-240": LaserParams(),  # Hokuyo URG-04LX: 240 degrees, 682 beams, 5.6 m (the default)
    "180-512": LaserParams(fov=math.pi, step=math.pi / 511, max_beams=512, range_max=8.0),
    "utm-270": LaserParams(fov=math.radians(270.0), step=math.radians(0.25), max_beams=1081, range_max=30.0,
                           time_increment=1.0 / (10.0 * 1440.0)),  # Hokuyo UTM-30LX geometry (at 10 Hz)
    "360": LaserParams(fov=2 * math.pi - math.radians(0.5), step=math.radians(0.5), max_beams=720, range_max=12.0,
                       time_increment=1.0 / (10.0 * 720.0)),
}
"""Named laser geometries for simulated logs (``sim:WORLD:TRIAL@NAME``). Every model scans at 10 Hz so
that runs on different lasers see the same number of scans; set ``rate_hz`` for a real 40 Hz UTM."""


def laser_model(name: str) -> LaserParams:
    from smokenav.core.errors import UsageError

    try:
        return LASER_MODELS[name]
    except KeyError:
        raise UsageError(f"unknown laser {name!r}; lasers: {', '.join(LASER_MODELS)}") from None


@dataclass(frozen=True, slots=True)
class SonarParams:
    """The P3-DX front ring: 8 transducers, a 15-degree cone, 5 m, published as a PointCloud at 10 Hz."""

    ring: SonarRing = SonarRing.p3dx_front()
    rate_hz: float = 10.0
    rays_per_cone: int = 7


@dataclass(frozen=True, slots=True)
class RobotSensors:
    """Which sensors the robot carries and their rates."""

    laser: LaserParams = LaserParams()
    sonar: SonarParams | None = SonarParams()
    odom_rate_hz: float = 20.0
    ground_truth_rate_hz: float = 20.0
    smoke_rate_hz: float = 2.0
