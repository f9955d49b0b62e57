"""Figures of a bench report (matplotlib, Agg backend: no display needed).

* map over ground truth: the aligned map as an occupancy image with the ground truth's walls over it;
* CPU load over log time, one line per mapper (the study's Fig. 4.9);
* CPU per scan against scan index on the long logs, with a graph mapper's back-end solves;
* trajectories: the estimate (aligned) over the reference.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from smokenav.metrics.gridpoints import UNKNOWN, classes
from smokenav.metrics.trajectory import rigid_align_2d

from smokenav.core.geometry import Pose2D
from smokenav.core.grid import OccupancyGrid
from smokenav.core.trajectory import Trajectory2D


def _save(fig: plt.Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    fig.savefig(tmp, dpi=90, bbox_inches="tight", format="png")
    plt.close(fig)
    tmp.replace(path)
    return path


def _warped_classes(m: OccupancyGrid, gt: OccupancyGrid, T: Pose2D) -> np.ndarray:
    """The map's classes (0 free, 1 occupied, 2 unknown) read at every ground-truth cell centre through T."""
    h, w = gt.prob.shape
    r, c = np.mgrid[0:h, 0:w]
    src = T.inverse().transform_points(gt.cell_centers(r.ravel(), c.ravel()))
    ij = m.world_to_cell(src)
    cls = classes(m)
    ok = (ij[:, 0] >= 0) & (ij[:, 0] < cls.shape[0]) & (ij[:, 1] >= 0) & (ij[:, 1] < cls.shape[1])
    out = np.full(h * w, UNKNOWN, dtype=np.uint8)
    out[ok] = cls[ij[ok, 0], ij[ok, 1]]
    return out.reshape(h, w)


DRAW_PIXELS = 450  # the longest side of a map figure's image, in pixels (about the axes' size at 90 dpi)


def _overlay(ax: plt.Axes, run_dir: Path, gt: OccupancyGrid, row: pd.Series) -> None:
    """Draw the aligned map as an occupancy image (free white, unknown grey, occupied black) in the ground
    truth's frame, with the ground truth's walls over it in translucent red: misalignment shows as red
    beside black, spurious walls as black with no red."""
    m = OccupancyGrid.load(run_dir / "map.yaml")
    T = Pose2D(float(row.get("align_x") or 0.0), float(row.get("align_y") or 0.0), float(row.get("align_theta") or 0.0))
    cls = _warped_classes(m, gt, T)
    walls = gt.occupied()
    h, w = walls.shape
    k = max(1, int(np.ceil(max(h, w) / DRAW_PIXELS)))  # cells per drawn pixel
    if k > 1:  # pool so that a one-cell wall survives: occupied wins over free, free over unknown
        hp, wp = -(-h // k) * k, -(-w // k) * k
        rank = np.full((hp, wp), 0, dtype=np.uint8)  # 0 unknown, 1 free, 2 occupied
        rank[:h, :w] = np.choose(cls, [1, 2, 0]).astype(np.uint8)
        cls = np.choose(rank.reshape(hp // k, k, wp // k, k).max(axis=(1, 3)), [2, 0, 1])
        pad = np.zeros((hp, wp), dtype=bool)
        pad[:h, :w] = walls
        walls = pad.reshape(hp // k, k, wp // k, k).any(axis=(1, 3))
    img = np.choose(cls, [np.float32(1.0), np.float32(0.0), np.float32(0.8)])
    rgb = np.repeat(img[:, :, None], 3, axis=2)
    rgb[walls] = 0.35 * rgb[walls] + 0.65 * np.array([1.0, 0.1, 0.1])
    cell = gt.resolution * k
    hh, ww = walls.shape
    if abs(gt.origin.theta) > 1e-9:  # ground truths are axis-aligned; draw a rotated one in its own cells
        extent = (0.0, ww * cell, 0.0, hh * cell)
    else:
        extent = (gt.origin.x, gt.origin.x + ww * cell, gt.origin.y, gt.origin.y + hh * cell)
    ax.imshow(rgb, origin="lower", extent=extent, interpolation="nearest")


def map_over_ground_truth(run_dir: Path, gt_yaml: Path, row: pd.Series, path: Path) -> Path:
    gt = OccupancyGrid.load(gt_yaml)
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    _overlay(ax, run_dir, gt, row)
    knn = row.get("knn_error_cells", float("nan"))
    ax.set_title(f"{row['mapper']} on {row['dataset']}: kNN {knn:.2f} cells of {gt.resolution:g} m\n"
                 "map: black occupied, white free, grey unknown; ground truth: red", fontsize=8)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return _save(fig, path)


def cpu_load_over_time(series: dict[str, pd.DataFrame], dataset: str, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(6, 3))
    for mapper, df in sorted(series.items()):
        ax.plot(df["t_s"], df["load_pct"], lw=0.8, label=mapper)
    ax.set_xlabel("log time (s)")
    ax.set_ylabel("CPU load (% of one core)")
    ax.set_title(f"CPU load at real-time playback: {dataset}", fontsize=9)
    ax.legend(fontsize=7)
    return _save(fig, path)


def cpu_per_scan_along_log(per: dict[str, tuple[tuple[np.ndarray, np.ndarray], list[list[float]]]], dataset: str,
                           path: Path) -> Path:
    """Mean CPU per scan in bins of the scan index, one line per mapper; a graph mapper's back-end runs
    as crosses (the CPU of each solve) in the mapper's colour."""
    fig, ax = plt.subplots(figsize=(6.5, 3.4))
    for mapper, ((x, y), runs) in sorted(per.items()):
        (line,) = ax.plot(x, y, lw=1.0, label=mapper)
        b = np.asarray(runs, dtype=np.float64).reshape(-1, 3)
        if len(b):
            ax.plot(b[:, 0], b[:, 2] * 1e3, "x", color=line.get_color(), ms=5, label=f"{mapper}: back-end solve")
    ax.set_yscale("log")
    ax.set_xlabel("scan index")
    ax.set_ylabel("CPU (ms): per scan, binned; per solve")
    ax.set_title(f"CPU per scan along the log: {dataset}", fontsize=9)
    ax.legend(fontsize=6, ncol=2)
    return _save(fig, path)


def trajectories(runs: dict[str, Path], reference: Path | None, dataset: str, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(5, 4))
    ref = Trajectory2D.from_tum(reference) if reference is not None and reference.exists() else None
    if ref is not None:
        ax.plot(ref.poses[:, 0], ref.poses[:, 1], "k-", lw=1.2, label="ground truth")
    for mapper, d in sorted(runs.items()):
        t = Trajectory2D.from_tum(d / "trajectory.tum")
        xy = t.poses[:, :2]
        if ref is not None and len(ref) == len(t):
            T = rigid_align_2d(xy, ref.poses[:, :2])
            xy = T.transform_points(xy)
        ax.plot(xy[:, 0], xy[:, 1], lw=0.8, label=mapper)
    ax.set_aspect("equal")
    ax.set_title(f"trajectories: {dataset}", fontsize=9)
    ax.legend(fontsize=7)
    return _save(fig, path)


def maps_side_by_side(panels: list[tuple[str, Path, pd.Series]], gt_yaml: Path, title: str, path: Path) -> Path:
    """One trial mapped by one mapper behind each filter chain (the study's Figs 5.14-5.16)."""
    gt = OccupancyGrid.load(gt_yaml)
    fig, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels), 3.2), squeeze=False)
    for ax, (label, run_dir, row) in zip(axes[0], panels, strict=True):
        _overlay(ax, run_dir, gt, row)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"{label}\nkNN {row.get('knn_error_cells', float('nan')):.1f} cells, "
                     f"ATE {row.get('ate_rmse_m', float('nan')):.2f} m", fontsize=8)
    fig.suptitle(f"{title} (map black, ground truth red)", fontsize=9)
    return _save(fig, path)


def layer_over_time(traces: dict[str, pd.DataFrame], dataset: str, path: Path) -> Path:
    """The density reading and, per filter chain, the fraction of beams replaced by the sonar or dropped
    (and, dashed, that plus the confidence weight taken off the laser returns it kept)."""
    fig, ax = plt.subplots(figsize=(6.5, 3))
    ax2 = ax.twinx()
    density_drawn = False
    for label, df in sorted(traces.items()):
        t = (df["stamp_ns"] - df["stamp_ns"].iloc[0]) / 1e9
        frac = (df["sonar"] + df["dropped"]) / df["beams"].clip(lower=1)
        line, = ax.plot(t, frac, lw=0.8, label=f"{label}: replaced or dropped")
        if "laser_weight" in df and (df["laser"] - df["laser_weight"]).abs().max() > 1e-6:
            off = (df["laser"] - df["laser_weight"]) / df["beams"].clip(lower=1)
            ax.plot(t, frac + off, lw=0.6, ls="--", color=line.get_color(),
                    label=f"{label}: and the weight taken off kept returns")
        if not density_drawn and df["density_per_m"].notna().any():
            ax2.plot(t, df["density_per_m"], "k-", lw=1.0, alpha=0.6, label="density reading")
            density_drawn = True
    ax.set_ylim(0, 1)
    ax.set_xlabel("log time (s)")
    ax.set_ylabel("fraction of beams")
    ax2.set_ylabel("smoke density (1/m)")
    ax.set_title(f"the layer over time: {dataset}", fontsize=9)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=6, loc="upper left")
    return _save(fig, path)
