"""Run one benchmark job in a child process, with a timeout and a memory limit.

The same function serves the local pool and Dask workers, so both paths give the same results.
The child is ``python -m smokenav.bench.worker``; the parent watches its resident memory (with its
own children) through psutil, kills it past the limit or the timeout, and records a run that died
without a result (timeout, memory, crash, signal) as a failed run naming the cause.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import psutil
from smokenav.core.proc import PARENT_ENV

from .worker import write_failed

_LIVE: set[int] = set()  # process groups of running workers, killed if the bench is interrupted
_LOCK = threading.Lock()
STOPPING = threading.Event()  # set on Ctrl-C: no new worker starts, a killed one is not a failed run


def kill_all() -> None:
    """Kill every running worker at once (on Ctrl-C). Their runs are not recorded as failed: a later bench
    runs them. (A bench killed outright takes its workers with it: they die with their parent.)"""
    STOPPING.set()
    with _LOCK:
        pids = list(_LIVE)
    for pid in pids:
        try:
            os.killpg(pid, signal.SIGKILL)
        except OSError:
            pass


def _rss_mb(proc: psutil.Process) -> float:
    try:
        total = proc.memory_info().rss
        for c in proc.children(recursive=True):
            try:
                total += c.memory_info().rss
            except psutil.Error:
                pass
        return total / 2**20
    except psutil.Error:
        return 0.0


def _last_line(path: Path) -> str:
    try:
        lines = [ln for ln in path.read_text(errors="replace").splitlines() if ln.strip()]
    except OSError:
        return ""
    return lines[-1].strip()[:300] if lines else ""


def _tail(path: Path, limit: int = 1 << 18) -> str:
    """The last ``limit`` bytes of the worker's stderr (a traceback, a fault handler's dump), kept with its row."""
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            f.seek(max(0, f.tell() - limit))
            return f.read().decode("utf-8", errors="replace")
    except OSError:
        return ""


def remove_stale(runs_dir: Path) -> int:
    """Remove temporary directories left by benches or workers that were killed (their pid is gone)."""
    import shutil

    removed = 0
    for d in runs_dir.glob(".*"):
        if not d.is_dir():
            continue
        rest = d.name[1:].replace(".tmp", "").split("-")
        pid = int(rest[1]) if len(rest) > 1 and rest[1].isdigit() else None
        if pid is None or not psutil.pid_exists(pid):
            shutil.rmtree(d, ignore_errors=True)
            removed += 1
    return removed


def run_isolated(job: dict[str, Any], timeout_s: float, memory_limit_mb: float, poll_s: float = 0.1) -> dict[str, Any]:
    """Execute ``job`` in a child process; returns the run's row (metrics.json)."""
    runs_dir = Path(job["runs_dir"])
    runs_dir.mkdir(parents=True, exist_ok=True)
    key = job["key"]
    final = runs_dir / key
    if STOPPING.is_set():
        return {"key": key, "status": "interrupted"}
    # one worker per run key, across benches sharing the results folder: a second waits, then takes the result
    with open(runs_dir / f".{key}.lock", "w") as lock:
        import fcntl

        fcntl.flock(lock, fcntl.LOCK_EX)
        if (final / "metrics.json").exists():
            return json.loads((final / "metrics.json").read_text())
        return _run_locked(job, runs_dir, key, final, timeout_s, memory_limit_mb, poll_s)


def _run_locked(job: dict[str, Any], runs_dir: Path, key: str, final: Path, timeout_s: float,
                memory_limit_mb: float, poll_s: float) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix=f".{key}-{os.getpid()}-", dir=runs_dir) as tmp:
        job_file = Path(tmp) / "job.json"
        job_file.write_text(json.dumps(job))
        err_file = Path(tmp) / "stderr.txt"
        # spawning and registering are one step under the lock that kill_all takes after setting STOPPING: a
        # worker spawned between kill_all's look at _LIVE and its registration outlived the Ctrl-C (and the
        # bench, whose exit joins this thread, waited for it to time out)
        with _LOCK:
            if STOPPING.is_set():
                return {"key": key, "status": "interrupted"}
            with open(err_file, "wb") as err:
                child = subprocess.Popen([sys.executable, "-m", "smokenav.bench.worker", str(job_file)],
                                         stdout=subprocess.DEVNULL, stderr=err, start_new_session=True,
                                         env={**os.environ, PARENT_ENV: str(os.getpid())})
            _LIVE.add(child.pid)
        proc = psutil.Process(child.pid)
        t0 = time.monotonic()
        peak = 0.0
        cause = ""
        while child.poll() is None:
            rss = _rss_mb(proc)
            peak = max(peak, rss)
            if rss > memory_limit_mb:
                cause = f"exceeded the memory limit of {memory_limit_mb:.0f} MB (resident {rss:.0f} MB); killed"
            elif time.monotonic() - t0 > timeout_s:
                cause = f"did not finish within the {timeout_s:g} s timeout; killed"
            if cause:
                try:
                    os.killpg(child.pid, signal.SIGKILL)
                except OSError:
                    child.kill()
                child.wait()
                break
            time.sleep(poll_s)
        with _LOCK:
            _LIVE.discard(child.pid)
        code = child.returncode
        if STOPPING.is_set() and not final.exists():
            return {"key": key, "status": "interrupted"}
        if not final.exists():
            if not cause:
                if code is not None and code < 0:
                    cause = f"worker died from signal {signal.Signals(-code).name}"
                else:
                    cause = f"worker exited with code {code} without a result"
                detail = _last_line(err_file)
                if detail:
                    cause += f": {detail}"
            from .suite import RunSpec
            from .worker import base_row

            write_failed(runs_dir, key, base_row(RunSpec.from_dict(job["spec"]), key), cause, "isolation",
                         {"stderr.txt": _tail(err_file)})
    return json.loads((final / "metrics.json").read_text())
