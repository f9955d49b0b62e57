"""Runs on a Dask cluster that shares no filesystem with the client.

The client ships each log once, by content: its bytes are scattered to the cluster as one object named by the
log's identity, and every run of that log takes the same object, so Dask moves it to a worker at most once.
The small reference files (ground-truth map, truth, relations) travel inside the job. The worker unpacks the log
into its own folder (kept per identity, so a second run of it on that worker reads it from disk), runs the job
there exactly as the local pool does (:func:`~smokenav.bench.isolate.run_isolated`: the same child process,
timeout and memory limit), and returns the finished run directory as bytes; the client unpacks it into its own
results folder and publishes it atomically. Nothing of the client's paths is used on the worker.

Trust: Dask pickles the jobs and results over its connections, so connect only to a scheduler you trust.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import tarfile
import tempfile
import time
from pathlib import Path
from typing import Any

from smokenav.core.io import atomic_write_text

REFERENCE_KEYS = ("gt_map", "gt_truth", "relations")


def pack(path: Path) -> bytes:
    """A file or a folder (a ROS 2 bag, a run directory) as an uncompressed tar, its top entry named ``path``'s name."""
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w") as tar:
        tar.add(path, arcname=path.name)
    return buf.getvalue()


def unpack(data: bytes, into: Path) -> Path:
    """Extract ``pack``'s bytes into the folder ``into``; returns the top entry's path."""
    into.mkdir(parents=True, exist_ok=True)
    with tarfile.open(fileobj=io.BytesIO(data), mode="r") as tar:
        names = tar.getnames()
        tar.extractall(into, filter="data")  # no absolute paths, no links out of ``into``
    return into / names[0].split("/")[0]


def reference_files(job: dict[str, Any]) -> dict[str, dict[str, bytes]]:
    """The job's reference files as bytes, by job key (a map_server map travels with its image)."""
    out: dict[str, dict[str, bytes]] = {}
    for k in REFERENCE_KEYS:
        if not job.get(k):
            continue
        p = Path(job[k])
        files = {p.name: p.read_bytes()}
        if p.suffix == ".yaml":
            for img in p.parent.glob(p.stem + ".*"):
                if img.suffix in (".pgm", ".png") and img.is_file():
                    files[img.name] = img.read_bytes()
        out[k] = files
    return out


def _workdir() -> Path:
    try:
        from distributed import get_worker

        return Path(get_worker().local_directory) / "smokenav"
    except (ImportError, ValueError):  # not on a Dask worker (tests call it directly)
        return Path(tempfile.gettempdir()) / f"smokenav-remote-{os.getpid()}"


def run_remote(job: dict[str, Any], log_blob: bytes, references: dict[str, dict[str, bytes]], timeout_s: float,
               memory_limit_mb: float) -> tuple[dict[str, Any], bytes]:
    """On a worker: run ``job`` against the shipped log and references; returns (row, packed run directory)."""
    from .isolate import run_isolated

    work = _workdir()
    ident = job["log_identity"].replace("/", "_")
    store = work / "logs" / ident
    if not store.exists():  # unpacked once per worker and log, published by a rename (a racing thread's loses)
        tmp = Path(tempfile.mkdtemp(prefix=f".{ident}.", dir=_mkdir(store.parent)))
        unpack(log_blob, tmp)
        try:
            os.rename(tmp, store)
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)
    log_name = next(p.name for p in store.iterdir() if not p.name.startswith("."))
    local = dict(job, log_path=str(store / log_name), runs_dir=str(work / "runs"))
    refdir = Path(tempfile.mkdtemp(prefix=f".{job['key']}-refs-", dir=_mkdir(work / "refs")))
    try:
        for k in REFERENCE_KEYS:
            local[k] = None
        for k, files in references.items():
            sub = _mkdir(refdir / k)
            for name, data in files.items():
                (sub / name).write_bytes(data)
            local[k] = str(sub / next(iter(files)))
        row = run_isolated(local, timeout_s, memory_limit_mb)
        run_dir = Path(local["runs_dir"]) / job["key"]
        blob = pack(run_dir) if run_dir.exists() else b""
        shutil.rmtree(run_dir, ignore_errors=True)
        return row, blob
    finally:
        shutil.rmtree(refdir, ignore_errors=True)


def _mkdir(p: Path) -> Path:
    p.mkdir(parents=True, exist_ok=True)
    return p


def receive(job: dict[str, Any], row: dict[str, Any], blob: bytes) -> dict[str, Any]:
    """On the client: publish a finished run directory from a worker into the results folder; the row's file
    references are the client's again."""
    from .worker import publish

    runs_dir = Path(job["runs_dir"])
    final = runs_dir / job["key"]
    if not blob:  # interrupted: nothing was published
        return row
    stage = Path(tempfile.mkdtemp(prefix=f".{job['key']}.tmp-{os.getpid()}-{time.monotonic_ns()}-", dir=runs_dir))
    try:
        got = unpack(blob, stage)
        mfile = got / "metrics.json"
        if mfile.exists():
            row = json.loads(mfile.read_text())
            for k in REFERENCE_KEYS:
                if k in row:
                    row[k] = job.get(k) or ""
            atomic_write_text(mfile, json.dumps(row, indent=2, sort_keys=True, default=str) + "\n")
        publish(got, final)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return json.loads((final / "metrics.json").read_text())
