"""Initial estimates: the odometry chain (a spanning tree of the graph's edges, composed from the fixed vertex)."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from numpy.typing import NDArray

from smokenav.core.errors import SmokenavError
from smokenav.core.geometry import se2_inverse, wrap_angle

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
        # keep the best edge per vertex pair (the first of equals), then the MST of those
        lo_all, hi_all = np.minimum(graph.i, graph.j), np.maximum(graph.i, graph.j)
        real = np.flatnonzero(lo_all != hi_all)
        key = lo_all[real] * n + hi_all[real]
        order_ = np.lexsort((real, w[real], key))
        first = np.ones(order_.size, dtype=bool)
        first[1:] = key[order_[1:]] != key[order_[:-1]]
        es = real[order_[first]]  # sorted by pair key
        lo, hi = lo_all[es], hi_all[es]
        mst = minimum_spanning_tree(coo_matrix((w[es] + 1e-300, (lo, hi)), shape=(n, n))).tocoo()
        mkey = np.minimum(mst.row, mst.col).astype(np.int64) * n + np.maximum(mst.row, mst.col)
        tree_edges = es[np.searchsorted(lo * n + hi, mkey)].tolist()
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
    gi, gj, z = graph.i.tolist(), graph.j.tolist(), graph.z.tolist()
    zi = zinv.tolist()
    xs = x.tolist()
    for v in order[1:].tolist():  # scalar composition: this loop is sequential by nature
        e = int(parent[v])
        bx, by, bth = xs[gi[e]] if fwd[v] else xs[gj[e]]
        dx, dy, dth = z[e] if fwd[v] else zi[e]
        c, s = math.cos(bth), math.sin(bth)
        xs[v] = [bx + c * dx - s * dy, by + s * dx + c * dy, wrap_angle(bth + dth)]
    return np.asarray(xs, dtype=np.float64).reshape(-1, 3)
