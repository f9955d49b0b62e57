"""Loop-closure gating: a closure must agree with what the robot already knows of the relative pose.

Two witnesses know the pose of node k relative to an older node c before any closure links them:

- the chain of sequential scan matches c -> c+1 -> ... -> k, its covariance compounded edge by edge
  (Smith, Self & Cheeseman, "Estimating uncertain spatial relationships in robotics", 1990);
- the odometry over the same stretch. Its noise is not a parameter but learned online from the sequential
  edges themselves: each node's odometric increment against its scan-matched one, per metre plus radian of
  motion (the variance of the odometry motion model grows with both; Thrun, Burgard & Fox 2005, 5.4), by
  robust (median) statistics, and its systematic part (a mean residual per unit of motion: wheel scale,
  heading drift) taken out of the prediction. Perfect wheels are then trusted as they deserve, a slipping
  robot's odometry hardly at all.

The two are independent; fused in information form they give the graph's own estimate of the relative pose
and its covariance. A closure that moves k by more than the χ²(3) quantile ``gate`` of the fused and the
match's joint uncertainty allows is refused: the individual-compatibility test of Neira & Tardós ("Data
association in stochastic mapping using the joint compatibility test", 2001). Two rooms alike match
perfectly one room-pitch apart; no odometry or scan chain drifts by a room in a few metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smokenav.core.geometry import se2_between, se2_compose

# floors of the learned odometry noise per unit of motion (m + rad): what a scan match itself resolves
MIN_VAR_T = 0.005**2  # m^2 per (m + rad)
MIN_VAR_R = 0.002**2  # rad^2 per (m + rad)
MIN_MOTION = 0.05  # m + rad: an increment's motion is floored so a still robot does not divide by zero
MIN_SAMPLES = 10  # sequential edges with odometry before the odometry witnesses anything
CHI2_TO_MEDIAN = 0.4549364  # median of chi^2 with one degree of freedom
MIN_MATCH_VAR = 1e-8  # m^2 or rad^2: floor of a match's variance where it weights a residual
MAX_WEAK_VAR = 1e6  # m^2: a weak axis without information weighs its component by this at most
MAX_INFORMATIVE_VAR_T = 0.05**2  # m^2: a position component the match resolves worse than 5 cm teaches nothing


def weighted_median(x: NDArray[np.float64], w: NDArray[np.float64]) -> float:
    """The smallest value at which the cumulative weight reaches half the total (the median at equal weights,
    its lower middle value for an even count)."""
    order = np.argsort(x, kind="stable")
    cum = np.cumsum(w[order])
    return float(x[order][int(np.searchsorted(cum, 0.5 * cum[-1]))])


def compound(increments: list[NDArray[np.float64]], covs: list[NDArray[np.float64]]
             ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The composed relative pose of a chain of increments and its first-order covariance (each increment's
    covariance in its own start frame)."""
    t = np.zeros(3)
    cov = np.zeros((3, 3))
    for z, q in zip(increments, covs, strict=True):
        c, s = math.cos(t[2]), math.sin(t[2])
        ja = np.array([[1.0, 0.0, -s * z[0] - c * z[1]], [0.0, 1.0, c * z[0] - s * z[1]], [0.0, 0.0, 1.0]])
        jb = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        cov = ja @ cov @ ja.T + jb @ q @ jb.T
        t = se2_compose(t, z)
    t[2] = math.remainder(t[2], 2.0 * math.pi)
    return t, cov


@dataclass(frozen=True, slots=True)
class OdometryNoise:
    """Odometry error per unit of motion (m + rad), learned from the sequential edges: along the robot's heading
    (x, wheel scale and slip) and across it (y, heading error within the step) apart, as the odometry motion
    model keeps them (Thrun, Burgard & Fox 2005, 5.4)."""

    var_x: float  # m^2 per unit, along the heading
    var_y: float  # m^2 per unit, across it
    var_r: float  # rad^2 per unit
    bias: NDArray[np.float64]  # mean residual (x, y, theta) per unit: the systematic part
    samples: int

    def along(self, axis: NDArray[np.float64]) -> float:
        """The position variance per unit along a unit vector ``axis`` of the robot's frame."""
        return float(axis[0]) ** 2 * self.var_x + float(axis[1]) ** 2 * self.var_y

    def summary(self) -> dict[str, float | int | list[float]]:
        """The model as a mapper's ``run.json`` reports it: σ per unit of motion, the bias, the samples."""
        return {"sigma_x_per_unit": math.sqrt(self.var_x), "sigma_y_per_unit": math.sqrt(self.var_y),
                "sigma_r_per_unit": math.sqrt(self.var_r), "bias_per_unit": [float(b) for b in self.bias],
                "samples": self.samples}


def motion_units(o: NDArray[np.float64]) -> float:
    """An increment's motion in m + rad, floored at MIN_MOTION: the unit its noise grows with."""
    return max(math.hypot(o[0], o[1]) + abs(o[2]), MIN_MOTION)


class LoopGate:
    """Records each node's scan-matched and odometric increments; tests closures against both."""

    def __init__(self, chi2_gate: float) -> None:
        self.gate = chi2_gate
        self.z: list[NDArray[np.float64]] = [np.zeros(3)]  # per node k: scan-matched increment k-1 -> k
        self.cov: list[NDArray[np.float64]] = [np.zeros((3, 3))]  # its covariance, in node k-1's frame
        self.odo: list[NDArray[np.float64] | None] = [None]  # the odometric increment (None: not known)
        # per edge with odometry, in buffers that double when full (noise() reads them whole at every node, so
        # rebuilding arrays from lists there made each node cost O(N) conversions): the residual odometry ->
        # match, its motion units, the match's variance per component
        self._rows = 0
        self._rows_r = np.zeros((64, 3))
        self._rows_m = np.zeros(64)
        self._rows_v = np.zeros((64, 3))
        self._noise: OdometryNoise | None = None
        self._noise_at = -1
        self.refused = 0
        self.tested: list[tuple[int, int, float, float]] = []  # (node, chain node, Mahalanobis^2, shift m)

    def add(self, z: NDArray[np.float64], cov: NDArray[np.float64], odo: NDArray[np.float64] | None,
            weak: tuple[NDArray[np.float64], float] | None = None) -> None:
        """One sequential edge: the scan-matched increment ``z`` and its covariance (both in the previous node's
        frame), the odometric one, and optionally the scan's weak axis (its frame) and the match's variance
        along it from the scan's geometry, which the residual's weights then also take in."""
        self.z.append(np.asarray(z, dtype=np.float64))
        self.cov.append(0.5 * (cov + cov.T))
        self.odo.append(None if odo is None else np.asarray(odo, dtype=np.float64))
        extra = np.zeros(3)
        if weak is not None:
            axis, var = weak
            extra[:2] = min(var, MAX_WEAK_VAR) * axis * axis
        if odo is not None:  # the residual row the noise is learned from
            if self._rows == self._rows_m.shape[0]:
                self._rows_r = np.concatenate((self._rows_r, np.zeros_like(self._rows_r)))
                self._rows_m = np.concatenate((self._rows_m, np.zeros_like(self._rows_m)))
                self._rows_v = np.concatenate((self._rows_v, np.zeros_like(self._rows_v)))
            i = self._rows
            self._rows_r[i] = se2_between(odo, z)
            self._rows_m[i] = motion_units(odo)
            self._rows_v[i] = np.diag(self.cov[-1]) + extra
            self._rows += 1

    def noise(self) -> OdometryNoise | None:
        """The odometry's error model from every sequential edge so far (None: too few with odometry).

        Each component of a residual (odometry against match, per unit of motion) counts by the match's
        precision in that component (its covariance's, plus the variance along the scan's weak axis where
        given), and a position component the match does not resolve to ``MAX_INFORMATIVE_VAR_T`` not at all: a
        match along a featureless corridor says nothing of the odometry's error there, and its drift is the
        matcher's bias. Learned from such matches, that drift would pass for a wheel-scale error, and the
        odometry for worse than it is."""
        n = len(self.z)
        if self._noise_at == n:
            return self._noise
        self._noise_at = n
        if self._rows < MIN_SAMPLES:
            self._noise = None
            return None
        r = self._rows_r[:self._rows]
        m = self._rows_m[:self._rows]
        v = self._rows_v[:self._rows]
        w = 1.0 / np.maximum(v, MIN_MATCH_VAR)  # (N, 3) precision per component
        inf = v[:, :2] <= MAX_INFORMATIVE_VAR_T  # (N, 2) position components the match resolves
        if inf.sum() < MIN_SAMPLES:
            self._noise = None
            return None
        rate = r / m[:, None]
        bias = np.zeros(3)
        for j in range(2):  # a component no match resolves keeps no systematic part
            if inf[:, j].sum() >= MIN_SAMPLES:
                bias[j] = weighted_median(rate[inf[:, j], j], w[inf[:, j], j])
        bias[2] = weighted_median(rate[:, 2], w[:, 2])
        e = r - bias[None, :] * m[:, None]
        # each position component from the matches that resolve it; one that too few resolve (a corridor's
        # length, never seen end to end) is taken as noisy as the other
        own: list[float | None] = [
            weighted_median(e[inf[:, j], j] ** 2 / m[inf[:, j]], w[inf[:, j], j]) / CHI2_TO_MEDIAN
            if inf[:, j].sum() >= MIN_SAMPLES else None for j in range(2)]
        pooled = 0.0
        if None in own:
            pooled = weighted_median(np.concatenate([e[inf[:, j], j] ** 2 / m[inf[:, j]] for j in range(2)]),
                                     np.concatenate([w[inf[:, j], j] for j in range(2)])) / CHI2_TO_MEDIAN
        var_x, var_y = (pooled if v is None else v for v in own)
        var_r = weighted_median(e[:, 2] ** 2 / m, w[:, 2]) / CHI2_TO_MEDIAN
        self._noise = OdometryNoise(max(var_x, MIN_VAR_T), max(var_y, MIN_VAR_T), max(var_r, MIN_VAR_R), bias,
                                    self._rows)
        return self._noise

    def witnesses(self, c: int, k: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The fused relative pose of node k in node c's frame (c < k) from the scan chain and the odometry,
        and its covariance; the scan chain alone where odometry is missing on the way."""
        zs, zc = compound(self.z[c + 1:k + 1], self.cov[c + 1:k + 1])
        noise = self.noise()
        odo = self.odo[c + 1:k + 1]
        if noise is None or any(o is None for o in odo):
            return zs, zc
        incs, covs = [], []
        for o in odo:
            assert o is not None
            m = motion_units(o)
            incs.append(se2_compose(o, noise.bias * m))  # the systematic part taken out
            covs.append(np.diag([noise.var_x * m, noise.var_y * m, noise.var_r * m]))
        zo, oc = compound(incs, covs)
        d = zo - zs
        d[2] = math.remainder(d[2], 2.0 * math.pi)
        i_s, i_o = np.linalg.pinv(zc), np.linalg.pinv(oc)
        cov = np.linalg.pinv(i_s + i_o)
        fused = zs + cov @ i_o @ d
        fused[2] = math.remainder(fused[2], 2.0 * math.pi)
        return fused, cov

    def test(self, c: int, k: int, closure: NDArray[np.float64], closure_cov: NDArray[np.float64]) -> bool:
        """Whether a closure saying node k sits at ``closure`` in node c's frame (covariance ``closure_cov``,
        in that frame) is compatible with the witnesses; every test is recorded in :attr:`tested`."""
        if c >= k:  # closures link a node to older ones only
            return True
        rel, cov = self.witnesses(c, k)
        d = closure - rel
        d[2] = math.remainder(d[2], 2.0 * math.pi)
        joint = cov + closure_cov
        m2 = float(d @ np.linalg.pinv(joint) @ d)
        self.tested.append((k, c, m2, float(math.hypot(d[0], d[1]))))
        ok = m2 <= self.gate
        if not ok:
            self.refused += 1
        return ok
