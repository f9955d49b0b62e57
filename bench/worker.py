"""One benchmark run, executed in its own process: ``python -m smokenav.bench.worker JOB.json``.

The worker opens the log, builds the mapper and filters from the plugin registry, runs them with the
framework's measurement, scores the result and writes the run directory (the ``smokenav run`` layout
plus ``metrics.json``, ``cpu_load.csv`` and ``status.json``) under a temporary name, renamed into
place only when complete: a run directory that exists is finished. A mapper that raises becomes a
failed run with its error; the process still exits 0. Timeouts, memory limits and crashes are the
parent's business (:mod:`smokenav.bench.isolate`).
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
import traceback
import warnings
from pathlib import Path
from typing import Any

from smokenav.core.io import atomic_write_text

from .suite import RunSpec


def base_row(spec: RunSpec, key: str) -> dict[str, Any]:
    return {"key": key, "dataset": spec.dataset.label, "log": spec.dataset.log, "mapper": spec.mapper.label,
            "mapper_name": spec.mapper.name, "filters": spec.chain_label, "seed": spec.seed}


def publish(tmp: Path, final: Path) -> None:
    """Move a finished run directory into place; a run that finished meanwhile wins."""
    try:
        os.rename(tmp, final)
    except OSError:
        if final.exists():
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            raise


def write_failed(runs_dir: Path, key: str, row: dict[str, Any], error: str, phase: str,
                 files: dict[str, str] | None = None) -> Path:
    """Publish a failed run: its row, its status and ``files`` (name: text; the traceback, the worker's
    stderr), so what went wrong is kept beside the row."""
    tmp = runs_dir / f".{key}.tmp-{os.getpid()}-{time.monotonic_ns()}"
    tmp.mkdir(parents=True, exist_ok=True)
    for name, text in (files or {}).items():
        atomic_write_text(tmp / name, text)
    row = dict(row, status="failed", error=error, phase=phase)
    atomic_write_text(tmp / "metrics.json", json.dumps(row, indent=2, sort_keys=True) + "\n")
    atomic_write_text(tmp / "status.json", json.dumps({"status": "failed", "error": error, "phase": phase}) + "\n")
    final = runs_dir / key
    publish(tmp, final)
    return final


def execute(job: dict[str, Any]) -> Path:
    from smokenav.algorithms.params import as_dict, base_params, with_overrides
    from smokenav.algorithms.plugins import default_registry
    from smokenav.algorithms.runner import Stage, run_mapper, write_run
    from smokenav.core.errors import SmokenavError
    from smokenav.datasets.open import open_log

    from .evaluate import evaluate

    spec = RunSpec.from_dict(job["spec"])
    key = job["key"]
    runs_dir = Path(job["runs_dir"])
    row = base_row(spec, key)
    phase = "setup"
    try:
        reg = default_registry()
        mcls = reg.load("mapper", spec.mapper.name)
        base = base_params(mcls, spec.mapper.preset, spec.mapper.label)
        mapper = Stage(spec.mapper.label, mcls, with_overrides(base, spec.mapper.params_dict(), spec.mapper.label))
        filters = []
        for f in spec.filters:
            fcls = reg.load("filter", f.name)
            filters.append(Stage(f.label, fcls, with_overrides(base_params(fcls, f.preset, f.label), f.params_dict(),
                                                               f.label)))
        phase = "reading the log"
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            log = open_log(job["log_path"])
            phase = "mapping"
            result = run_mapper(log, mapper, spec.seed, filters, realtime=bool(job.get("realtime")))
        tmp = runs_dir / f".{key}.tmp-{os.getpid()}-{time.monotonic_ns()}"
        phase = "writing"
        write_run(result, tmp, log, {"bench": {"key": key, "spec": spec.as_dict(), "log_identity": job["log_identity"],
                                               "warnings": sorted({str(w.message) for w in caught})}})
        phase = "scoring"
        p = lambda k: Path(job[k]) if job.get(k) else None  # noqa: E731
        metrics, series = evaluate(result.output.grid, result.output.trajectory, result.scan_stamps_ns,
                                   result.scan_cpu_ns, spec.metrics, p("gt_map"), p("gt_truth"), p("relations"))
        if "cpu_load_pct" in series:
            lines = ["t_s,load_pct"] + [f"{t:.3f},{v:.4f}" for t, v in
                                        zip(series["cpu_load_t_s"], series["cpu_load_pct"], strict=True)]
            atomic_write_text(tmp / "cpu_load.csv", "\n".join(lines) + "\n")
        summary = result.summary()
        row.update({k: summary[k] for k in ("scans", "scans_processed", "cpu_s", "cpu_ms_per_scan_mean",
                                            "cpu_ms_per_scan_median", "realtime_factor", "peak_rss_mb",
                                            "mapper_rss_mb", "wall_s",
                                            "log_duration_s")})
        row.update(metrics)
        row.update(metric_keys=sorted(metrics), eval_key=job.get("eval_key", ""))
        row["mapper_params"] = json.dumps(as_dict(mapper.params), sort_keys=True)
        row.update(gt_map=job.get("gt_map") or "", gt_truth=job.get("gt_truth") or "", relations=job.get("relations") or "")
        row["realtime_playback"] = bool(job.get("realtime"))
        # what the log's reader warned of ("no odometry", "mount assumed identity"): shown in the table and report
        row["log_warnings"] = " | ".join(sorted({str(w.message) for w in caught}))
        row["status"], row["error"] = "ok", ""
        atomic_write_text(tmp / "metrics.json", json.dumps(row, indent=2, sort_keys=True, default=str) + "\n")
        atomic_write_text(tmp / "status.json", json.dumps({"status": "ok"}) + "\n")
        publish(tmp, runs_dir / key)
        return runs_dir / key
    except (SmokenavError, Exception) as exc:  # noqa: BLE001 - any failure of a run is a failed row
        msg = str(exc).splitlines()[0] if str(exc) else ""
        err = msg if isinstance(exc, SmokenavError) else f"{type(exc).__name__}: {msg}".rstrip(": ")
        tb = traceback.format_exc()
        if not isinstance(exc, SmokenavError):
            sys.stderr.write(tb)
        return write_failed(runs_dir, key, row, err, phase, {"traceback.txt": tb})


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m smokenav.bench.worker JOB.json", file=sys.stderr)
        return 2
    from smokenav.core.proc import PARENT_ENV, die_with_parent

    parent = os.environ.get(PARENT_ENV, "")
    if parent.isdigit():  # a bench killed outright (SIGKILL, SIGTERM) takes its runs with it
        die_with_parent(int(parent))
    execute(json.loads(Path(args[0]).read_text()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
