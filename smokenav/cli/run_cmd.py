"""``smokenav run``: one mapper over one log, written as a run directory."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from .common import add_data_option, add_log_options, log_options


def register(sub: Any) -> None:
    p = sub.add_parser(
        "run", help="run a mapper over a log and write its map, trajectory and run.json", add_help=False,
        description="Run MAPPER over LOG (a bag, a CARMEN or tinySLAM log, a dataset name, or "
                    "sim:WORLD[:TRIAL[:SEED]]) and write DIR/map.pgm + map.yaml, DIR/trajectory.tum (a pose "
                    "for every scan), DIR/timing.csv and DIR/run.json (resolved parameters, seed, log SHA-256, "
                    "versions, CPU and memory).",
        epilog="`smokenav run MAPPER --help` lists the mapper's parameters with defaults and units; "
               "`smokenav plugins list` lists mappers and filters.")
    p.add_argument("-h", "--help", action="store_true", help="show this help (and MAPPER's parameters) and exit")
    p.add_argument("mapper", metavar="MAPPER", nargs="?", help="mapper name (hector, coreslam, odometry, ...)")
    p.add_argument("log", metavar="LOG", nargs="?", help="log path, dataset name or sim:WORLD[:TRIAL[:SEED]]")
    p.add_argument("--filter", action="append", default=[], metavar="NAME",
                   help="apply a filter before the mapper (repeatable, applied in order)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="set a mapper parameter, or FILTER.KEY=VALUE for a filter's (repeatable; SI units)")
    p.add_argument("--preset", metavar="NAME", help="start from one of the mapper's named parameter sets "
                   "(e.g. gmapping's sonar), then apply --set")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--time-shift", type=float, default=0.0, metavar="S",
                   help="the scan clock runs S seconds ahead of the odometry's: pair each scan with the odometry "
                        "at its stamp - S (the time offset `smokenav diagnose` fits; positive = latency)")
    p.add_argument("-o", "--output", type=Path, metavar="DIR", help="run directory to write")
    p.add_argument("--overwrite", action="store_true",
                   help="DIR holds an earlier run: clear it before writing this one (without it, a non-empty DIR "
                        "is refused)")
    p.add_argument("--json", action="store_true", help="print run.json's measurements as JSON")
    add_data_option(p)
    add_log_options(p)
    p.set_defaults(func=_run, parser=p)


def _split_sets(items: list[str], filters: list[str]) -> tuple[list[str], dict[str, list[str]]]:
    from smokenav.core.errors import UsageError

    mapper_sets: list[str] = []
    per_filter: dict[str, list[str]] = {f: [] for f in filters}
    for text in items:
        key = text.partition("=")[0]
        head, dot, rest = key.partition(".")
        if dot:
            if head not in per_filter:
                raise UsageError(f"--set {text!r}: {head!r} is not one of the --filter names "
                                 f"({', '.join(filters) or 'none given'})")
            per_filter[head].append(text[len(head) + 1:])
        else:
            mapper_sets.append(text)
    return mapper_sets, per_filter


def _run(args: argparse.Namespace) -> int:
    from smokenav.algorithms.params import base_params, format_table, with_overrides
    from smokenav.algorithms.plugins import default_registry
    from smokenav.algorithms.runner import Stage, run_mapper, write_run
    from smokenav.core.errors import UsageError
    from smokenav.datasets.open import open_log
    from smokenav.datasets.registry import DatasetRegistry
    from smokenav.datasets.topics import TopicConfig

    reg = default_registry()
    if args.help:
        text = args.parser.format_help()
        if args.mapper:
            cls = reg.load("mapper", args.mapper)
            text += f"\n{args.mapper}: {getattr(cls, 'summary', '')}\nparameters (--set KEY=VALUE):\n"
            text += format_table(cls.Params)
            if getattr(cls, "presets", None):
                text += f"presets (--preset NAME): {', '.join(sorted(cls.presets))}\n"
        sys.stdout.write(text + filters_help(reg, args.filter))
        return 0
    if not args.mapper or not args.log:
        raise UsageError("run needs MAPPER and LOG (see smokenav run --help)")
    if args.output is None:
        raise UsageError("run needs -o DIR for the run directory")
    from smokenav.core.outputs import check_output_dir, clear_dir

    check_output_dir(args.output, _log_paths(args.log, args.data), overwrite=args.overwrite, marker="run.json")
    mapper_sets, filter_sets = _split_sets(args.set, args.filter)
    mcls = reg.load("mapper", args.mapper)
    mapper = Stage(args.mapper, mcls, with_overrides(base_params(mcls, args.preset, args.mapper), mapper_sets,
                                                     args.mapper))
    filters = filter_stages(reg, args.filter, filter_sets)
    topics = TopicConfig().with_overrides(args.topic)
    log = open_log(args.log, topics=topics, options=log_options(args),
                   registry=DatasetRegistry.default(args.data)).with_scan_time_shift(args.time_shift)

    from smokenav.algorithms.kernels import cache_is_warm

    if getattr(mcls, "warmup", None) is not None and not cache_is_warm():
        print("smokenav: compiling the numba kernels (the first run after an install or an update; cached "
              "from then on, `make install` warms the cache)", file=sys.stderr, flush=True)
    bar = None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(log), unit="scan", desc=args.mapper, file=sys.stderr, leave=False)
    last = [0]
    import time

    t0 = time.monotonic()
    every = max(1, len(log) // 10)  # not a terminal (a log file, CI): a plain line each tenth of the log

    def tick(k: int) -> None:
        if bar is not None and (k - last[0] >= 50 or k == len(log)):
            bar.update(k - last[0])
            last[0] = k
        elif bar is None and not args.json and (k % every == 0 and k < len(log)):
            rest = (time.monotonic() - t0) / k * (len(log) - k)
            print(f"{args.mapper}: {k}/{len(log)} scans, ETA {int(rest // 60)}m{int(rest % 60):02d}s",
                  file=sys.stderr, flush=True)

    try:
        result = run_mapper(log, mapper, args.seed, filters, on_frame=tick)
    finally:
        if bar is not None:
            bar.close()
    if args.overwrite:
        clear_dir(args.output)  # one run's files only: nothing of the run it replaces stays
    write_run(result, args.output, log, {"log_argument": args.log, "scan_time_shift_s": args.time_shift})
    s = result.summary()
    if args.json:
        from .common import print_json

        print_json(s)
    else:
        print(f"{args.mapper} on {args.log}: {s['scans']} scans ({s['scans_processed']} processed), "
              f"CPU {s['cpu_s']:.2f} s ({s['cpu_ms_per_scan_mean']:.2f} ms/scan, real-time factor "
              f"{s['realtime_factor']:.0f}), peak RSS {s['peak_rss_mb']:.0f} MB -> {args.output}")
    return 0


def _log_paths(target: str, data: str | None) -> list[Path]:
    """The files a LOG argument reads (a path, or a dataset's bag), for the output check."""
    from smokenav.datasets.registry import DatasetRegistry

    p = Path(target)
    if p.exists():
        return [p]
    try:
        reg = DatasetRegistry.default(data)
        if target in reg:
            return [reg.resolve(target).log]
    except Exception:  # an unknown name is open_log's to explain
        pass
    return []


def filters_help(reg: Any, names: list[str]) -> str:
    """The parameter tables of the named filters, for --help."""
    from smokenav.algorithms.params import format_table

    text = ""
    for name in names:
        cls = reg.load("filter", name)
        text += f"\nfilter {name}: {getattr(cls, 'summary', '')}\nparameters (--set {name}.KEY=VALUE):\n"
        text += format_table(cls.Params)
    return text


def filter_stages(reg: Any, names: list[str], sets: dict[str, list[str]]) -> list[Any]:
    """The named filters with their FILTER.KEY=VALUE overrides applied and validated."""
    from smokenav.algorithms.params import with_overrides
    from smokenav.algorithms.runner import Stage

    stages = []
    for name in names:
        cls = reg.load("filter", name)
        stages.append(Stage(name, cls, with_overrides(cls.Params(), sets[name], name)))
    return stages
