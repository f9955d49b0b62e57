"""The mapper around :class:`~smokenav.algorithms.graphslam.GraphFrontEnd`: odometry gating, a pose for
every scan (nodes, and odometry fill-in between them), and the map rendered from the optimised nodes.

Parameter names and defaults are slam_karto's (open_karto's Mapper), in SI units; open_karto squares
three of them internally (distance and angle variance penalties, coarse loop variance), which appear
here already squared. Seven defaults differ, measured on the shared logs and generated worlds (README): beams
are used to 20 m (open_karto: 12 m), scans between nodes are matched against the node buffer for their pose
(``fill_in=match``) instead of composed from odometry, loop closures pass the loop gate (:mod:`.loopgate`),
the back end down-weights closures the rest of the graph contradicts (``dcs_phi``, Dynamic Covariance Scaling:
:mod:`.graph.spa`), and where the match's response cannot place the scan along an axis (a featureless
corridor's) the odometry does (``ambiguity_fusion``), as it does along the axis the scan's own surfaces
constrain least (``weak_axis_fusion``). And where a witness (gmapping's, :mod:`.pathwitness`) finds that no
match beats the odometry, the nodes take the odometry (``match_evidence``). The ``open-karto`` preset restores
all seven.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np
from numpy.typing import NDArray

from smokenav.core.errors import MapperError
from smokenav.core.geometry import Pose2D, se2_compose
from smokenav.core.log import Frame
from smokenav.core.trajectory import Trajectory2D

from . import kernels
from .api import MapperOutput, SensorSetup
from .beams import BeamProjector, Beams
from .evidence import EvidenceRule
from .graphslam import FrontEndSettings, GraphBackend, GraphFrontEnd
from .kernels import GridMap, UpdateModel
from .params import param, validate
from .pathwitness import PathWitness
from .poses import OdometryDelta, ScanPoses
from .scanmatch import Penalties, SearchSpace
from .tilemaps import TileBeams, tile_beams


@dataclass(frozen=True, slots=True)
class GraphMapperParams:
    minimum_travel_distance: float = param(0.2, "odometric travel since the last node that makes a scan a node", "m",
                                           minimum=0.0)
    minimum_travel_heading: float = param(0.174, "odometric rotation since the last node that makes a scan a node",
                                          "rad", minimum=0.0)
    scan_buffer_size: int = param(70, "nodes in the rolling buffer the sequential matcher matches against",
                                  minimum=1)
    scan_buffer_maximum_scan_distance: float = param(20.0, "largest distance between the buffer's first and last "
                                                     "node", "m", minimum=0.0)
    link_match_minimum_response_fine: float = param(0.8, "response a near chain must reach to be linked",
                                                    minimum=0.0, maximum=1.0)
    link_scan_maximum_distance: float = param(10.0, "reach of near-chain and buffer links", "m", minimum=0.0)
    loop_search_maximum_distance: float = param(4.0, "loop candidates lie this close to the node", "m", minimum=0.0)
    do_loop_closing: bool = param(True, "search for loop closures")
    loop_match_minimum_chain_size: int = param(10, "nodes a candidate chain needs", minimum=1)
    loop_match_maximum_variance_coarse: float = param(0.16, "largest positional variance of a coarse loop match",
                                                      "m^2", minimum=0.0)
    loop_match_minimum_response_coarse: float = param(0.8, "response a coarse loop match must exceed",
                                                      minimum=0.0, maximum=1.0)
    loop_match_minimum_response_fine: float = param(0.8, "response the fine loop match must reach",
                                                    minimum=0.0, maximum=1.0)
    correlation_search_space_dimension: float = param(0.3, "side of the sequential search window", "m",
                                                      minimum=0.0)
    correlation_search_space_resolution: float = param(0.01, "cell of the sequential correlation grid", "m",
                                                       minimum=1e-4)
    correlation_search_space_smear_deviation: float = param(0.03, "smear of the sequential correlation grid", "m",
                                                            minimum=0.0)
    loop_search_space_dimension: float = param(8.0, "side of the coarse loop search window", "m", minimum=0.0)
    loop_search_space_resolution: float = param(0.05, "cell of the loop correlation grid", "m", minimum=1e-4)
    loop_search_space_smear_deviation: float = param(0.03, "smear of the loop correlation grid", "m", minimum=0.0)
    distance_variance_penalty: float = param(0.09, "sigma^2 of the distance penalty of sequential matches",
                                             "m^2", minimum=1e-9)
    angle_variance_penalty: float = param(0.1218, "sigma^2 of the angle penalty of sequential matches", "rad^2",
                                          minimum=1e-9)
    fine_search_angle_offset: float = param(0.00349, "angular step of the fine search", "rad", minimum=1e-6)
    coarse_search_angle_offset: float = param(0.349, "half-width of the coarse angular search", "rad", minimum=0.0)
    coarse_angle_resolution: float = param(0.0349, "angular step of the coarse search", "rad", minimum=1e-6)
    minimum_angle_penalty: float = param(0.9, "floor of the angle penalty", minimum=0.0, maximum=1.0)
    minimum_distance_penalty: float = param(0.5, "floor of the distance penalty", minimum=0.0, maximum=1.0)
    use_scan_barycenter: bool = param(True, "measure distances between scan barycentres, not node positions")
    loop_gate_chi2: float = param(16.27, "refuse a loop closure whose correction is beyond this Mahalanobis^2 of "
                                  "what the scan chain and the odometry (its noise learned online) already say "
                                  "of the relative pose (chi^2 with 3 degrees of freedom: 16.27 is its 0.999 "
                                  "quantile; 0: off, as open_karto)", minimum=0.0)
    weak_axis_fusion: bool = param(True, "along the direction a scan's surfaces constrain least (a corridor's), "
                                   "take the variance-weighted mean of the match's and the odometry's position, "
                                   "the match's variance from its surface normals and the odometry's learned "
                                   "online")
    ambiguity_fusion: bool = param(True, "where the match's response leaves its position ambiguous (flat, a ridge "
                                   "along a corridor, or a second peak: its response-weighted covariance, Olson "
                                   "2009, spread along one axis), take the variance-weighted mean of the match's "
                                   "and the odometry's position along that axis, the odometry's variance learned "
                                   "online")
    ambiguity_span: float = param(0.5, "ambiguity_fusion: the response counts as ambiguous along an axis where the "
                                  "positions along it scoring within 0.01 of the best spread as widely as a "
                                  "uniform spread over this fraction of the search window (1: all of it, a "
                                  "featureless corridor; 0.5 also half of it, or two equal peaks 15 cm apart)",
                                  minimum=0.0, maximum=1.0)
    ambiguity_surface_points: float = param(0.0, "ambiguity_fusion: and only where the scan's own surfaces leave that "
                                            "axis as open, with at most this many points seen head-on along it "
                                            "(the information of its surface normals along the axis, Censi 2007); "
                                            "0: no such check (the default: a corridor's end wall that the scan sees "
                                            "but the map does not have yet fails it, and the drift comes back)",
                                            "points", minimum=0.0)
    ignore_unseen: bool = param(False, "points of a scan that no scan it is matched against observed (beyond their "
                                "range, in their no-return gaps, outside their field of view) do not vote in the "
                                "match: they would pull it towards wherever they land on mapped surfaces, and in "
                                "a featureless corridor always backwards")
    surface_incidence: float = param(0.0, "reference scans are their surfaces, not bare hits: adjacent hits of one "
                                     "surface seen down to this incidence (the adaptive breakpoint distance of "
                                     "Borges & Aldon 2004) are joined, so a wall seen at a grazing angle is as "
                                     "continuous in the correlation grid as one seen head-on (0: bare hits, as "
                                     "open_karto)", "rad", minimum=0.0, maximum=1.5)
    dcs_phi: float = param(7.81, "Dynamic Covariance Scaling of loop closures and near-chain links in the back end "
                           "(Agarwal et al. 2013): a closure of chi^2 above this has its information scaled by "
                           "(2 phi / (phi + chi^2))^2 (0: off, as open_karto)", minimum=0.0)
    match_evidence: float = param(
        1.0, "how much better than the odometry a match must keep proving (gmapping's matchEvidence: a map of the "
        "odometry's own recent scans, judged on gmapping's schedule of 1 m or 0.5 rad, averaged over about the last "
        "10 judgements and over the whole run); where both are below this, the scan cannot tell the odometry from "
        "right: a node takes the odometric pose, the scans between nodes the odometry's, and no closure is added "
        "(trusted_closure_chi2); at the first judgement the graph takes the "
        "odometry's path. 0: every node is matched (open_karto)", minimum=0.0)
    trusted_closure_chi2: float = param(
        0.0, "match_evidence: while the odometry is trusted, a near-chain link or loop closure is added only if its "
        "pose lies beyond this Mahalanobis^2 of the node's odometric pose under the match's own covariance; 0 (the "
        "default): none is added, and none is searched for. With perfect wheels every closure that passed 16.27 "
        "(chi^2 with 3 degrees of freedom at 0.999, the loop gate's quantile) was false: README", minimum=0.0)
    between_node_fusion: Literal["both", "ambiguity", "none"] = param(
        "both", "which of the weak-axis fusions act on the scans between nodes, whose poses are matched against the "
        "node buffer (fill_in=match): both (weak_axis_fusion and ambiguity_fusion, as at nodes), ambiguity "
        "(ambiguity_fusion alone: only where the match's response cannot tell the positions apart), none")
    range_threshold: float = param(20.0, "beams longer than this are not used (open_karto's RangeThreshold, 12 m "
                                   "there)", "m", minimum=0.0)
    min_points: int = param(10, "scans with fewer usable points are not made nodes", minimum=1)
    fill_in: Literal["odometry", "match"] = param(
        "match", "poses of scans between nodes: the last node composed with odometry (as the open_karto "
        "anchor is scored), or each scan matched against the node buffer and kept relative to the last node")
    resolution: float = param(0.05, "cell size of the rendered map", "m", minimum=0.005, maximum=1.0)
    update_factor_free: float = param(0.4, "rendered map: occupancy a free observation moves a cell to",
                                      minimum=0.01, maximum=0.5)
    update_factor_occupied: float = param(0.9, "rendered map: occupancy an obstacle observation moves a cell to",
                                          minimum=0.5, maximum=0.99)

    def front_end(self) -> FrontEndSettings:
        return FrontEndSettings(
            self.minimum_travel_distance, self.minimum_travel_heading, self.scan_buffer_size,
            self.scan_buffer_maximum_scan_distance, self.link_match_minimum_response_fine,
            self.link_scan_maximum_distance, self.loop_search_maximum_distance, self.do_loop_closing,
            self.loop_match_minimum_chain_size, self.loop_match_maximum_variance_coarse,
            self.loop_match_minimum_response_coarse, self.loop_match_minimum_response_fine,
            self.use_scan_barycenter,
            SearchSpace(self.correlation_search_space_dimension, self.correlation_search_space_resolution,
                        self.correlation_search_space_smear_deviation),
            SearchSpace(self.loop_search_space_dimension, self.loop_search_space_resolution,
                        self.loop_search_space_smear_deviation),
            Penalties(self.distance_variance_penalty, self.angle_variance_penalty, self.minimum_distance_penalty,
                      self.minimum_angle_penalty, self.coarse_search_angle_offset, self.coarse_angle_resolution,
                      self.fine_search_angle_offset), self.loop_gate_chi2, self.weak_axis_fusion,
            self.ignore_unseen, self.surface_incidence, self.ambiguity_fusion, self.ambiguity_span,
            self.ambiguity_surface_points, self.trusted_closure_chi2, self.between_node_fusion)


class GraphMapper:
    """Base of the graph mappers; subclasses name themselves and choose the back end."""

    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    Params: ClassVar[type] = GraphMapperParams
    warmup = staticmethod(kernels.warmup)

    def __init__(self, params: Any, sensor: SensorSetup, seed: int = 0) -> None:
        validate(params, self.name)
        self.p = params
        self.sensor = sensor
        self.front = GraphFrontEnd(params.front_end(), self.make_backend(params),
                                   (sensor.laser_mount.x, sensor.laser_mount.y))
        self.beams = BeamProjector(sensor.laser_mount, 0.0, params.range_threshold, 0.0)
        self.odom = OdometryDelta()
        self.poses = ScanPoses()
        self.scans: list[Beams] = []
        self.since = Pose2D()  # odometric motion since the last node
        self.estimate = Pose2D()
        self.online: list[tuple[int, float, float, float]] = []
        self.without_odometry = 0
        self.since_known = True  # every frame since the last node had odometry
        self.backend_runs: list[tuple[int, int, float]] = []  # scan index, nodes, CPU s of each back-end run
        # match_evidence: the odometry's own pose and the test's maps (PathWitness, the rule's memory, warm-up and
        # window gmapping's); the graph keeps no map of its own, so the witness's "map" is only its start pose
        self.witness: PathWitness[Pose2D] | None = (
            PathWitness(EvidenceRule(params.match_evidence), sensor.laser_mount, lambda pose: pose,
                        lambda start, b, pose: None) if params.match_evidence > 0.0 else None)
        self._witness_ranges = (min(params.range_threshold, sensor.geometry.range_max), sensor.geometry.range_max)
        self.trusted = False
        self._witnessed: list[int] = []  # the ScanPoses entries whose witness pose was kept (witness.key())

    def make_backend(self, params: Any) -> GraphBackend:
        raise NotImplementedError

    def process(self, frame: Frame) -> Pose2D:
        delta, _ = self.odom.step(frame.odometry)
        blind = frame.odometry is None
        witness = self.witness
        if witness is not None:
            witness.move(frame.odometry)
        if blind:
            self.without_odometry += 1
            self.since_known = False
            self.trusted = False  # no odometry to trust until the witness judges it again
        self.since = self.since.compose(delta)
        self.estimate = self.estimate.compose(delta)
        last = len(self.scans) - 1
        still = not blind and not self._moved(self.since)
        if last >= 0 and still and (self.p.fill_in == "odometry" or self.trusted):
            return self._offset(frame.stamp_ns, last)
        b = self.beams.project(frame.scan, frame.beam_confidence)
        if b.hits.shape[0] < self.p.min_points:
            return self._offset(frame.stamp_ns, last)
        if last < 0:
            guess = np.zeros(3)
        else:
            node = Pose2D.from_array(self.front.graph.poses[last])
            guess = (self.estimate if blind else node.compose(self.since)).as_array()
            if blind or still:
                # between nodes (or without odometry, to learn whether it moved): match against the buffer
                est = Pose2D.from_array(self.front.localize(guess, b.hits, not blind))
                rel = node.between(est)
                if not (blind and self._moved(rel)):
                    self._keep(stamp_ns=frame.stamp_ns, key=last, offset=rel)
                    self.estimate = est
                    self._record(frame.stamp_ns)
                    return est
                guess = est.as_array()
        odometry = self.since.as_array() if self.since_known and last >= 0 else None
        tb = None
        if witness is not None:
            if last < 0:
                witness.start(Pose2D.from_array(guess))
            elif witness.due:
                tb = tile_beams(frame, *self._witness_ranges, False, 0)
                self._judge(witness, tb, odometry is not None)
                if self.trusted:  # from the last node as it now is (the witness's, if it was just adopted)
                    guess = se2_compose(self.front.graph.poses[last], self.since.as_array())
        runs = len(self.front.backend_runs)
        pose = self.front.add_scan(guess, b.hits, odometry, self.trusted)
        for nodes, ns in self.front.backend_runs[runs:]:  # the back end ran for this scan
            self.backend_runs.append((len(self.online), nodes, ns * 1e-9))
        self.scans.append(b)
        self._keep(frame.stamp_ns, len(self.scans) - 1)
        if witness is not None:
            witness.integrate(b, tb)
        self.since = Pose2D()
        self.since_known = True
        self.estimate = Pose2D.from_array(pose)
        self._record(frame.stamp_ns)
        return self.estimate

    def _moved(self, d: Pose2D) -> bool:
        return (math.hypot(d.x, d.y) >= self.p.minimum_travel_distance
                or abs(d.theta) >= self.p.minimum_travel_heading)

    def _offset(self, stamp_ns: int, last: int) -> Pose2D:
        self._keep(stamp_ns, last, self.since)
        self._record(stamp_ns)
        return self.estimate

    def _keep(self, stamp_ns: int, key: int, offset: Pose2D | None = None) -> None:
        """Record a scan's pose (a node's key, or an offset from node ``key``), and the witness's pose there
        while the witness keeps its path."""
        if offset is None:
            self.poses.key(stamp_ns, key)
        else:
            self.poses.offset(stamp_ns, key, offset)
        w = self.witness
        if w is not None and key >= 0 and w.whole is not None:
            w.key()
            self._witnessed.append(len(self.poses) - 1)

    def _judge(self, witness: PathWitness[Pose2D], tb: TileBeams, known: bool) -> None:
        """At a node due for the witness, before its scan is added: whether the odometry is trusted from here
        (only with the odometry since the last node ``known``); at the first judgement, trusted, the graph and
        every scan so far take the witness's path."""
        trusted = witness.judge(tb) and known
        if trusted and witness.evidence.first_judgement:
            _, path = witness.adopt()
            self._adopt(path)
        self.trusted = trusted

    def _adopt(self, path: NDArray[np.float64]) -> None:
        """The witness's pose at every scan kept since the first node (``path``, in :attr:`_witnessed` order):
        the nodes take theirs (:meth:`GraphFrontEnd.adopt`), and the scans between nodes their offsets there."""
        keys, is_key = self.poses.keys(), self.poses.key_mask()
        rows = np.asarray(self._witnessed, dtype=np.int64)
        nodes = np.full((len(self.front.graph), 3), np.nan)
        nodes[keys[rows[is_key[rows]]]] = path[is_key[rows]]
        if np.isnan(nodes).any():
            raise MapperError(f"{self.name}: the witness's path misses {int(np.isnan(nodes[:, 0]).sum())} nodes")
        self.front.adopt(nodes)
        for r, p in zip(rows[~is_key[rows]], path[~is_key[rows]]):
            self.poses.set_offset(int(r), Pose2D.from_array(nodes[keys[r]]).between(Pose2D.from_array(p)))
        self.estimate = Pose2D.from_array(nodes[-1])
        self._witnessed = []

    def _record(self, stamp_ns: int) -> None:
        e = self.estimate
        self.online.append((stamp_ns, e.x, e.y, e.theta))

    def state(self) -> dict[str, Any]:
        """The node poses and the current estimate (for plots)."""
        return {"pose": self.estimate, "nodes": self.front.graph.poses.copy()}

    def finish(self) -> MapperOutput:
        g = self.front.graph
        if len(g) == 0:
            raise MapperError(f"{self.name}: no scan had {self.p.min_points} or more usable points; no node was made")
        grid = GridMap(self.p.resolution, (float(g.poses[0, 0]), float(g.poses[0, 1])), probability_layer=False)
        model = UpdateModel(self.p.update_factor_free, self.p.update_factor_occupied)
        for k, b in enumerate(self.scans):
            sensor_xy, ends, hit = b.in_map(Pose2D.from_array(g.poses[k]))
            grid.integrate(sensor_xy, ends, hit, model, b.weights())
        on = np.asarray(self.online, dtype=np.float64).reshape(-1, 4)
        online = Trajectory2D(on[:, 0].astype(np.int64), on[:, 1:], "map")
        info = {"nodes": len(g), "edges": len(g.edge_i), "loops_closed": self.front.loops_closed,
                "loop_attempts": self.front.loop_attempts, "loops_refused": self.front.gate.refused,
                "near_links": self.front.near_links, "degenerate_scans": self.front.degenerate_scans,
                "optimizations": self.front.optimizations, "backend": self.front.backend.name,
                "scans_without_odometry": self.without_odometry,
                # measured here, inside process() (whose CPU the runner measures), for the growth figures
                "backend_cpu_s": sum(r[2] for r in self.backend_runs),
                "backend_runs": [list(r) for r in self.backend_runs]}
        if self.witness is not None:  # the matches' evidence over the odometry at the end
            info.update(self.witness.summary())
            info["odometric_nodes"] = self.front.trusted_scans
            info["closures_against_odometry"] = self.front.trusted_closures
        noise = self.front.gate.noise()
        if noise is not None:  # what the front end learned of the odometry (loop gate, weak-axis fusion)
            info["odometry_noise"] = noise.summary()
        return MapperOutput(grid.to_occupancy(), self.poses.trajectory(g.poses), len(g), info,
                            {"online": online})
