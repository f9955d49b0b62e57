"""Sparse Pose Adjustment: damped Gauss-Newton on SE(2) with a sparse factorisation.

Konolige, Grisetti, Kümmerle, Burgard, Limketkai & Vincent, "Efficient Sparse Pose Adjustment for 2D
Mapping", IROS 2010: the normal equations are assembled directly in compressed-column form, solved by
a sparse Cholesky-type factorisation (:mod:`.factor`) and damped Levenberg-Marquardt style, here as
(H + λ·diag(H)) δ = −g with λ ÷ 10 after an accepted step and × 10 after a rejected one.

``damping``:
- ``"marquardt"``: the paper's monotone LM.
- ``"none"``: plain Gauss-Newton (every step taken).
- ``"auto"`` (default): Gauss-Newton while it makes progress, watched: after three steps in a row
  without a new best χ², or a non-finite one, it returns to the best estimate and finishes with LM.
  Graphs whose information spans many orders of magnitude need it: on LAGO's INTEL (eigenvalues up to
  2.7e12) the first Gauss-Newton step from odometry raises χ² 30-fold and then converges in six
  steps, while any monotone LM stalls near 5e4, and even λ = 1e-8·diag(H) distorts the step.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smokenav.core.errors import UsageError

from .factor import SymmetricFactor
from .linearize import NormalEquations, chi2
from .model import PoseGraph, Residual

DAMPINGS = ("auto", "marquardt", "none")


@dataclass(frozen=True, slots=True)
class SpaParams:
    max_iterations: int = 100  # linearisations
    damping: str = "auto"  # see the module docstring
    initial_lambda: float = 1e-4
    rel_tolerance: float = 1e-9  # converged when χ² changes by less than this fraction
    abs_tolerance: float = 1e-12
    watchdog: int = 3  # Gauss-Newton steps without a new best before "auto" switches to LM

    def __post_init__(self) -> None:
        if self.damping not in DAMPINGS:
            raise UsageError(f"unknown damping {self.damping!r}: use one of {', '.join(DAMPINGS)}")
        if self.max_iterations < 0:
            raise UsageError("max_iterations must be >= 0")


@dataclass(frozen=True, slots=True)
class SpaTrace:
    poses: NDArray[np.float64]
    chi2: float
    initial_chi2: float
    iterations: int  # linearisations
    factorisations: int
    converged: bool
    cpu_s: float


class _Run:
    def __init__(self, graph: PoseGraph, kind: Residual, params: SpaParams, ne: NormalEquations) -> None:
        self.g, self.kind, self.p, self.ne = graph, kind, params, ne
        self.factor = SymmetricFactor()
        self.its = 0
        self.facts = 0

    def small(self, old: float, new: float) -> bool:
        return abs(old - new) <= self.p.rel_tolerance * max(new, 1e-300) + self.p.abs_tolerance

    def gauss_newton(self, x: NDArray[np.float64], cur: float, watch: int | None
                     ) -> tuple[NDArray[np.float64], float, bool]:
        """Undamped steps; with ``watch``, stop after that many steps without a new best (return the best)."""
        best_x, best = x, cur
        stall = 0
        while self.its < self.p.max_iterations:
            h, g, _ = self.ne.build(x, self.kind)
            self.its += 1
            xn = self.ne.apply(x, self.factor.solve(h, -g))
            self.facts += 1
            new = chi2(self.g, xn, self.kind)
            if not np.isfinite(new):
                return best_x, best, False
            done = self.small(cur, new)
            x, cur = xn, new
            if new < best:
                best_x, best, stall = xn, new, 0
            else:
                stall += 1
            if done:
                return best_x, best, True
            if watch is not None and stall >= watch:
                return best_x, best, False
        return best_x, best, False

    def levenberg_marquardt(self, x: NDArray[np.float64], cur: float) -> tuple[NDArray[np.float64], float, bool]:
        lam = self.p.initial_lambda
        while self.its < self.p.max_iterations:
            h, g, _ = self.ne.build(x, self.kind)
            self.its += 1
            while True:
                hd = h.copy()
                hd.data[self.ne.diag_slots] += lam * np.maximum(h.data[self.ne.diag_slots], 1e-12)
                xn = self.ne.apply(x, self.factor.solve(hd, -g))
                self.facts += 1
                new = chi2(self.g, xn, self.kind)
                if np.isfinite(new) and new <= cur:
                    done = self.small(cur, new)
                    x, cur = xn, new
                    lam = max(lam / 10.0, 1e-15)
                    if done:
                        return x, cur, True
                    break
                lam *= 10.0
                if lam > 1e12:  # no descent left: a minimum to numerical precision
                    return x, cur, True
        return x, cur, False


def spa(graph: PoseGraph, poses: NDArray[np.float64], kind: Residual, params: SpaParams = SpaParams(),
        system: NormalEquations | None = None) -> SpaTrace:
    """Minimise χ² from ``poses``; returns the best estimate reached."""
    t0 = time.process_time()
    ne = system if system is not None else NormalEquations(graph)
    x = np.asarray(poses, dtype=np.float64).copy()
    start = cur = chi2(graph, x, kind)
    run = _Run(graph, kind, params, ne)
    if ne.size == 0:
        return SpaTrace(x, cur, start, 0, 0, True, time.process_time() - t0)
    if params.damping == "none":
        x, cur, ok = run.gauss_newton(x, cur, None)
    elif params.damping == "marquardt":
        x, cur, ok = run.levenberg_marquardt(x, cur)
    else:
        x, cur, ok = run.gauss_newton(x, cur, params.watchdog)
        x, cur, ok = run.levenberg_marquardt(x, cur)  # a polish: one linearisation when already converged
    return SpaTrace(x, cur, start, run.its, run.facts, ok, time.process_time() - t0)
