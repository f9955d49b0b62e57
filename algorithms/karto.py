"""Karto-style mapper: open_karto's front end with Sparse Pose Adjustment as the back end.

Konolige, Grisetti, Kümmerle, Burgard, Limketkai & Vincent, "Efficient Sparse Pose Adjustment for 2D
Mapping", IROS 2010 (the solver slam_karto ships); front end in :mod:`.graphslam`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from .graph.model import PoseGraph, Residual
from .graph.spa import SpaParams, spa
from .graphmapper import GraphMapper, GraphMapperParams
from .params import param


@dataclass(frozen=True, slots=True)
class KartoParams(GraphMapperParams):
    spa_max_iterations: int = param(40, "SPA linearisations per loop closure", minimum=1)


class SpaBackend:
    name = "spa"

    def __init__(self, max_iterations: int, dcs_phi: float = 0.0) -> None:
        self.params = SpaParams(max_iterations=max_iterations, dcs_phi=dcs_phi)

    def solve(self, graph: PoseGraph) -> NDArray[np.float64]:
        return spa(graph, graph.poses, Residual.LAGO, self.params).poses


class KartoMapper(GraphMapper):
    """Correlative scan matching, loop closure, SPA (open_karto + slam_karto's solver)."""

    name = "karto"
    summary = "Karto-style graph SLAM: correlative matching, loop closure, sparse pose adjustment (Konolige et al. 2010)"
    Params = KartoParams
    presets: ClassVar[dict[str, KartoParams]] = {
        "open-karto": KartoParams(range_threshold=12.0, fill_in="odometry", loop_gate_chi2=0.0, dcs_phi=0.0,
                                  ambiguity_fusion=False, weak_axis_fusion=False, match_evidence=0.0)}

    def make_backend(self, params: KartoParams) -> SpaBackend:
        return SpaBackend(params.spa_max_iterations, params.dcs_phi)
