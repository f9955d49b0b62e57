"""Core-style mapper: tinySLAM / CoreSLAM, Steux & El Hamzaoui, ICARCV 2010.

The pose of each scan is predicted from the odometry increment and corrected by a search on the
integer "hole" map (:mod:`~smokenav.algorithms.kernels.holes`): random-mutation hill climbing
(``search=rmhc``, seeded, BreezySLAM's RMHC_SLAM). Two deterministic variants: a compass pattern
search (``search=pattern``), and no search at all (``search=none``: odometry poses on the hole map,
BreezySLAM's Deterministic_SLAM).
The scan is then drawn into the map with the estimated pose. ``latency`` delays that drawing by a
number of scans, the paper's latency between localisation and map integration, so that the map a
scan is matched against never contains the few scans just before it. With ``match_evidence`` (not in
tinySLAM) gmapping's witness (:mod:`.pathwitness`) asks on gmapping's schedule whether a match can beat the
odometry at all; where it cannot, the pose is the odometric one without a search. With ``odometry_fusion``
(not in tinySLAM) the search's pose and the odometric prediction are fused by their covariances
(:mod:`.posefilter`). The two go together: drawn at once, a scan's hole map holds the last scans at the fused
poses, so the next search, and the learner of the odometry's noise, agree with the odometry more than the wheels
deserve; ``latency`` (8 by default) keeps those scans out of the map the search reads.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from smokenav.core.errors import MapperError
from smokenav.core.geometry import Pose2D
from smokenav.core.grid import OccupancyGrid
from smokenav.core.log import Frame

from . import kernels
from .api import MapperOutput, SensorSetup
from .beams import BeamProjector, Beams
from .kernels.gridmap import GrowingGrid
from .evidence import EvidenceRule
from .kernels.holes import NO_OBSTACLE, OBSTACLE, draw_rays, pattern_search, rmhc_search
from .params import param, validate
from .pathwitness import PathWitness
from .posefilter import PoseFilter
from .poses import KeyedTracker
from .tilemaps import tile_beams


@dataclass(frozen=True, slots=True)
class CoreSlamParams:
    map_resolution: float = param(0.05, "map cell size", "m", minimum=0.005, maximum=1.0)
    hole_width: float = param(0.6, "width of the hole drawn around each obstacle (tinySLAM: 600 mm)", "m",
                              minimum=0.0)
    map_quality: int = param(50, "blending weight of a new scan, out of 256 (no-return rays use a quarter)",
                             minimum=1, maximum=255)
    search: Literal["rmhc", "pattern", "none"] = param("rmhc", "rmhc: random-mutation hill climbing (seeded); "
                                                      "pattern: deterministic compass search; none: odometry only")
    sigma_xy: float = param(0.1, "initial translation sigma (rmhc) or step (pattern)", "m", minimum=0.0)
    sigma_theta: float = param(0.349, "initial rotation sigma (rmhc) or step (pattern)", "rad",
                               minimum=0.0)
    max_search_iter: int = param(1000, "rmhc: consecutive failures that end the search; pattern: "
                                 "evaluation budget", minimum=1)
    latency: int = param(8, "scans between a scan's localisation and its drawing into the map (tinySLAM's latency; "
                         "8 chosen with odometry_fusion on the development worlds: README, Wheel noise in coreslam)",
                         minimum=0)
    use_odometry: bool = param(True, "predict each pose with the odometry increment")
    draw_order: Literal["beam", "centre-out", "outside-in"] = param(
        "outside-in", "the order a scan's rays are drawn in: each ray blends the cells it crosses, so a cell "
        "several rays cross keeps most of the last; beam: the scan's own order, as tinySLAM, which makes the map "
        "lean one way and the search's heading drift clockwise whatever the world; centre-out / outside-in: by "
        "the ray's angle off the robot's heading, the same on both sides (mirror pairs alternating). outside-in "
        "chosen on the development worlds (README, Handedness in coreslam)")
    odometry_fusion: bool = param(
        True, "with use_odometry: the pose is the match and the odometric prediction fused by their covariances "
        "(posefilter: the match's from the scan's surfaces, the odometry's noise learned online from the matches), "
        "not the match alone as in tinySLAM, whose search drifts of itself on its own map (README, Wheel noise in "
        "coreslam)")
    match_evidence: float = param(
        1.0, "with use_odometry: how much better than the odometry a match must keep proving, by gmapping's "
        "witness (see gmapping's matchEvidence: a map of the odometry's own recent scans, judged on gmapping's "
        "schedule of updates 1 m or 0.5 rad apart); where both its averages are below this, the scan cannot tell "
        "the odometry from right and the pose is the odometric one without a search (and the odometry's path and "
        "map, if so at the first judgement). 0: every scan is searched, as tinySLAM", minimum=0.0)
    laser_min_dist: float = param(0.1, "beams shorter than this are ignored", "m", minimum=0.0)
    laser_max_dist: float = param(40.0, "beams longer than this are ignored", "m", minimum=0.0)
    no_return_clear: float = param(0.0, "draw no-return beams free this far (BreezySLAM draws them to its "
                                   "distance_no_detection, 4 m for the URG-04LX); 0 ignores them", "m", minimum=0.0)
    min_points: int = param(10, "scans with fewer usable points are not matched", minimum=1)
    occupied_value: float = param(0.25, "output map: valley-floor cells darker than this fraction of the free "
                                  "value are occupied (the hole map itself has no occupancy threshold)",
                                  minimum=0.0, maximum=0.5)


def mirror_order(points: NDArray[np.float64], sensor: tuple[float, float], outside_in: bool) -> NDArray[np.intp]:
    """The rays to ``points`` (base frame) by their angle off the robot's heading from the sensor, smallest
    first (largest with ``outside_in``), so that a scene and its mirror image are drawn in mirrored orders; of
    each pair of rays at the same angle either side, every other one takes its left ray first."""
    signed = np.arctan2(points[:, 1] - sensor[1], points[:, 0] - sensor[0])
    a = np.abs(signed)
    order = np.argsort(-a if outside_in else a, kind="stable")
    tie = np.flatnonzero(np.abs(np.diff(a[order])) < 1e-9)
    tie = tie[np.signbit(signed[order[tie]]) != np.signbit(signed[order[tie + 1]])]  # a ray and its mirror
    tie = tie[np.concatenate(([True], np.diff(tie) > 1))] if tie.size else tie  # pairs that do not overlap
    left_first = signed[order[tie]] > 0
    swap = tie[left_first != (np.arange(tie.size) % 2 == 1)]  # right first, then left first, in turn
    out = order.copy()
    out[swap], out[swap + 1] = order[swap + 1], order[swap]
    return out


class _HoleMap(GrowingGrid):
    m: np.ndarray
    seen: np.ndarray

    def _layers(self) -> dict[str, tuple[type, float]]:
        return {"m": (np.uint16, (OBSTACLE + NO_OBSTACLE) // 2), "seen": (np.bool_, False)}

    def draw(self, beams: Beams, pose: Pose2D, p: CoreSlamParams) -> None:
        sensor_xy, ends, hit = beams.in_map(pose)
        if ends.shape[0] == 0:
            return
        # the hole extends hole_width / 2 past each hit
        o = np.array(sensor_xy)
        v = ends - o
        d = np.maximum(np.hypot(v[:, 0], v[:, 1]), 1e-9)
        self.ensure_rays(sensor_xy, o + v * (1.0 + 0.5 * p.hole_width / d)[:, None])
        sx, sy = sensor_xy
        if p.draw_order != "beam":
            order = mirror_order(np.concatenate((beams.hits, beams.clears)), beams.sensor,
                                 p.draw_order == "outside-in")
            ends, hit = ends[order], hit[order]
        draw_rays(self.m, self.seen, self.origin_x, self.origin_y, self.resolution, sx, sy,
                  np.ascontiguousarray(ends), np.ascontiguousarray(hit), p.hole_width, p.map_quality)

    def to_occupancy(self, occupied_value: float) -> OccupancyGrid:
        """Occupancy from hole-map values. The hole map draws each wall as a V-shaped valley
        ``hole_width`` wide; a cell is occupied where it is darker than the ``occupied_value`` fraction of
        the free value *and* lies on the valley floor (no darker than both neighbours along x or along
        y), which thins the valley to the wall line as edge detectors thin gradients. Other cells map
        monotonically (initial grey -> 0.5, free -> 0), dark off-floor cells stay just below
        map_saver's occupied threshold. Never-drawn cells are unknown."""
        rs, cs, ox, oy = self.crop_box(self.seen)
        v = self.m[rs, cs].astype(np.float64)
        pad = np.pad(v, 1, mode="edge")
        floor_x = (v <= pad[1:-1, :-2]) & (v <= pad[1:-1, 2:])
        floor_y = (v <= pad[:-2, 1:-1]) & (v <= pad[2:, 1:-1])
        vm = 0.5 * (OBSTACLE + NO_OBSTACLE)
        vo = occupied_value * NO_OBSTACLE
        p = np.interp(v, [0.0, vo, vm, NO_OBSTACLE], [0.64, 0.6, 0.5, 0.0])
        occ = (floor_x | floor_y) & (v < vo)
        p[occ] = 1.0 - 0.35 * v[occ] / max(vo, 1.0)
        prob = np.where(self.seen[rs, cs], p, np.nan)
        return OccupancyGrid(prob.astype(np.float32), self.resolution, Pose2D(ox, oy, 0.0))


class CoreSlamMapper:
    """tinySLAM: Monte-Carlo search on a hole map."""

    name = "coreslam"
    summary = "Core-style tinySLAM: RMHC or pattern search on an integer hole map (Steux & El Hamzaoui 2010)"
    warmup = staticmethod(kernels.warmup)
    Params = CoreSlamParams

    def __init__(self, params: CoreSlamParams, sensor: SensorSetup, seed: int = 0) -> None:
        validate(params, self.name)
        self.p = params
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, 0x7541]))
        self.beams = BeamProjector(sensor.laser_mount, params.laser_min_dist, params.laser_max_dist,
                                   params.no_return_clear)
        self.map: _HoleMap | None = None
        self.track = KeyedTracker(params.use_odometry)
        self.pending: deque[tuple[Beams, Pose2D]] = deque()
        self.evaluations = 0
        # match_evidence: the odometry's own pose and maps (with use_odometry and a search to skip), and whether
        # the pose is the odometry's; the rule's memory, warm-up and window are gmapping's (EvidenceRule's defaults)
        self.witness: PathWitness[_HoleMap] | None = (
            PathWitness(EvidenceRule(params.match_evidence), sensor.laser_mount, self._new_map, self._draw)
            if params.use_odometry and params.match_evidence > 0.0 and params.search != "none" else None)
        self._witness_ranges = (min(params.laser_max_dist, sensor.geometry.range_max), sensor.geometry.range_max)
        self.trusted = False
        self.filter = PoseFilter(params.map_resolution) if params.use_odometry and params.odometry_fusion else None

    def _new_map(self, at: Pose2D) -> _HoleMap:
        return _HoleMap(self.p.map_resolution, (at.x, at.y), 20.0)

    def _draw(self, hole_map: _HoleMap, b: Beams, pose: Pose2D) -> None:
        hole_map.draw(b, pose, self.p)

    def process(self, frame: Frame) -> Pose2D:
        predicted = self.track.predict(frame.odometry)
        witness = self.witness
        if witness is not None:
            witness.move(frame.odometry)
        b = self.beams.project(frame.scan)
        if b.hits.shape[0] < self.p.min_points:
            return self.track.skip(frame.stamp_ns)
        tb = tile_beams(frame, *self._witness_ranges, False, 0) if witness is not None and witness.due else None
        if self.map is None:
            self.map = self._new_map(predicted)
            est = predicted
            if witness is not None:
                witness.start(predicted)
        else:
            adopted = False
            if witness is not None and tb is not None:
                self.trusted = witness.judge(tb)
                if self.trusted and witness.evidence.first_judgement:  # the warm-up's searches leave nothing
                    self.map, keys = witness.adopt()
                    self.track.adopt(keys, witness.pose)
                    self.pending.clear()  # drawn into the witness's map already, at its poses
                    adopted = True
            filt = self.filter
            fused = filt is not None and frame.odometry is not None
            if filt is not None and fused and not adopted:
                predicted = filt.predict(self.track.pose, self.track.pose.between(predicted))
            if adopted:
                est = witness.pose
            elif self.trusted:  # the odometry taken: no match to fuse or to learn from
                est = predicted
                if filt is not None:
                    filt.learn(None, None)
            elif filt is not None and fused:
                matched = self._search(predicted, b.hits)
                filt.learn(matched, frame.odometry)
                est = filt.update(predicted, matched, b.hits)
            else:
                est = self._search(predicted, b.hits)
        self.track.key(frame.stamp_ns, est)
        if witness is not None:
            witness.key()
        self.pending.append((b, est))
        while len(self.pending) > self.p.latency:
            beams, pose = self.pending.popleft()
            self.map.draw(beams, pose, self.p)
        if witness is not None:
            witness.integrate(b, tb)
        return est

    def _search(self, guess: Pose2D, pts: np.ndarray) -> Pose2D:
        assert self.map is not None
        g = self.map
        start = guess.as_array()
        if self.p.search == "none":
            return guess
        if self.p.search == "rmhc":
            seed = np.uint64(self.rng.integers(1, 2**63 - 1))
            best, _, n = rmhc_search(g.m, g.origin_x, g.origin_y, g.resolution, pts, start, self.p.sigma_xy,
                                     self.p.sigma_theta, self.p.max_search_iter, seed)
        else:
            best, _, n = pattern_search(g.m, g.origin_x, g.origin_y, g.resolution, pts, start, self.p.sigma_xy,
                                        self.p.sigma_theta, self.p.max_search_iter)
        self.evaluations += int(n)
        return Pose2D(float(best[0]), float(best[1]), float(np.arctan2(np.sin(best[2]), np.cos(best[2]))))

    def state(self) -> dict[str, Any]:
        """The current pose and map (for plots)."""
        grid = self.map.to_occupancy(self.p.occupied_value) if self.map is not None else None
        return {"pose": self.track.pose, "grid": grid}

    def finish(self) -> MapperOutput:
        if self.map is None:
            raise MapperError(f"coreslam: no scan had {self.p.min_points} or more usable points; no map was started")
        while self.pending:
            beams, pose = self.pending.popleft()
            self.map.draw(beams, pose, self.p)
        info: dict[str, Any] = {"score_evaluations": self.evaluations}
        if self.witness is not None:  # the matches' evidence over the odometry at the end
            info.update(self.witness.summary())
        if self.filter is not None:
            info.update(self.filter.summary())
        return MapperOutput(self.map.to_occupancy(self.p.occupied_value), self.track.trajectory(),
                            len(self.track.keys), info)
