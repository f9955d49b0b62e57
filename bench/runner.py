"""Run a suite: prepare its logs, skip what is done, run the rest in isolated workers, tabulate.

Results directory::

    RESULTS/suite.json          the suite and its expanded runs
    RESULTS/runs/KEY/           one finished run (``smokenav run`` layout + metrics.json, status.json)
    RESULTS/results.csv         one row per run of the suite (ok, failed or skipped), rebuilt each time

Runs are keyed by content (:mod:`smokenav.bench.keys`) and a run directory appears only when the
run is complete, so killing the bench at any moment loses no finished run, and starting it again
re-does none. Runs go to ``jobs`` local worker processes, or to a Dask cluster (``scheduler``).
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from smokenav.core.io import atomic_write_text

from .isolate import run_isolated
from .keys import code_version, eval_key, file_identity, plugin_identity, run_key, scoring_version
from .progress import Progress
from .suite import RunSpec, StageEntry, Suite, SuiteError
from .worker import base_row


@dataclass(frozen=True, slots=True)
class PreparedLog:
    log_path: str | None  # None: not available
    identity: str
    gt_map: str | None = None
    gt_truth: str | None = None
    relations: str | None = None
    reason: str = ""  # why it is not available


def prepare_log(ref: str, results: Path, data_root: str | None = None) -> PreparedLog:
    """Resolve a dataset reference: simulate it into the cache, or find the real log and its relations."""
    from smokenav.datasets.open import simulated_log, simulation_truth
    from smokenav.datasets.registry import DatasetRegistry, cache_dir

    from smokenav.core.errors import SmokenavError

    if ref.startswith("sim:"):
        bag = simulated_log(ref, cache_dir())
        gt_map, truth = simulation_truth(bag)
        return PreparedLog(str(bag), f"sim/{bag.name}", str(gt_map), str(truth))
    reg = DatasetRegistry.default(data_root)
    if ref in reg:
        r = reg.resolve(ref)
        if not r.available:
            return PreparedLog(None, "", reason=f"{r.log} not found (set SMOKENAV_DATA or --data)")
        rel = str(r.relations) if r.relations is not None and r.relations.exists() else None
        gmap = str(r.ground_truth_map) if r.ground_truth_map is not None and r.ground_truth_map.exists() else None
        return PreparedLog(str(r.log), file_identity(r.log, results / ".sha256-cache.json"), gmap, None, rel)
    p = Path(ref)
    if not p.exists():
        return PreparedLog(None, "", reason=f"{ref} not found")
    try:
        return PreparedLog(str(p), file_identity(p, results / ".sha256-cache.json"))
    except (OSError, SmokenavError) as exc:
        return PreparedLog(None, "", reason=str(exc))


def references(pl: PreparedLog, results: Path) -> list[str]:
    """The identities of the files a run is scored against (ground-truth map, truth, relations)."""
    out = []
    for f in (pl.gt_map, pl.gt_truth, pl.relations):
        if f and Path(f).is_file():
            out.append(file_identity(Path(f), results / ".sha256-cache.json"))
            if f.endswith(".yaml"):  # a map_server map's image
                pgm = Path(f).with_suffix(".pgm")
                if pgm.is_file():
                    out.append(file_identity(pgm, results / ".sha256-cache.json"))
        else:
            out.append("-")
    return out


def rescore_run(final: Path, spec: RunSpec, pl: PreparedLog, ekey: str) -> dict[str, Any]:
    """Score a finished run again from its files (map, trajectory, timing) and rewrite its metrics.json: the
    scoring code, the metrics or the references changed, the mapping did not."""
    from smokenav.core.grid import OccupancyGrid
    from smokenav.core.trajectory import Trajectory2D

    from .evaluate import evaluate

    row = json.loads((final / "metrics.json").read_text())
    for k in row.get("metric_keys", []):
        row.pop(k, None)
    try:
        timing = pd.read_csv(final / "timing.csv", dtype={"stamp_ns": np.int64, "cpu_us": np.float64})
        p = lambda f: Path(f) if f else None  # noqa: E731
        metrics, series = evaluate(OccupancyGrid.load(final / "map.yaml"), Trajectory2D.from_tum(final / "trajectory.tum"),
                                   timing["stamp_ns"].to_numpy(), np.rint(timing["cpu_us"].to_numpy() * 1000).astype(np.int64),
                                   spec.metrics, p(pl.gt_map), p(pl.gt_truth),
                                   p(pl.relations))
    except Exception as exc:  # noqa: BLE001 - a run that cannot be scored is a failed row; its files stay
        row.update(status="failed", error=f"rescoring: {type(exc).__name__}: {exc}".splitlines()[0], phase="scoring")
        return row
    if "cpu_load_pct" in series:
        lines = ["t_s,load_pct"] + [f"{t:.3f},{v:.4f}" for t, v in
                                    zip(series["cpu_load_t_s"], series["cpu_load_pct"], strict=True)]
        atomic_write_text(final / "cpu_load.csv", "\n".join(lines) + "\n")
    row.update(metrics)
    row.update(metric_keys=sorted(metrics), eval_key=ekey, status="ok", error="")
    atomic_write_text(final / "metrics.json", json.dumps(row, indent=2, sort_keys=True, default=str) + "\n")
    return row


def resolved_params(kind: str, name: str, overrides: dict[str, Any], preset: str = ""
                    ) -> tuple[dict[str, Any] | None, str]:
    """The full parameter set of a plugin with overrides applied, or (None, the one-line reason)."""
    from smokenav.algorithms.params import as_dict, base_params, with_overrides
    from smokenav.algorithms.plugins import default_registry

    from smokenav.core.errors import SmokenavError

    try:
        cls = default_registry().load(kind, name)  # type: ignore[arg-type]
        return as_dict(with_overrides(base_params(cls, preset, name), overrides, name)), ""
    except SmokenavError as exc:
        return None, str(exc)


def check_params(specs: list[RunSpec], source: str) -> None:
    """Raise a one-line :class:`SuiteError` for a parameter or preset that a mapper or filter does not have,
    before any log is prepared, and for a mapper or filter no plugin is named (a typo). A plugin that exists but
    cannot load is left to its rows (reported, not fatal)."""
    from smokenav.algorithms.params import base_params, with_overrides
    from smokenav.algorithms.plugins import default_registry

    from smokenav.core.errors import PluginError, UsageError

    seen: set[tuple[str, StageEntry]] = set()
    for s in specs:
        for kind, stage in [("mapper", s.mapper)] + [("filter", f) for f in s.filters]:
            if (kind, stage) in seen:
                continue
            seen.add((kind, stage))
            known = default_registry().names(kind)  # type: ignore[arg-type]
            if stage.name not in known:
                raise SuiteError(f"{source}: no {kind} named {stage.name!r}; available: {', '.join(known)}")
            try:
                cls = default_registry().load(kind, stage.name)  # type: ignore[arg-type]
            except PluginError:
                continue
            try:
                with_overrides(base_params(cls, stage.preset, stage.name), stage.params_dict(), stage.name)
            except UsageError as exc:
                raise SuiteError(f"{source}: {kind} {stage.label!r}: {exc}") from None


def run_suite(suite: Suite, results: Path, *, jobs: int = 2, scheduler: str | None = None,
              retry_failed: bool = False, realtime: bool = False, data_root: str | None = None,
              timeout_s: float | None = None, memory_limit_mb: float | None = None,
              progress: bool | None = None, on_row: Callable[[dict[str, Any]], None] | None = None) -> pd.DataFrame:
    results = Path(results)
    check_params(suite.runs(), suite.source or suite.name)
    from .isolate import STOPPING

    STOPPING.clear()  # a bench interrupted earlier in this process does not stop this one
    runs_dir = results / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    from .isolate import remove_stale

    remove_stale(runs_dir)
    specs = suite.runs()
    timeout = float(timeout_s or suite.timeout_s)
    mem = float(memory_limit_mb or suite.memory_limit_mb)
    atomic_write_text(results / "suite.json", json.dumps(
        {"name": suite.name, "description": suite.description, "source": suite.source, "timeout_s": timeout,
         "memory_limit_mb": mem, "code_version": code_version(), "runs": [s.as_dict() for s in specs]},
        indent=2, sort_keys=True) + "\n")

    from .prepare import missing_simulations, simulate_missing

    refs_all = [s.dataset.log for s in specs]
    simulate_missing(refs_all, jobs)  # the missing simulations in parallel children, into the cache
    left = set(missing_simulations(refs_all))  # one, or what a child could not simulate: here, with its error
    logs: dict[str, PreparedLog] = {}
    for s in specs:
        if s.dataset.log not in logs:
            if s.dataset.log in left:
                print(f"bench: simulating {s.dataset.log}", file=sys.stderr, flush=True)
            logs[s.dataset.log] = prepare_log(s.dataset.log, results, data_root)

    rows: dict[int, dict[str, Any]] = {}
    todo: list[tuple[int, dict[str, Any]]] = []
    rescore: list[tuple[int, Path, RunSpec, PreparedLog, str]] = []  # mapped, but scored by other code or metrics
    scoring = scoring_version()
    refs = {ref: tuple(references(pl, results)) for ref, pl in logs.items()}  # once per log, not per run
    plugin_ids: dict[tuple[str, str], str] = {}
    for i, s in enumerate(specs):
        pl = logs[s.dataset.log]
        if pl.log_path is None:
            rows[i] = dict(base_row(s, ""), status="skipped", error=pl.reason)
            continue
        mp, merr = resolved_params("mapper", s.mapper.name, s.mapper.params_dict(), s.mapper.preset)
        fres = [resolved_params("filter", f.name, f.params_dict(), f.preset) for f in s.filters]
        fps = [fp for fp, _ in fres]
        stages = [("mapper", s.mapper.name)] + [("filter", f.name) for f in s.filters]
        for st in stages:
            if st not in plugin_ids:
                plugin_ids[st] = plugin_identity(*st)
        plugins = tuple(plugin_ids[st] for st in stages)
        key = run_key(pl.identity, s.mapper.name, mp if mp is not None else {"unresolved": s.mapper.params_dict()},
                      [(f.name, fp if fp is not None else {"unresolved": f.params_dict()})
                       for f, fp in zip(s.filters, fps, strict=True)], s.seed, realtime=realtime, plugins=plugins)
        ekey = eval_key(key, s.metrics, refs[s.dataset.log], scoring)
        final = runs_dir / key
        if (final / "status.json").exists():
            status = json.loads((final / "status.json").read_text()).get("status")
            if status == "ok" or not retry_failed:
                row = json.loads((final / "metrics.json").read_text())
                if status == "ok" and row.get("eval_key") != ekey:
                    rescore.append((i, final, s, pl, ekey))
                # labels name a run and do not make it: the cached row takes this suite's
                rows[i] = {**row, **base_row(s, key)}
                continue
            import shutil

            shutil.rmtree(final)
        if mp is None or any(fp is None for fp in fps):  # a plugin that cannot load: failed without a worker
            err = merr or next(e for _, e in fres if e)
            from .worker import write_failed

            write_failed(runs_dir, key, base_row(s, key), err, "loading the plugin")
            rows[i] = json.loads((final / "metrics.json").read_text())
            continue
        todo.append((i, {"key": key, "spec": s.as_dict(), "runs_dir": str(runs_dir), "log_path": pl.log_path,
                         "log_identity": pl.identity, "gt_map": pl.gt_map, "gt_truth": pl.gt_truth,
                         "relations": pl.relations, "realtime": realtime, "eval_key": ekey}))

    for i, final, s, pl, ekey in rescore:  # in this process: scoring is seconds, mapping is what is cached
        rows[i] = {**rescore_run(final, s, pl, ekey), **base_row(s, final.name)}

    bar = Progress(len(todo), skipped=len(rows), bar=progress)
    t0 = time.monotonic()

    def collect(futures: dict[Any, int], completed: Callable[[Any], Any]) -> None:
        for fut in completed(futures):
            row = fut.result()
            rows[futures[fut]] = row
            bar.update(row)
            if on_row:
                on_row(row)

    try:
        if todo and scheduler:
            from distributed import Client
            from distributed import as_completed as dask_completed

            from .remote import pack, receive, reference_files, run_remote

            with Client(scheduler, timeout="30s") as client:
                # each log once, by content: every run of it takes the same scattered object
                blobs = {}
                for _, job in todo:
                    if job["log_identity"] not in blobs:
                        blobs[job["log_identity"]] = client.scatter(pack(Path(job["log_path"])), hash=False)
                futs = {client.submit(run_remote, job, blobs[job["log_identity"]], reference_files(job), timeout, mem,
                                      pure=False, key=f"smokenav-{job['key']}"): (i, job) for i, job in todo}
                for fut in dask_completed(futs):
                    i, job = futs[fut]
                    row = receive(job, *fut.result())
                    rows[i] = row
                    bar.update(row)
                    if on_row:
                        on_row(row)
        elif todo:
            pool = ThreadPoolExecutor(max_workers=max(1, jobs))

            def started(job: dict[str, Any]) -> dict[str, Any]:
                what = Progress.label(base_row(RunSpec.from_dict(job["spec"]), job["key"]))
                bar.start(what)
                try:
                    return run_isolated(job, timeout, mem)
                finally:
                    bar.stopped(what)

            try:
                collect({pool.submit(started, job): i for i, job in todo}, as_completed)
            except BaseException:
                # Ctrl-C (or a failure here): kill the workers first, so the threads that watch them return at
                # once, instead of waiting on the pool for runs that would go on to their timeout
                from .isolate import kill_all

                kill_all()
                pool.shutdown(wait=False, cancel_futures=True)
                raise
            pool.shutdown(wait=True)
    except KeyboardInterrupt:
        from .isolate import kill_all

        kill_all()
        # the table of what finished, so that a long bench stopped midway can be reported; it resumes as before.
        # A run can finish between the last row collected and the interrupt: its directory says so
        for i, job in todo:
            done = runs_dir / job["key"] / "metrics.json"
            if i not in rows and done.exists():
                rows[i] = json.loads(done.read_text())
        _write_table(results, suite.name, len(specs), rows, len(todo), t0, interrupted=True)
        raise
    finally:
        bar.close()
    return _write_table(results, suite.name, len(specs), rows, len(todo), t0, interrupted=False)


def _write_table(results: Path, name: str, runs: int, rows: dict[int, dict[str, Any]], todo: int, t0: float,
                 interrupted: bool) -> pd.DataFrame:
    """RESULTS/results.csv (a row per run with a result, in the suite's order) and RESULTS/bench.json."""
    table = pd.DataFrame([rows[i] for i in sorted(rows) if rows[i].get("status") != "interrupted"])
    atomic_write_text(results / "results.csv", table.to_csv(index=False))
    status = table["status"] if "status" in table else pd.Series(dtype=object)
    atomic_write_text(results / "bench.json", json.dumps(
        {"suite": name, "runs": runs, "ran": todo, "wall_s": time.monotonic() - t0,
         "failed": int((status == "failed").sum()), "skipped": int((status == "skipped").sum()),
         "interrupted": interrupted, "not_run": runs - len(table)}, indent=2) + "\n")
    return table


