"""Simulate a suite's missing ``sim:`` logs into the cache before its runs, ``jobs`` at a time.

Each log is simulated by a child process (``python -m smokenav.bench.prepare SPEC``) that dies with the bench
and is killed with the workers on Ctrl-C. This step only fills the cache: a log it could not simulate is left
to :func:`~smokenav.bench.runner.prepare_log`, which raises the error (naming the spec) in the bench's own
process, so the bench fails the same way with one job or many. The cache's per-log lock makes a log that
another bench is simulating wait for it instead of racing it.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from typing import TextIO

from smokenav.core.proc import PARENT_ENV, die_with_parent


def missing_simulations(refs: Sequence[str]) -> list[str]:
    """The distinct ``sim:`` refs of ``refs`` whose bag is not in the cache yet. A malformed one (unknown world,
    laser or effect) raises its :class:`~smokenav.core.errors.UsageError` here, before anything is simulated."""
    from smokenav.datasets.open import cached_simulation
    from smokenav.datasets.registry import cache_dir

    cache = cache_dir()
    return [ref for ref in dict.fromkeys(refs) if ref.startswith("sim:") and cached_simulation(ref, cache) is None]


def simulate_missing(refs: Sequence[str], jobs: int, stream: TextIO | None = None) -> int:
    """Simulate the missing logs among ``refs`` with ``jobs`` children at once, one progress line per log;
    returns how many were missing. A single missing log is left to the caller (no child is worth it)."""
    from .isolate import _LIVE, _LOCK, STOPPING

    todo = missing_simulations(refs)
    if len(todo) < 2 or jobs < 2:
        return len(todo)
    out = stream or sys.stderr
    print(f"bench: simulating {len(todo)} logs into the cache, {min(jobs, len(todo))} at a time", file=out,
          flush=True)
    t0 = time.monotonic()

    def one(ref: str) -> tuple[str, int | None, float]:
        start = time.monotonic()
        with _LOCK:  # spawned and registered in one step, as the workers are (isolate.kill_all)
            if STOPPING.is_set():
                return ref, None, 0.0
            child = subprocess.Popen([sys.executable, "-m", "smokenav.bench.prepare", ref],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
                                     env={**os.environ, PARENT_ENV: str(os.getpid())})
            _LIVE.add(child.pid)
        try:
            code = child.wait()
        finally:
            with _LOCK:
                _LIVE.discard(child.pid)
        return ref, code, time.monotonic() - start

    pool = ThreadPoolExecutor(max_workers=min(jobs, len(todo)))
    try:
        futures = [pool.submit(one, ref) for ref in todo]
        for n, fut in enumerate(as_completed(futures), 1):
            ref, code, dt = fut.result()
            how = f"in {dt:.0f} s" if code == 0 else "not simulated here (reported below)"
            rest = (time.monotonic() - t0) / n * (len(todo) - n)
            print(f"bench: [{n}/{len(todo)}] {ref} {how}; ETA {int(rest // 60)}m{int(rest % 60):02d}s",
                  file=out, flush=True)
    except BaseException:
        from .isolate import kill_all

        kill_all()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    return len(todo)


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if os.environ.get(PARENT_ENV):
        die_with_parent(int(os.environ[PARENT_ENV]))
    from smokenav.datasets.open import simulated_log
    from smokenav.datasets.registry import cache_dir

    for ref in args:
        simulated_log(ref, cache_dir())
    return 0


if __name__ == "__main__":
    sys.exit(main())
