"""The graph mappers' witness (``match_evidence``): perfect wheels are taken as they are, noisy ones are not, and
while the odometry is trusted no closure is added (by default) or only one that contradicts it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from smokenav.algorithms.graph.linearize import chi2
from smokenav.algorithms.graph.model import Residual
from smokenav.algorithms.graphslam import GraphFrontEnd
from smokenav.algorithms.karto import KartoMapper, KartoParams, SpaBackend
from smokenav.algorithms.lagoslam import LagoSlamMapper
from smokenav.algorithms.odometry import OdometryMapper
from smokenav.algorithms.params import base_params
from smokenav.algorithms.runner import Stage, run_mapper
from smokenav.algorithms.scanmatch import Match
from smokenav.core.geometry import se2_compose
from smokenav.datasets.sim.sensors import LASER_MODELS, RobotSensors
from smokenav.datasets.sim.simulate import simulate_trial, to_log
from smokenav.metrics.trajectory import ate


def _front(n: int = 6, **settings: float) -> GraphFrontEnd:
    """A front end with a chain of ``n`` nodes 0.5 m apart along x (a square of points as each scan)."""
    p = replace(KartoParams(), **settings)
    f = GraphFrontEnd(p.front_end(), SpaBackend(p.spa_max_iterations, p.dcs_phi))
    local = np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, 1.0], [-1.0, -1.0]])
    for k in range(n):
        f.graph.add_node(np.array([0.5 * k, 0.0, 0.0]), local)
        if k:
            f._link(k - 1, k, f.graph.poses[k], np.diag([1e-4, 1e-4, 1e-4]))
    return f


@pytest.mark.parametrize("chi2_max", [0.0, 16.27])
def test_while_trusted_a_closure_is_added_only_where_it_contradicts_the_odometry(chi2_max: float) -> None:
    f = _front(trusted_closure_chi2=chi2_max)
    k = len(f.graph) - 1
    cov = np.diag([1e-4, 1e-4, 1e-5])  # 1 cm, 3 mrad
    agrees = Match(f.graph.poses[k] + [0.005, -0.004, 0.002], cov, 0.9)  # Mahalanobis^2 0.81
    planted = Match(f.graph.poses[k] + [0.30, 0.0, 0.0], cov, 0.9)  # 30 cm off: Mahalanobis^2 900
    f._trusted = True
    assert not f._contradicts(k, agrees)
    assert f._contradicts(k, planted) == (chi2_max > 0.0) and f.trusted_closures == (chi2_max > 0.0)
    f._trusted = False  # untrusted, every closure goes on to the response checks and the loop gate
    assert f._contradicts(k, agrees) and f._contradicts(k, planted)


def test_adopting_the_witness_path_leaves_every_edge_satisfied() -> None:
    f = _front()
    g = f.graph
    g.add_edge(0, 5, np.array([2.6, 0.1, 0.05]), np.eye(3) * 1e4, True)  # a warm-up closure the matches made
    path = np.array([[0.0, 0.0, 0.0]] + [[0.0, 0.0, 0.0]] * 5)
    for k in range(1, 6):
        path[k] = se2_compose(path[k - 1], np.array([0.49, 0.01, 0.02]))
    f.adopt(path)
    np.testing.assert_array_equal(g.poses, path)
    pg = g.pose_graph()
    assert chi2(pg, path, Residual.LAGO) < 1e-20
    with pytest.raises(ValueError, match="one pose per node"):
        f.adopt(path[:3])


def _log(effects: list[str]):
    sim = simulate_trial("gen-corridor-2", "tour", effects,
                         sensors=replace(RobotSensors(sonar=None), laser=LASER_MODELS["urg-240"]))
    return sim, to_log(sim)


def _ate(cls, sim, log, **kw) -> tuple[float, dict]:
    r = run_mapper(log, Stage(cls.name, cls, replace(base_params(cls, None, cls.name), **kw)), 0)
    return ate(r.output.trajectory, sim.truth).translation_m.rmse, r.output.info


@pytest.mark.parametrize("cls", [KartoMapper, LagoSlamMapper])
def test_perfect_wheels_are_taken_and_noisy_ones_corrected(cls) -> None:
    """gen-corridor-2, route ``tour``, URG-04LX. With ideal odometry every match only adds the matcher's noise:
    karto with every node matched ends 1.1 cm off (ATE), above dead reckoning's 0. The witness finds that no
    match beats these wheels, so the graph takes them and ends where the odometry does. With the catalogue's
    wheel noise it never trusts them, and karto corrects the odometry's 0.84 m to about 3 cm (lago's front end,
    and so its witness, is karto's: it runs the ideal log only)."""
    sim, log = _log([])
    taken, info = _ate(cls, sim, log)
    odometry, _ = _ate(OdometryMapper, sim, log)
    assert info["witness_adopted"] and info["odometric_nodes"] > 0.8 * info["nodes"]
    assert taken <= odometry + 1e-6
    if cls is not KartoMapper:
        return
    matched, _ = _ate(cls, sim, log, match_evidence=0.0)
    assert matched > 0.003, "every node matched, the perfect wheels are not reproduced"
    sim, log = _log(["odom-random"])
    corrected, info = _ate(cls, sim, log)
    odometry, _ = _ate(OdometryMapper, sim, log)
    assert info["odometric_nodes"] == 0 and not info["witness_adopted"]
    assert corrected < 0.1 * odometry, (corrected, odometry)
