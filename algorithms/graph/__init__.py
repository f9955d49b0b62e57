"""Planar pose graphs: the model, g2o/TORO files, and the two back ends the study compares.

- :mod:`.spa`: Sparse Pose Adjustment, Levenberg-Marquardt on SE(2) with a sparse factorisation
  (Konolige, Grisetti, Kümmerle, Burgard, Limketkai & Vincent, "Efficient Sparse Pose Adjustment for
  2D Mapping", IROS 2010).
- :mod:`.lago`: Linear Approximation for Graph Optimisation (Carlone, Aragues, Castellanos & Bona,
  "A linear approximation for graph-based simultaneous localization and mapping", RSS 2011).
"""

from .graphio import read_graph, write_graph
from .model import PoseGraph, Residual
from .solve import GraphResult, optimize

__all__ = ["GraphResult", "PoseGraph", "Residual", "optimize", "read_graph", "write_graph"]
