"""One entry point for both back ends: initial estimate, optimisation, and the costs to report."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smokenav.core.errors import UsageError

from .init import odometry_init
from .lago import LagoParams, lago
from .linearize import chi2
from .model import PoseGraph, Residual
from .spa import SpaParams, spa

BACKENDS = ("spa", "lago")
INITS = ("odometry", "lago", "file")


@dataclass(frozen=True, slots=True)
class GraphResult:
    poses: NDArray[np.float64]
    backend: str
    init: str
    residual: Residual
    chi2: float  # Σ rᵀΩr with ``residual``, not halved
    initial_chi2: float  # at the initial estimate
    iterations: int  # Gauss-Newton/LM linearisations (0 for unrefined LAGO)
    converged: bool
    cpu_s: float  # process CPU of initialisation and optimisation (not of reading the file)

    def summary(self) -> dict[str, object]:
        return {"backend": self.backend, "init": self.init, "residual": self.residual.value,
                "chi2": self.chi2, "initial_chi2": self.initial_chi2, "iterations": self.iterations,
                "converged": self.converged, "cpu_s": self.cpu_s}


def optimize(graph: PoseGraph, backend: str = "spa", init: str | None = None, residual: Residual | None = None,
             refine: bool = True, spa_params: SpaParams | None = None,
             lago_params: LagoParams | None = None) -> GraphResult:
    """Optimise ``graph``.

    ``spa`` starts from ``init`` (default the odometry chain; ``lago`` or the file's vertices);
    ``lago`` is the LAGO estimate, refined by SPA's Gauss-Newton unless ``refine`` is false.
    """
    if backend not in BACKENDS:
        raise UsageError(f"unknown backend {backend!r}: use one of {', '.join(BACKENDS)}")
    init = init or ("odometry" if backend == "spa" else "lago")
    if init not in INITS:
        raise UsageError(f"unknown init {init!r}: use one of {', '.join(INITS)}")
    if backend == "lago" and init != "lago":
        raise UsageError("the lago backend computes its own initial estimate: use --init lago (or the spa backend)")
    kind = residual or graph.default_residual
    spa_params = spa_params or SpaParams()
    lago_params = lago_params or LagoParams()
    t0 = time.process_time()
    if init == "odometry":
        x0 = odometry_init(graph)
    elif init == "lago":
        x0 = lago(graph, kind, lago_params).poses
    else:
        x0 = graph.poses.copy()
    start = chi2(graph, x0, kind)
    if backend == "lago" and not refine:
        return GraphResult(x0, backend, init, kind, start, start, 0, True, time.process_time() - t0)
    tr = spa(graph, x0, kind, spa_params)
    return GraphResult(tr.poses, backend, init, kind, tr.chi2, start, tr.iterations, tr.converged,
                       time.process_time() - t0)
