"""Hector-style mapper: Kohlbrecher, von Stryk, Meyer & Klingauf, "A flexible and scalable SLAM
system with full 3D motion estimation", SSRR 2011.

Every scan is matched against the current map by Gauss-Newton on the bilinearly interpolated
occupancy (:func:`~smokenav.algorithms.kernels.gauss_newton_match`), coarse to fine over a map
pyramid (3 iterations on coarser levels, 5 on the finest, as hector_mapping). The map is updated only
when the pose has moved more than the distance or angle thresholds since the last update.
Odometry is not used unless ``use_odometry`` is set, in which case the odometry increment seeds
the match instead of the constant-pose prediction.

Known bias of the method, kept: the objective's optimum is pulled a fraction of a cell towards the
unknown side of the walls (free cells read 0.4 in front of a wall, unknown ones 0.5 behind it),
weighted by how many points each wall gets. ``line_search`` adds a backtracking step to the
paper's solver (see :func:`~smokenav.algorithms.kernels.gauss_newton_match`); it is off by default.
Each Gauss-Newton step moves at most one cell of its level: undamped, a near-singular step on the
0.8 m level of a 5-level pyramid threw the pose 1.15 km on an ideal mrl-arena log.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from smokenav.core.errors import MapperError
from smokenav.core.geometry import Pose2D, wrap_angle
from smokenav.core.log import Frame

from . import kernels
from .api import MapperOutput, SensorSetup
from .beams import BeamProjector
from .kernels import MapPyramid, UpdateModel, gauss_newton_pyramid
from .params import param, validate
from .poses import KeyedTracker


@dataclass(frozen=True, slots=True)
class HectorParams:
    map_resolution: float = param(0.05, "cell size of the finest map level", "m", minimum=0.005, maximum=1.0)
    map_levels: int = param(3, "levels of the map pyramid (hector_mapping default 3; the SmokeNav study used 5)",
                            minimum=1, maximum=8)
    update_factor_free: float = param(0.4, "occupancy probability a free observation moves a cell to",
                                      minimum=0.01, maximum=0.5)
    update_factor_occupied: float = param(0.9, "occupancy probability an obstacle observation moves a cell to",
                                          minimum=0.5, maximum=0.99)
    map_update_distance_thresh: float = param(0.4, "travel since the last map update that triggers one", "m",
                                              minimum=0.0)
    map_update_angle_thresh: float = param(0.9, "rotation since the last map update that triggers one", "rad",
                                           minimum=0.0)
    laser_min_dist: float = param(0.4, "beams shorter than this are ignored", "m", minimum=0.0)
    laser_max_dist: float = param(30.0, "beams longer than this are ignored", "m", minimum=0.0)
    no_return_clear: float = param(0.0, "clear free space this far along no-return beams (0: ignore them)", "m",
                                   minimum=0.0)
    use_odometry: bool = param(False, "seed each match with the odometry increment instead of the last pose")
    min_points: int = param(10, "scans with fewer usable points are not matched", minimum=1)
    max_angle_step: float = param(0.2, "largest rotation of one Gauss-Newton step", "rad", minimum=0.0)
    # the translation of one step is limited to one cell of the level it is taken on
    iterations_coarse: int = param(3, "Gauss-Newton iterations on each coarser level", minimum=1)
    iterations_fine: int = param(5, "Gauss-Newton iterations on the finest level", minimum=1)
    line_search: bool = param(False, "halve steps that do not lower the cost (not in the paper)")


_NO_WEIGHTS = np.ones(0)


class HectorMapper:
    """Multi-resolution Gauss-Newton scan-to-map matching (hector_mapping)."""

    name = "hector"
    summary = "Hector-style scan-to-map Gauss-Newton matching on a map pyramid (Kohlbrecher et al. 2011)"
    warmup = staticmethod(kernels.warmup)
    Params = HectorParams

    def __init__(self, params: HectorParams, sensor: SensorSetup, seed: int = 0) -> None:
        validate(params, self.name)
        self.p = params
        self.sensor = sensor
        self.model = UpdateModel(params.update_factor_free, params.update_factor_occupied)
        self.beams = BeamProjector(sensor.laser_mount, params.laser_min_dist, params.laser_max_dist,
                                   params.no_return_clear)
        self.maps: MapPyramid | None = None
        self.track = KeyedTracker(params.use_odometry)
        self.last_update: Pose2D | None = None
        self.map_updates = 0

    def process(self, frame: Frame) -> Pose2D:
        predicted = self.track.predict(frame.odometry)
        b = self.beams.project(frame.scan, frame.beam_confidence)
        if b.hits.shape[0] < self.p.min_points:
            return self.track.skip(frame.stamp_ns)
        if self.maps is None:
            self.maps = MapPyramid(self.p.map_resolution, self.p.map_levels, (predicted.x, predicted.y))
            est = predicted
        else:
            est = self._match(predicted, b.hits, b.hit_weights)
        self.track.key(frame.stamp_ns, est)
        if self._needs_update(est):
            sensor_xy, ends, hit = b.in_map(est)
            self.maps.integrate(sensor_xy, ends, hit, self.model, b.weights())
            self.last_update = est
            self.map_updates += 1
        return est

    def _match(self, guess: Pose2D, pts: np.ndarray, weights: np.ndarray | None) -> Pose2D:
        assert self.maps is not None
        w = _NO_WEIGHTS if weights is None else weights.astype(np.float64)
        probs, origins, resolutions = self.maps.match_arrays()
        return Pose2D(*gauss_newton_pyramid(probs, origins, resolutions, pts, w, guess.x, guess.y, guess.theta,
                                            self.p.iterations_coarse, self.p.iterations_fine, self.p.max_angle_step,
                                            self.p.line_search))

    def _needs_update(self, est: Pose2D) -> bool:
        last = self.last_update
        if last is None:
            return True
        # the travel and turn since the last update (a rotation keeps the distance, so no composition is needed)
        return (math.hypot(est.x - last.x, est.y - last.y) > self.p.map_update_distance_thresh
                or abs(wrap_angle(est.theta - last.theta)) > self.p.map_update_angle_thresh)

    def state(self) -> dict[str, Any]:
        """The current pose and map (for plots)."""
        return {"pose": self.track.pose, "grid": self.maps[0].to_occupancy() if self.maps is not None else None}

    def finish(self) -> MapperOutput:
        if self.maps is None:
            raise MapperError(f"hector: no scan had {self.p.min_points} or more usable points; no map was started")
        return MapperOutput(self.maps[0].to_occupancy(), self.track.trajectory(), len(self.track.keys),
                            {"map_updates": self.map_updates})
