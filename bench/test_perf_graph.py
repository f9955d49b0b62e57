"""pytest-benchmark suite: the pose-graph back ends on the standard graphs, and the correlative matcher.

The graph cases need the shared pose graphs (``$SMOKENAV_POSEGRAPHS``, else ``posegraph`` beside the
real-data folder) and skip otherwise. Each round optimises one graph from scratch (reading excluded);
the final χ² and the iterations go into ``extra_info``. Reference: g2o's Gauss-Newton takes about
1.6 s or less per graph on this kind of machine.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from smokenav.algorithms.graph import optimize, read_graph
from smokenav.algorithms.graphmapper import GraphMapperParams
from smokenav.algorithms.kernels import warmup
from smokenav.algorithms.scanmatch import CorrelativeMatcher
from smokenav.datasets.registry import default_data_root

GRAPHS = ["input_INTEL_g2o.g2o", "input_M3500_g2o.g2o", "CSAIL_P_toro.graph", "FR079_P_toro.graph",
          "sesync_city10000.g2o", "input_MITb_g2o.g2o", "efpno_M3500a.g2o", "gtsam_w100.graph"]


def _graph(name: str):
    root = Path(os.environ.get("SMOKENAV_POSEGRAPHS") or default_data_root().parent / "posegraph")
    if not (root / name).exists():
        pytest.skip(f"{root / name} not found (set SMOKENAV_POSEGRAPHS)")
    return read_graph(root / name)


@pytest.mark.parametrize("backend", ["spa", "lago"])
@pytest.mark.parametrize("name", GRAPHS)
def test_graph_optimisation(benchmark, name: str, backend: str) -> None:
    g = _graph(name)
    res = benchmark.pedantic(optimize, args=(g, backend), rounds=3, iterations=1)
    benchmark.extra_info.update(chi2=res.chi2, iterations=res.iterations, poses=g.n_poses, edges=g.n_edges,
                                cpu_s=res.cpu_s)
    assert np.isfinite(res.chi2)


def test_correlative_sequential_match_360_points(benchmark) -> None:
    rng = np.random.default_rng(0)
    a = np.linspace(-np.pi / 2, np.pi / 2, 360)
    r = 3.0 + np.abs(np.sin(2 * a))
    local = np.column_stack((r * np.cos(a), r * np.sin(a)))
    ref = local + rng.normal(0, 0.005, local.shape)
    fe = GraphMapperParams().front_end()
    m = CorrelativeMatcher(fe.sequential, fe.penalties)
    warmup()
    res = benchmark(m.match, local, np.array([0.05, -0.04, 0.03]), ref)
    assert res.response > 0.5


def test_correlative_loop_match_360_points(benchmark) -> None:
    a = np.linspace(-np.pi / 2, np.pi / 2, 360)
    r = 3.0 + np.abs(np.sin(2 * a))
    local = np.column_stack((r * np.cos(a), r * np.sin(a)))
    fe = GraphMapperParams().front_end()
    m = CorrelativeMatcher(fe.loop, fe.penalties)
    warmup()
    res = benchmark(m.match, local, np.array([1.0, -0.8, 0.1]), local, False, False)
    assert res.response > 0.5
