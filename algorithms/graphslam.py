"""Graph-based SLAM front end shared by the Karto-style and LAGO-style mappers.

Follows open_karto (Konolige et al., "Efficient Sparse Pose Adjustment for 2D Mapping", IROS 2010;
the front end of SRI's Karto): a scan becomes a node when odometry says the robot travelled at least
``minimum_travel_distance`` or turned ``minimum_travel_heading`` since the last node. Each node is
matched (:mod:`.scanmatch`) against a rolling buffer of recent nodes and linked to the previous node
and to the closest node of the buffer; it is also matched against every *near chain* (consecutive
nodes within ``link_scan_maximum_distance`` that are not part of its own chain) and linked to the ones
that respond well; its pose is the information-weighted mean of those matches. Loop closure takes
chains of at least ``loop_match_minimum_chain_size`` nodes near the pose but not near it along the
graph, matches coarsely over ``loop_search_space_dimension``, confirms with the fine matcher, adds
the edge and calls the back end. Edges carry the inverse of the matcher's covariance, rotated into
the frame of the edge's first node.

The back end is pluggable (:class:`GraphBackend`): the comparison of Karto and LagoSLAM differs only
there. Node poses are base_link poses; the matcher rotates scans about base_link.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from smokenav.core.geometry import se2_compose

from .graph.model import PoseGraph, Residual
from .degeneracy import PRIOR_VAR_T, along_axis, degeneracy, fusion_weight, weak_axis_variance
from .kernels.coverage import seen_points
from .kernels.surfaces import join_surfaces
from .loopgate import LoopGate, motion_units
from .scanmatch import CorrelativeMatcher, Match, Penalties, PreparedGrid, SearchSpace, facing_points_many


@dataclass(frozen=True, slots=True)
class FrontEndSettings:
    """open_karto's Mapper parameters (slam_karto's names), SI units; variances in m² and rad²."""

    minimum_travel_distance: float
    minimum_travel_heading: float
    scan_buffer_size: int
    scan_buffer_maximum_scan_distance: float
    link_match_minimum_response_fine: float
    link_scan_maximum_distance: float
    loop_search_maximum_distance: float
    do_loop_closing: bool
    loop_match_minimum_chain_size: int
    loop_match_maximum_variance_coarse: float
    loop_match_minimum_response_coarse: float
    loop_match_minimum_response_fine: float
    use_scan_barycenter: bool
    sequential: SearchSpace
    loop: SearchSpace
    penalties: Penalties
    loop_gate_chi2: float = 0.0  # refuse closures beyond this Mahalanobis^2 from the chain's and odometry's witness (0: off)
    weak_axis_fusion: bool = False  # fuse the match with the odometry along the scan's weak axis by their variances
    ignore_unseen: bool = False  # points of a scan that no reference scan observed do not vote in its match
    surface_incidence: float = 0.0  # rad: reference hits are joined into surfaces seen down to this incidence (0: off)
    ambiguity_fusion: bool = True  # fuse the match with the odometry along its response's widest axis by their variances
    ambiguity_span: float = 0.5  # ambiguous: plausible positions spread as a uniform spread over this fraction of the window
    ambiguity_surface_points: float = 0.0  # and the scan's surfaces see at most this many points head-on along the axis (0: any)
    trusted_closure_chi2: float = 0.0  # odometry trusted: no closure within this Mahalanobis^2 of it (0: none at all)
    between_node_fusion: Literal["both", "ambiguity", "none"] = "both"  # which weak-axis fusions act between nodes




class GraphBackend(Protocol):
    """Optimises the node poses of a pose graph (vertex 0 fixed)."""

    name: str

    def solve(self, graph: PoseGraph) -> NDArray[np.float64]: ...


def _rotate_cov(cov: NDArray[np.float64], theta: float) -> NDArray[np.float64]:
    """Covariance of a map-frame pose, expressed in a frame rotated by ``theta``."""
    c, s = math.cos(theta), math.sin(theta)
    j = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    return j @ cov @ j.T


def _between(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    c, s = math.cos(a[2]), math.sin(a[2])
    dx, dy = b[0] - a[0], b[1] - a[1]
    return np.array([c * dx + s * dy, -s * dx + c * dy, math.remainder(b[2] - a[2], 2.0 * math.pi)])


@dataclass(frozen=True, slots=True, eq=False)
class ScanView:
    """A scan's hits seen from its sensor: bearings (sorted, base-frame orientation) and ranges, and the largest
    bearing step that is still one beam (1.5 of its median step; wider is a gap without returns)."""

    bearings: NDArray[np.float64]
    ranges: NDArray[np.float64]
    max_gap: float

    @staticmethod
    def of(local: NDArray[np.float64], origin: NDArray[np.float64]) -> ScanView:
        q = np.asarray(local, dtype=np.float64).reshape(-1, 2) - origin
        b = np.arctan2(q[:, 1], q[:, 0])
        order = np.argsort(b, kind="stable")
        b = np.ascontiguousarray(b[order])
        steps = np.diff(b)
        steps = steps[steps > 1e-9]
        gap = 1.5 * float(np.median(steps)) if steps.size else 0.0
        return ScanView(b, np.ascontiguousarray(np.hypot(q[order, 0], q[order, 1])), gap)


class ScanGraph:
    """Nodes (pose, base-frame scan points) and edges (relative pose, information)."""

    def __init__(self, surface_incidence: float = 0.0, surface_noise: float = 0.0, surface_spacing: float = 0.0
                 ) -> None:
        self.surface = (surface_incidence, surface_noise, surface_spacing)  # :mod:`.kernels.surfaces`; 0: off
        self.poses = np.zeros((0, 3))
        self.local: list[NDArray[np.float64]] = []
        self.refs: list[NDArray[np.float64]] = []  # the points each scan contributes to correlation grids
        self.bary: list[NDArray[np.float64]] = []  # barycentre of each scan, base frame
        self.views: list[ScanView] = []  # what each scan observed, for :mod:`.kernels.coverage`
        self.sensor_origin = np.zeros(2)  # the laser's position in the base frame
        self.adj: list[list[int]] = []
        self.edge_i: list[int] = []
        self.edge_j: list[int] = []
        self.edge_z: list[NDArray[np.float64]] = []
        self.edge_info: list[NDArray[np.float64]] = []
        self.edge_robust: list[bool] = []  # closures (loop and near-chain links) a robust back end may down-weight
        self._edge_set: set[tuple[int, int]] = set()
        self._world: dict[int, NDArray[np.float64]] = {}
        self._ref = np.zeros((0, 2))

    def __len__(self) -> int:
        return self.poses.shape[0]

    def add_node(self, pose: NDArray[np.float64], local: NDArray[np.float64]) -> int:
        self.poses = np.vstack((self.poses, np.asarray(pose, dtype=np.float64)[None, :]))
        self.local.append(np.ascontiguousarray(local, dtype=np.float64))
        self.bary.append(local.mean(axis=0) if local.shape[0] else np.zeros(2))
        view = ScanView.of(local, self.sensor_origin)
        self.views.append(view)
        incidence, noise, spacing = self.surface
        self.refs.append(self.local[-1] if incidence <= 0.0 else join_surfaces(
            self.local[-1], float(self.sensor_origin[0]), float(self.sensor_origin[1]), view.max_gap, incidence,
            noise, spacing))
        self.adj.append([])
        self._ref = np.vstack((self._ref, self._ref_of(len(self) - 1)[None, :]))
        return len(self) - 1

    def set_pose(self, k: int, pose: NDArray[np.float64]) -> None:
        self.poses[k] = pose
        self._world.pop(k, None)
        self._ref[k] = self._ref_of(k)

    def set_poses(self, poses: NDArray[np.float64]) -> None:
        self.poses = np.asarray(poses, dtype=np.float64).copy()
        self._world.clear()
        self._ref = np.array([self._ref_of(k) for k in range(len(self))]).reshape(-1, 2)

    def _ref_of(self, k: int) -> NDArray[np.float64]:
        p = self.poses[k]
        b = self.bary[k]
        c, s = math.cos(p[2]), math.sin(p[2])
        return np.array([p[0] + c * b[0] - s * b[1], p[1] + s * b[0] + c * b[1]])

    def reference(self, use_barycenter: bool) -> NDArray[np.float64]:
        """(N, 2) reference positions: scan barycentres (open_karto's default) or node positions."""
        return self._ref if use_barycenter else self.poses[:, :2]

    def world(self, k: int, bare: bool = False) -> NDArray[np.float64]:
        """Node ``k``'s reference points in the map frame: its surfaces (:attr:`refs`) or its bare hits."""
        loc = self.local[k] if bare else self.refs[k]
        if bare and loc is not self.refs[k]:
            return self._to_map(k, loc)
        w = self._world.get(k)
        if w is None:
            w = self._world[k] = self._to_map(k, loc)
        return w

    def _to_map(self, k: int, loc: NDArray[np.float64]) -> NDArray[np.float64]:
        p = self.poses[k]
        c, s = math.cos(p[2]), math.sin(p[2])
        w = np.empty_like(loc)
        w[:, 0] = p[0] + c * loc[:, 0] - s * loc[:, 1]
        w[:, 1] = p[1] + s * loc[:, 0] + c * loc[:, 1]
        return w

    def add_edge(self, i: int, j: int, z: NDArray[np.float64], info: NDArray[np.float64], robust: bool = False
                 ) -> bool:
        if i == j or (i, j) in self._edge_set:
            return False
        self._edge_set.add((i, j))
        self.edge_i.append(i)
        self.edge_j.append(j)
        self.edge_z.append(z)
        self.edge_info.append(info)
        self.edge_robust.append(robust)
        self.adj[i].append(j)
        self.adj[j].append(i)
        return True

    def pose_graph(self) -> PoseGraph:
        n = len(self)
        return PoseGraph(np.arange(n, dtype=np.int64), self.poses.copy(), np.asarray(self.edge_i, dtype=np.int64),
                         np.asarray(self.edge_j, dtype=np.int64), np.asarray(self.edge_z).reshape(-1, 3),
                         np.asarray(self.edge_info).reshape(-1, 3, 3), 0, "g2o", Residual.LAGO,
                         np.asarray(self.edge_robust, dtype=bool))


class GraphFrontEnd:
    """open_karto's Mapper::Process for one laser, with a pluggable back end."""

    def __init__(self, settings: FrontEndSettings, backend: GraphBackend,
                 sensor_origin: tuple[float, float] = (0.0, 0.0)) -> None:
        self.s = settings
        self.backend = backend
        self.graph = ScanGraph(settings.surface_incidence, settings.sequential.smear_deviation,
                               max(0.5 * settings.sequential.smear_deviation, settings.sequential.resolution))
        self.graph.sensor_origin = np.asarray(sensor_origin, dtype=np.float64)
        self.seq = CorrelativeMatcher(settings.sequential, settings.penalties)
        self.loop = CorrelativeMatcher(settings.loop, settings.penalties)
        self.running: list[int] = []
        self.loops_closed = 0
        self.loop_attempts = 0
        self.gate = LoopGate(settings.loop_gate_chi2)
        self.near_links = 0
        self.optimizations = 0
        self.backend_runs: list[tuple[int, int]] = []  # per back-end run: nodes, CPU ns (graph build, solve, update)
        self.degenerate_scans = 0  # scans whose position along their weak axis was the odometry's
        self._trusted = False  # the node being added takes the odometry (add_scan's ``trusted``)
        self.trusted_scans = 0  # nodes that took the odometric pose
        self.trusted_closures = 0  # closures added while the odometry was trusted, contradicting it
        self._fill: PreparedGrid | None = None
        self._fill_key: tuple[int, int] | None = None

    # --- matching helpers -------------------------------------------------------------------
    def _refs(self, nodes: list[int], view: NDArray[np.float64], bare: bool = False) -> NDArray[np.float64]:
        if not nodes:
            return np.zeros((0, 2))
        parts = [self.graph.world(k, bare) for k in nodes]
        return facing_points_many(parts, view)

    def _match(self, matcher: CorrelativeMatcher, local: NDArray[np.float64], guess: NDArray[np.float64],
               nodes: list[int], penalize: bool, refine: bool, loop: bool = False) -> Match:
        # a loop candidate's guess may be metres off: what its chain saw is judged only near the pose
        # and its thresholds are open_karto's, set on bare hits: it matches against them
        seen = None if loop else self._seen(local, guess, nodes)
        spread = penalize and self.s.ambiguity_fusion
        if seen is None:
            return matcher.match(local, guess, self._refs(nodes, guess[:2], loop), penalize, refine, spread=spread)
        return matcher.match(local[seen], guess, self._refs(nodes, guess[:2]), penalize, refine,
                             total_points=local.shape[0], spread=spread)

    def _seen(self, local: NDArray[np.float64], guess: NDArray[np.float64], nodes: list[int]
              ) -> NDArray[np.bool_] | None:
        """Which of the points ``local`` (base frame) at ``guess`` the scans of ``nodes`` observed
        (:mod:`.kernels.coverage`); None where every point votes (``ignore_unseen`` off)."""
        if not self.s.ignore_unseen or not nodes or local.shape[0] == 0:
            return None
        g = self.graph
        views = [g.views[k] for k in nodes]
        starts = np.zeros(len(views) + 1, dtype=np.int64)
        np.cumsum([v.bearings.shape[0] for v in views], out=starts[1:])
        poses = g.poses[nodes]
        c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        o = g.sensor_origin
        sensors = np.column_stack((poses[:, 0] + c * o[0] - s * o[1], poses[:, 1] + s * o[0] + c * o[1], poses[:, 2]))
        cg, sg = math.cos(guess[2]), math.sin(guess[2])
        world = np.column_stack((guess[0] + cg * local[:, 0] - sg * local[:, 1],
                                 guess[1] + sg * local[:, 0] + cg * local[:, 1]))
        depth = 0.5 * self.s.sequential.dimension + 2.0 * self.s.sequential.smear_deviation
        return seen_points(world, sensors, np.concatenate([v.bearings for v in views]),
                           np.concatenate([v.ranges for v in views]), starts,
                           np.array([v.max_gap for v in views]), depth)

    def _link(self, i: int, j: int, mean: NDArray[np.float64], cov: NDArray[np.float64], robust: bool = False
              ) -> None:
        pi = self.graph.poses[i]
        z = _between(pi, mean)
        rel = _rotate_cov(cov, float(pi[2]))
        rel = 0.5 * (rel + rel.T)
        try:
            info = np.linalg.inv(rel)
        except np.linalg.LinAlgError:
            info = np.linalg.pinv(rel)
        self.graph.add_edge(i, j, z, 0.5 * (info + info.T), robust)

    def _closest(self, chain: list[int], k: int) -> int:
        ref = self.graph.reference(self.s.use_scan_barycenter)
        d = ((ref[chain] - ref[k]) ** 2).sum(axis=1)
        return chain[int(np.argmin(d))]

    def _link_chain(self, chain: list[int], k: int, mean: NDArray[np.float64], cov: NDArray[np.float64],
                    robust: bool = False) -> None:
        c = self._closest(chain, k)
        ref = self.graph.reference(self.s.use_scan_barycenter)
        if ((ref[c] - ref[k]) ** 2).sum() < self.s.link_scan_maximum_distance ** 2 + 1e-9:
            self._link(c, k, mean, cov, robust)

    def _dist2(self, k: int) -> NDArray[np.float64]:
        """Squared distance of every node's reference position to node ``k``'s."""
        ref = self.graph.reference(self.s.use_scan_barycenter)
        return ((ref - ref[k]) ** 2).sum(axis=1)

    def _near_linked(self, k: int, d2: NDArray[np.float64], distance: float) -> set[int]:
        """Nodes reachable from ``k`` along edges without leaving ``distance`` of it (open_karto's BFS)."""
        inside = d2 <= distance * distance - 1e-9
        adj = self.graph.adj
        seen = {k}
        out: set[int] = set()
        todo = [k]
        while todo:
            v = todo.pop()
            if not inside[v]:
                continue
            out.add(v)
            for u in adj[v]:
                if u not in seen:
                    seen.add(u)
                    todo.append(u)
        return out

    def _near_chains(self, k: int) -> list[list[int]]:
        d2 = self._dist2(k)
        inside = d2 < self.s.link_scan_maximum_distance ** 2 + 1e-9
        processed: set[int] = set()
        chains = []
        n = len(self.graph)
        for v in sorted(self._near_linked(k, d2, self.s.link_scan_maximum_distance)):
            if v == k or v in processed:
                continue
            processed.add(v)
            lo = v
            while lo - 1 >= 0 and inside[lo - 1]:
                lo -= 1
            hi = v
            while hi + 1 < n and inside[hi + 1]:
                hi += 1
            processed.update(range(lo, hi + 1))
            if lo <= k <= hi:
                continue  # the chain that holds the new node
            chains.append(list(range(lo, hi + 1)))
        return chains

    # --- the pipeline -------------------------------------------------------------------------
    def add_scan(self, guess: NDArray[np.float64], local: NDArray[np.float64],
                 odometry: NDArray[np.float64] | None = None, trusted: bool = False) -> NDArray[np.float64]:
        """Match, add and link one node (loop closure included); returns its pose. ``odometry`` is the
        odometric increment since the last node (None: not known), the loop gate's second witness. ``trusted``
        (with ``odometry``): the odometry is trusted (a witness's judgement, :mod:`.evidence`), so the node takes
        the odometric pose, linked to the last by the odometry under the match's covariance, and closures are
        added only where they contradict it (:meth:`_contradicts`)."""
        g = self.graph
        if len(g) == 0:
            k = g.add_node(guess, local)
            self.running.append(k)
            return g.poses[k].copy()
        m = self._match(self.seq, local, guess, self.running, True, True)
        prev = g.poses[len(g) - 1]
        geometry = self._geometry(local)
        # the gate learns the odometry's noise from the raw match: fused, it would learn its own prediction back
        self.gate.add(_between(prev, m.pose), _rotate_cov(m.covariance, float(prev[2])), odometry, geometry)
        self._trusted = trusted and odometry is not None
        weak = None
        if self._trusted:
            assert odometry is not None
            m = Match(se2_compose(prev, odometry), m.covariance, m.response)
            self.trusted_scans += 1
        elif odometry is not None and (self.s.weak_axis_fusion or self.s.ambiguity_fusion):
            odometric = self._odometric(prev, odometry)
            weak = self._weak_axis(geometry, m, odometric, odometry, local)
            if weak is not None:
                m = _odometry_along(m, odometric, *weak)
        k = g.add_node(m.pose, local)
        self._link(k - 1, k, m.pose, m.covariance)
        means, covs = [m.pose], [m.covariance]
        self._link_chain(self.running, k, m.pose, m.covariance)
        # trusted, with no closure to be added against the odometry: nothing to match for one
        closing = not (self._trusted and self.s.trusted_closure_chi2 <= 0.0)
        for chain in self._near_chains(k) if closing else ():
            if len(chain) < self.s.loop_match_minimum_chain_size:
                continue
            nm = self._match(self.seq, local, g.poses[k], chain, False, True)
            if weak is not None:
                nm = _odometry_along(nm, g.poses[k], *weak)
            if nm.response > self.s.link_match_minimum_response_fine - 1e-9 and self._contradicts(k, nm):
                means.append(nm.pose)
                covs.append(nm.covariance)
                self._link_chain(chain, k, nm.pose, nm.covariance, True)
                self.near_links += 1
        if len(means) > 1:
            g.set_pose(k, _weighted_mean(means, covs))
        self._add_running(k)
        if self.s.do_loop_closing and closing:
            self._try_close_loop(k)
        return g.poses[k].copy()

    def localize(self, guess: NDArray[np.float64], local: NDArray[np.float64], odometric: bool = False
                 ) -> NDArray[np.float64]:
        """Pose of a scan that is not made a node: the sequential match against the buffer, nothing added.

        The correlation grid is built once per node (over the last node's reach, reference points facing
        the last node) and reused for every scan until the next node or optimisation.
        """
        g = self.graph
        if not self.running or len(g) == 0:
            return np.asarray(guess, dtype=np.float64)
        key = (len(g), self.optimizations)
        if self._fill_key != key:
            last = len(g) - 1
            self._fill = self.seq.prepare(g.local[last], g.poses[last], self._refs(self.running, g.poses[last, :2]))
            self._fill_key = key
        assert self._fill is not None
        seen = self._seen(local, guess, self.running)
        mode = self.s.between_node_fusion
        spread = odometric and self.s.ambiguity_fusion and mode != "none"  # the response's profile: only if fused
        if seen is None:
            m = self.seq.match(local, guess, None, True, True, prepared=self._fill, spread=spread)
        else:
            m = self.seq.match(local[seen], guess, None, True, True, prepared=self._fill,
                               total_points=local.shape[0], spread=spread)
        if odometric and mode != "none" and (self.s.weak_axis_fusion or self.s.ambiguity_fusion):
            last = g.poses[len(g) - 1]
            inc = _between(last, guess)  # ``guess``: the odometry's
            odometry_pose = self._odometric(last, inc)
            weak = self._weak_axis(self._geometry(local) if mode == "both" else None, m, odometry_pose, inc, local)
            if weak is not None:
                m = _odometry_along(m, odometry_pose, *weak)
        return m.pose

    def _geometry(self, local: NDArray[np.float64]) -> tuple[NDArray[np.float64], float] | None:
        """The scan's weak axis (base frame, :mod:`.degeneracy`) and the match's variance along it from the
        scan's surfaces (floored by what the matcher resolves: its cell and its smear); None where the fusion
        is off."""
        if not self.s.weak_axis_fusion:
            return None
        d = degeneracy(local)
        return d.weak_axis, weak_axis_variance(d, max(self.s.sequential.resolution,
                                                      self.s.sequential.smear_deviation))

    def _ambiguity(self, m: Match, odometric: NDArray[np.float64], local: NDArray[np.float64]
                   ) -> tuple[NDArray[np.float64], float] | None:
        """The axis (base frame) along which the scan alone leaves the match open, and the match's variance
        there (:meth:`.CorrelativeMatcher._spread`). Ambiguous means that the positions along that axis within
        ``AMBIGUITY_WINDOW`` of the best spread at least as widely as a uniform spread over ``ambiguity_span`` of
        the search window (1: all of it, a featureless corridor's axis; 0.5 also two equal peaks 15 cm apart),
        with the ``odometric`` pose among the positions the scan cannot rule out (where the scan does rule it
        out, the odometry slipped and the match decides), and with the scan's own surfaces seeing at most
        ``ambiguity_surface_points`` points head-on along the axis (:mod:`.degeneracy`): where they see more, the
        scan does fix that axis and the flat response comes from elsewhere (a sparse or smeared map), which the
        odometry does not explain. None where it is not ambiguous, or where the fusion is off."""
        sp = m.spread
        if not self.s.ambiguity_fusion or sp is None:
            return None
        side = sp.step * (sp.plausible.shape[0] - 1)  # the window's side along the axis
        if sp.variance < (self.s.ambiguity_span * side) ** 2 / 12.0:
            return None
        if not sp.allows(float(sp.axis @ (odometric[:2] - m.pose[:2]))):
            return None
        c, s = math.cos(float(m.pose[2])), math.sin(float(m.pose[2]))
        ax, ay = float(sp.axis[0]), float(sp.axis[1])
        axis = np.array([c * ax + s * ay, -s * ax + c * ay])
        if self.s.ambiguity_surface_points > 0.0:
            d = degeneracy(local)
            along = float(axis @ d.weak_axis) ** 2  # the information along the axis: λ_weak·cos² + λ_strong·sin²
            if d.weak_points * along + d.strong_points * (1.0 - along) > self.s.ambiguity_surface_points:
                return None
        return axis, sp.variance

    def _weak_axis(self, geometry: tuple[NDArray[np.float64], float] | None, m: Match,
                   odometric: NDArray[np.float64], odometry: NDArray[np.float64], local: NDArray[np.float64]
                   ) -> tuple[NDArray[np.float64], float] | None:
        """The weak axis and the weight of the match along it against the odometric increment ``odometry``, by
        their variances (the odometry's learned online, ``PRIOR_VAR_T`` per unit of motion until it is); None
        where both fusions are off or the match is at least as precise as the odometry along its axes. The axis
        comes from the scan's surfaces (``weak_axis_fusion``) or the match's response (``ambiguity_fusion``, with
        ``odometric`` the odometry's pose); with both on, the one where the match earns the least weight."""
        axes = [a for a in (geometry, self._ambiguity(m, odometric, local)) if a is not None]
        if not axes:
            return None
        axis, var_m = max(axes, key=lambda a: a[1])
        noise = self.gate.noise()
        var_o = (noise.along(axis) if noise is not None else PRIOR_VAR_T) * motion_units(odometry)
        w = fusion_weight(var_m, var_o)
        if w is None:
            return None
        self.degenerate_scans += 1
        return axis, w

    def _odometric(self, prev: NDArray[np.float64], odometry: NDArray[np.float64]) -> NDArray[np.float64]:
        """``prev`` ⊕ ``odometry`` with the odometry's learned systematic part taken out (if learned yet)."""
        noise = self.gate.noise()
        if noise is None:
            return se2_compose(prev, odometry)
        return se2_compose(prev, se2_compose(odometry, noise.bias * motion_units(odometry)))

    def _add_running(self, k: int) -> None:
        self.running.append(k)
        p = self.graph.poses
        while len(self.running) > self.s.scan_buffer_size or (
                ((p[self.running[0], :2] - p[self.running[-1], :2]) ** 2).sum()
                > self.s.scan_buffer_maximum_scan_distance ** 2 - 1e-9):
            self.running.pop(0)

    def _loop_region(self, k: int) -> tuple[set[int], NDArray[np.bool_]]:
        """The nodes near ``k`` along the graph and the mask of nodes near it in space (loop search radius)."""
        d2 = self._dist2(k)
        r = self.s.loop_search_maximum_distance
        return self._near_linked(k, d2, r), d2 < r * r

    def _loop_candidates(self, k: int, start: int, region: tuple[set[int], NDArray[np.bool_]]
                         ) -> tuple[list[int], int]:
        near, inside = region
        n = len(self.graph)
        chain: list[int] = []
        i = start
        while i < n:
            if i == k:
                i += 1
                continue
            if inside[i]:
                if i in near:
                    chain = []
                else:
                    chain.append(i)
            else:
                if len(chain) >= self.s.loop_match_minimum_chain_size:
                    return chain, i + 1
                chain = []
                # jump to the next node inside the radius
                nxt = np.flatnonzero(inside[i + 1:])
                i = i + 1 + int(nxt[0]) if nxt.size else n
                continue
            i += 1
        return [], n

    def _try_close_loop(self, k: int) -> bool:
        g = self.graph
        closed = False
        region = self._loop_region(k)  # changes only when a loop closes
        chain, start = self._loop_candidates(k, 0, region)
        while chain:
            self.loop_attempts += 1
            local = g.local[k]
            coarse = self._match(self.loop, local, g.poses[k], chain, False, False, loop=True)
            if (coarse.response > self.s.loop_match_minimum_response_coarse
                    and coarse.covariance[0, 0] < self.s.loop_match_maximum_variance_coarse
                    and coarse.covariance[1, 1] < self.s.loop_match_maximum_variance_coarse):
                fine = self._match(self.seq, local, coarse.pose, chain, False, True, loop=True)
                if (fine.response >= self.s.loop_match_minimum_response_fine and self._contradicts(k, fine)
                        and self._compatible(chain, k, fine)):
                    g.set_pose(k, fine.pose)
                    self._link_chain(chain, k, fine.pose, fine.covariance, True)
                    self.correct_poses()
                    self.loops_closed += 1
                    closed = True
                    region = self._loop_region(k)
            chain, start = self._loop_candidates(k, start, region)
        return closed

    def _contradicts(self, k: int, m: Match) -> bool:
        """Whether a closure's match ``m`` of node ``k`` is to be added: always, but while the odometry is
        trusted only where it puts the node beyond ``trusted_closure_chi2`` (Mahalanobis², the match's own
        covariance) of its odometric pose (never at 0). One within it says only what the trusted odometry says,
        and added it would move the graph by the match's own noise."""
        if not self._trusted:
            return True
        if self.s.trusted_closure_chi2 <= 0.0:
            return False
        r = m.pose - self.graph.poses[k]
        r[2] = math.remainder(float(r[2]), 2.0 * math.pi)
        try:
            d2 = float(r @ np.linalg.solve(m.covariance, r))
        except np.linalg.LinAlgError:
            return True
        if d2 > self.s.trusted_closure_chi2:
            self.trusted_closures += 1
            return True
        return False

    def adopt(self, path: NDArray[np.float64]) -> None:
        """At a witness's first judgement, trusted: every node takes the witness's pose (``path``, one per
        node) and every edge its relative pose there, so the matches made before leave nothing behind."""
        g = self.graph
        if path.shape != (len(g), 3):
            raise ValueError(f"adopt needs one pose per node: {path.shape[0]} poses for {len(g)} nodes")
        g.set_poses(path)
        for e, (i, j) in enumerate(zip(g.edge_i, g.edge_j)):
            g.edge_z[e] = _between(path[i], path[j])

    def _compatible(self, chain: list[int], k: int, fine: Match) -> bool:
        """The loop gate (:mod:`.loopgate`): off at ``loop_gate_chi2`` 0."""
        if self.s.loop_gate_chi2 <= 0.0:
            return True
        c = self._closest(chain, k)
        pc = self.graph.poses[c]
        return self.gate.test(c, k, _between(pc, fine.pose), _rotate_cov(fine.covariance, float(pc[2])))

    def correct_poses(self) -> None:
        """Run the back end over the whole graph and move every node."""
        if len(self.graph) < 2 or not self.graph.edge_i:
            return
        t0 = time.thread_time_ns()
        self.graph.set_poses(self.backend.solve(self.graph.pose_graph()))
        self.backend_runs.append((len(self.graph), time.thread_time_ns() - t0))
        self.optimizations += 1


def _odometry_along(m: Match, odometric: NDArray[np.float64], weak_axis: NDArray[np.float64], weight: float
                    ) -> Match:
    """The match with its position along the scan's weak axis (base frame) moved to the odometric pose's but for
    ``weight`` of the difference: the variance-weighted mean of the two there (:func:`.degeneracy.along_axis`).
    Along a featureless corridor the match earns no weight, and a shift there is the matcher's bias (more of the
    scan laid on walls already mapped), not the robot's motion."""
    return Match(along_axis(m.pose, odometric, weak_axis, weight), m.covariance, m.response)


def _weighted_mean(means: list[NDArray[np.float64]], covs: list[NDArray[np.float64]]) -> NDArray[np.float64]:
    """Information-weighted mean of poses (headings unwrapped around the first)."""
    ref = means[0][2]
    acc_info = np.zeros((3, 3))
    acc = np.zeros(3)
    for m, c in zip(means, covs):
        v = m.copy()
        v[2] = ref + math.remainder(v[2] - ref, 2.0 * math.pi)
        inf = np.linalg.pinv(c)
        acc_info += inf
        acc += inf @ v
    out = np.linalg.solve(acc_info, acc)
    out[2] = math.remainder(out[2], 2.0 * math.pi)
    return out
