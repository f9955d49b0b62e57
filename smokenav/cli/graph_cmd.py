"""``smokenav graph``: optimise g2o/TORO pose graphs with the SPA or LAGO back end."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def register(sub: Any) -> None:
    p = sub.add_parser("graph", help="pose-graph tools (g2o and TORO files)",
                       description="Optimise planar pose graphs with the back ends the graph mappers use.")
    s = p.add_subparsers(dest="graph_command", metavar="COMMAND", required=True)
    o = s.add_parser("optimize", help="optimise a g2o or TORO 2D pose graph",
                     description="Optimise a 2D pose graph (VERTEX_SE2/EDGE_SE2 or VERTEX2/EDGE2; the first vertex "
                                 "is fixed) and print chi2 = sum of r^T Omega r over the edges (not halved), the "
                                 "iterations and the CPU time of the optimisation.")
    o.add_argument("file", type=Path, help="the graph file")
    o.add_argument("--backend", choices=("spa", "lago"), default="spa",
                   help="spa: sparse Levenberg-Marquardt / Gauss-Newton (Konolige et al. 2010); lago: the linear "
                        "approximation of Carlone et al. 2011, then Gauss-Newton refinement (default spa)")
    o.add_argument("--init", choices=("odometry", "lago", "file"), default=None,
                   help="initial estimate for spa: the odometry chain (default), LAGO, or the file's vertices")
    o.add_argument("--residual", choices=("g2o", "lago"), default=None,
                   help="edge error: g2o's t2v(Z^-1 Xi^-1 Xj) or LAGO/TORO's (default: g2o for g2o tags, lago "
                        "for TORO tags)")
    o.add_argument("--damping", choices=("auto", "marquardt", "none"), default="auto",
                   help="auto: Gauss-Newton watched, then LM (default); marquardt: monotone LM with "
                        "lambda*diag(H); none: plain Gauss-Newton")
    o.add_argument("--max-iterations", type=int, default=100, metavar="N", help="linearisations (default 100)")
    o.add_argument("--tree", choices=("mst", "odometry"), default="mst",
                   help="LAGO's spanning tree for the 2k*pi regularisation (default mst)")
    o.add_argument("--no-refine", action="store_true", help="lago: report the linear estimate unrefined")
    o.add_argument("-o", "--output", type=Path, default=None, metavar="OUT",
                   help="write the optimised graph (same format as the input)")
    o.add_argument("--json", action="store_true", help="print JSON (chi2, iterations, cpu_s, ...)")
    o.set_defaults(func=_optimize)


def _optimize(args: argparse.Namespace) -> int:
    import time

    from smokenav.algorithms.graph import read_graph, write_graph
    from smokenav.algorithms.graph.lago import LagoParams
    from smokenav.algorithms.graph.model import Residual
    from smokenav.algorithms.graph.solve import optimize
    from smokenav.algorithms.graph.spa import SpaParams
    from smokenav.core.errors import UsageError

    if args.max_iterations < 0:
        raise UsageError("--max-iterations must be >= 0")
    if args.output is not None:
        from smokenav.core.outputs import check_output_file

        check_output_file(args.output, [args.file])
    t0 = time.process_time()
    graph = read_graph(args.file)
    read_s = time.process_time() - t0
    res = optimize(graph, args.backend, args.init, Residual.parse(args.residual) if args.residual else None,
                   refine=not args.no_refine,
                   spa_params=SpaParams(max_iterations=args.max_iterations, damping=args.damping),
                   lago_params=LagoParams(args.tree))
    if args.output is not None:
        write_graph(graph.with_poses(res.poses), args.output)
    out = {"file": str(args.file), "poses": graph.n_poses, "edges": graph.n_edges, "read_cpu_s": read_s,
           **res.summary()}
    if args.json:
        from .common import print_json

        print_json(out)
    else:
        print(f"{args.file}: {graph.n_poses} poses, {graph.n_edges} edges; {res.backend} from {res.init}, "
              f"{res.residual.value} residual")
        print(f"chi2 {res.chi2:.6g} (initial {res.initial_chi2:.6g}), {res.iterations} iterations, "
              f"{'converged' if res.converged else 'NOT converged'}, {res.cpu_s:.3f} s CPU")
    return 0
