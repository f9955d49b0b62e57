"""The estimated path's base frame against the odometry's: a laser mounted elsewhere than the log says.

Without ground truth the path is a mapper's estimate of the *laser's* poses, taken back to the base by the
published mount m0. If the laser really sits at m0 δ, the estimate's base frame is X = m0 δ m0⁻¹ off the true
one, so every estimated increment is X⁻¹ O X for the odometric O: it moves sideways in every turn (the lever
arm) and crabs on every straight (X's yaw), which a differential-drive base cannot. A twin built along that
path with the published mount puts its laser exactly where the real one was, so the laser statistics see
nothing and the odometry's mismatch passes for a wheel error (stop 35's blind mount-offset case was named
``odom-systematic`` with Eb on its bound). Fitted here, X is taken out of the path (B = B̂ X⁻¹) before the twin
is built; the laser stage then finds δ as it does against a true path.

X comes from the segment increments by linear least squares, t_E − t_O = (R(θ) − I) t_X − φ J t_E + s t_O
(linearised in X's yaw φ, J the 90° rotation, with a translation scale s of the odometry's own left free):
the hand-eye problem AX = XB in the plane (Censi, Franchi, Marchionni & Oriolo, "Simultaneous calibration of
odometry and sensor parameters for mobile robots", T-RO 2013, who solve it jointly with the wheels).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smokenav.core.geometry import Pose2D, se2_compose

from .compare import Statistic, measure
from .odometry import increments, segments

# the least mounting error the catalogue's mount-offset covers: 5 mm, 5 mrad
TOL_T = 0.005  # m
TOL_R = 0.005  # rad
NAMES = ("hand-eye x offset", "hand-eye y offset", "hand-eye yaw offset")
MIN_SEGMENTS = 20
# a component is identified by the route when its 95 % interval is at most this wide each side (twice the
# least error looked for); a route without turns cannot tell the lever arm, and its fit there is the
# estimate's own drift (a corridor's: -1.4 m with an interval of ±0.36 m on a blind case)
IDENTIFIED = (2 * TOL_T, 2 * TOL_T, 2 * TOL_R)


@dataclass(frozen=True, slots=True)
class HandEye:
    """The estimate's base frame in the odometry's (X), the statistics it comes from, and whether any is
    significant (a correctly mounted laser on a differential-drive base shows none)."""

    offset: Pose2D
    statistics: tuple[Statistic, ...]

    @property
    def significant(self) -> bool:
        return any(s.significant for s in self.statistics)

    def corrected(self, poses: NDArray[np.float64]) -> NDArray[np.float64]:
        """Estimated base poses (N, 3) with the offset taken out: B̂ X⁻¹."""
        inv = self.offset.inverse().as_array()
        return se2_compose(poses, np.broadcast_to(inv, poses.shape))


def _solve(te: NDArray[np.float64], to: NDArray[np.float64], th: NDArray[np.float64], w: NDArray[np.float64],
           free: tuple[int, ...]) -> NDArray[np.float64]:
    """X's (x, y, yaw), the components not in ``free`` held at zero."""
    c, s = np.cos(th) - 1.0, np.sin(th)
    a = np.vstack((np.column_stack((c, -s, te[:, 1], to[:, 0])) * w[:, None],
                   np.column_stack((s, c, -te[:, 0], to[:, 1])) * w[:, None]))
    b = np.concatenate(((te[:, 0] - to[:, 0]) * w, (te[:, 1] - to[:, 1]) * w))
    cols = [*free, 3]
    sol, *_ = np.linalg.lstsq(a[:, cols], b, rcond=None)
    out = np.zeros(3)
    out[list(free)] = sol[:-1]
    return out


def hand_eye(estimate: NDArray[np.float64], odometry: NDArray[np.float64], ok: NDArray[np.bool_], seed: int
             ) -> HandEye | None:
    """X from (N, 3) estimated base poses and odometry poses at the same stamps (``ok`` where both are valid);
    None with fewer than MIN_SEGMENTS segments. Each statistic's twin is zero: what a correctly mounted laser
    gives, whatever the wheels (their scale is fitted apart and their noise averages out). Components the route
    does not identify (:data:`IDENTIFIED`) are held at zero, the rest fitted again without them, and only the
    identified ones are statistics."""
    segs = segments(estimate, ok)
    if len(segs) < MIN_SEGMENTS:
        return None
    de, do = increments(estimate, segs), increments(odometry, segs)
    length = np.array([float(np.hypot(*np.diff(estimate[a:b + 1, :2], axis=0).T).sum()) for a, b in segs])
    w = 1.0 / np.sqrt(np.maximum(length + np.abs(de[:, 2]), 1e-3))  # the noise grows with travel and turn

    def fit(free: tuple[int, ...]) -> list[Statistic]:
        return [measure("odometry", NAMES[j], ("m", "m", "rad")[j], len(segs),
                        lambda i, j=j: (float(_solve(de[i, :2], do[i, :2], de[i, 2], w[i], free)[j]), 0.0),
                        (TOL_T, TOL_T, TOL_R)[j], seed) for j in free]

    stats = fit((0, 1, 2))
    free = tuple(j for j, s in enumerate(stats) if (s.ci_high - s.ci_low) / 2 <= IDENTIFIED[j])
    if len(free) < 3:
        stats = fit(free) if free else []
    x = np.zeros(3)
    for j, s in zip(free, stats, strict=True):
        x[j] = s.real
    return HandEye(Pose2D(*(float(v) for v in x)), tuple(stats))
