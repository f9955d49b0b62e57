"""Initial estimates: the odometry chain (a spanning tree of the graph's edges, composed from the fixed vertex)."""

from __future__ import annotations

from collections import deque

import numpy as np
from numpy.typing import NDArray

from smokenav.core.errors import SmokenavError
from smokenav.core.geometry import se2_compose, se2_inverse

from .model import PoseGraph


def spanning_tree(graph: PoseGraph, weights: NDArray[np.float64] | None = None
                  ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_]]:
    """(order, parent_edge, forward) of a spanning tree rooted at the fixed vertex.

    Without ``weights`` the tree is the odometry chain: vertex k hangs from the first edge between
    rows k−1 and k where there is one, the rest by breadth-first search. With ``weights`` (one per
    edge, smaller is better) it is a minimum spanning tree. ``order`` lists vertices parents-first;
    ``forward[v]`` says whether v is the edge's ``j`` end.
    """
    n = graph.n_poses
    parent = np.full(n, -1, dtype=np.int64)
    fwd = np.zeros(n, dtype=bool)
    if weights is None:
        chain = graph.j == graph.i + 1
        idx = np.flatnonzero(chain)
        first = {}
        for e in idx.tolist():
            first.setdefault(int(graph.j[e]), e)
        tree_edges = list(first.values())
    else:
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import minimum_spanning_tree

        w = np.asarray(weights, dtype=np.float64)
        eid = np.arange(graph.n_edges)
        # keep the best edge per vertex pair, then the MST of those
        best: dict[tuple[int, int], int] = {}
        for e, a, b in zip(eid.tolist(), graph.i.tolist(), graph.j.tolist()):
            k = (min(a, b), max(a, b))
            if a != b and (k not in best or w[e] < w[best[k]]):
                best[k] = e
        es = np.fromiter(best.values(), dtype=np.int64)
        lo, hi = np.minimum(graph.i[es], graph.j[es]), np.maximum(graph.i[es], graph.j[es])
        mst = minimum_spanning_tree(coo_matrix((w[es] + 1e-300, (lo, hi)), shape=(n, n))).tocoo()
        lookup = {(int(a), int(b)): e for a, b, e in zip(lo.tolist(), hi.tolist(), es.tolist())}
        tree_edges = [lookup[(int(a), int(b))] for a, b in zip(mst.row, mst.col)]
    adj: list[list[int]] = [[] for _ in range(n)]
    for e in tree_edges:
        adj[int(graph.i[e])].append(e)
        adj[int(graph.j[e])].append(e)
    seen = np.zeros(n, dtype=bool)
    order: list[int] = []

    def bfs(from_edges: list[list[int]], roots: list[int]) -> None:
        q = deque(roots)
        while q:
            v = q.popleft()
            order.append(v)
            for e in from_edges[v]:
                a, b = int(graph.i[e]), int(graph.j[e])
                u = b if a == v else a
                if not seen[u]:
                    seen[u] = True
                    parent[u] = e
                    fwd[u] = u == b
                    q.append(u)

    seen[graph.fixed] = True
    bfs(adj, [graph.fixed])
    if not seen.all():  # the chain does not reach everything: extend by BFS over all edges
        full: list[list[int]] = [[] for _ in range(n)]
        for e, (a, b) in enumerate(zip(graph.i.tolist(), graph.j.tolist())):
            full[a].append(e)
            full[b].append(e)
        roots = list(order)
        order.clear()
        bfs(full, roots)
    if not seen.all():
        missing = int(graph.ids[np.flatnonzero(~seen)[0]])
        raise SmokenavError(f"pose graph: vertex {missing} is not connected to the fixed vertex "
                            f"{int(graph.ids[graph.fixed])}")
    return np.asarray(order, dtype=np.int64), parent, fwd


def odometry_init(graph: PoseGraph) -> NDArray[np.float64]:
    """Poses composed along the odometry chain from the fixed vertex's pose in the file."""
    order, parent, fwd = spanning_tree(graph)
    x = np.zeros((graph.n_poses, 3))
    x[graph.fixed] = graph.poses[graph.fixed]
    zinv = se2_inverse(graph.z)
    for v in order[1:].tolist():
        e = int(parent[v])
        if fwd[v]:
            x[v] = se2_compose(x[int(graph.i[e])], graph.z[e])
        else:
            x[v] = se2_compose(x[int(graph.j[e])], zinv[e])
    return x
