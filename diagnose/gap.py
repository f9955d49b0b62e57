"""Mappers: each chosen mapper run on the log and on its twin, scored the same way on both.

The gap is metric(log) - metric(twin): what the unmodelled effects cost the mapper. Over time it is the
difference of the two runs' aligned position errors (each against its own truth: the reference path for
the log, the twin's true path for the twin), averaged over :data:`WINDOW_S` windows; it *opens* at the
first window where it exceeds :data:`OPEN_M` and twice the twin's own error.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from smokenav.algorithms.params import base_params
from smokenav.algorithms.plugins import default_registry
from smokenav.algorithms.runner import RunResult, Stage, run_mapper
from smokenav.metrics.trajectory import ate, match_stamps

from smokenav.core.geometry import se2_compose
from smokenav.core.grid import OccupancyGrid
from smokenav.core.log import Log
from smokenav.core.trajectory import Trajectory2D

WINDOW_S = 10.0
OPEN_M = 0.05


@dataclass(frozen=True, eq=False)
class MapperGap:
    mapper: str
    metric: str  # "ate_m", "knn_cells" or "relations_m"
    log: float
    twin: float
    metrics_log: dict[str, float]
    metrics_twin: dict[str, float]
    t_s: NDArray[np.float64]  # window starts, s since the first scan
    gap_m: NDArray[np.float64]  # windowed position-error gap
    opens_at_s: float | None
    error: str | None = None

    @property
    def gap(self) -> float:
        return self.log - self.twin

    def as_dict(self) -> dict[str, object]:
        f = lambda v: None if v is None or not math.isfinite(v) else float(v)
        return {"metric": self.metric, "log": f(self.log), "twin": f(self.twin), "gap": f(self.gap),
                "opens_at_s": self.opens_at_s, "all_log": {k: f(v) for k, v in self.metrics_log.items()},
                "all_twin": {k: f(v) for k, v in self.metrics_twin.items()}, "error": self.error}


def run(log: Log, mapper: str, seed: int = 0) -> RunResult:
    cls = default_registry().load("mapper", mapper)
    return run_mapper(log, Stage(mapper, cls, base_params(cls, None, mapper)), seed)


def _errors(est: Trajectory2D, ref: Trajectory2D) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Stamps and aligned position errors of ``est`` against ``ref``."""
    e = ate(est, ref)
    idx = match_stamps(ref.stamps_ns, est.stamps_ns, 1_000_000)
    ok = idx >= 0
    p = se2_compose(np.broadcast_to(e.alignment.as_array(), (int(ok.sum()), 3)), est.poses[idx[ok]])
    return ref.stamps_ns[ok], np.hypot(*(p[:, :2] - ref.poses[ok, :2]).T)


def _windowed(stamps: NDArray[np.int64], err: NDArray[np.float64], t0: int, edges: NDArray[np.float64]
              ) -> NDArray[np.float64]:
    """Mean error per window [edges[i], edges[i+1]) of log time (NaN where a window has none)."""
    k = np.searchsorted(edges, (stamps - t0) / 1e9, side="right") - 1
    ok = (k >= 0) & (k < edges.size - 1)
    n = edges.size - 1
    cnt = np.bincount(k[ok], minlength=n)
    tot = np.bincount(k[ok], weights=err[ok], minlength=n)
    return np.where(cnt > 0, tot / np.maximum(cnt, 1), np.nan)


def _scores(r: RunResult, truth: Trajectory2D | None, gt_map: OccupancyGrid | None,
            relations: object | None) -> dict[str, float]:
    out: dict[str, float] = {}
    if truth is not None:
        out["ate_m"] = ate(r.output.trajectory, truth).translation_m.rmse
    if gt_map is not None:
        from smokenav.metrics.mapscore import score_map

        initial = None
        if truth is not None and len(truth):
            initial = truth[0][1]
        out["knn_cells"] = score_map(r.output.grid, gt_map, initial=initial).knn_error_cells
    if relations is not None:
        from smokenav.metrics.relations import relations_error

        out["relations_m"] = relations_error(r.output.trajectory, relations).trans_abs_mean  # type: ignore[arg-type]
    return out


def mapper_gaps(mappers: Sequence[str], log: Log, twin: Log, truth: Trajectory2D | None,
                twin_truth: Trajectory2D, gt_map: OccupancyGrid | None, twin_map: OccupancyGrid | None,
                relations: object | None = None, twin_relations: object | None = None, seed: int = 0,
                runs: dict[str, RunResult] | None = None, progress: object | None = None,
                prefer: Sequence[str] = ("ate_m", "relations_m", "knn_cells"),
                twin_runs: dict[str, RunResult] | None = None) -> list[MapperGap]:
    """Each mapper on both logs. ``runs`` holds finished runs on the log (reused, e.g. the estimate's);
    ``prefer`` orders the metrics the gap is given in (the first both runs have); the runs on the twin are
    put into ``twin_runs`` when it is given."""
    out = []
    for name in mappers:
        if callable(progress):
            progress(f"{name} on the log and the twin")
        try:
            rl = (runs or {}).get(name) or run(log, name, seed)
            rt = run(twin, name, seed)
            if twin_runs is not None:
                twin_runs[name] = rt
        except Exception as exc:  # noqa: BLE001 - a broken plugin is reported, not fatal
            out.append(MapperGap(name, "", math.nan, math.nan, {}, {}, np.zeros(0), np.zeros(0), None,
                                 f"{type(exc).__name__}: {exc}"))
            continue
        ml = _scores(rl, truth, gt_map, relations)
        mt = _scores(rt, twin_truth, twin_map, twin_relations)
        metric = next((m for m in prefer if m in ml and m in mt), "")
        t_s = gap = np.zeros(0)
        opens = None
        if truth is not None:
            sl, el = _errors(rl.output.trajectory, truth)
            st, et = _errors(rt.output.trajectory, twin_truth)
            t0 = int(min(sl[0], st[0]))
            edges = np.arange(0.0, (max(sl[-1], st[-1]) - t0) / 1e9 + WINDOW_S, WINDOW_S)
            wl, wt = _windowed(sl, el, t0, edges), _windowed(st, et, t0, edges)
            t_s, gap = edges[:-1], wl - wt
            open_ = np.flatnonzero(np.isfinite(gap) & (gap > OPEN_M) & (wl > 2 * wt))
            opens = float(t_s[open_[0]]) if open_.size else None
        out.append(MapperGap(name, metric, ml.get(metric, math.nan), mt.get(metric, math.nan), ml, mt, t_s, gap,
                             opens))
    return out
