"""Reading and writing g2o (``VERTEX_SE2``/``EDGE_SE2``) and TORO (``VERTEX2``/``EDGE2``) graph files.

The line tag decides the format, not the extension. g2o stores the information's upper triangle in the
order I11 I12 I13 I22 I23 I33; TORO stores Ixx Ixy Iyy Iθθ Ixθ Iyθ. A file is written back in the tags
it was read with. Any malformed line is an error naming the file and the line.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from smokenav.core.errors import LogError
from smokenav.core.io import atomic_write_text

from .model import PoseGraph, Residual

_G2O_UT = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
_TORO_UT = ((0, 0), (0, 1), (1, 1), (2, 2), (0, 2), (1, 2))
_IGNORED = {"FIX", "EQUIV", "PARAMS_SE2OFFSET", "#"}


def _infos(values: list[list[float]], order: tuple[tuple[int, int], ...]) -> np.ndarray:
    """(E, 3, 3) symmetric information matrices from the files' six upper-triangle entries per edge."""
    v = np.asarray(values, dtype=np.float64).reshape(-1, 6)
    m = np.zeros((v.shape[0], 3, 3))
    for k, (a, b) in enumerate(order):
        m[:, a, b] = m[:, b, a] = v[:, k]
    return m


def read_graph(path: str | Path) -> PoseGraph:
    """Read a g2o or TORO 2D pose graph; the first vertex in the file is the fixed one unless a FIX line says."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise LogError(f"cannot read: {exc.strerror or exc}", file=path) from None
    ids: list[int] = []
    poses: list[tuple[float, float, float]] = []
    edges: list[tuple[int, int, float, float, float]] = []
    infos: list[list[float]] = []
    edge_lines: list[int] = []
    fixed_id: int | None = None
    tags: set[str] = set()
    for lineno, line in enumerate(text.splitlines(), 1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        tag = parts[0]
        try:
            if tag in ("VERTEX_SE2", "VERTEX2"):
                if len(parts) < 5:
                    raise ValueError("expected: id x y theta")
                ids.append(int(parts[1]))
                vals = [float(parts[2]), float(parts[3]), float(parts[4])]
                poses.append((vals[0], vals[1], vals[2]))
                tags.add(tag)
            elif tag in ("EDGE_SE2", "EDGE2"):
                if len(parts) < 12:
                    raise ValueError("expected: i j dx dy dtheta and 6 information entries")
                vals = [float(v) for v in parts[3:12]]
                edges.append((int(parts[1]), int(parts[2]), vals[0], vals[1], vals[2]))
                infos.append(vals[3:])
                edge_lines.append(lineno)
                tags.add(tag)
            elif tag == "FIX":
                fixed_id = int(parts[1])
                continue
            elif tag in _IGNORED:
                continue
            else:
                raise ValueError(f"unknown tag {tag!r} (expected VERTEX_SE2/EDGE_SE2 or VERTEX2/EDGE2)")
        except (ValueError, IndexError) as exc:
            raise LogError(f"line {lineno}: {exc}", file=path, field=tag) from None
        if not all(map(math.isfinite, vals)):
            raise LogError(f"line {lineno}: non-finite value", file=path, field=tag)
    if not ids:
        raise LogError("no VERTEX_SE2 or VERTEX2 line", file=path)
    if {"VERTEX_SE2", "EDGE_SE2"} & tags and {"VERTEX2", "EDGE2"} & tags:
        raise LogError("mixes g2o (VERTEX_SE2/EDGE_SE2) and TORO (VERTEX2/EDGE2) tags", file=path)
    id_arr = np.asarray(ids, dtype=np.int64)
    order = np.argsort(id_arr, kind="stable")
    id_arr = id_arr[order]
    if np.any(np.diff(id_arr) == 0):
        dup = int(id_arr[np.flatnonzero(np.diff(id_arr) == 0)[0]])
        raise LogError(f"vertex {dup} defined twice", file=path, field="VERTEX")
    pose_arr = np.asarray(poses, dtype=np.float64)[order]
    e = np.asarray([ed[:2] for ed in edges], dtype=np.int64).reshape(-1, 2)
    rows = np.searchsorted(id_arr, e)
    bad = (rows >= id_arr.size) | (id_arr[np.minimum(rows, id_arr.size - 1)] != e)
    if bad.any():
        k = int(np.flatnonzero(bad.any(axis=1))[0])
        raise LogError(f"edge {edges[k][0]} -> {edges[k][1]} names a vertex that is not defined", file=path,
                       field="EDGE")
    z = np.asarray([ed[2:] for ed in edges], dtype=np.float64).reshape(-1, 3)
    toro = "VERTEX2" in tags or "EDGE2" in tags
    info = _infos(infos, _TORO_UT if toro else _G2O_UT)
    if info.shape[0]:
        # the solvers need Ω > 0: a singular or indefinite one makes the normal equations meaningless
        low = np.linalg.eigvalsh(info)[:, 0]
        bad_pd = np.flatnonzero(~(low > 0.0))
        if bad_pd.size:
            k = int(bad_pd[0])
            raise LogError(f"line {edge_lines[k]}: edge {edges[k][0]} -> {edges[k][1]}: the information matrix is "
                           f"not positive definite (smallest eigenvalue {low[k]:.3g})"
                           + (f"; {bad_pd.size} edges in all" if bad_pd.size > 1 else ""),
                           file=path, field="EDGE information")
    fixed = 0 if fixed_id is None else int(np.searchsorted(id_arr, fixed_id))
    if fixed_id is not None and (fixed >= id_arr.size or id_arr[fixed] != fixed_id):
        raise LogError(f"FIX names vertex {fixed_id}, which is not defined", file=path, field="FIX")
    return PoseGraph(id_arr, pose_arr, rows[:, 0].copy(), rows[:, 1].copy(), z, info, fixed,
                     "toro" if toro else "g2o", Residual.LAGO if toro else Residual.G2O)


def write_graph(graph: PoseGraph, path: str | Path, fmt: str | None = None) -> Path:
    """Write ``graph`` (its current poses) atomically, in ``fmt`` ("g2o"/"toro"; default: as read)."""
    fmt = fmt or graph.source_format
    vtag, etag, order = (("VERTEX_SE2", "EDGE_SE2", _G2O_UT) if fmt == "g2o" else ("VERTEX2", "EDGE2", _TORO_UT))
    out: list[str] = []
    for vid, (x, y, th) in zip(graph.ids.tolist(), graph.poses.tolist()):
        out.append(f"{vtag} {vid} {x:.9g} {y:.9g} {th:.9g}")
    for a, b, zz, om in zip(graph.ids[graph.i].tolist(), graph.ids[graph.j].tolist(), graph.z.tolist(),
                            graph.info):
        inf = " ".join(f"{om[r, c]:.9g}" for r, c in order)
        out.append(f"{etag} {a} {b} {zz[0]:.9g} {zz[1]:.9g} {zz[2]:.9g} {inf}")
    if graph.fixed != 0:
        out.append(f"FIX {int(graph.ids[graph.fixed])}")
    return atomic_write_text(Path(path), "\n".join(out) + "\n")
