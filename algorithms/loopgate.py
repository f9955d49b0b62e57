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
    """Odometry error per unit of motion (m + rad), learned from the sequential edges."""

    var_t: float  # m^2 per unit, each of x and y
    var_r: float  # rad^2 per unit
    bias: NDArray[np.float64]  # mean residual (x, y, theta) per unit: the systematic part
    samples: int


def _motion(o: NDArray[np.float64]) -> float:
    return max(math.hypot(o[0], o[1]) + abs(o[2]), MIN_MOTION)


class LoopGate:
    """Records each node's scan-matched and odometric increments; tests closures against both."""

    def __init__(self, chi2_gate: float) -> None:
        self.gate = chi2_gate
        self.z: list[NDArray[np.float64]] = [np.zeros(3)]  # per node k: scan-matched increment k-1 -> k
        self.cov: list[NDArray[np.float64]] = [np.zeros((3, 3))]  # its covariance, in node k-1's frame
        self.odo: list[NDArray[np.float64] | None] = [None]  # the odometric increment (None: not known)
        self._noise: OdometryNoise | None = None
        self._noise_at = -1
        self.refused = 0
        self.tested: list[tuple[int, int, float, float]] = []  # (node, chain node, Mahalanobis^2, shift m)

    def add(self, z: NDArray[np.float64], cov: NDArray[np.float64], odo: NDArray[np.float64] | None) -> None:
        self.z.append(np.asarray(z, dtype=np.float64))
        self.cov.append(0.5 * (cov + cov.T))
        self.odo.append(None if odo is None else np.asarray(odo, dtype=np.float64))

    def noise(self) -> OdometryNoise | None:
        """The odometry's error model from every sequential edge so far (None: too few with odometry)."""
        n = len(self.z)
        if self._noise_at == n:
            return self._noise
        rows = [(se2_between(o, z), _motion(o)) for z, o in zip(self.z[1:], self.odo[1:], strict=True) if o is not None]
        self._noise_at = n
        if len(rows) < MIN_SAMPLES:
            self._noise = None
            return None
        r = np.array([x for x, _ in rows])
        m = np.array([x for _, x in rows])
        rate = r / m[:, None]
        bias = np.median(rate, axis=0)
        e = r - bias[None, :] * m[:, None]
        var_t = float(np.median(np.concatenate((e[:, 0] ** 2 / m, e[:, 1] ** 2 / m)))) / CHI2_TO_MEDIAN
        var_r = float(np.median(e[:, 2] ** 2 / m)) / CHI2_TO_MEDIAN
        self._noise = OdometryNoise(max(var_t, MIN_VAR_T), max(var_r, MIN_VAR_R), bias, len(rows))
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
            m = _motion(o)
            incs.append(se2_compose(o, noise.bias * m))  # the systematic part taken out
            covs.append(np.diag([noise.var_t * m, noise.var_t * m, noise.var_r * m]))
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
