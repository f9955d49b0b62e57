"""Refining a direct estimate by simulation: indirect inference on the stage statistics.

The direct estimate (:mod:`.which`) inverts a statistic by a first-order formula, which a real measurement
bends: ICP's own lag bias, noise that a grid twin partly absorbs, a ramp that the incidences sample unevenly.
Indirect inference (Gourieroux, Monfort & Renault 1993) fits the parameters θ so that the twin carrying the
effect, measured against the ideal twin exactly as the log was, gives the log's statistics:

    min_θ  Σ_i ((d_i(log) − d_i(twin_θ)) / se_i)²

over the statistics the candidate came from, d_i the difference from the ideal twin and se_i the log's
bootstrap standard error (floored at a tenth of the statistic's tolerance). Every evaluation simulates the
twin with the same seed (common random numbers), so the objective is a smooth function of θ rather than a
new draw of noise each time. The solver is SciPy's trust-region least squares (Branch, Coleman & Li 1999)
with forward differences, on parameters scaled by the direct estimate's interval, so a step means the same
on every parameter. The interval of the result is the Gauss–Newton covariance (JᵀJ)⁻¹ of the whitened
residuals at the solution, taken as 95 % (±1.96 σ); where J is singular the direct interval is kept.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares
from smokenav.datasets.sim.effects import parse_effect
from smokenav.datasets.sim.gridworld import GridWorld
from smokenav.datasets.sim.world import World

from smokenav.core.log import Log
from smokenav.core.trajectory import Trajectory2D

from .bounds import bound, clip_interval
from .compare import Statistic
from .handeye import NAMES as HAND_EYE
from .where import Where, where
from .which import Candidate

MAX_EVALUATIONS = 10  # twins per candidate; each is a full simulation and measurement of the log
# effects whose statistics are sample spreads of random noise: one twin's draw is as far from the mean as the
# log's (a 90 s log's rotation noise varies by a factor two from seed to seed), so each point is the mean of
# several twins with their own seeds (H replicates, Gourieroux, Monfort & Renault 1993), in a larger budget
REPLICATES = {"odom-random": 3, "stamp-jitter": 3, "scan-drop": 3}
XTOL = 0.02  # stop when a step moves the parameters by under 2 % of the direct interval
FTOL = 1e-3  # or the cost by under 0.1 %
STEP = 1.0  # forward-difference step, in units of the direct interval's half-width (finer steps drown in the statistics' discretisation)


@dataclass(frozen=True, slots=True)
class Refinement:
    candidate: Candidate  # with the refined parameters and their interval
    direct: Candidate  # the direct estimate it started from
    cost_direct: float  # the objective at the direct estimate
    cost: float  # at the refined parameters
    evaluations: int  # parameter points simulated (each the mean of ``replicates`` twins)
    statistics: tuple[str, ...]  # the statistics matched
    twin: Where | None = None  # the best twin's measurement against the ideal twin (None: not refined)
    replicates: int = 1

    def as_dict(self) -> dict[str, object]:
        return {"direct": self.direct.params, "refined": self.candidate.params, "cost_direct": self.cost_direct,
                "cost": self.cost, "evaluations": self.evaluations, "replicates": self.replicates,
                "statistics": list(self.statistics)}


class _Budget(Exception):
    """The evaluation budget is spent: the best twin so far is the answer."""


def _residuals(real: dict[str, Statistic], sim: tuple[Statistic, ...], names: tuple[str, ...]) -> NDArray[np.float64]:
    got = {s.name: s for s in sim}
    out = []
    for n in names:
        r, e = real[n], got.get(n)
        d = e.difference if e is not None and math.isfinite(e.difference) else 0.0
        out.append((r.difference - d) / max(r.se, r.tolerance / 10.0, 1e-12))
    return np.array(out)


def refine(log: Log, world: World | GridWorld, path: Trajectory2D, w: Where, c: Candidate, seed: int = 0,
           max_evaluations: int = MAX_EVALUATIONS, progress: Callable[[str], None] | None = None) -> Refinement:
    """``c`` refined so that its twin reproduces the log's statistics (see the module docstring)."""
    say = progress or (lambda _s: None)
    reps = REPLICATES.get(c.name, 1)
    max_evaluations = max(2, max_evaluations // 2) if reps > 1 else max_evaluations  # points, each of reps twins
    real = {s.name: s for s in w.statistics if math.isfinite(s.difference)}
    names = tuple(n for n in c.source if n in real)
    if any(n in HAND_EYE for n in names):  # shown only by a mapper's estimate, which these twins are not scored by
        return Refinement(c, c, math.nan, math.nan, 0, names)
    tied = {k: (anchor, factor) for k, anchor, factor in c.tied}
    keys = [k for k in c.params if k not in tied]
    if not keys or len(names) < len(keys):  # fewer statistics than parameters: the direct fit (e.g. sigma by
        return Refinement(c, c, math.nan, math.nan, 0, names)  # range for range-noise) uses more than these
    x0 = np.array([c.params[k] for k in keys])
    half = np.array([max((c.ci[k][1] - c.ci[k][0]) / 2.0, 1e-3 * max(abs(c.params[k]), 1e-2)) for k in keys])
    lo = np.array([(bound(k)[0] - v) / h for k, v, h in zip(keys, x0, half, strict=True)])
    hi = np.array([(bound(k)[1] - v) / h for k, v, h in zip(keys, x0, half, strict=True)])
    cache: dict[tuple[float, ...], NDArray[np.float64]] = {}
    kept: dict[str, tuple[float, Where]] = {}  # the best twin so far

    def spec(u: NDArray[np.float64]) -> Candidate:
        free = {k: float(v) for k, v in zip(keys, x0 + u * half, strict=True)}
        p = {k: free[k] if k in free else tied[k][1] * free[tied[k][0]] for k in c.params}
        return Candidate(c.name, p, c.ci, c.source, c.tied)

    def fun(u: NDArray[np.float64]) -> NDArray[np.float64]:
        key = tuple(float(v) for v in np.round(u, 12))
        if key not in cache:
            if len(cache) >= max_evaluations:
                raise _Budget
            from smokenav.datasets.sim.simulate import to_log

            from .twin import build_twin

            say(f"refining {c.name} ({len(cache) + 1}/{max_evaluations})")
            res = []
            for h in range(reps):
                twin, _ = build_twin(log, world, path, (parse_effect(spec(u).spec),), seed=seed + 1 + h)
                w2 = where(to_log(twin), world, path, seed=seed, calibrate=False)
                res.append(_residuals(real, w2.statistics, names))
            r = cache[key] = np.mean(res, axis=0)
            if "best" not in kept or float(r @ r) < kept["best"][0]:
                kept["best"] = (float(r @ r), w2)
        return cache[key]

    u0 = np.clip(np.zeros(len(keys)), lo, hi)
    r0 = fun(u0)
    try:  # solved in v = u + 1: SciPy's difference step is relative to |v|, and would vanish at u = 0
        least_squares(lambda v: fun(v - 1.0), u0 + 1.0, bounds=(lo + 1.0, hi + 1.0), method="trf", diff_step=STEP,
                      x_scale=1.0, xtol=XTOL, ftol=FTOL)
    except _Budget:
        pass
    pts = list(cache.items())
    costs = [float(r @ r) for _, r in pts]
    i = int(np.argmin(costs))
    u = np.array(pts[i][0])
    best = spec(u)
    ci = dict(c.ci)
    # the Jacobian of the residuals, by a linear fit through every twin evaluated (the solver's own steps)
    U = np.array([k for k, _ in pts])
    R = np.array([r for _, r in pts])
    if len(pts) > len(keys):
        A = np.column_stack((np.ones(len(pts)), U - u))
        coef, *_ = np.linalg.lstsq(A, R, rcond=None)
        J = coef[1:].T  # (statistics, parameters)
        if np.linalg.matrix_rank(J) == len(keys):
            sd = np.sqrt(np.diag(np.linalg.inv(J.T @ J))) * half
            ci = {k: clip_interval(k, best.params[k] - 1.96 * s, best.params[k] + 1.96 * s)
                  for k, s in zip(keys, sd, strict=True)}
            ci.update({k: clip_interval(k, f * ci[a][0], f * ci[a][1]) for k, (a, f) in tied.items()})
    return Refinement(Candidate(c.name, best.params, ci, c.source, c.tied), c, float(r0 @ r0), costs[i], len(cache), names,
                      kept["best"][1], reps)
