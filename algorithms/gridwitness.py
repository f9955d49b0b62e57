"""A witness's test on gmapping's likelihood field, for any mapper with a laser and odometry (:mod:`.evidence`).

The witness keeps two maps of the odometry's own recent scans in gmapping's tiles (hit counts and sub-cell hit
means, :mod:`.tilemaps`), the older holding the last ``window`` + 1 to ``2 * window`` updates. Its updates are
gmapping's: where the odometry has moved 1 m or turned 0.5 rad since the last (slam_gmapping's linearUpdate and
angularUpdate), at the first of the host mapper's own map updates after that, so that its rule's constants,
set on gmapping (``EVIDENCE_MEMORY`` there), hold as they are. At an update the scan
is laid at the odometric pose on the older map, gmapping's hill climbing runs from there
(:func:`~.kernels.gmatch.optimize`), and the per-beam log-likelihood gain of the match over the odometric pose,
over the beams that map explains at both poses, is the update's z (:func:`~.kernels.significance.gain_z`).
The sub-cell means make the field nearly unbiased where the map is right: with perfect wheels a match only
fits the scan's noise. A mapper's own objective is not (hector's (1 − M)² on a bilinear occupancy map gains
two to six standard errors at the true pose, its optimum pulled towards the walls' unknown side), and would
never trust perfect wheels.

Along a direction the scan cannot fix (a featureless corridor, :mod:`.degeneracy`) the climb still slides, by
up to a metre, to lay beam ends on the older scans' hit means. So the match is judged at the pose the weak-axis
fusion would make of it: its lead there cut to the share its variance earns against the odometry's, as
gmapping's particles and hector's and karto's matches are fused. A match left within the climb's finest step
of the odometric pose counts as not having moved, since the z is scale-free and would call a sub-millimetre
remainder "significant".
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smokenav.core.geometry import Pose2D

from .degeneracy import PRIOR_VAR_T, along_axis, degeneracy, fusion_weight, weak_axis_variance
from .evidence import EvidenceRule, MatchEvidence, RecentMaps
from .kernels.gmatch import beam_likelihoods, optimize
from .kernels.sharedgrid import TilePool
from .kernels.significance import gain_z
from .loopgate import motion_units
from .tilemaps import TileBeams, base_points, grow_tables, register_tiles, scan_ends

# runs of consecutive beams the z's standard error is taken from (why 16: gmapping's matchEvidence comment)
BATCHES = 16


def climb_gain_z(args: tuple[Any, ...], pose: NDArray[np.float64], sigma: float, lsigma: float, kernel: int,
                 free_delta: float, lstep: float, astep: float, iterations: int,
                 cut: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None = None) -> float:
    """A witness's z: the scan climbs from the odometric pose ``pose`` on a map of the odometry's own scans
    (``args``: :func:`~.kernels.gmatch.optimize`'s map and beams), ``cut`` (if any) makes what it will of the
    match, and the per-beam log-likelihood gain over ``pose``, over the beams that map explains at both poses,
    is judged (:func:`~.kernels.significance.gain_z`, ``BATCHES`` runs of beams)."""
    best, _ = optimize(*args, pose, sigma, lsigma, kernel, free_delta, lstep, astep, iterations)
    if cut is not None:
        best = cut(best)
    gain = (beam_likelihoods(*args, best, sigma, lsigma, kernel, free_delta, True)
            - beam_likelihoods(*args, pose, sigma, lsigma, kernel, free_delta, True))
    return gain_z(gain[np.isfinite(gain)], BATCHES)


def weak_axis_cut(b: TileBeams, mount: NDArray[np.float64], best: NDArray[np.float64], pose: NDArray[np.float64],
                  lin: float, ang: float, delta: float, lstep: float, astep: float, iterations: int
                  ) -> NDArray[np.float64]:
    """The match ``best`` with its lead on ``pose`` along the scan's weak axis cut to the share its variance there
    earns against the odometry's prior noise over the travel since the last update (``lin`` m, ``ang`` rad), as
    the weak-axis fusions take their matches (gmapping's ``weakAxisFusion``): a scan cannot witness against the
    odometry along a direction it cannot fix. A remainder within the climb's finest step (``lstep``, ``astep``
    halved ``iterations`` times) is no move."""
    d = degeneracy(base_points(b, mount))
    w = fusion_weight(weak_axis_variance(d, delta), PRIOR_VAR_T * motion_units(np.array([lin, 0.0, ang])))
    if w is None:
        return best
    cut = along_axis(best, pose, d.weak_axis, w)
    fine = 0.5 ** iterations
    if math.hypot(cut[0] - pose[0], cut[1] - pose[1]) < lstep * fine and abs(cut[2] - pose[2]) < astep * fine:
        return pose.copy()  # what is left of the match the climb could not have resolved: it has not moved
    return cut


@dataclass(frozen=True, slots=True)
class LikelihoodModel:
    """The scan matcher's settings the witness uses: slam_gmapping's defaults (see GmappingParams)."""

    delta: float = 0.05  # m, cell size
    sigma: float = 0.05  # m^2, the climb's score exp(-d^2 / sigma)
    lsigma: float = 0.075  # m^2, the beam log-likelihood -d^2 / lsigma
    kernel: int = 1  # cells searched around each beam end
    lstep: float = 0.05  # m
    astep: float = 0.05  # rad
    iterations: int = 5
    linear_update: float = 1.0  # m of travel, or
    angular_update: float = 0.5  # rad of turning, between two updates
    weak_axis_fusion: bool = True  # the match judged with its lead along a scan's weak axis cut to its share


class LikelihoodWitness:
    """The test's maps and evidence; the caller owns the odometric pose and passes it at each update."""

    def __init__(self, rule: EvidenceRule, mount: NDArray[np.float64], model: LikelihoodModel = LikelihoodModel()
                 ) -> None:
        self.evidence = MatchEvidence(rule)
        self.recent = RecentMaps(rule.window)
        self.model = model
        self.mount = np.asarray(mount, dtype=np.float64)
        self.pool = TilePool(1024)
        self.tables = np.full((2, 1, 1), -1, np.int32)
        self.origin = (0.0, 0.0)
        self.updates = 0  # scans integrated
        self.last_z = float("nan")
        self.lin = self.ang = 0.0  # the odometry's travel and turning since the last update

    def move(self, increment: Pose2D) -> None:
        self.lin += math.hypot(increment.x, increment.y)
        self.ang += abs(increment.theta)

    @property
    def due(self) -> bool:
        """Whether the odometry has moved far enough since the last update for the next (always, before any)."""
        return (self.updates == 0 or self.lin >= self.model.linear_update
                or self.ang >= self.model.angular_update)

    def _ensure(self, pose: NDArray[np.float64], b: TileBeams) -> None:
        lp = scan_ends(pose, self.mount, np.zeros((0, 2)))[0]
        reach = float(b.reg[:, 0].max()) if b.reg.size else 0.0
        grown = grow_tables(self.tables, self.origin, self.model.delta,
                            (lp[0] - reach, lp[1] - reach, lp[0] + reach, lp[1] + reach))
        if grown is not None:
            self.tables, self.origin = grown

    def judge(self, b: TileBeams, pose: NDArray[np.float64]) -> bool:
        """Before the update's scan is added: its z on the older recent map from the odometric pose ``pose``,
        added to the evidence; whether the odometry is trusted at this update."""
        m = self.model
        self._ensure(pose, b)
        pl = self.pool
        args = (self.tables[self.recent.older], pl.vh, pl.sxy, self.origin[0], self.origin[1], m.delta, b.ranges,
                b.angles, b.weights, self.mount)
        cut = (lambda best: self._along(b, best, pose)) if m.weak_axis_fusion else None
        self.last_z = climb_gain_z(args, pose, m.sigma, m.lsigma, m.kernel, 0.0, m.lstep, m.astep, m.iterations, cut)
        return self.evidence.judge(self.last_z)

    def _along(self, b: TileBeams, best: NDArray[np.float64], pose: NDArray[np.float64]) -> NDArray[np.float64]:
        m = self.model
        return weak_axis_cut(b, self.mount, best, pose, self.lin, self.ang, m.delta, m.lstep, m.astep, m.iterations)

    def integrate(self, b: TileBeams, pose: NDArray[np.float64]) -> None:
        """The scan into both recent maps at the odometric pose, the older one first started again when due."""
        reset = self.recent.due(self.updates) if self.updates > 0 else None
        if reset is not None:
            self.tables[reset] = -1
            self.pool.recount(self.tables)
        self._ensure(pose, b)
        sensor, ends = scan_ends(pose, self.mount, b.reg)
        for k in range(2):
            register_tiles(self.tables[k], self.pool, self.origin, self.model.delta, sensor, ends, b, False)
        self.updates += 1
        self.lin = self.ang = 0.0
