"""LAGO: linear approximation for planar pose-graph optimisation.

Carlone, Aragues, Castellanos & Bona, "A linear approximation for graph-based simultaneous localization
and mapping", RSS 2011 (and "A fast and accurate approximation for planar pose graph optimization",
IJRR 2014). No initial guess is needed:

1. Orientations: relative rotations are composed, unwrapped, along a spanning tree; every edge's
   measured rotation is regularised by the multiple of 2π that makes it agree with the tree
   (k = round((θ̂_j − θ̂_i − z_θ) / 2π)), and the orientations solve the linear least-squares problem
   θ_j − θ_i = z_θ + 2πk weighted by the rotational information.
2. Positions: with the orientations fixed, p_j − p_i = R(θ_i) z_t is linear in the positions; solved
   weighted by the translational information given the rotation (rotated into the world frame, and
   for the g2o residual also by R(z_θ)).

:func:`lago` returns that estimate; :func:`~smokenav.algorithms.graph.solve.optimize` then refines it
by Gauss-Newton when asked.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from smokenav.core.errors import UsageError

from .factor import SymmetricFactor
from .init import spanning_tree
from .model import PoseGraph, Residual

TREES = ("odometry", "mst")


@dataclass(frozen=True, slots=True)
class LagoParams:
    tree: str = "mst"  # spanning tree for the 2kπ regularisation: the MST of rotational variances, or the
    # odometry chain ("odometry"; worse when the rotations are noisy: M3500a 8,779 vs 912 after refinement)

    def __post_init__(self) -> None:
        if self.tree not in TREES:
            raise UsageError(f"unknown LAGO tree {self.tree!r}: use one of {', '.join(TREES)}")


def _rot_variance(info: NDArray[np.float64]) -> NDArray[np.float64]:
    """Marginal variance of each edge's rotation, (Ω⁻¹)_θθ (pseudo-inverse where Ω is singular)."""
    try:
        cov = np.linalg.inv(info)
    except np.linalg.LinAlgError:
        cov = np.linalg.pinv(info)
    v = cov[:, 2, 2]
    return np.where(np.isfinite(v) & (v > 0), v, np.inf)


def _solve_differences(graph: PoseGraph, weight: NDArray[np.float64], target: NDArray[np.float64],
                       fixed_value: NDArray[np.float64]) -> NDArray[np.float64]:
    """argmin Σ_e (x_j − x_i − t_e)ᵀ W_e (x_j − x_i − t_e) over d-vectors x, with x[fixed] = ``fixed_value``.

    ``weight`` is (E, d, d), ``target`` (E, d); returns (N, d). Both LAGO steps are this linear problem:
    d = 1 for the orientations, d = 2 for the positions.
    """
    n, d = graph.n_poses, target.shape[1]
    col = graph.free_index()
    ci, cj = col[graph.i], col[graph.j]
    rd = np.arange(d)
    rows, cols, vals = [], [], []
    for a, sa in ((ci, -1.0), (cj, 1.0)):
        for b, sb in ((ci, -1.0), (cj, 1.0)):
            ok = (a >= 0) & (b >= 0)
            rows.append((d * a[ok, None, None] + rd[None, :, None] + 0 * rd[None, None, :]).ravel())
            cols.append((d * b[ok, None, None] + rd[None, None, :] + 0 * rd[None, :, None]).ravel())
            vals.append((sa * sb * weight[ok]).ravel())
    # right-hand side: Aᵀ W (t − the fixed vertex's contribution)
    known = target + np.where((ci < 0)[:, None], fixed_value, 0.0) - np.where((cj < 0)[:, None], fixed_value, 0.0)
    wk = np.einsum("eab,eb->ea", weight, known)
    rhs = np.zeros(d * (n - 1))
    for a, sa in ((ci, -1.0), (cj, 1.0)):
        ok = a >= 0
        idx = (d * a[ok, None] + rd[None, :]).ravel()
        rhs += np.bincount(idx, weights=(sa * wk[ok]).ravel(), minlength=d * (n - 1))
    h = sparse.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(d * (n - 1), d * (n - 1))).tocsc()
    h.sum_duplicates()
    x = np.empty((n, d))
    x[col >= 0] = SymmetricFactor().solve(h, rhs).reshape(-1, d)
    x[graph.fixed] = fixed_value
    return x


def lago_orientations(graph: PoseGraph, tree: str = "mst") -> NDArray[np.float64]:
    """Step 1: unwrapped orientations of every vertex (the fixed one keeps its file value)."""
    var = _rot_variance(graph.info)
    order, parent, fwd = spanning_tree(graph, None if tree == "odometry" else var)
    n = graph.n_poses
    zt = graph.z[:, 2]
    tree_th = np.zeros(n)
    tree_th[graph.fixed] = graph.poses[graph.fixed, 2]
    for v in order[1:].tolist():
        e = int(parent[v])
        tree_th[v] = tree_th[int(graph.i[e])] + zt[e] if fwd[v] else tree_th[int(graph.j[e])] - zt[e]
    k = np.round((tree_th[graph.j] - tree_th[graph.i] - zt) / (2.0 * np.pi))
    delta = zt + 2.0 * np.pi * k
    w = np.where(np.isfinite(var), 1.0 / np.where(np.isfinite(var), var, 1.0), 0.0)
    th = _solve_differences(graph, w[:, None, None], delta[:, None], graph.poses[graph.fixed, 2:3])
    return th[:, 0]


def lago_positions(graph: PoseGraph, theta: NDArray[np.float64], kind: Residual) -> NDArray[np.float64]:
    """Step 2: positions given the orientations ``theta`` (unwrapped is fine)."""
    info = graph.info
    ott = info[:, :2, :2]
    # the translation's target given the rotation residual: z_t − Ω_tt⁻¹ Ω_tθ r_θ
    r_th = (theta[graph.j] - theta[graph.i] - graph.z[:, 2] + np.pi) % (2.0 * np.pi) - np.pi
    shift = np.linalg.solve(ott, (info[:, :2, 2] * r_th[:, None])[..., None])[..., 0]
    zt = graph.z[:, :2]
    if kind is Residual.G2O:
        cz, sz = np.cos(graph.z[:, 2]), np.sin(graph.z[:, 2])
        rz = np.stack([np.stack([cz, -sz], -1), np.stack([sz, cz], -1)], -2)  # R(z_θ)
        shift = np.einsum("eab,eb->ea", rz, shift)
        ott = np.einsum("eab,ebc,edc->ead", rz, ott, rz)
    c, s = np.cos(theta[graph.i]), np.sin(theta[graph.i])
    ri = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # R(θ_i)
    wmat = np.einsum("eab,ebc,edc->ead", ri, ott, ri)  # R_i Ω R_iᵀ
    cvec = np.einsum("eab,eb->ea", ri, zt - shift)  # p_j − p_i ≈ R_i z_t
    return _solve_differences(graph, wmat, cvec, graph.poses[graph.fixed, :2])


@dataclass(frozen=True, slots=True)
class LagoResult:
    poses: NDArray[np.float64]  # orientations wrapped to (−π, π]
    cpu_s: float


def lago(graph: PoseGraph, kind: Residual, params: LagoParams = LagoParams()) -> LagoResult:
    """The LAGO estimate (orientations, then positions); no initial guess used."""
    t0 = time.process_time()
    th = lago_orientations(graph, params.tree)
    p = lago_positions(graph, th, kind)
    out = np.column_stack([p, (th + np.pi) % (2.0 * np.pi) - np.pi])
    return LagoResult(out, time.process_time() - t0)
