"""LAGO-style mapper: the Karto front end with LAGO as the back end.

Carlone, Aragues, Castellanos & Bona, "A linear approximation for graph-based simultaneous localization
and mapping", RSS 2011: every loop closure re-estimates the whole graph linearly (orientations first,
then positions) with no initial guess; ``refine`` adds SPA's Gauss-Newton iterations after it. The
front end is the one :class:`~smokenav.algorithms.karto.KartoMapper` uses, so the two differ only in
the optimiser, as in the SmokeNav study.

With ``dcs_phi`` > 0, LAGO is made robust to closures by iterative reweighting: each estimate gives every
closure its Dynamic Covariance Scaling factor (Agarwal et al. 2013, :mod:`.graph.spa`) and LAGO is solved again
with the closures' information so scaled, until no scale moves by more than :data:`DCS_TOL` (at most
:data:`DCS_ROUNDS` rounds); the refinement, if on, uses DCS too.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np
from numpy.typing import NDArray

from .graph.lago import LagoParams, lago
from .graph.model import PoseGraph, Residual
from .graph.linearize import edge_chi2
from .graph.spa import SpaParams, dcs_scales, spa
from .graphmapper import GraphMapper, GraphMapperParams
from .params import param


@dataclass(frozen=True, slots=True)
class LagoSlamParams(GraphMapperParams):
    refine: bool = param(False, "follow each LAGO estimate with Gauss-Newton refinement")
    lago_tree: Literal["mst", "odometry"] = param("mst", "spanning tree for LAGO's 2k*pi regularisation")


DCS_ROUNDS = 5
DCS_TOL = 0.05


class LagoBackend:
    name = "lago"

    def __init__(self, refine: bool, tree: str, dcs_phi: float = 0.0) -> None:
        self.refine = refine
        self.params = LagoParams(tree)
        self.dcs_phi = dcs_phi

    def solve(self, graph: PoseGraph) -> NDArray[np.float64]:
        x = lago(graph, Residual.LAGO, self.params).poses
        rob = graph.robust
        if self.dcs_phi > 0.0 and rob is not None and rob.any():
            w = np.ones(graph.n_edges)
            for _ in range(DCS_ROUNDS):
                nw = dcs_scales(edge_chi2(graph, x, Residual.LAGO), rob, self.dcs_phi)
                if np.max(np.abs(nw - w)) <= DCS_TOL:
                    break
                w = nw
                scaled = PoseGraph(graph.ids, graph.poses, graph.i, graph.j, graph.z, graph.info * w[:, None, None],
                                   graph.fixed, graph.source_format, graph.default_residual, rob)
                x = lago(scaled, Residual.LAGO, self.params).poses
        if self.refine:
            x = spa(graph, x, Residual.LAGO, SpaParams(max_iterations=20, dcs_phi=self.dcs_phi)).poses
        return x


class LagoSlamMapper(GraphMapper):
    """The Karto front end with LAGO's linear back end (LagoSLAM)."""

    name = "lago"
    summary = "LAGO-style graph SLAM: Karto's front end, linear-approximation back end (Carlone et al. 2011)"
    Params = LagoSlamParams
    presets: ClassVar[dict[str, LagoSlamParams]] = {
        "open-karto": LagoSlamParams(range_threshold=12.0, fill_in="odometry", loop_gate_chi2=0.0, dcs_phi=0.0,
                                     ambiguity_fusion=False, weak_axis_fusion=False, match_evidence=0.0)}

    def make_backend(self, params: LagoSlamParams) -> LagoBackend:
        return LagoBackend(params.refine, params.lago_tree, params.dcs_phi)
