"""The reference a log is diagnosed against: its world and its true path, given or estimated.

- The world: one of our worlds (``--world``), a map_server map (``--map``), or, with neither, the map of
  the estimate.
- The path: a TUM trajectory (``--truth``, any stamps: it is interpolated), the log's own ground-truth
  topic, or the estimate.
- The estimate: every candidate mapper is run on the log and the one whose map best explains its own
  scans (the share of scan end points within one cell of an occupied cell of its map, along its path) is
  taken; the disagreement between the two best (aligned position RMSE) says how uncertain the estimate is.
  A given map and an estimated path are put in one frame by registering the estimate's map to it; a given
  path and no map give the map of the log's scans along that path.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import ndimage
from smokenav.algorithms.beams import BeamProjector
from smokenav.algorithms.kernels import GridMap, UpdateModel
from smokenav.algorithms.runner import RunResult
from smokenav.datasets.sim.gridworld import GridWorld
from smokenav.datasets.sim.world import World
from smokenav.datasets.sim.worlds import scenario
from smokenav.metrics.trajectory import ate

from smokenav.core.errors import UsageError
from smokenav.core.geometry import Pose2D, se2_compose
from smokenav.core.grid import OccupancyGrid
from smokenav.core.log import Log
from smokenav.core.trajectory import Trajectory2D

from .gap import run

CANDIDATES = ("karto", "gmapping")
CONSISTENCY_STRIDE = 5  # every 5th scan is enough to score a map against its scans


@dataclass(frozen=True, eq=False)
class Estimate:
    mapper: str
    consistency: dict[str, float]  # per candidate
    disagreement_m: float | None  # aligned position RMSE between the two most consistent candidates
    runs: dict[str, RunResult] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Reference:
    world: World | GridWorld
    world_source: str  # "world:NAME", "map:PATH", "estimate:MAPPER"
    world_map: OccupancyGrid  # what map metrics score against
    path: Trajectory2D
    path_source: str  # "truth:PATH", "log:/ground_truth", "estimate:MAPPER"
    estimate: Estimate | None


def consistency(log: Log, r: RunResult) -> float:
    """Share of the scans' end points (every few scans) that fall within one cell of the map's walls."""
    grid = r.output.grid
    occ = grid.occupied()
    if not occ.any():
        return 0.0
    near = ndimage.binary_dilation(occ, iterations=1)
    traj = r.output.trajectory
    pose_of = {int(s): p for s, p in zip(traj.stamps_ns, traj.poses, strict=True)}
    proj = BeamProjector(log.laser_mount, 0.1, 30.0, 0.0)
    inside = total = 0
    for k, f in enumerate(log):
        if k % CONSISTENCY_STRIDE or f.stamp_ns not in pose_of:
            continue
        _, ends, hit = proj.project(f.scan).in_map(Pose2D.from_array(pose_of[f.stamp_ns]))
        e = ends[hit]
        if not e.size:
            continue
        cells = grid.world_to_cell(e)
        ok = (cells[:, 0] >= 0) & (cells[:, 0] < grid.height) & (cells[:, 1] >= 0) & (cells[:, 1] < grid.width)
        inside += int(near[cells[ok, 0], cells[ok, 1]].sum())
        total += int(e.shape[0])
    return inside / total if total else 0.0


def estimate(log: Log, candidates: Sequence[str], seed: int, say: Callable[[str], None]) -> Estimate:
    runs: dict[str, RunResult] = {}
    score: dict[str, float] = {}
    errors = []
    for name in candidates:
        say(f"estimate: {name} on the log")
        try:
            runs[name] = run(log, name, seed)
        except Exception as exc:  # noqa: BLE001 - a mapper that fails is reported and skipped
            errors.append(f"{name}: {type(exc).__name__}: {exc}")
            continue
        score[name] = consistency(log, runs[name])
    if not runs:
        raise UsageError("no mapper could estimate the path and map: " + "; ".join(errors))
    order = sorted(score, key=lambda n: -score[n])
    dis = None
    if len(order) > 1:
        dis = ate(runs[order[1]].output.trajectory, runs[order[0]].output.trajectory).translation_m.rmse
    return Estimate(order[0], score, dis, runs)


def map_from_path(log: Log, path: Trajectory2D, resolution: float = 0.05) -> OccupancyGrid:
    """The log's scans integrated (log-odds) along a known path."""
    poses, ok, _ = _track(path).interpolate(log.scan_stamps_ns)
    proj = BeamProjector(log.laser_mount, 0.1, 30.0, 0.0)
    gm: GridMap | None = None
    model = UpdateModel()
    for f, p, good in zip(log, poses, ok, strict=True):
        if not good:
            continue
        sensor, ends, hit = proj.project(f.scan).in_map(Pose2D.from_array(p))
        if ends.shape[0]:
            if gm is None:
                gm = GridMap(resolution, (float(p[0]), float(p[1])), probability_layer=False)
            gm.integrate(sensor, ends, hit, model)
    if gm is None:
        raise UsageError("the path covers no scan with a usable beam: no map can be built along it")
    return gm.to_occupancy()


def _track(path: Trajectory2D):
    from smokenav.core.tracks import PoseTrack

    return PoseTrack(path.stamps_ns, path.poses, path.frame_id)


def resolve(log: Log, *, world: str | None, map_yaml: Path | None, truth: Path | None, candidates: Sequence[str],
            seed: int, say: Callable[[str], None]) -> Reference:
    """The world and path to build the twin from, and where each came from."""
    if world and map_yaml:
        raise UsageError("give --world or --map, not both")
    path: Trajectory2D | None = None
    path_source = ""
    if truth is not None:
        path = Trajectory2D.from_tum(truth)
        path_source = f"truth:{truth}"
        if len(path) < 2:
            raise UsageError(f"{truth}: the trajectory has {len(path)} poses")
    elif log.ground_truth is not None and len(log.ground_truth) >= 2:
        path = Trajectory2D(log.ground_truth.stamps_ns, log.ground_truth.poses, "map")
        path_source = "log:/ground_truth"
    est: Estimate | None = None
    if world:
        w: World | GridWorld = scenario(world).world
        wmap = w.ground_truth_map(0.05)
        wsrc = f"world:{world}"
    elif map_yaml is not None:
        wmap = OccupancyGrid.load(map_yaml)
        w = GridWorld(map_yaml.stem, wmap)
        wsrc = f"map:{map_yaml}"
    else:
        w = None  # type: ignore[assignment]
        wmap = None  # type: ignore[assignment]
        wsrc = ""
    if path is None:
        est = estimate(log, candidates, seed, say)
        r = est.runs[est.mapper]
        path = r.output.trajectory
        path_source = f"estimate:{est.mapper}"
        if wmap is not None:  # put the estimate into the given map's frame
            from smokenav.metrics.registration import align

            a = align(r.output.grid, wmap)
            if not a.converged:
                raise UsageError(f"the {est.mapper} estimate's map does not register to the given map "
                                 f"(fitness {a.fitness:.2f}); give --truth")
            path = Trajectory2D(path.stamps_ns, se2_compose(np.broadcast_to(a.transform.as_array(),
                                                                         path.poses.shape), path.poses), "map")
        else:
            wmap = r.output.grid
            w = GridWorld(f"estimate-{est.mapper}", wmap)
            wsrc = f"estimate:{est.mapper}"
    elif wmap is None:
        say("map along the path")
        wmap = map_from_path(log, path)
        w = GridWorld("map-along-path", wmap)
        wsrc = f"scans along {path_source}"
    if not math.isfinite(float(np.nanmax(np.abs(path.poses)))):
        raise UsageError("the reference path has non-finite poses")
    return Reference(w, wsrc, wmap, path, path_source, est)
