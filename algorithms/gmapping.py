"""Gmapping-style mapper: Grisetti, Stachniss & Burgard, "Improved Techniques for Grid Mapping with
Rao-Blackwellized Particle Filters", IEEE T-RO 23(1), 2007, as in openslam_gmapping.

Each particle carries a pose, a weight, a path and a map (:mod:`~smokenav.algorithms.kernels.sharedgrid`,
copy-on-write tiles shared between particles). Every scan moves every particle by gmapping's odometry
motion model (srr, srt, str, stt). After the robot has travelled ``linearUpdate`` or turned
``angularUpdate`` (or ``temporalUpdate`` seconds passed) the filter updates: each particle is scan
matched against its own map (:func:`~smokenav.algorithms.kernels.gmatch.optimize`). By default
(``proposal=optimum``, what openslam_gmapping's code and so ROS slam_gmapping do) the particle takes
the match and its weight grows by the match's likelihood; ``proposal=gaussian`` is the paper's improved
proposal: the pose is drawn from a Gaussian fitted to likelihood × motion prior sampled around the
match (llsamplerange/step, lasamplerange/step) and the weight grows by its normaliser. The particles
are resampled when N_eff < resampleThreshold·N, and the scan is written into every particle's map.
Parameter names and defaults are ROS slam_gmapping's. The optimum path measured better on all three
shared logs (ACES 0.052 vs 0.062 m over seeds 0-4; see the README).

With ``matchEvidence`` the filter also asks whether a match can beat the odometry at all. A witness, kept
beside the particles, lays each scan at the odometric pose on a map of the odometry's own recent scans; the
scan climbs there, and the log-likelihood gain of the match over the odometric pose, over the beams the map
explains at both, is judged by a paired test (Vuong, "Likelihood ratio tests for model selection and
non-nested hypotheses", Econometrica 1989; the standard error from batch means, Schmeiser 1982). Where the
averaged significance, recent and over the whole run, falls below the threshold every particle takes its
odometric pose, and if it does so at the first judgement the particles become the witness, so the warm-up's
matches leave nothing behind. A match then only adds its own noise: with perfect wheels openslam_gmapping's
matches random-walk away from the truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np
from numpy.typing import NDArray

from smokenav.core.errors import MapperError
from smokenav.core.geometry import Pose2D, se2_between, se2_compose, wrap_angles
from smokenav.core.grid import OccupancyGrid
from smokenav.core.log import Frame
from smokenav.core.trajectory import Trajectory2D

from . import kernels
from .api import MapperOutput, SensorSetup
from .degeneracy import MATCH_VAR_R, PRIOR_VAR_T, along_axis, degeneracy, fusion_weight, weak_axis_variance
from .evidence import EvidenceRule, MatchEvidence, RecentMaps
from .gridwitness import climb_gain_z, weak_axis_cut
from .kernels.gmatch import likelihood_and_score, match_particles, optimize, proposal
from .kernels.gridmap import crop_box
from .kernels.sharedgrid import TilePool, occupancy_image
from .loopgate import LoopGate, motion_units
from .params import param, validate
from .poses import OdometryDelta, ScanPoses
from .tilemaps import TileBeams, base_points, grow_tables, register_tiles, scan_ends, tile_beams


@dataclass(frozen=True, slots=True)
class GmappingParams:
    particles: int = param(30, "number of particles", minimum=1)
    delta: float = param(0.05, "map resolution", "m", minimum=0.005, maximum=1.0)
    maxUrange: float = param(80.0, "usable range of the laser: longer beams are cut here and clear only", "m",
                             minimum=0.0)
    maxRange: float = param(0.0, "maximum range of the sensor (0: the scan's range_max)", "m", minimum=0.0)
    sigma: float = param(0.05, "scan-matcher score: exp(-d^2 / sigma) per beam", "m^2", minimum=1e-6)
    kernelSize: int = param(1, "cells searched around each beam end for a match", minimum=0)
    lstep: float = param(0.05, "initial translation step of the hill climbing", "m", minimum=0.0)
    astep: float = param(0.05, "initial rotation step of the hill climbing", "rad", minimum=0.0)
    iterations: int = param(5, "step halvings of the hill climbing", minimum=0)
    lsigma: float = param(0.075, "beam likelihood: -d^2 / lsigma per beam", "m^2", minimum=1e-6)
    ogain: float = param(3.0, "gain smoothing the weights for N_eff and resampling", minimum=1e-6)
    lskip: int = param(0, "beams skipped between two used ones in matching", minimum=0)
    minimumScore: float = param(0.0, "a match scoring below this is not trusted (odometry pose kept)",
                                minimum=0.0)
    srr: float = param(0.1, "odometry translation noise per translation", minimum=0.0)
    srt: float = param(0.2, "odometry rotation noise per translation", "rad/m", minimum=0.0)
    str: float = param(0.1, "odometry translation noise per rotation", "m/rad", minimum=0.0)
    stt: float = param(0.2, "odometry rotation noise per rotation", minimum=0.0)
    linearUpdate: float = param(1.0, "travel that triggers a filter update", "m", minimum=0.0)
    angularUpdate: float = param(0.5, "rotation that triggers a filter update", "rad", minimum=0.0)
    temporalUpdate: float = param(-1.0, "time that triggers a filter update (negative: never)", "s")
    resampleThreshold: float = param(0.5, "resample when N_eff < this fraction of the particles",
                                     minimum=0.0, maximum=1.0)
    llsamplerange: float = param(0.01, "proposal sampling half-range in translation", "m", minimum=0.0)
    llsamplestep: float = param(0.01, "proposal sampling step in translation", "m", minimum=1e-6)
    lasamplerange: float = param(0.005, "proposal sampling half-range in rotation", "rad", minimum=0.0)
    lasamplestep: float = param(0.005, "proposal sampling step in rotation", "rad", minimum=1e-6)
    freeCellCheck: bool = param(False, "a beam matches a cell only if the cell just before it is not occupied "
                                "(the paper's test; off by default because openslam_gmapping's offset arithmetic makes "
                                "it a no-op, and matching that measured better)")
    maps: Literal["copy-on-write", "shared"] = param(
        "copy-on-write", "shared: particles resampled from one parent share its map tiles and write into them in place, "
        "so each sees its siblings' scans too (what openslam_gmapping does: its map copies share their patches); "
        "copy-on-write: a particle copies a shared tile before writing, so every particle keeps a map of its own "
        "(the RBPF of the paper, at up to one map per particle of memory)")
    clearNoReturns: bool = param(False, "a beam with no return (+inf, REP 117) clears the cells along it up to "
                                 "maxUrange; off, as openslam_gmapping driven by slam_gmapping, which skips every "
                                 "reading beyond maxRange (the scan's range_max less 1 cm)")
    weakAxisFusion: bool = param(
        True, "along the direction the scan's surfaces constrain least (a featureless corridor's), each particle's "
        "match keeps only the share its variance there earns against the odometry's (its prior noise, 5 % per "
        "unit of motion), the rest going to the particle's odometric pose (not in openslam_gmapping)")
    matchEvidence: float = param(
        1.0, "how much better than the odometry a match must keep proving: at each update, how many standard "
        "errors a match gains in log-likelihood over the odometric pose on a map of the odometry's own last 10-20 "
        "scans (over the beams that map explains at both poses; beams in 16 runs, Vuong 1989), averaged over "
        "about the last 10 updates and over the whole run; where both are below this the scan cannot tell the "
        "odometry from right, and every particle takes its odometric pose (all of them the odometry's path and "
        "map, if so at the first judgement). 0: every match is taken, as openslam_gmapping does", minimum=0.0)
    proposal: Literal["gaussian", "optimum"] = param(
        "optimum", "optimum: take the match and weight by its likelihood (what openslam_gmapping's code, and so "
        "ROS slam_gmapping, does); gaussian: draw from the Gaussian fitted to likelihood x motion prior around the "
        "match and weight by its normaliser (the paper)")


# The SmokeNav study's sonar-only parameter set, at 2.5 cm cells instead of the study's 1 cm. A sonar map
# cannot claim 1 cm: with kernelSize 1 the matcher then looks for a wall within 1 cm of each filled beam, and
# the registration's inlier band (two cells) is 2 cm, where the sonar's arcs miss by centimetres. Over the
# mrl-arena trials, ideal and with odometry error, seeds 0-2 (18 runs each), the registration converged on
# 0/18 at 1 cm (the odometry baseline's 1 cm maps with odometry error do not converge either), 17/18 at
# 2.5 cm, 15/18 at 5 cm, at a mean ATE of 0.09-0.12 m for all three.
# ``slam-gmapping`` is ROS slam_gmapping's defaults as they are: without the weak-axis fusion and the match
# evidence, which are ours. The sonar preset keeps both off too: a ring of 8 sonars has no surfaces to read a
# weak axis from, and the preset's figures were measured without them.
PRESETS: dict[str, GmappingParams] = {
    "sonar": GmappingParams(maxUrange=16.0, sigma=0.05, kernelSize=1, iterations=5, linearUpdate=0.5,
                            angularUpdate=0.8, temporalUpdate=3.0, resampleThreshold=0.5, particles=30,
                            delta=0.025, weakAxisFusion=False, matchEvidence=0.0),
    "slam-gmapping": GmappingParams(weakAxisFusion=False, matchEvidence=0.0),
}


# matchEvidence. The witness's test runs on the odometry's recent scans only, the older of two maps that are reset
# in turn every EVIDENCE_WINDOW updates (so 10-20 scans, 10-20 m of path at the default linearUpdate): over a whole
# run noisy wheels smear their map into double walls, and there the test fell to nothing (gen-loop-1 UTM-30LX
# with the catalogue's wheel noise: z 0.32 in the median, 137 updates on the odometry, ATE 0.047 -> 0.585 m).
# Only the beams the map explains at both poses count: a beam whose end meets no mapped cell has the fixed no-hit
# term (NULL_LIKELIHOOD / lsigma = -6.7 against a few hundredths for a matched one), so a climb that brings one or
# two onto the map made z about 1 whatever the rest did (exactly 1 when one run of beams carries the gain). A run
# of 1/16 of the scan (gridwitness.BATCHES) is 11-22 degrees of a 180-360 degree laser, longer than a surface's
# stretch of beams that err together at a room's scale, and 16 sums still give the error with 15 degrees of
# freedom. The evidence is the exponential average of the updates' z over EVIDENCE_MEMORY updates (their plain
# mean until that many are seen), each z capped so that one large gain does not stand for ten updates, and it is
# judged once the memory is full. On the 36 development logs (README, "Perfect wheels in gmapping") the ideal
# ones' evidence stayed under 0.84 from the first judgement on (one open hall reached 1.75) and the ones with wheel
# noise never fell under 1.09.
EVIDENCE_MEMORY = 10
EVIDENCE_WARMUP = 10
EVIDENCE_CAP = 10.0
EVIDENCE_WINDOW = 10


@dataclass(eq=False)
class _Particles:
    poses: NDArray[np.float64]  # (P, 3) current
    at_update: NDArray[np.float64]  # (P, 3) pose at the last filter update
    weight: NDArray[np.float64]  # log weights since the last resampling
    weight_sum: NDArray[np.float64]  # accumulated log weights (best-particle choice, as gmapping)
    node: NDArray[np.int64]  # (P,) the particle's last node in the path tree
    tables: NDArray[np.int32]  # (P, TH, TW) tile indices
    node_pose: list[tuple[float, float, float]] = field(default_factory=list)
    node_parent: list[int] = field(default_factory=list)


def _motion_sigmas(d: NDArray[np.float64], srr: float, srt: float, str_: float, stt: float) -> NDArray[np.float64]:
    """Standard deviations of gmapping's motion model for increments d (…, 3) in the old robot frame."""
    sxy = 0.3 * srr
    ax, ay, at = np.abs(d[..., 0]), np.abs(d[..., 1]), np.abs(d[..., 2])
    return np.stack((srr * ax + str_ * at + sxy * ay, srr * ay + str_ * at + sxy * ax,
                     stt * at + srt * np.hypot(d[..., 0], d[..., 1])), axis=-1)


class GmappingMapper:
    """Rao-Blackwellized particle filter with the improved proposal and adaptive resampling."""

    name = "gmapping"
    summary = "Gmapping-style RBPF: improved proposal, adaptive resampling (Grisetti et al. 2007)"
    Params = GmappingParams
    presets: ClassVar[dict[str, GmappingParams]] = PRESETS
    warmup = staticmethod(kernels.warmup)

    def __init__(self, params: GmappingParams, sensor: SensorSetup, seed: int = 0) -> None:
        validate(params, self.name)
        self.p = params
        self.sensor = sensor
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, 0x6D61]))
        self.mount = np.array([sensor.laser_mount.x, sensor.laser_mount.y, sensor.laser_mount.theta])
        self.max_range = params.maxRange or sensor.geometry.range_max
        self.usable = min(params.maxUrange, self.max_range)
        self.pool = TilePool(4096)
        P = params.particles
        self.ps: _Particles | None = None
        self._P = P
        self.origin = (0.0, 0.0)
        self.odom = OdometryDelta()
        self.poses = ScanPoses()
        self.since_update = Pose2D()  # odometry increment since the last update
        self.lin = 0.0
        self.ang = 0.0
        self.last_update_ns: int | None = None
        self.updates = 0
        self.resamplings = 0
        self.tiles_peak = 0  # most tiles in use after an update (the maps' share of the memory)
        self.odometry_noise = LoopGate(0.0)  # the updates' residuals (weakAxisFusion); see the note at add()
        self.degenerate_updates = 0
        # the matches' averaged significance over the odometry (matchEvidence); its trusted updates are those at
        # which every particle took its odometric pose
        rule = EvidenceRule(params.matchEvidence, EVIDENCE_MEMORY, EVIDENCE_WARMUP, EVIDENCE_CAP, EVIDENCE_WINDOW)
        self.evidence = MatchEvidence(rule)
        # matchEvidence's witness: maps built from the odometry alone, the tables' last three rows: the whole path's
        # (until the evidence's first judgement) and two of its recent updates, reset in turn every EVIDENCE_WINDOW
        self.witness = params.matchEvidence > 0.0
        self.recent = RecentMaps(EVIDENCE_WINDOW)
        self.witness_whole = True  # the whole path's map is still kept
        self.witness_at = np.zeros(3)  # the odometric pose at the last update
        self.witness_node = 0  # its last node in the path tree
        self.witness_adopted = False
        self.online_stamps: list[int] = []
        self.online: list[tuple[float, float, float]] = []

    # --- helpers -----------------------------------------------------------------
    def _beams(self, frame: Frame) -> TileBeams:
        return tile_beams(frame, self.usable, self.max_range, self.p.clearNoReturns, self.p.lskip)

    def _ends(self, pose: NDArray[np.float64], reg: NDArray[np.float64]) -> tuple[tuple[float, float], NDArray[np.float64]]:
        return scan_ends(pose, self.mount, reg)

    def _ensure_extent(self, xmin: float, ymin: float, xmax: float, ymax: float) -> None:
        assert self.ps is not None
        grown = grow_tables(self.ps.tables, self.origin, self.p.delta, (xmin, ymin, xmax, ymax))
        if grown is not None:
            self.ps.tables, self.origin = grown

    def _register(self, i: int, pose: NDArray[np.float64], b: TileBeams) -> None:
        assert self.ps is not None
        sensor, ends = self._ends(pose, b.reg)
        register_tiles(self.ps.tables[i], self.pool, self.origin, self.p.delta, sensor, ends, b, self.p.maps == "shared")

    def _start(self, b: TileBeams) -> None:
        P = self._P
        z = np.zeros((P, 3))
        sensor, ends = self._ends(np.zeros(3), b.reg)
        self.origin = (0.0, 0.0)
        self.ps = _Particles(z.copy(), z.copy(), np.zeros(P), np.zeros(P), np.zeros(P, np.int64),
                             np.full((P + 3 * self.witness, 1, 1), -1, np.int32))
        lo = ends.min(axis=0) if ends.size else np.zeros(2)
        hi = ends.max(axis=0) if ends.size else np.zeros(2)
        self._ensure_extent(min(lo[0], sensor[0]), min(lo[1], sensor[1]), max(hi[0], sensor[0]), max(hi[1], sensor[1]))
        self._register(0, np.zeros(3), b)
        self.ps.tables[1:] = self.ps.tables[0]  # one map, shared by every particle (and the witness)
        self.pool.recount(self.ps.tables)
        self.ps.node_pose.append((0.0, 0.0, 0.0))
        self.ps.node_parent.append(-1)

    # --- the filter ----------------------------------------------------------------
    def process(self, frame: Frame) -> Pose2D:
        p = self.p
        delta, from_odom = self.odom.step(frame.odometry)
        d = delta.as_array()
        if self.ps is not None and from_odom:
            # every particle moves by the odometry increment with gmapping's motion noise
            sig = _motion_sigmas(d, p.srr, p.srt, p.str, p.stt)
            noisy = d + self.rng.standard_normal((self._P, 3)) * sig
            noisy[:, 2] = wrap_angles(noisy[:, 2])
            self.ps.poses = se2_compose(self.ps.poses, noisy)
            self.since_update = self.since_update.compose(delta)
            self.lin += math.hypot(d[0], d[1])
            self.ang += abs(d[2])
        due = (self.ps is None or self.lin >= p.linearUpdate or self.ang >= p.angularUpdate
               or (p.temporalUpdate >= 0 and self.last_update_ns is not None
                   and (frame.stamp_ns - self.last_update_ns) * 1e-9 > p.temporalUpdate))
        b = self._beams(frame) if due else None
        if b is not None and b.ranges.shape[0] > 0:
            if self.ps is None:
                self._start(b)
            else:
                self._update(b)
            self.poses.key(frame.stamp_ns, self.updates)
            self.updates += 1
            self.since_update = Pose2D()
            self.lin = self.ang = 0.0
            self.last_update_ns = frame.stamp_ns
        else:
            self.poses.offset(frame.stamp_ns, self.updates - 1, self.since_update)
        best = self._best() if self.ps is not None else 0
        pose = Pose2D.from_array(self.ps.poses[best]) if self.ps is not None else Pose2D()
        self.online_stamps.append(frame.stamp_ns)
        self.online.append((pose.x, pose.y, pose.theta))
        return pose

    def _best(self) -> int:
        assert self.ps is not None
        return int(np.argmax(self.ps.weight_sum))

    def _update(self, b: TileBeams) -> None:
        p = self.p
        rr, aa, ww, reg = b.ranges, b.angles, b.weights, b.reg
        ps = self.ps
        assert ps is not None
        pl = self.pool
        res = p.delta
        free_delta = res * math.sqrt(2.0) if p.freeCellCheck else 0.0
        acc = self.since_update.as_array()
        prior_sigma = np.maximum(_motion_sigmas(acc, p.srr, p.srt, p.str, p.stt), [1e-3, 1e-3, 1e-3])
        witness = se2_compose(self.witness_at, acc)  # the odometry's own pose
        # bounds for the matcher's reads: the whole scan of every particle (and the witness) must be inside the tables
        lp = se2_compose(np.vstack((ps.poses, witness)), self.mount)
        reach = float(reg[:, 0].max()) if reg.size else 0.0
        self._ensure_extent(float(lp[:, 0].min()) - reach, float(lp[:, 1].min()) - reach,
                            float(lp[:, 0].max()) + reach, float(lp[:, 1].max()) + reach)
        ox, oy = self.origin
        P = self._P
        trusted = False
        if self.witness:
            trusted = self.evidence.judge(self._witness_z(b, witness, free_delta))
            if trusted and self.evidence.first_judgement:
                self._adopt_witness(witness)
        estimate = self._best()  # the particle whose match teaches the odometry's noise
        weak, keep, targets = self._weak_axis(b, acc)
        axis = weak[0] if weak is not None else np.array([1.0, 0.0])
        odometric = se2_compose(ps.at_update, np.broadcast_to(acc, ps.at_update.shape))
        matched = None
        if trusted and p.weakAxisFusion:  # every particle takes its odometric pose: only the estimate's match is
            start = ps.poses[estimate]  # wanted, for what the fusion learns of the odometry's noise
            best, score = optimize(ps.tables[estimate], pl.vh, pl.sxy, ox, oy, res, rr, aa, ww, self.mount, start,
                                   p.sigma, p.lsigma, p.kernelSize, free_delta, p.lstep, p.astep, p.iterations)
            matched = best if score > p.minimumScore else start.copy()
        if p.proposal == "optimum" and trusted:  # the odometric poses, weighted by their likelihoods
            likes = np.array([likelihood_and_score(ps.tables[i], pl.vh, pl.sxy, ox, oy, res, rr, aa, ww, self.mount,
                                                   odometric[i], p.sigma, p.lsigma, p.kernelSize, free_delta)[1]
                              for i in range(P)])
            ps.poses = odometric.copy()
            ps.weight += likes
            ps.weight_sum += likes
        elif p.proposal == "optimum":  # every particle's match in one kernel call
            poses, _, likes, raw, _, _ = match_particles(
                ps.tables[:P], pl.vh, pl.sxy, ox, oy, res, rr, aa, ww, self.mount, ps.poses, p.sigma, p.lsigma,
                p.kernelSize, free_delta, p.lstep, p.astep, p.iterations, p.minimumScore, targets, float(axis[0]),
                float(axis[1]), keep, odometric, 0)
            matched = raw[estimate].copy()
            ps.poses = poses
            ps.weight += likes
            ps.weight_sum += likes
        elif trusted:
            centres = odometric.copy()
        else:
            centres = np.empty((self._P, 3))
            for i in range(self._P):
                t = ps.tables[i]
                start = ps.poses[i].copy()
                best, score = optimize(t, pl.vh, pl.sxy, ox, oy, res, rr, aa, ww, self.mount, start,
                                       p.sigma, p.lsigma, p.kernelSize, free_delta, p.lstep, p.astep, p.iterations)
                centre = best if score > p.minimumScore else start
                if i == estimate:
                    matched = centre.copy()
                if keep < 1.0 and score > p.minimumScore:
                    centre = along_axis(centre, targets[i], axis, keep)
                centres[i] = centre
        if p.proposal == "gaussian":
            for i in range(self._P):
                mean, cov, logeta = proposal(ps.tables[i], pl.vh, pl.sxy, ox, oy, res, rr, aa, ww, self.mount,
                                             centres[i], odometric[i], prior_sigma, p.sigma, p.lsigma, p.kernelSize,
                                             free_delta, p.llsamplerange, p.llsamplestep, p.lasamplerange,
                                             p.lasamplestep)
                try:
                    L = np.linalg.cholesky(cov + np.eye(3) * 1e-12)
                    new = mean + L @ self.rng.standard_normal(3)
                except np.linalg.LinAlgError:
                    new = mean
                ps.poses[i] = new
                ps.weight[i] += logeta
                ps.weight_sum[i] += logeta
        if p.weakAxisFusion:  # the raw match, not the fused one: fused, it would learn its own prediction back
            # The match's position variance is res^2 (a cell's width squared): the loop gate's MAX_INFORMATIVE_VAR_T at
            # 5 cm, so with the weak axis's share added no update teaches it and the fusion runs on the odometry's
            # prior noise (PRIOR_VAR_T). Learned instead (cell_variance, as hector), the development worlds gained
            # 4 % (geo-mean ATE, 36 logs, failures 7 either way) but gen-corridor-2's test went 0.157 -> 0.236 m:
            # not shipped (README, "Corridors in gmapping").
            mv = res * res
            self.odometry_noise.add(se2_between(ps.at_update[estimate], matched), np.diag([mv, mv, MATCH_VAR_R]),
                                    acc, weak)
        for i in range(self._P):
            ps.poses[i, 2] = math.atan2(math.sin(ps.poses[i, 2]), math.cos(ps.poses[i, 2]))
        # normalised weights with gmapping's gain, N_eff, adaptive resampling
        gain = 1.0 / (p.ogain * self._P)
        w = np.exp(gain * (ps.weight - ps.weight.max()))
        w /= w.sum()
        neff = 1.0 / float((w * w).sum())
        # the path tree: a node per particle for this update
        parents = ps.node.copy()
        if neff < p.resampleThreshold * self._P:
            # stochastic universal sampling, ordered: deterministic for a given seed
            u = (self.rng.random() + np.arange(self._P)) / self._P
            idx = np.minimum(np.searchsorted(np.cumsum(w), u), self._P - 1)
            ps.poses = ps.poses[idx].copy()
            ps.weight = np.zeros(self._P)
            ps.weight_sum = ps.weight_sum[idx].copy()
            ps.tables[:P] = ps.tables[idx]  # the witness's row stays
            parents = parents[idx]
            pl.recount(ps.tables)
            self.resamplings += 1
        base = len(ps.node_pose)
        for i in range(self._P):
            ps.node_pose.append((float(ps.poses[i, 0]), float(ps.poses[i, 1]), float(ps.poses[i, 2])))
            ps.node_parent.append(int(parents[i]))
        ps.node = base + np.arange(self._P)
        ps.at_update = ps.poses.copy()
        for i in range(self._P):
            self._register(i, ps.poses[i], b)
        if self.witness:
            self._register_witness(witness, b)
            if self.evidence.warming_up:  # its path, for the particles to take at the first judgement
                ps.node_pose.append((float(witness[0]), float(witness[1]), float(witness[2])))
                ps.node_parent.append(self.witness_node)
                self.witness_node = len(ps.node_pose) - 1
            self.witness_at = witness
        self.tiles_peak = max(self.tiles_peak, pl.capacity - int(pl.top[0]))

    def _witness_z(self, b: TileBeams, pose: NDArray[np.float64], free_delta: float) -> float:
        """How far a match beats the odometry on the odometry's own map (:func:`gain_z`): the scan climbs from the
        odometric pose ``pose`` on the witness's map, built from the odometry alone, and its log-likelihood gain
        there is judged. The witness is independent of the particles, so what they took cannot vouch for itself.
        With ``weakAxisFusion``, the climb's lead along the scan's weak axis is cut first (:func:`weak_axis_cut`,
        as hector's and coreslam's witness): a slide along a corridor is no evidence against the odometry."""
        assert self.ps is not None
        p, pl = self.p, self.pool
        t = self.ps.tables[self._P + 1 + self.recent.older]
        args = (t, pl.vh, pl.sxy, self.origin[0], self.origin[1], p.delta, b.ranges, b.angles, b.weights, self.mount)
        lin, ang = self.lin, self.ang
        cut = ((lambda best: weak_axis_cut(b, self.mount, best, pose, lin, ang, p.delta, p.lstep, p.astep,
                                           p.iterations)) if p.weakAxisFusion else None)
        return climb_gain_z(args, pose, p.sigma, p.lsigma, p.kernelSize, free_delta, p.lstep, p.astep, p.iterations,
                            cut)

    def _adopt_witness(self, pose: NDArray[np.float64]) -> None:
        """At the evidence's first judgement, trusted: every particle becomes the witness (its map, path and pose),
        so the warm-up's matched updates leave no error behind."""
        ps = self.ps
        assert ps is not None
        P = self._P
        ps.tables[:P] = ps.tables[P]
        ps.node[:] = self.witness_node
        ps.at_update[:] = self.witness_at
        ps.poses[:] = pose
        ps.weight[:] = 0.0
        ps.weight_sum[:] = 0.0
        self.pool.recount(ps.tables)
        self.witness_adopted = True

    def _register_witness(self, pose: NDArray[np.float64], b: TileBeams) -> None:
        """The scan into the witness's maps at the odometric pose; every EVIDENCE_WINDOW updates the older recent
        map starts again, and the whole path's map is let go once the evidence has first been judged."""
        ps = self.ps
        assert ps is not None
        P = self._P
        freed = False
        if self.witness_whole and not self.evidence.warming_up:
            ps.tables[P] = -1
            self.witness_whole = False
            freed = True
        reset = self.recent.due(self.updates)
        if reset is not None:
            ps.tables[P + 1 + reset] = -1
            freed = True
        if freed:
            self.pool.recount(ps.tables)
        if self.witness_whole:
            self._register(P, pose, b)
        self._register(P + 1, pose, b)
        self._register(P + 2, pose, b)

    def _weak_axis(self, b: TileBeams, acc: NDArray[np.float64]
                   ) -> tuple[tuple[NDArray[np.float64], float] | None, float, NDArray[np.float64]]:
        """The scan's weak axis (base frame) and the match's variance along it (None: ``weakAxisFusion`` off),
        the share ``keep`` of its position there that a match keeps (1: all, the scan fixes that axis at least
        as well as the odometry does), and each particle's odometric pose: its pose at the last update composed
        with the odometry since, less the systematic part learned (Zhang, Kaess & Singh 2016, as karto's
        :func:`~smokenav.algorithms.graphslam._odometry_along`)."""
        ps = self.ps
        assert ps is not None
        if not self.p.weakAxisFusion:
            return None, 1.0, ps.poses
        d = degeneracy(base_points(b, self.mount))
        weak = (d.weak_axis, weak_axis_variance(d, self.p.delta))
        noise = self.odometry_noise.noise()
        units = motion_units(acc)
        w = fusion_weight(weak[1], (noise.along(weak[0]) if noise is not None else PRIOR_VAR_T) * units)
        if w is None:
            return weak, 1.0, ps.poses
        self.degenerate_updates += 1
        inc = acc if noise is None else se2_compose(acc, noise.bias * units)
        return weak, w, se2_compose(ps.at_update, np.broadcast_to(inc, ps.at_update.shape))

    # --- results ---------------------------------------------------------------------
    def _path(self, i: int) -> NDArray[np.float64]:
        assert self.ps is not None
        out = []
        n = int(self.ps.node[i])
        while n >= 0:
            out.append(self.ps.node_pose[n])
            n = self.ps.node_parent[n]
        return np.array(out[::-1]).reshape(-1, 3)

    def _grid(self, i: int) -> OccupancyGrid:
        assert self.ps is not None
        img = occupancy_image(self.ps.tables[i], self.pool.vh)
        rs, cs, ox, oy = crop_box(~np.isnan(img), self.origin[0], self.origin[1], self.p.delta)
        return OccupancyGrid(img[rs, cs], self.p.delta, Pose2D(ox, oy, 0.0))

    def state(self) -> dict[str, Any]:
        if self.ps is None:
            return {"pose": Pose2D(), "grid": None, "particles": np.zeros((0, 3))}
        b = self._best()
        return {"pose": Pose2D.from_array(self.ps.poses[b]), "grid": self._grid(b), "particles": self.ps.poses.copy()}

    def finish(self) -> MapperOutput:
        if self.ps is None:
            raise MapperError("gmapping: no scan had a usable beam; the filter never started")
        b = self._best()
        traj = self.poses.trajectory(self._path(b))
        online = Trajectory2D(np.array(self.online_stamps, np.int64), np.array(self.online).reshape(-1, 3))
        info: dict[str, Any] = {"updates": self.updates, "resamplings": self.resamplings,
                                "tiles": self.pool.capacity, "tile_pool_mb": self.pool.bytes() / 2**20,
                                "tiles_peak": self.tiles_peak, "degenerate_updates": self.degenerate_updates,
                                "odometric_updates": self.evidence.trusted_updates,
                                "tiles_peak_mb": self.tiles_peak * self.pool.bytes() / self.pool.capacity / 2**20}
        ev = self.evidence
        if ev.value is not None:  # the matches' evidence over the odometry at the end (matchEvidence)
            info["match_evidence"] = ev.value
            info["witness_adopted"] = self.witness_adopted
            info["match_evidence_run"] = ev.run_mean  # the whole run's mean z
        noise = self.odometry_noise.noise() if self.p.weakAxisFusion else None
        if noise is not None:  # what the fusion learned of the odometry (the loop gate's form, as karto's run.json)
            info["odometry_noise"] = noise.summary()
        return MapperOutput(self._grid(b), traj, self.updates, info, extra_trajectories={"online": online})
