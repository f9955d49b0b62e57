"""Hector-style mapper: Kohlbrecher, von Stryk, Meyer & Klingauf, "A flexible and scalable SLAM
system with full 3D motion estimation", SSRR 2011.

Every scan is matched against the current map by Gauss-Newton on the bilinearly interpolated
occupancy (:func:`~smokenav.algorithms.kernels.gauss_newton_match`), coarse to fine over a map
pyramid (3 iterations on coarser levels, 5 on the finest, as hector_mapping). The map is updated only
when the pose has moved more than the distance or angle thresholds since the last update.
Odometry is not used unless ``use_odometry`` is set, in which case the odometry increment seeds
the match instead of the constant-pose prediction, and (``weak_axis_fusion``) along the direction the
scan's surfaces constrain least, a featureless corridor's, the pose is the variance-weighted mean of the
match's and the odometry's (Zhang, Kaess & Singh 2016; the match's variance from the scan's normals,
Censi 2007; the odometry's learned online from the matches, :mod:`.loopgate`), as karto's and gmapping's.
Gauss-Newton on a corridor slides along it: a shift back lays the scan's far points on walls already
mapped, and nothing in the objective pulls it forward again. The weak axis is read from every scan: one
read at map updates only and kept for the scans between (0.4 m) let a scan that saw a door lend its
information to the blind ones after it, and hector slid again (gen-corridor-0, ideal odometry: 6.3 m
against 0.07 m, both with the odometry's prior noise). The noise is learned at map updates, from the
raw match against the odometry since the last. Only the points on surfaces the map already holds count
in that information (``mapped_information``): the normals Censi's estimate sums assume the reference has
the surface, and a wall just come into range, not yet in the map, gives Gauss-Newton nothing to hold
(in an open hall such a wall let the match slide 0.9 m along the one wall it did hold). With
``match_evidence`` gmapping's witness (:mod:`.pathwitness`) asks on gmapping's schedule whether a match can
beat the odometry at all; where it cannot, hector takes the odometric pose without matching. With
``heading_fusion`` the heading is filtered as a Kalman filter has it (Bar-Shalom & Fortmann 1988): the
prediction's variance is the last heading's plus the odometry's turn since, the match's is the scan's heading
information with the position left free (Censi 2007, :func:`~smokenav.algorithms.degeneracy.degeneracy`'s
``heading_points``, mapped points only), so 16 points of one short wall seen across an open hall no longer
spin the heading by 15 degrees. With
``turn_gate`` (off by default) a fused scan's match whose heading leaves the odometry's validation gate is
refused whole (Bar-Shalom & Fortmann 1988).

Known bias of the method, kept: the objective's optimum is pulled a fraction of a cell towards the
unknown side of the walls (free cells read 0.4 in front of a wall, unknown ones 0.5 behind it),
weighted by how many points each wall gets. ``line_search`` adds a backtracking step to the
paper's solver (see :func:`~smokenav.algorithms.kernels.gauss_newton_match`); by default (``auto``) only with
odometry, where every step of a match must then lower its level's cost from the odometric pose it starts at.
Each Gauss-Newton step moves at most one cell of its level: undamped, a near-singular step on the
0.8 m level of a 5-level pyramid threw the pose 1.15 km on an ideal mrl-arena log.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from smokenav.core.errors import MapperError
from smokenav.core.geometry import Pose2D, wrap_angle
from smokenav.core.log import Frame

from . import kernels
from .api import MapperOutput, SensorSetup
from .beams import BeamProjector, Beams
from .degeneracy import (Degeneracy, MATCH_VAR_R, PRIOR_VAR_R, PRIOR_VAR_T, along_axis, cell_variance, degeneracy,
                         fusion_weight, heading_variance, turn_refused, weak_axis_variance)
from .kernels import MapPyramid, UpdateModel, gauss_newton_pyramid
from .evidence import EvidenceRule
from .loopgate import LoopGate, OdometryNoise, motion_units
from .params import param, validate
from .poses import KeyedTracker
from .pathwitness import PathWitness
from .tilemaps import tile_beams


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
    weak_axis_fusion: bool = param(True, "with use_odometry: along the direction the scan's surfaces constrain "
                                   "least (a corridor's), take the variance-weighted mean of the match's and the "
                                   "odometry's position, the odometry's noise learned online from the matches")
    mapped_information: bool = param(
        True, "with the weak-axis fusion: a scan's information along its weak axis counts only the points that "
        "land on a surface the map already holds (an occupied cell within the coarsest level's lookup at the "
        "odometric pose); a wall just come into range, not yet mapped, gives the match nothing to hold on to "
        "(not in hector_mapping)")
    heading_fusion: bool = param(
        True, "with the weak-axis fusion: the heading filtered as a Kalman filter has it: where the last scan's "
        "heading variance plus the odometry's turn since is smaller than the match's heading variance from the "
        "scan's surfaces (its heading information with the position left free, over the mapped points where "
        "mapped_information), the heading is their variance-weighted mean; a few points of one short wall fix "
        "the heading poorly (not in hector_mapping)")
    turn_gate: float = param(
        0.0, "with the weak-axis fusion: a scan it fuses (one its surfaces leave weak along an axis) "
        "whose match turns further from the odometric heading than this chi^2 of the odometry's heading variance "
        "(learned, summed since the last match taken) and a match's allow is refused whole, and the pose is the "
        "odometric one: a few points of one surface spun onto another (not in hector_mapping). 10.83 (chi^2 of one "
        "degree of freedom at 99.9 %) is the value measured; off (0) by default, since on Intel it refused good "
        "matches where the wheels slipped (README, Open halls in hector)", minimum=0.0)
    min_points: int = param(10, "scans with fewer usable points are not matched", minimum=1)
    max_angle_step: float = param(0.2, "largest rotation of one Gauss-Newton step", "rad", minimum=0.0)
    # the translation of one step is limited to one cell of the level it is taken on
    iterations_coarse: int = param(3, "Gauss-Newton iterations on each coarser level", minimum=1)
    iterations_fine: int = param(5, "Gauss-Newton iterations on the finest level", minimum=1)
    line_search: Literal["auto", "on", "off"] = param(
        "auto", "halve steps that do not lower the cost (not in the paper); auto: on with use_odometry, so that a "
        "match leaves the odometric pose it starts at only downhill on each level's map, off without "
        "(hector_mapping)")
    match_evidence: float = param(
        1.0, "with use_odometry: how much better than the odometry a match must keep proving: at map updates, "
        "how many standard errors a match gains in log-likelihood over the odometric pose on a map of the "
        "odometry's own recent scans (gmapping's witness, on gmapping's schedule of updates 1 m or 0.5 rad "
        "apart: see gmapping's matchEvidence), averaged over about the last 10 of them and over the whole run; "
        "where both are below this, the scan cannot tell the odometry from right and hector takes the "
        "odometric pose without matching (and its path and map, if so at the first judgement). "
        "0: every scan is matched (not in hector_mapping)", minimum=0.0)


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
        # weak-axis fusion: the odometry's noise, learned at each map update from the raw match against the odometry
        # since the last one; the weak axis of the last matched scan (base frame) and the match's variance along it
        self.fuse = params.use_odometry and params.weak_axis_fusion
        self.backtrack = params.line_search == "on" or (params.line_search == "auto" and params.use_odometry)
        self.odometry_noise = LoopGate(0.0)
        self._noise: OdometryNoise | None = None
        self._analysed: tuple[Pose2D, Pose2D | None] | None = None
        self._weak: tuple[np.ndarray, float] | None = None
        self.degenerate_scans = 0
        self.fused_headings = 0
        self._heading_var = 0.0  # rad^2: the last fused scan's heading variance (heading_fusion)
        # the turn gate: the odometry's heading variance since the last match whose heading was taken
        self._turn_var = 0.0
        self.refused_turns = 0
        # match_evidence: the odometry's own pose and maps (with use_odometry), and whether hector takes the odometry;
        # the rule's memory, warm-up and window are gmapping's (EvidenceRule's defaults), on gmapping's schedule
        self.witness: PathWitness[MapPyramid] | None = (
            PathWitness(EvidenceRule(params.match_evidence), sensor.laser_mount, self._new_map, self._draw)
            if params.use_odometry and params.match_evidence > 0.0 else None)
        # the witness's beams: hits up to hector's laser_max_dist, the longer ones clearing up to the laser's range
        self._witness_ranges = (min(params.laser_max_dist, sensor.geometry.range_max), sensor.geometry.range_max)
        self.trusted = False

    def process(self, frame: Frame) -> Pose2D:
        predicted = self.track.predict(frame.odometry)
        witness = self.witness
        if witness is not None:
            witness.move(frame.odometry)
        b = self.beams.project(frame.scan, frame.beam_confidence)
        if b.hits.shape[0] < self.p.min_points:
            return self.track.skip(frame.stamp_ns)
        matched: Pose2D | None
        if self.maps is None:
            self.maps = self._new_map(predicted)
            est = matched = predicted
            if witness is not None:
                witness.start(predicted)
        elif self.trusted:  # the odometry, unmatched
            est, matched = predicted, None
        else:
            est, matched = self._estimate(predicted, b, frame.odometry)
        if self._needs_update(est):
            tb = tile_beams(frame, *self._witness_ranges, False, 0) if witness is not None and witness.due else None
            if witness is not None and tb is not None and self.map_updates > 0:
                trusted = witness.judge(tb)
                if trusted and witness.evidence.first_judgement:  # the warm-up's matches leave nothing behind
                    self.maps, keys = witness.adopt()
                    self.track.adopt(keys, witness.pose)
                    est, matched = witness.pose, None
                elif trusted:
                    est, matched = predicted, None
                elif self.trusted:  # trust lost here: this scan is matched after all
                    est, matched = self._estimate(predicted, b, frame.odometry)
                self.trusted = trusted
            if self.fuse:
                self._learn(est, matched, frame.odometry)
            self._key(frame.stamp_ns, est)
            self._draw(self.maps, b, est)
            if witness is not None:
                witness.integrate(b, tb)
            self.last_update = est
            self.map_updates += 1
        else:
            self._key(frame.stamp_ns, est)
        return est

    def _new_map(self, at: Pose2D) -> MapPyramid:
        return MapPyramid(self.p.map_resolution, self.p.map_levels, (at.x, at.y))

    def _draw(self, maps: MapPyramid, b: Beams, pose: Pose2D) -> None:
        sensor_xy, ends, hit = b.in_map(pose)
        maps.integrate(sensor_xy, ends, hit, self.model, b.weights())

    def _key(self, stamp_ns: int, est: Pose2D) -> None:
        self.track.key(stamp_ns, est)
        if self.witness is not None:
            self.witness.key()

    def _estimate(self, predicted: Pose2D, b: Beams, odometry: Pose2D | None) -> tuple[Pose2D, Pose2D]:
        """The scan's estimate and its raw match."""
        matched = self._match(predicted, b.hits, b.hit_weights)
        return (self._fuse(predicted, matched, b.hits) if self.fuse and odometry is not None else matched), matched

    def _match(self, guess: Pose2D, pts: np.ndarray, weights: np.ndarray | None) -> Pose2D:
        assert self.maps is not None
        w = _NO_WEIGHTS if weights is None else weights.astype(np.float64)
        probs, origins, resolutions = self.maps.match_arrays()
        return Pose2D(*gauss_newton_pyramid(probs, origins, resolutions, pts, w, guess.x, guess.y, guess.theta,
                                            self.p.iterations_coarse, self.p.iterations_fine, self.p.max_angle_step,
                                            self.backtrack))

    def _fuse(self, predicted: Pose2D, matched: Pose2D, pts: np.ndarray) -> Pose2D:
        """The match, with its position along the scan's weak axis pulled to the odometric one by their variances
        (:func:`~smokenav.algorithms.degeneracy.fusion_weight`) where the odometry is the more precise there."""
        counted = None
        if self.p.mapped_information:
            assert self.maps is not None
            counted = self.maps.supported_at(predicted, pts)
        d = degeneracy(pts, counted, self.p.heading_fusion)
        var = weak_axis_variance(d, self.p.map_resolution)
        self._weak = (d.weak_axis, var)
        last = self.track.pose
        inc = last.between(predicted)  # the odometry since the last scan
        units = motion_units(inc.as_array())
        noise = self._noise
        w = fusion_weight(var, (noise.along(d.weak_axis) if noise is not None else PRIOR_VAR_T) * units)
        if noise is not None:  # the systematic part taken out
            inc = inc.compose(Pose2D.from_array(noise.bias * units))
        target = last.compose(inc)
        var_turn = (noise.var_r if noise is not None else PRIOR_VAR_R) * units  # the odometry's turn since
        if self.p.heading_fusion:
            matched = self._fuse_heading(matched, target, d, var_turn)
        if w is None:
            self._turn_var = 0.0
            return matched
        self.degenerate_scans += 1
        if self.p.turn_gate > 0.0:
            self._turn_var += var_turn
            if turn_refused(wrap_angle(matched.theta - target.theta), self._turn_var, self.p.turn_gate):
                self.refused_turns += 1
                return target
            self._turn_var = 0.0
        return Pose2D.from_array(along_axis(matched.as_array(), target.as_array(), d.weak_axis, w))

    def _fuse_heading(self, matched: Pose2D, target: Pose2D, d: Degeneracy, var_odometry: float) -> Pose2D:
        """The heading as a Kalman filter on it has it (Bar-Shalom & Fortmann 1988): the last scan's variance plus
        the odometry's turn since (``var_odometry``, rad²) is the prediction's, ``target``'s; the match's is its
        heading variance from the scan's surfaces. Where the prediction is the more precise, the heading is their
        variance-weighted mean, and its variance the mean's; where the match is, it is the match's, and so its
        variance. The position stays the match's."""
        var_m = heading_variance(d, self.p.map_resolution)
        prior = self._heading_var + var_odometry
        w = fusion_weight(var_m, prior)
        if w is None:
            self._heading_var = var_m
            return matched
        self._heading_var = w * var_m
        self.fused_headings += 1
        return Pose2D(matched.x, matched.y, wrap_angle(target.theta + w * wrap_angle(matched.theta - target.theta)))

    def _learn(self, est: Pose2D, matched: Pose2D | None, odometry: Pose2D | None) -> None:
        """At each map update, the raw match against the odometry since the last update teaches the odometry's
        noise (:class:`~smokenav.algorithms.loopgate.LoopGate`); the variance along the weak axis of the scan keeps
        a component the match does not resolve out of it. An update on the odometry, unmatched, teaches nothing."""
        prev = self._analysed
        if (prev is not None and odometry is not None and prev[1] is not None and self._weak is not None
                and matched is not None):
            # the match's position variance, one cell's (with res^2 the noise stayed at its prior: on the
            # development worlds, the corridors' ATE 0.28-0.54 m with the prior, 0.02-0.10 m learned)
            mv = cell_variance(self.p.map_resolution)
            self.odometry_noise.add(prev[0].between(matched).as_array(), np.diag([mv, mv, MATCH_VAR_R]),
                                    prev[1].between(odometry).as_array(), self._weak)
            self._noise = self.odometry_noise.noise()
        self._analysed = (est, odometry)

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
        info: dict[str, Any] = {"map_updates": self.map_updates, "degenerate_scans": self.degenerate_scans}
        if self.fuse and self.p.heading_fusion:
            info["fused_headings"] = self.fused_headings
        if self.fuse and self.p.turn_gate > 0.0:
            info["refused_turns"] = self.refused_turns
        if self.witness is not None:  # the matches' evidence over the odometry at the end
            info.update(self.witness.summary())
        noise = self._noise
        if noise is not None:  # what the fusion learned of the odometry (the loop gate's form, as karto's run.json)
            info["odometry_noise"] = noise.summary()
        return MapperOutput(self.maps[0].to_occupancy(), self.track.trajectory(), len(self.track.keys), info)
