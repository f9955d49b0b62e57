"""Run one mapper over one log, with framework-owned measurement, and write the run directory.

Measured here, never by the mapper: CPU time (user + sys of the calling thread) of every
``process`` call and of ``finish``, the filters' CPU, wall time, and the process's peak RSS.
numba kernels are compiled (or loaded from their cache) before the clock starts, and that time is
reported apart as ``warmup_s``.

Run directory (``smokenav run -o DIR``): ``map.pgm`` + ``map.yaml`` (map_server), ``trajectory.tum``
(one pose per scan at its header stamp), ``timing.csv`` (CPU per scan), ``layer.csv`` when filters ran
(their CPU per scan, the smoke-density reading, and how many beams came from the laser, from the sonar
or were dropped) and ``run.json`` (resolved parameters, seed, log SHA-256, versions, git revision and
the measurements).
"""

from __future__ import annotations

import itertools
import math
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smokenav.core.errors import MapperError, SmokenavError
from smokenav.core.geometry import Pose2D
from smokenav.core.io import atomic_write_text
from smokenav.core.log import Frame, Log
from smokenav.core.manifest import write_manifest

from .api import MapperOutput, SensorSetup, sensor_setup
from .params import as_dict


@dataclass(frozen=True, slots=True)
class Stage:
    """A configured mapper or filter: its registered name, class and resolved parameters."""

    name: str
    cls: type
    params: Any


@dataclass(frozen=True, eq=False)
class LayerTrace:
    """What the filters did, scan by scan: CPU, the density reading, and where the beams came from."""

    filter_cpu_ns: NDArray[np.int64]  # (N,) CPU of the whole filter chain per scan
    density: NDArray[np.float64]  # (N,) latest smoke-density reading at the scan (NaN: none)
    sources: NDArray[np.int32]  # (N, 3) beams from the laser, from the sonar, dropped (BeamSource order)
    beams: NDArray[np.int32]  # (N,) beams per scan
    laser_weight: NDArray[np.float64]  # (N,) the laser beams' summed confidence (= their count without one)

    def csv(self, stamps_ns: NDArray[np.int64]) -> str:
        lines = ["stamp_ns,filter_cpu_us,density_per_m,beams,laser,sonar,dropped,laser_weight"]
        for t, c, d, b, (a, s_, x), w in zip(stamps_ns.tolist(), self.filter_cpu_ns.tolist(), self.density.tolist(),
                                             self.beams.tolist(), self.sources.tolist(), self.laser_weight.tolist(),
                                             strict=True):
            lines.append(f"{t},{c / 1000:.3f},{'' if math.isnan(d) else f'{d:.6g}'},{b},{a},{s_},{x},{w:.6g}")
        return "\n".join(lines) + "\n"


class FilterChain:
    """Filters built in order, each from the sensor setup the previous one outputs; every call guarded."""

    def __init__(self, stages: Sequence[Stage], sensor: SensorSetup, seed: int) -> None:
        self.stages = tuple(stages)
        self.filters = []
        for i, st in enumerate(self.stages):
            f = _guard(st, "construction", lambda st=st, sensor=sensor, i=i: st.cls(st.params, sensor,
                                                                                   seed + 1000 * (i + 1)))
            self.filters.append(f)
            sensor = _guard(st, "output_sensor()", f.output_sensor)
        self.sensor = sensor

    def apply(self, frame: Frame) -> Frame:
        for st, f in zip(self.stages, self.filters, strict=True):
            frame = _guard(st, f"apply() on scan {frame.index}", lambda f=f, frame=frame: f.apply(frame))
        return frame


@dataclass(frozen=True, eq=False)
class RunResult:
    output: MapperOutput
    mapper: Stage
    filters: tuple[Stage, ...]
    seed: int
    scan_stamps_ns: NDArray[np.int64]
    scan_cpu_ns: NDArray[np.int64]  # mapper CPU for each scan
    finish_cpu_s: float
    filter_cpu_s: float
    wall_s: float
    warmup_s: float
    peak_rss_mb: float
    log_duration_s: float
    extra: dict[str, Any] = field(default_factory=dict)
    layer: LayerTrace | None = None
    baseline_rss_mb: float = 0.0  # resident memory when mapping started (interpreter, imports, warmed kernels)

    @property
    def scans(self) -> int:
        return int(self.scan_stamps_ns.shape[0])

    @property
    def cpu_s(self) -> float:
        """User + sys CPU of the mapping: every process() call plus finish()."""
        return float(self.scan_cpu_ns.sum()) * 1e-9 + self.finish_cpu_s

    def summary(self) -> dict[str, Any]:
        per = self.scan_cpu_ns * 1e-6
        return {
            "scans": self.scans,
            "scans_processed": int(self.output.scans_processed),
            "cpu_s": self.cpu_s,
            "finish_cpu_s": self.finish_cpu_s,
            "filter_cpu_s": self.filter_cpu_s,
            "filter_ms_per_scan_median": (float(np.median(self.layer.filter_cpu_ns)) * 1e-6
                                          if self.layer is not None and self.scans else None),
            "cpu_ms_per_scan_mean": float(per.mean()) if per.size else 0.0,
            "cpu_ms_per_scan_median": float(np.median(per)) if per.size else 0.0,
            "cpu_ms_per_scan_max": float(per.max()) if per.size else 0.0,
            "wall_s": self.wall_s,
            "warmup_s": self.warmup_s,
            "peak_rss_mb": self.peak_rss_mb,
            # the mapper's own share: the high-water mark above what the process held when mapping started
            "mapper_rss_mb": max(0.0, self.peak_rss_mb - self.baseline_rss_mb) if self.baseline_rss_mb else None,
            "log_duration_s": self.log_duration_s,
            "realtime_factor": (self.log_duration_s / self.cpu_s) if self.cpu_s > 0 else math.inf,
        }


def peak_rss_mb() -> float:
    """Peak resident set size of this process so far (MiB)."""
    try:
        import resource

        kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        return kb / 1024.0 if sys.platform != "darwin" else kb / 2**20
    except ImportError:  # Windows
        import psutil

        info = psutil.Process().memory_info()
        return float(getattr(info, "peak_wset", info.rss)) / 2**20


def current_rss_mb() -> float:
    """Resident set size of this process now (MiB)."""
    import psutil

    return float(psutil.Process().memory_info().rss) / 2**20


def run_mapper(log: Log, mapper: Stage, seed: int = 0, filters: Sequence[Stage] = (),
               on_frame: Callable[[int], None] | None = None, realtime: bool = False) -> RunResult:
    """Feed every frame of ``log`` through ``filters`` into ``mapper`` and measure it.

    With ``realtime`` each frame is handed over no earlier than its stamp's offset from the first
    scan (a true real-time playback); otherwise frames follow each other as fast as they are mapped.
    """
    t_warm = time.perf_counter()
    for st in (*filters, mapper):
        warm = getattr(st.cls, "warmup", None)
        if callable(warm):
            warm()
    warmup_s = time.perf_counter() - t_warm

    chain = FilterChain(filters, sensor_setup(log), seed)
    m = _guard(mapper, "construction", lambda: mapper.cls(mapper.params, chain.sensor, seed))
    baseline_rss = current_rss_mb()

    n = len(log)
    stamps = np.empty(n, dtype=np.int64)
    cpu = np.empty(n, dtype=np.int64)
    filter_ns = 0
    f_cpu = np.zeros(n, dtype=np.int64)
    density = np.full(n, np.nan)
    sources = np.zeros((n, 3), dtype=np.int32)
    beams = np.zeros(n, dtype=np.int32)
    weight = np.zeros(n, dtype=np.float64)
    k = 0
    clock = time.thread_time_ns
    t0 = time.perf_counter()
    first_ns: int | None = None
    for frame in _read_ahead(log, READ_AHEAD):
        if realtime:
            first_ns = frame.stamp_ns if first_ns is None else first_ns
            due = t0 + (frame.stamp_ns - first_ns) * 1e-9
            while (wait := due - time.perf_counter()) > 0:
                time.sleep(min(wait, 0.5))
        if filters:
            c0 = clock()
            frame = chain.apply(frame)
            dt = clock() - c0
            filter_ns += dt
            f_cpu[k] = dt
            beams[k] = frame.scan.geometry.beams
            if frame.smoke is not None:
                density[k] = frame.smoke.extinction_per_m
            sources[k] = frame.source_counts()
            weight[k] = frame.laser_weight()
        c0 = clock()
        try:  # inline, not through _guard: the interval holds the mapper's call and nothing of ours
            pose = m.process(frame)
        except SmokenavError:
            raise
        except Exception as exc:
            raise _plugin_error(mapper, f"process() on scan {frame.index} (stamp {frame.stamp_ns} ns)", exc) from exc
        cpu[k] = clock() - c0
        if not isinstance(pose, Pose2D):
            raise MapperError(f"{mapper.name}: process() returned {type(pose).__name__}, not a Pose2D "
                              f"(scan {frame.index})")
        stamps[k] = frame.stamp_ns
        k += 1
        if on_frame is not None:
            on_frame(k)
    c0 = clock()
    out = _guard(mapper, "finish()", m.finish)
    finish_s = (clock() - c0) * 1e-9
    wall = time.perf_counter() - t0
    _check_output(mapper.name, out, stamps[:k])
    layer = LayerTrace(f_cpu[:k], density[:k], sources[:k], beams[:k], weight[:k]) if filters else None
    return RunResult(out, mapper, tuple(filters), seed, stamps[:k], cpu[:k], finish_s, filter_ns * 1e-9, wall,
                     warmup_s, peak_rss_mb(), log.duration_s, layer=layer, baseline_rss_mb=baseline_rss)


READ_AHEAD = 64  # frames decoded before they are mapped, so decoding does not evict the mapper's caches per scan


def _read_ahead(log: Log, n: int) -> Iterator[Frame]:
    """The log's frames, decoded ``n`` at a time: a mapper's per-scan CPU is measured between decodes,
    and a decode between every two scans (a bag read, numpy and Python objects) costs a scan-matching
    mapper its warm caches, which is the reader's cost rather than the mapper's."""
    it = iter(log)
    while chunk := list(itertools.islice(it, n)):
        yield from chunk


def _guard(stage: Stage, what: str, call: Callable[[], Any]) -> Any:
    """Run a plugin call; anything it raises becomes one MapperError naming the stage and the call."""
    try:
        return call()
    except SmokenavError:
        raise
    except Exception as exc:
        raise _plugin_error(stage, what, exc) from exc


def _plugin_error(stage: Stage, what: str, exc: Exception) -> MapperError:
    """The one-line error for an exception a plugin raised in ``what``."""
    msg = str(exc).splitlines()[0] if str(exc) else ""
    return MapperError(f"{stage.name} ({stage.cls.__module__}.{stage.cls.__qualname__}) failed in {what}: "
                       f"{type(exc).__name__}{': ' + msg if msg else ''}")


def _check_output(name: str, out: MapperOutput, stamps: NDArray[np.int64]) -> None:
    if not isinstance(out, MapperOutput):
        raise MapperError(f"{name}: finish() returned {type(out).__name__}, not a MapperOutput")
    t = out.trajectory
    if len(t) != stamps.shape[0]:
        raise MapperError(f"{name}: trajectory has {len(t)} poses for {stamps.shape[0]} scans")
    if not np.array_equal(t.stamps_ns, stamps):
        bad = int(np.flatnonzero(t.stamps_ns != stamps)[0])
        raise MapperError(f"{name}: trajectory stamp {bad} is {t.stamps_ns[bad]} ns, the scan's is {stamps[bad]} ns")
    if not np.isfinite(t.poses).all():
        raise MapperError(f"{name}: trajectory has non-finite poses")


def write_run(result: RunResult, out_dir: Path, log: Log, extra: dict[str, Any] | None = None) -> Path:
    """Write the run directory; returns the path of run.json (written last, atomically)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    result.output.grid.save(out_dir / "map.yaml")
    result.output.trajectory.to_tum(out_dir / "trajectory.tum")
    for name, traj in result.output.extra_trajectories.items():
        traj.to_tum(out_dir / f"trajectory_{name}.tum")
    lines = ["stamp_ns,cpu_us"] + [f"{s},{c / 1000:.3f}" for s, c in
                                   zip(result.scan_stamps_ns.tolist(), result.scan_cpu_ns.tolist(), strict=True)]
    atomic_write_text(out_dir / "timing.csv", "\n".join(lines) + "\n")
    files = {"map": "map.yaml", "trajectory": "trajectory.tum", "timing": "timing.csv"}
    if result.layer is not None:
        atomic_write_text(out_dir / "layer.csv", result.layer.csv(result.scan_stamps_ns))
        files["layer"] = "layer.csv"
    body: dict[str, Any] = {
        "kind": "run",
        "mapper": {"name": result.mapper.name, "summary": getattr(result.mapper.cls, "summary", ""),
                   "class": f"{result.mapper.cls.__module__}.{result.mapper.cls.__qualname__}",
                   "params": as_dict(result.mapper.params)},
        "filters": [{"name": f.name, "params": as_dict(f.params)} for f in result.filters],
        "seed": result.seed,
        "log": {"path": str(log.path) if log.path else None, "sha256": log.sha256, "format": log.format,
                "scans": len(log), "duration_s": log.duration_s, "no_return": log.no_return.as_dict(),
                "laser_mount": log.laser_mount.as_array().tolist(), "warnings": list(log.warnings)},
        "info": dict(result.output.info),
        "files": files,
        **result.summary(),
    }
    if extra:
        body.update(extra)
    return write_manifest(out_dir / "run.json", body)
