"""LAGO-style mapper: the Karto front end with LAGO as the back end.

Carlone, Aragues, Castellanos & Bona, "A linear approximation for graph-based simultaneous localization
and mapping", RSS 2011: every loop closure re-estimates the whole graph linearly (orientations first,
then positions) with no initial guess; ``refine`` adds SPA's Gauss-Newton iterations after it. The
front end is the one :class:`~smokenav.algorithms.karto.KartoMapper` uses, so the two differ only in
the optimiser, as in the SmokeNav study.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np
from numpy.typing import NDArray

from .graph.lago import LagoParams, lago
from .graph.model import PoseGraph, Residual
from .graph.spa import SpaParams, spa
from .graphmapper import GraphMapper, GraphMapperParams
from .params import param


@dataclass(frozen=True, slots=True)
class LagoSlamParams(GraphMapperParams):
    refine: bool = param(False, "follow each LAGO estimate with Gauss-Newton refinement")
    lago_tree: Literal["mst", "odometry"] = param("mst", "spanning tree for LAGO's 2k*pi regularisation")


class LagoBackend:
    name = "lago"

    def __init__(self, refine: bool, tree: str) -> None:
        self.refine = refine
        self.params = LagoParams(tree)

    def solve(self, graph: PoseGraph) -> NDArray[np.float64]:
        x = lago(graph, Residual.LAGO, self.params).poses
        if self.refine:
            x = spa(graph, x, Residual.LAGO, SpaParams(max_iterations=20)).poses
        return x


class LagoSlamMapper(GraphMapper):
    """The Karto front end with LAGO's linear back end (LagoSLAM)."""

    name = "lago"
    summary = "LAGO-style graph SLAM: Karto's front end, linear-approximation back end (Carlone et al. 2011)"
    Params = LagoSlamParams
    presets: ClassVar[dict[str, LagoSlamParams]] = {
        "open-karto": LagoSlamParams(range_threshold=12.0, fill_in="odometry")}

    def make_backend(self, params: LagoSlamParams) -> LagoBackend:
        return LagoBackend(params.refine, params.lago_tree)
