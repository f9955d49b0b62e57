"""``smokenav score`` (maps) and ``smokenav score-trajectory`` (trajectories)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from .common import print_json


def _pose(text: str) -> Any:
    from smokenav.core.errors import UsageError
    from smokenav.core.geometry import Pose2D

    try:
        x, y, th = (float(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"--initial takes x,y,theta (m, m, rad), not {text!r}") from None
    return Pose2D(x, y, th)


def register(sub: Any) -> None:
    p = sub.add_parser(
        "score", help="align a map to a ground-truth map and score it",
        description="Register MAP onto the ground-truth map (rotation sweep with FFT cross-correlation, then "
                    "robust least squares) and report the SmokeNav study's kNN error in ground-truth cells and "
                    "metres, the reverse and symmetric errors, precision/recall and coverage.",
        epilog="The kNN error never penalises spurious occupied cells; read it with the reverse error and "
               "precision. Exit code 1 when the alignment did not converge.")
    p.add_argument("map", type=Path, metavar="MAP.yaml", help="map_server YAML of the map to score")
    p.add_argument("--ground-truth", type=Path, required=True, metavar="GT.yaml", help="map_server YAML")
    p.add_argument("--initial", type=_pose, metavar="X,Y,THETA", help="initial guess of the map->GT transform")
    p.add_argument("--no-search", action="store_true", help="refine the initial guess only (needs --initial)")
    p.add_argument("--tolerance", type=float, default=None, metavar="M",
                   help="distance for precision/recall in metres (default: one cell of the coarser map)")
    p.add_argument("--cells", choices=("centres", "area"), default="centres",
                   help="carry the map's occupied cells into the ground-truth grid by their centres (the study's "
                        "resampling, default) or by the area they cover (thickens a coarser map's walls)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_score)

    t = sub.add_parser(
        "score-trajectory", help="score a TUM trajectory by relations (Kümmerle) and/or ATE/RPE",
        description="Score a trajectory against Kümmerle et al.'s relation file, and/or against a reference "
                    "trajectory (ATE after SE(2) alignment, RPE).")
    t.add_argument("trajectory", type=Path, metavar="TRAJ.tum")
    t.add_argument("--relations", type=Path, metavar="FILE", help="relations file (t1 t2 x y z roll pitch yaw)")
    t.add_argument("--reference", type=Path, metavar="REF.tum", help="reference trajectory for ATE/RPE")
    t.add_argument("--tolerance", type=float, default=None, metavar="S",
                   help="stamp matching tolerance in seconds (default 1e-4 for relations, 1e-3 for ATE)")
    t.add_argument("--rpe-delta", type=int, default=10, metavar="N", help="RPE pair spacing in poses (default 10)")
    t.add_argument("--json", action="store_true", help="print JSON")
    t.set_defaults(func=_score_trajectory)


def _score(args: argparse.Namespace) -> int:
    from smokenav.core.errors import UsageError
    from smokenav.core.grid import OccupancyGrid
    from smokenav.metrics.mapscore import score_map
    from smokenav.metrics.registration import AlignOptions

    if args.no_search and args.initial is None:
        raise UsageError("--no-search needs --initial")
    grids = [_scorable(OccupancyGrid.load(path), path) for path in (args.map, args.ground_truth)]
    s = score_map(grids[0], grids[1], initial=args.initial,
                  tolerance_m=args.tolerance, options=AlignOptions(search=not args.no_search),
                  cells=args.cells)
    d = s.as_dict()
    if args.json:
        print_json(d)
        return 0 if s.converged else 1
    t = s.transform
    print(f"kNN error      {_f(s.knn_error_cells)} cells = {_f(s.knn_error_m)} m (ground truth at {s.resolution_m:g} m/cell, "
          f"map cells by {s.cells})")
    print(f"reverse error  {_f(s.reverse_error_cells)} cells; symmetric {_f(s.symmetric_error_cells)} cells")
    print(f"precision      {s.precision:.3f}  recall {s.recall:.3f}  F1 {s.f1:.3f} (within {s.tolerance_m:g} m)")
    print(f"coverage       {s.coverage:.3f} of the ground truth's known cells")
    print(f"transform      x={t.x:.4f} m y={t.y:.4f} m theta={t.theta:.5f} rad "
          f"(fitness {s.alignment.fitness:.3f}, {'converged' if s.converged else 'NOT converged'})")
    return 0 if s.converged else 1


def _scorable(grid: Any, path: Path) -> Any:
    """``grid``, or a one-line error if it cannot be scored: no cells, or not one occupied cell."""
    from smokenav.core.errors import LogError

    if grid.prob.size == 0:
        raise LogError(f"the map is empty ({grid.prob.shape[1]} x {grid.prob.shape[0]} cells): nothing to score",
                       file=path)
    if not grid.occupied().any():
        raise LogError("the map has no occupied cell (all free or unknown): nothing to score", file=path)
    return grid


def _score_trajectory(args: argparse.Namespace) -> int:
    from smokenav.core.errors import UsageError
    from smokenav.core.trajectory import Trajectory2D
    from smokenav.datasets.relations import read_relations
    from smokenav.metrics.relations import DEFAULT_TOLERANCE_S, relations_error
    from smokenav.metrics.trajectory import ate, rpe

    if args.relations is None and args.reference is None:
        raise UsageError("score-trajectory needs --relations FILE and/or --reference REF.tum")
    traj = Trajectory2D.from_tum(args.trajectory)
    out: dict[str, Any] = {}
    if args.relations is not None:
        e = relations_error(traj, read_relations(args.relations),
                            DEFAULT_TOLERANCE_S if args.tolerance is None else args.tolerance)
        out.update(e.as_dict())
    if args.reference is not None:
        ref = Trajectory2D.from_tum(args.reference)
        tol = 1e-3 if args.tolerance is None else args.tolerance
        a = ate(traj, ref, tolerance_s=tol)
        r = rpe(traj, ref, delta=args.rpe_delta, tolerance_s=tol)
        out["ate"] = {"trans_rmse_m": a.translation_m.rmse, "trans_mean_m": a.translation_m.mean,
                      "trans_max_m": a.translation_m.max, "rot_rmse_deg": math.degrees(a.rotation_rad.rmse),
                      "matched": a.matched, "total": a.total,
                      "alignment": {"x": a.alignment.x, "y": a.alignment.y, "theta": a.alignment.theta}}
        out["rpe"] = {"delta": args.rpe_delta, "trans_rmse_m": r.translation_m.rmse,
                      "rot_rmse_deg": math.degrees(r.rotation_rad.rmse), "pairs": r.matched}
    if args.json:
        print_json(out)
        return 0
    if "matched" in out:
        print(f"relations      {out['matched']} of {out['total']} matched (tolerance {out['tolerance_s']:g} s)")
        print(f"translation    {_f(out['trans_abs_mean'])} +- {_f(out['trans_abs_std'])} m; squared "
              f"{_f(out['trans_sq_mean'])} +- {_f(out['trans_sq_std'])} m^2")
        print(f"rotation       {_f(out['rot_abs_mean_deg'])} +- {_f(out['rot_abs_std_deg'])} deg; squared "
              f"{_f(out['rot_sq_mean_deg'])} +- {_f(out['rot_sq_std_deg'])} deg^2")
    if "ate" in out:
        a = out["ate"]
        print(f"ATE            RMSE {_f(a['trans_rmse_m'])} m, {_f(a['rot_rmse_deg'])} deg ({a['matched']} of "
              f"{a['total']} poses matched)")
        print(f"RPE            RMSE {_f(out['rpe']['trans_rmse_m'])} m, {_f(out['rpe']['rot_rmse_deg'])} deg over "
              f"{args.rpe_delta} poses")
    return 0


def _f(v: float | None) -> str:
    return "n/a" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.4f}"
