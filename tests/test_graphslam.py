"""Graph mappers: the correlative matcher, the shared front end, karto and lago on a known world."""

from __future__ import annotations

import math

import numpy as np
import pytest
from smokenav.algorithms.api import sensor_setup
from smokenav.algorithms.graph.linearize import chi2
from smokenav.algorithms.graph.model import Residual
from smokenav.algorithms.graphmapper import GraphMapperParams
from smokenav.algorithms.graphslam import _weighted_mean
from smokenav.algorithms.karto import KartoMapper, KartoParams
from smokenav.algorithms.kernels.correlative import (
    correlate,
    correlate_pruned,
    fill_grid,
    smear_kernel,
    valid_points,
    window_max,
)
from smokenav.algorithms.lagoslam import LagoSlamMapper, LagoSlamParams
from smokenav.algorithms.runner import Stage, run_mapper
from smokenav.algorithms.scanmatch import CorrelativeMatcher
from smokenav.datasets.sim.simulate import simulate_trial, to_log
from smokenav.metrics.mapscore import score_map
from smokenav.metrics.trajectory import ate

from smokenav.testing import MapperContract


class TestKartoContract(MapperContract):
    mapper = KartoMapper


class TestLagoContract(MapperContract):
    mapper = LagoSlamMapper


def _room(n: int = 400) -> np.ndarray:
    """Points on the walls of an L-shaped room (map frame), 5 mm apart, with a pillar."""
    segs = [((0, 0), (6, 0)), ((6, 0), (6, 3)), ((6, 3), (3, 3)), ((3, 3), (3, 5)), ((3, 5), (0, 5)),
            ((0, 5), (0, 0)), ((1.5, 1.5), (2.0, 1.5)), ((2.0, 1.5), (2.0, 2.0))]
    pts = []
    for (x0, y0), (x1, y1) in segs:
        m = max(2, int(math.hypot(x1 - x0, y1 - y0) / 0.005))
        t = np.linspace(0, 1, m)
        pts.append(np.column_stack([x0 + t * (x1 - x0), y0 + t * (y1 - y0)]))
    return np.vstack(pts)


def _scan_from(pose: np.ndarray, world: np.ndarray, step: int = 7) -> np.ndarray:
    """Every step-th room point expressed in the sensor frame at ``pose`` (a dense 'scan')."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    d = world[::step] - pose[:2]
    return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])


@pytest.mark.parametrize("penalize", [False, True])
@pytest.mark.parametrize("offset", [(0.06, -0.04, 0.05), (-0.1, 0.08, -0.12), (0.0, 0.0, 0.0), (0.013, 0.027, 0.3)])
def test_sequential_matcher_recovers_a_known_offset(offset: tuple[float, float, float], penalize: bool) -> None:
    room = _room()
    truth = np.array([2.2, 1.1, 0.3])
    local = _scan_from(truth, room)
    guess = truth + np.array(offset)
    m = CorrelativeMatcher(GraphMapperParams().front_end().sequential, GraphMapperParams().front_end().penalties)
    res = m.match(local, guess, room, penalize=penalize, refine=True)
    assert res.response > 0.9
    # within one 0.01 m cell per axis; the odometry penalty may pull one more cell towards the guess
    cells = 2 if penalize else 1
    assert np.abs(res.pose[:2] - truth[:2]).max() <= 0.01 * cells + 1e-9
    # the angle: one fine step (0.0035 rad), plus what a one-cell translation error trades for at the
    # room's 2-3 m ranges (0.01 m / 3 m = 0.0033 rad), plus the penalty's pull when it is on
    assert abs(math.remainder(res.pose[2] - truth[2], 2 * math.pi)) <= 0.0035 * (cells + 1)
    assert np.all(np.linalg.eigvalsh(res.covariance) > 0)


def test_loop_matcher_finds_a_pose_far_outside_the_sequential_window() -> None:
    room = _room()
    truth = np.array([4.0, 1.5, -0.2])
    local = _scan_from(truth, room)
    fe = GraphMapperParams().front_end()
    coarse = CorrelativeMatcher(fe.loop, fe.penalties).match(local, truth + [1.3, -0.9, 0.15], room, False, False)
    assert np.hypot(*(coarse.pose[:2] - truth[:2])) < 0.1
    fine = CorrelativeMatcher(fe.sequential, fe.penalties).match(local, coarse.pose, room, False, True)
    assert np.abs(fine.pose[:2] - truth[:2]).max() <= 0.01 + 1e-9  # one cell per axis


def test_covariance_is_larger_along_a_corridor_than_across_it() -> None:
    t = np.linspace(-4, 4, 1600)
    corridor = np.vstack([np.column_stack([t, np.full_like(t, -1.0)]), np.column_stack([t, np.full_like(t, 1.0)])])
    pose = np.array([0.0, 0.0, 0.0])
    local = _scan_from(pose, corridor, 5)
    fe = GraphMapperParams().front_end()
    res = CorrelativeMatcher(fe.sequential, fe.penalties).match(local, pose, corridor, True, True)
    assert res.covariance[0, 0] > 5 * res.covariance[1, 1]


def _ambiguity_front_end(span: float = 0.5):
    from dataclasses import replace

    from smokenav.algorithms.graphslam import GraphFrontEnd
    from smokenav.algorithms.karto import SpaBackend

    return GraphFrontEnd(replace(GraphMapperParams().front_end(), ambiguity_fusion=True, ambiguity_span=span),
                         SpaBackend(10))


def _rotated(points: np.ndarray, phi: float) -> np.ndarray:
    c, s = math.cos(phi), math.sin(phi)
    return points @ np.array([[c, s], [-s, c]])


@pytest.mark.parametrize("phi,heading", [(0.0, 0.0), (0.6, 0.0), (0.6, 0.6), (-1.1, 0.4), (2.0, -2.9)])
def test_the_ambiguity_axis_is_the_corridors_in_the_base_frame(phi: float, heading: float) -> None:
    """A corridor along world direction ``phi`` seen at ``heading``: the response's widest axis, in the base
    frame, is the corridor's (direction phi - heading), and its variance dwarfs the across-corridor one."""
    t = np.linspace(-6, 6, 2400)  # the walls run on beyond what the scan sees (its points within 4 m)
    corridor = _rotated(np.vstack([np.column_stack([t, np.full_like(t, -1.0)]),
                                   np.column_stack([t, np.full_like(t, 1.0)])]), phi)
    pose = np.array([0.0, 0.0, heading])
    fe = _ambiguity_front_end()
    scan = _scan_from(pose, corridor, 5)
    near = scan[np.hypot(scan[:, 0], scan[:, 1]) < 4.0]
    m = fe.seq.match(near, pose, corridor, True, True, spread=True)
    along = np.array([math.cos(phi), math.sin(phi)])
    for odometric_offset in (0.0, 0.1, -0.13):  # anywhere along the corridor is as good to the scan
        assert fe._ambiguity(m, pose + np.r_[odometric_offset * along, 0.0], near) is not None
    amb = fe._ambiguity(m, pose, near)
    assert amb is not None
    axis, var = amb
    assert abs(float(axis @ [math.cos(phi - heading), math.sin(phi - heading)])) > 0.99
    # flat over the whole 0.3 m window along the axis, at any angle: the variance of 31 positions 1 cm apart
    assert var == pytest.approx(0.01**2 * (31**2 - 1) / 12, rel=0.05)


def test_a_room_is_not_ambiguous_and_two_equal_peaks_are() -> None:
    """A room pins the match: its spread is a cell or two, and the front end finds no ambiguity, whatever
    offset the guess has (the odometry penalty is divided out). A wall of posts 12 cm apart gives equal
    responses one period either way along it (a multi-modal response): the ambiguous axis is the wall's, and
    the variance is that of the three peaks, (2/3)·(0.12 m)^2, wider than a uniform spread over the window."""
    fe = _ambiguity_front_end()
    room = _room()
    truth = np.array([2.2, 1.1, 0.3])
    for offset in ([0.0, 0.0, 0.0], [0.08, -0.05, 0.1]):
        scan = _scan_from(truth, room)
        m = fe.seq.match(scan, truth + offset, room, True, True, spread=True)
        assert m.spread is not None and m.spread.variance < 0.02**2
        assert fe._ambiguity(m, truth, scan) is None
    posts = np.array([(0.12 * k + dx, y) for k in range(-40, 41) for dx in np.linspace(-0.01, 0.01, 5)
                      for y in (-1.5, 1.5)])
    at = np.array([0.0, 0.0, 0.0])
    seen = posts[np.abs(posts[:, 0]) < 3.0]  # the row of posts runs on beyond the scan
    seen = seen[np.argsort(np.arctan2(seen[:, 1], seen[:, 0]))]  # in beam order, as a scan
    m = fe.seq.match(seen, at, posts, True, True, spread=True)
    amb = fe._ambiguity(m, at + [0.12, 0.0, 0.0], seen)  # the odometry on the next peak: the scan cannot tell
    assert amb is not None
    axis, var = amb
    assert abs(axis[0]) > 0.99
    assert var == pytest.approx(2 / 3 * 0.12**2, rel=0.2)
    # the odometry between two peaks, where the scan rules it out: it slipped, and the match decides
    assert fe._ambiguity(m, at + [0.06, 0.0, 0.0], seen) is None


def test_the_ambiguity_axis_is_none_with_the_fusion_off() -> None:
    from dataclasses import replace

    from smokenav.algorithms.graphslam import GraphFrontEnd
    from smokenav.algorithms.karto import SpaBackend

    fe = GraphFrontEnd(replace(GraphMapperParams().front_end(), ambiguity_fusion=False), SpaBackend(10))
    pose = np.array([0.0, 0.0, 0.0])
    t = np.linspace(-4, 4, 1600)
    corridor = np.vstack([np.column_stack([t, np.full_like(t, -1.0)]), np.column_stack([t, np.full_like(t, 1.0)])])
    scan = _scan_from(pose, corridor, 5)
    m = fe.seq.match(scan, pose, corridor, True, True, spread=True)
    assert fe._ambiguity(m, pose, scan) is None


def test_the_surface_check_refuses_a_flat_response_along_an_axis_the_scan_sees_head_on() -> None:
    """The map has a corridor's walls but not the end wall that the scan sees 2.5 m ahead: the end wall's points
    vote for no shift, so the response is as flat along the corridor as a featureless one's, while the scan's
    own surfaces see dozens of points head-on along that axis. The surface check (``ambiguity_surface_points``
    5) refuses it; without the check (the default: this is how a corridor looks while its end wall is not yet
    mapped, and refusing it brings the drift back) the front end takes it as the corridor's axis."""
    from dataclasses import replace

    from smokenav.algorithms.graphslam import GraphFrontEnd
    from smokenav.algorithms.karto import SpaBackend

    t = np.linspace(-6, 6, 2400)
    walls = np.vstack([np.column_stack([t, np.full_like(t, -1.0)]), np.column_stack([t, np.full_like(t, 1.0)])])
    end = np.column_stack([np.full(200, 2.5), np.linspace(-0.99, 0.99, 200)])
    pose = np.array([0.0, 0.0, 0.0])
    scan = _scan_from(pose, np.vstack([walls[walls[:, 0] < 2.5], end]))
    scan = scan[np.hypot(scan[:, 0], scan[:, 1]) < 4.0]
    fe = _ambiguity_front_end()
    on = GraphFrontEnd(replace(fe.s, ambiguity_surface_points=5.0), SpaBackend(10))
    m = fe.seq.match(scan, pose, walls, True, True, spread=True)
    assert m.spread is not None and abs(m.spread.axis[0]) > 0.99
    assert on._ambiguity(m, pose, scan) is None
    amb = fe._ambiguity(m, pose, scan)
    assert amb is not None and abs(amb[0][0]) > 0.99


def test_valid_points_drop_the_far_side_of_a_wall() -> None:
    # a wall along y = 1 scanned left to right from below (counter-clockwise seen from (0, 0))
    x = np.linspace(2.0, -2.0, 41)
    wall = np.column_stack([x, np.ones_like(x)])
    # facing the view point: kept, except the points after the last step of more than 0.1 m (as open_karto)
    assert valid_points(wall, 0.0, 0.0)[:-2].all()
    assert not valid_points(wall, 0.0, 2.0).any()  # seen from behind: dropped


def test_weighted_mean_follows_the_more_certain_estimate() -> None:
    a, b = np.array([1.0, 0.0, math.pi - 0.01]), np.array([1.2, 0.0, -math.pi + 0.01])
    m = _weighted_mean([a, b], [np.diag([1e-4, 1e-4, 1e-4]), np.diag([1e-2, 1e-2, 1e-2])])
    assert 1.0 < m[0] < 1.01 and abs(math.remainder(m[2] - math.pi, 2 * math.pi)) < 0.01


@pytest.fixture(scope="module", params=["1", "3"])
def arena(request):
    sim = simulate_trial("mrl-arena", request.param, seed=0)
    return sim, to_log(sim)


# The same bounds as the other mappers on the ideal arena (kNN <= 6 ground-truth cells, see test_mappers;
# reverse error <= 2 cells; ATE <= 0.02 m). The matcher is what is tested on these perfect wheels, so the witness
# (match_evidence), which would hand them the odometry, is off: see test_graph_witness for it.
MATCHED = {"match_evidence": 0.0}


@pytest.mark.parametrize("cls,params", [(KartoMapper, KartoParams(**MATCHED)),
                                        (LagoSlamMapper, LagoSlamParams(**MATCHED))])
def test_graph_mappers_map_the_ideal_arena_within_bounds(arena, cls, params) -> None:
    sim, log = arena
    r = run_mapper(log, Stage(cls.name, cls, params), 0)
    s = score_map(r.output.grid, sim.world.ground_truth_map())
    assert s.converged and s.knn_error_cells <= 6.0 and s.reverse_error_cells <= 2.0, s.as_dict()
    e = ate(r.output.trajectory, sim.truth)
    assert e.matched == len(log) and e.translation_m.rmse <= 0.02
    assert r.output.info["nodes"] == r.output.scans_processed > 50


def test_loop_closure_edges_are_consistent_with_the_optimised_graph(arena) -> None:
    """After optimisation every edge is nearly satisfied: chi2 per edge is small."""
    _, log = arena
    m = KartoMapper(KartoParams(**MATCHED), sensor_setup(log), 0)
    for f in log:
        m.process(f)
    m.front.correct_poses()
    g = m.front.graph.pose_graph()
    assert g.n_edges > g.n_poses - 1  # more than the chain: buffer, near-chain or loop links
    assert chi2(g, g.poses, Residual.LAGO) / g.n_edges < 3.0  # about one per residual dimension or less


def test_window_max_is_the_maximum_over_the_window() -> None:
    rng = np.random.default_rng(4)
    g = rng.integers(0, 101, (37, 53)).astype(np.uint8)
    for width in (1, 3, 15):
        m = window_max(g, width)
        for y in range(g.shape[0]):
            for x in range(g.shape[1]):
                assert m[y, x] == g[y:y + width, x:x + width].max()


def test_branch_and_bound_search_is_exact_near_the_best_response() -> None:
    room = _room() * 3
    grid = np.zeros((500, 500), np.uint8)
    fill_grid(grid, -3.0, -3.0, 0.05, room, smear_kernel(0.05, 0.03))
    local = np.ascontiguousarray(_scan_from(np.array([7.0, 3.0, 0.4]), room, 20))
    angles = np.linspace(-0.349, 0.349, 21)
    args = (-3.0, -3.0, 0.05, local, 8.2, 2.1, 0.5, 40, 2, angles)
    full = correlate(grid, *args, False, 0.09, 0.12, 0.5, 0.9)
    pruned = correlate_pruned(grid, window_max(grid, 15), 8, *args, 0.1)
    near = full >= full.max() - 0.1
    assert full.max() > 0.5 and near.sum() >= 1
    np.testing.assert_array_equal(pruned[near], full[near])
    assert (pruned <= full + 1e-15).all()  # what it leaves out is reported as 0, never above the truth
    assert (pruned > 0).mean() < 0.1  # and it does leave most of the window out


def test_without_odometry_scans_are_matched_and_nodes_follow_the_matched_motion(arena) -> None:
    import dataclasses

    sim, log = arena
    blind = dataclasses.replace(log, odometry=None)
    r = run_mapper(blind, Stage("karto", KartoMapper, KartoParams()), 0)
    assert r.output.info["scans_without_odometry"] == len(log)
    # nodes only where the matched motion passed the travel thresholds, as with odometry
    with_odom = run_mapper(log, Stage("karto", KartoMapper, KartoParams(**MATCHED)), 0).output.info["nodes"]
    assert 0.7 * with_odom <= r.output.info["nodes"] <= 1.3 * with_odom
    e = ate(r.output.trajectory, sim.truth)
    assert e.matched == len(log) and e.translation_m.rmse <= 0.05


def test_scans_between_nodes_follow_odometry_or_the_match(arena) -> None:
    """open-karto's scheme: a scan between nodes is its node composed with the odometry since; with
    fill_in=match it is the buffer match, which on this ideal log agrees with that to a cell."""
    from smokenav.core.geometry import se2_between, se2_compose

    _, log = arena
    odom, _, _ = log.odometry_at_scans()
    for fill, tol in (("odometry", 1e-9), ("match", 0.011)):
        m = KartoMapper(KartoParams(range_threshold=12.0, fill_in=fill, **MATCHED), sensor_setup(log), 0)
        for f in log:
            m.process(f)
        t = m.finish().trajectory
        is_node = m.poses.key_mask()
        assert len(t) == len(log) == is_node.size and 50 < is_node.sum() < len(log) // 2
        last, checked = -1, 0
        for k in range(len(t)):
            if is_node[k]:
                last = k
            elif last >= 0:
                expect = se2_compose(t.poses[last], se2_between(odom[last], odom[k]))
                assert np.abs(t.poses[k, :2] - expect[:2]).max() <= tol
                checked += 1
        assert checked > len(t) // 2


@pytest.mark.parametrize("cls", [KartoMapper, LagoSlamMapper])
@pytest.mark.parametrize("evidence", [None, 0.0], ids=["defaults", "matched"])
def test_two_rooms_alike_are_not_folded_onto_each_other_with_perfect_odometry(cls, evidence) -> None:
    """gen-repeated-rooms-1 (identical rooms side by side, the route driven twice, a 180 deg / 512-beam
    laser, ideal odometry): a scan in one room matches the other room's chain one room-pitch off, and open_karto's
    response and variance checks accept it (ATE 0.44 m with the gate off, against odometry's 0). The loop gate
    refuses what neither the scan chain nor the odometry could have drifted by, with every node matched
    (match_evidence 0), where the gate alone holds the map. At the defaults the witness trusts these wheels: the
    nodes take them and no closure is sought while it does."""
    from dataclasses import replace

    from smokenav.algorithms.params import base_params
    from smokenav.datasets.sim.sensors import LASER_MODELS, RobotSensors

    sim = simulate_trial("gen-repeated-rooms-1", "twice", sensors=replace(RobotSensors(sonar=None),
                                                                          laser=LASER_MODELS["180-512"]))
    p = base_params(cls, None, cls.name)
    assert p.loop_gate_chi2 > 0.0, "the gate is on by default"
    if evidence is not None:
        p = replace(p, match_evidence=evidence)
    r = run_mapper(to_log(sim), Stage(cls.name, cls, p), 0)
    info = r.output.info
    if evidence is None:
        assert info["odometric_nodes"] >= 0.9 * info["nodes"] and info["closures_against_odometry"] == 0, info
    else:
        assert info["loops_refused"] >= 1
    assert ate(r.output.trajectory, sim.truth).translation_m.rmse <= 0.02


@pytest.mark.parametrize("option", [{"weak_axis_fusion": True, "ambiguity_fusion": False},
                                    {"ambiguity_fusion": True, "ambiguity_span": 0.5}], ids=["weak-axis", "ambiguity"])
def test_along_a_featureless_corridor_the_match_keeps_the_odometrys_position(option: dict[str, object]) -> None:
    """gen-corridor-2 (walls without features, URG-04LX, wheel noise at the catalogue's defaults): karto's
    correlative match drifts along the corridor (more of the scan laid on walls already mapped as it shifts
    back). With ``weak_axis_fusion`` the position along the scan's weak axis (its surface normals all point
    across the corridor) is the variance-weighted mean of the match's and the odometry's, and there the match
    has no information; the scans still fix heading and the cross-track position: far better than either the
    bare match or the odometry alone. ``ambiguity_fusion`` (on by default) finds the same axis from the match's
    response (flat along the corridor once the odometry penalty is divided out) instead of the scan's normals;
    "bare" is karto with both off."""
    from dataclasses import replace

    from smokenav.algorithms.odometry import OdometryMapper
    from smokenav.algorithms.params import base_params
    from smokenav.datasets.sim.sensors import LASER_MODELS, RobotSensors

    sim = simulate_trial("gen-corridor-2", "tour", ["odom-random"],
                         sensors=replace(RobotSensors(sonar=None), laser=LASER_MODELS["urg-240"]))
    log = to_log(sim)

    def err(cls, **kw) -> float:
        p = replace(base_params(cls, None, cls.name), **kw)
        return ate(run_mapper(log, Stage(cls.name, cls, p), 0).output.trajectory, sim.truth).translation_m.rmse

    odometry = err(OdometryMapper)
    default = err(KartoMapper, ambiguity_fusion=False, weak_axis_fusion=False)
    fallback = err(KartoMapper, **option)
    assert fallback < 0.25 * odometry and fallback < 0.25 * default, (fallback, odometry, default)


@pytest.mark.parametrize("between,ambiguity", [("both", True), ("none", True), ("ambiguity", False)])
def test_a_scan_between_nodes_is_fused_along_a_corridor_only_as_between_node_fusion_says(between: str,
                                                                                        ambiguity: bool) -> None:
    """A scan between nodes in a featureless corridor (the odometry 1 cm further along it than the match, which
    has no information there): with ``between_node_fusion`` both (the default) its position along the corridor
    is the odometry's, across it and in heading the match's; with none, or with ambiguity while only the
    surfaces' fusion is on, the pose is the raw match, bit for bit."""
    from dataclasses import replace

    from smokenav.algorithms.graphslam import GraphFrontEnd
    from smokenav.algorithms.karto import SpaBackend

    t = np.linspace(-8, 8, 3200)
    corridor = np.vstack([np.column_stack([t, np.full_like(t, -1.0)]), np.column_stack([t, np.full_like(t, 1.0)])])

    def seen(pose: np.ndarray) -> np.ndarray:
        s = _scan_from(pose, corridor, 5)
        return s[np.hypot(s[:, 0], s[:, 1]) < 4.0]

    settings = replace(GraphMapperParams().front_end(), between_node_fusion=between, ambiguity_fusion=ambiguity)
    assert settings.weak_axis_fusion
    fe = GraphFrontEnd(settings, SpaBackend(10))
    fe.add_scan(np.zeros(3), seen(np.zeros(3)), None)
    truth, odometric = np.array([0.1, 0.02, 0.0]), np.array([0.16, 0.0, 0.01])
    raw = fe.localize(odometric, seen(truth), False)
    pose = fe.localize(odometric, seen(truth), True)
    if between == "both":
        assert abs(pose[0] - odometric[0]) < 0.002 and abs(raw[0] - odometric[0]) > 0.005, (pose, raw)
        assert pose[1] == pytest.approx(raw[1], abs=0.001) and pose[2] == raw[2]
        assert fe.degenerate_scans == 1
    else:
        assert np.array_equal(pose, raw) and fe.degenerate_scans == 0
