"""The odometry and a scan match fused by their covariances: a Kalman filter on the robot's pose in the map.

Between scans the pose is predicted by the odometry increment, and its covariance grows by the odometry's
noise per unit of motion (Thrun, Burgard & Fox 2005, 5.4; the Jacobians of Smith, Self & Cheeseman 1990).
The match against the map measures that pose. Its covariance comes from the scan's surfaces: the point noise
over the point-to-surface information Σ JᵢᵀJᵢ, Jᵢ = (nᵢ, pᵢ × nᵢ) (Censi, ICRA 2007), plus what a grid matcher
resolves at best (a cell, ``MATCH_VAR_R`` in heading). Along a featureless corridor the match's variance is
unbounded there and the odometry's position is kept; where the wheels are good the match corrects them only as
much as it is more precise, so a matcher's own drift (tinySLAM's search) is damped instead of accumulated.

The odometry's noise is learned online from raw matches 0.4 m or 0.4 rad apart against the odometry over the
same stretch, per metre travelled from the straight stretches and per radian turned from the turning ones
(the motion model's terms, by medians), since wheels that are poor turn worst and most stretches are
straight; until MIN_SAMPLES are in, it is poor wheels' (``PRIOR_VAR_T``). Unlike the loop gate's learner
(:class:`.loopgate.LoopGate`, hector's fusion), no systematic part is taken out of the prediction: a matcher
that drifts of itself teaches its drift as the wheels' bias, the prediction carries it, the search starts there
and drifts further. A systematic wheel error enters the learned variance instead, and the matches are then
trusted more. The matches must be made on a map without the last few scans (coreslam's ``latency``): drawn at
the fused poses at once, they make the next match, and so the learner, agree with the odometry more than the
wheels deserve, and the filter settles on dead reckoning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smokenav.core.geometry import Pose2D, wrap_angle

from .degeneracy import MATCH_VAR_R, PRIOR_VAR_R, PRIOR_VAR_T, cell_variance, match_information
from .loopgate import CHI2_TO_MEDIAN, MAX_WEAK_VAR, MIN_MOTION, MIN_SAMPLES, MIN_VAR_R, MIN_VAR_T

LEARN_DISTANCE = 0.4  # m: raw matches this far apart (by odometry) teach the odometry's noise (hector's update)
LEARN_ANGLE = 0.4  # rad: or this far turned
MIN_INFORMATION = 1e-9  # points: an eigenvalue of the scan's information below this is none
STRAIGHT = 0.25  # rad per m: a stretch turning less than this teaches the noise per metre travelled
TURN = 1.0  # rad per m: one turning more teaches the noise per radian turned


@dataclass(frozen=True, slots=True)
class WheelNoise:
    """The odometry's noise learned from the matches: variance per metre travelled and per radian turned, of the
    position (each axis) and of the heading (the motion model's four terms, Thrun, Burgard & Fox 2005, 5.4,
    in their random-walk form: variance linear in the motion)."""

    t_per_m: float  # m^2 per m
    t_per_rad: float  # m^2 per rad
    r_per_m: float  # rad^2 per m
    r_per_rad: float  # rad^2 per rad
    samples: int

    def variances(self, travel: float, turn: float) -> tuple[float, float]:
        """(position variance per axis, heading variance) of an increment; a still robot's as MIN_MOTION's."""
        still = max(MIN_MOTION - travel - turn, 0.0)
        return (self.t_per_m * travel + self.t_per_rad * turn + max(self.t_per_m, self.t_per_rad) * still,
                self.r_per_m * travel + self.r_per_rad * turn + max(self.r_per_m, self.r_per_rad) * still)

    def summary(self) -> dict[str, float | int]:
        """σ per square root of metre and of radian, for ``run.json``."""
        return {"sigma_t_per_sqrt_m": math.sqrt(self.t_per_m), "sigma_t_per_sqrt_rad": math.sqrt(self.t_per_rad),
                "sigma_r_per_sqrt_m": math.sqrt(self.r_per_m), "sigma_r_per_sqrt_rad": math.sqrt(self.r_per_rad),
                "samples": self.samples}


PRIOR = WheelNoise(PRIOR_VAR_T, PRIOR_VAR_T, PRIOR_VAR_R, PRIOR_VAR_R, 0)


def _rate(e2: NDArray[np.float64], motion: NDArray[np.float64], floor: float) -> float | None:
    """Variance per unit of ``motion`` from squared residuals, by their median (None: too few)."""
    if e2.size < MIN_SAMPLES:
        return None
    return max(float(np.median(e2 / motion)) / CHI2_TO_MEDIAN, floor)


def learn_noise(residuals: NDArray[np.float64], travel: NDArray[np.float64], turn: NDArray[np.float64]
                ) -> WheelNoise | None:
    """The odometry's noise from (N, 3) residuals odometry -> match and each stretch's travel (m) and turn (rad):
    per metre from the straight stretches, per radian from the turning ones (what the straight part of a turn
    explains taken out), each by a median; a kind of stretch with too few samples takes the rate of all of them
    per unit of motion (m + rad). None with fewer than MIN_SAMPLES in all."""
    n = residuals.shape[0]
    if n < MIN_SAMPLES:
        return None
    out = []
    # the position's two axes are samples alike (each one degree of freedom)
    for e2, tr, tu, floor in ((np.concatenate((residuals[:, 0], residuals[:, 1])) ** 2, np.tile(travel, 2),
                               np.tile(turn, 2), MIN_VAR_T), (residuals[:, 2] ** 2, travel, turn, MIN_VAR_R)):
        every = _rate(e2, np.maximum(tr + tu, MIN_MOTION), floor)
        assert every is not None
        straight = tu <= STRAIGHT * tr
        per_m = _rate(e2[straight], np.maximum(tr[straight], MIN_MOTION), floor)
        per_m = every if per_m is None else per_m
        turning = tu >= TURN * tr
        rest = np.maximum(e2[turning] - per_m * tr[turning], 0.0)
        per_rad = _rate(rest, np.maximum(tu[turning], MIN_MOTION), floor)
        out += [per_m, every if per_rad is None else per_rad]
    return WheelNoise(out[0], out[1], out[2], out[3], n)


def _rotation3(theta: float) -> NDArray[np.float64]:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def match_covariance(points: NDArray[np.float64], resolution: float) -> NDArray[np.float64]:
    """A match's covariance in the scan's own frame (x, y, θ): the point noise (at least a cell) over the scan's
    information, each direction's variance at most ``MAX_WEAK_VAR``, plus a cell's uniform error and
    ``MATCH_VAR_R``, what a grid matcher resolves at best."""
    info, noise = match_information(points)
    sigma2 = max(noise, resolution) ** 2
    w, v = np.linalg.eigh(0.5 * (info + info.T))
    var = np.minimum(sigma2 / np.maximum(w, MIN_INFORMATION), MAX_WEAK_VAR)
    cov = (v * var) @ v.T
    return cov + np.diag([cell_variance(resolution), cell_variance(resolution), MATCH_VAR_R])


class PoseFilter:
    """The fused pose's covariance, the odometry's learned noise and the learner's last anchor."""

    def __init__(self, resolution: float) -> None:
        self.resolution = resolution
        self.cov = np.zeros((3, 3))  # of the pose in the map frame
        self._residuals: list[NDArray[np.float64]] = []
        self._travel: list[float] = []
        self._turn: list[float] = []
        self.noise: WheelNoise | None = None
        self._anchor: tuple[Pose2D, Pose2D] | None = None  # (raw match, odometry) where the learner last read
        self.fused = 0

    def predict(self, last: Pose2D, increment: Pose2D) -> Pose2D:
        """The pose after the odometry ``increment`` (base frame) from ``last``; the covariance grows by the
        increment's noise."""
        inc = increment.as_array()
        var_t, var_r = (self.noise or PRIOR).variances(math.hypot(inc[0], inc[1]), abs(float(inc[2])))
        c, s = math.cos(last.theta), math.sin(last.theta)
        ja = np.array([[1.0, 0.0, -s * inc[0] - c * inc[1]], [0.0, 1.0, c * inc[0] - s * inc[1]], [0.0, 0.0, 1.0]])
        jb = _rotation3(last.theta)
        self.cov = ja @ self.cov @ ja.T + jb @ np.diag([var_t, var_t, var_r]) @ jb.T
        return last.compose(Pose2D.from_array(inc))

    def update(self, predicted: Pose2D, matched: Pose2D, points: NDArray[np.float64]) -> Pose2D:
        """The predicted pose corrected by the match of the scan's ``points`` (base frame), by their covariances."""
        g = _rotation3(matched.theta)
        r = g @ match_covariance(points, self.resolution) @ g.T
        s = self.cov + r  # the innovation's covariance
        nu = matched.as_array() - predicted.as_array()
        nu[2] = wrap_angle(float(nu[2]))
        k = self.cov @ np.linalg.inv(s)
        out = predicted.as_array() + k @ nu
        ik = np.eye(3) - k
        self.cov = ik @ self.cov @ ik.T + k @ r @ k.T  # Joseph form: symmetric and positive
        self.fused += 1
        return Pose2D(float(out[0]), float(out[1]), wrap_angle(float(out[2])))

    def learn(self, matched: Pose2D | None, odometry: Pose2D | None) -> None:
        """Teach the odometry's noise with the raw match and the odometry reading of a scan, once they are
        ``LEARN_DISTANCE`` or ``LEARN_ANGLE`` from the last ones taught; a scan without either restarts."""
        if matched is None or odometry is None:
            self._anchor = None
            return
        a = self._anchor
        if a is None:
            self._anchor = (matched, odometry)
            return
        odo = a[1].between(odometry)
        if math.hypot(odo.x, odo.y) < LEARN_DISTANCE and abs(odo.theta) < LEARN_ANGLE:
            return
        self._residuals.append(odo.between(a[0].between(matched)).as_array())
        self._travel.append(math.hypot(odo.x, odo.y))
        self._turn.append(abs(odo.theta))
        self.noise = learn_noise(np.array(self._residuals), np.array(self._travel), np.array(self._turn))
        self._anchor = (matched, odometry)

    def summary(self) -> dict[str, object]:
        """The filter's counts and what it learned of the odometry, for ``run.json``."""
        out: dict[str, object] = {"fused_matches": self.fused}
        if self.noise is not None:
            out["odometry_noise"] = self.noise.summary()
        return out
