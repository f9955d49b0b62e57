"""``smokenav bench``: run a suite; ``smokenav report``: tables and figures from its results."""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from .common import add_data_option


def register(sub: Any) -> None:
    p = sub.add_parser(
        "bench", help="run a benchmark suite (every mapper over identical logs, scored and measured)",
        description="Run SUITE (a shipped suite: default, study, real, quick; or a suite YAML file) into "
                    "RESULTS: one run directory per run, keyed by content, and RESULTS/results.csv. Finished "
                    "runs are never redone, so an interrupted bench resumes where it stopped. Each run is an "
                    "isolated worker process with a timeout and a memory limit; a run that fails, hangs or "
                    "leaks is a failed row and the suite goes on.")
    p.add_argument("suite", metavar="SUITE", nargs="?", help="shipped suite name or suite YAML path")
    p.add_argument("-o", "--output", type=Path, metavar="RESULTS", help="results directory")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="parallel runs (default: cores)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on a Dask distributed scheduler (e.g. tcp://10.0.0.5:8786) instead of locally")
    p.add_argument("--timeout", type=float, metavar="S", help="per-run timeout (default: the suite's)")
    p.add_argument("--memory-limit", type=float, metavar="MB", help="per-run resident-memory limit (default: the suite's)")
    p.add_argument("--realtime", action="store_true",
                   help="play every log back in real time (slow; the CPU-load figures are the same by construction)")
    p.add_argument("--retry-failed", action="store_true", help="run failed runs again instead of keeping them")
    p.add_argument("--list", action="store_true", help="list the shipped suites, or SUITE's runs, and exit")
    p.add_argument("--strict", action="store_true", help="exit 1 if any run failed")
    p.add_argument("--report", type=Path, metavar="DIR", help="also write the report to DIR")
    add_data_option(p)
    p.set_defaults(func=_bench)

    r = sub.add_parser("report", help="write report.md and index.html from bench results",
                       description="Tables in the SmokeNav study's form (kNN map error per mapper and dataset, CPU "
                                   "load mean/median/std), relations error next to the published figures, memory "
                                   "and throughput, figures (maps over ground truth, CPU load over time, "
                                   "trajectories), every run's manifest and the failed runs. Tables are also "
                                   "saved as CSV and LaTeX.")
    r.add_argument("results", metavar="RESULTS", type=Path, help="a results directory written by smokenav bench")
    r.add_argument("-o", "--output", type=Path, metavar="DIR", help="report directory (default: RESULTS/report)")
    r.set_defaults(func=_report)


def _bench(args: argparse.Namespace) -> int:
    from smokenav.bench.runner import run_suite
    from smokenav.bench.suite import describe_runs, load_suite, shipped_suites
    from smokenav.core.errors import UsageError

    if args.list and not args.suite:
        for name in shipped_suites():
            s = load_suite(name)
            print(f"{name:<10} {len(s.runs()):>4} runs  {s.description}")
        return 0
    if not args.suite:
        raise UsageError("bench needs SUITE (see smokenav bench --list)")
    suite = load_suite(args.suite)
    if args.list:
        print(describe_runs(suite.runs()))
        return 0
    if args.output is None:
        raise UsageError("bench needs -o RESULTS")
    if args.jobs < 1:
        raise UsageError("--jobs must be at least 1")
    from smokenav.core.outputs import check_output_dir

    # a results folder is resumed, so it may hold rows; it must not be the suite file or hold it
    check_output_dir(args.output, [args.suite] if Path(args.suite).exists() else [], resumable=True)
    if args.report:
        check_output_dir(args.report, resumable=True)
    import signal

    def terminate(signum: int, frame: object) -> None:
        raise KeyboardInterrupt  # SIGTERM stops the bench as Ctrl-C does: workers killed, the table of what finished

    previous = signal.signal(signal.SIGTERM, terminate)
    try:
        table = run_suite(suite, args.output, jobs=args.jobs, scheduler=args.scheduler,
                          retry_failed=args.retry_failed, realtime=args.realtime, data_root=args.data,
                          timeout_s=args.timeout, memory_limit_mb=args.memory_limit)
    finally:
        signal.signal(signal.SIGTERM, previous)
    status = table["status"].value_counts().to_dict() if "status" in table else {}
    print(f"bench {suite.name}: {len(table)} runs: {status.get('ok', 0)} ok, {status.get('failed', 0)} failed, "
          f"{status.get('skipped', 0)} skipped -> {args.output / 'results.csv'}")
    if args.report:
        from smokenav.reports.report import write_report

        print(f"report: {write_report(args.output, args.report)}")
    return 1 if (args.strict and status.get("failed", 0)) else 0


def _report(args: argparse.Namespace) -> int:
    from smokenav.reports.report import write_report

    from smokenav.core.errors import UsageError
    from smokenav.core.outputs import check_output_dir

    if not (args.results / "results.csv").is_file():
        raise UsageError(f"{args.results}: no results.csv (give the folder `smokenav bench -o` wrote)")
    out = check_output_dir(args.output or args.results / "report", resumable=True)
    out = write_report(args.results, out)
    print(f"report: {out}")
    return 0
