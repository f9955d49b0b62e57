"""``smokenav diagnose``: where a log and its simulated twin diverge."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from .common import add_data_option, add_log_options, log_options


def register(sub: Any) -> None:
    p = sub.add_parser(
        "diagnose", help="diagnose the sim-to-real gap of a log against its simulated twin",
        description="Build LOG's simulated twin (the same path, stamps, laser and mount through the world, with "
                    "no effect) and compare every stage on both: odometry, timing, laser (with the mount) and "
                    "the environment; run each mapper on both and report the gap. Without ground truth the path "
                    "and map are estimated by the most self-consistent mapper, and the report says which. "
                    "Writes DIR/diagnosis.json, DIR/report.md, DIR/index.html, figures, and the ideal twin as DIR/twin.bag "
                    "(ROS2: the folder DIR/twin) "
                    "(same format and no-return encoding as LOG) with its map and true path.",
        epilog="Examples: smokenav diagnose run.bag --world r32-arena -o diag/;  smokenav diagnose intel -o diag/ "
               "(no ground truth: estimated).  The JSON schema is in docs/diagnosis-schema.md.")
    p.add_argument("log", metavar="LOG", help="a bag, a CARMEN/tinySLAM log, a dataset name or sim:WORLD:TRIAL")
    p.add_argument("--map", type=Path, metavar="GT.yaml", help="ground-truth map (map_server YAML)")
    p.add_argument("--truth", type=Path, metavar="TRUTH.tum", help="ground-truth base path (TUM; any stamps)")
    p.add_argument("--world", metavar="NAME", help="one of our worlds as the ground truth (e.g. r32-arena)")
    p.add_argument("--relations", type=Path, metavar="FILE", help="a relations file for the mappers' relations "
                   "metric")
    p.add_argument("--mappers", default="gmapping,karto", metavar="A,B",
                   help="mappers run on the log and the twin (default gmapping,karto; '' for none)")
    p.add_argument("-o", "--output", type=Path, metavar="DIR", help="folder for the diagnosis")
    p.add_argument("--overwrite", action="store_true", help="replace the files of an existing DIR")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap and the mappers (default 0)")
    p.add_argument("--refine", type=int, default=1, metavar="N",
                   help="refine the N leading effects by simulation (default 1; 0: the direct estimates only, "
                   "minutes faster)")
    p.add_argument("--no-twin-bag", action="store_true",
                   help="do not write the ideal twin (DIR/twin.bag, or the ROS2 folder DIR/twin)")
    p.add_argument("--json", action="store_true", help="print diagnosis.json as one line")
    add_data_option(p)
    add_log_options(p)
    p.set_defaults(func=_diagnose)


def _check_output(out: Path, inputs: list[Path], overwrite: bool) -> None:
    from smokenav.core.errors import UsageError
    from smokenav.datasets.bag_rewrite import same_or_inside

    for src in inputs:
        if src.exists() and (same_or_inside(src, out) or same_or_inside(out, src)):
            raise UsageError(f"{out}: the output folder would hold or overwrite the input {src}")
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out}: exists and is not a folder")
    if out.exists() and any(out.iterdir()) and not overwrite:
        raise UsageError(f"{out}: exists and is not empty (give --overwrite to replace its files)")
    probe = out
    while not probe.exists():
        probe = probe.parent
    import os

    if not os.access(probe, os.W_OK | os.X_OK):
        raise UsageError(f"{out}: {probe} is not writable")


def _diagnose(args: argparse.Namespace) -> int:
    from smokenav.algorithms.plugins import default_registry
    from smokenav.core.errors import UsageError
    from smokenav.core.manifest import write_manifest
    from smokenav.datasets.open import open_log
    from smokenav.datasets.registry import DatasetRegistry
    from smokenav.datasets.topics import TopicConfig
    from smokenav.diagnose.diagnosis import diagnose
    from smokenav.diagnose.report import write_report

    if args.output is None:
        raise UsageError("diagnose needs -o DIR")
    for opt, path in (("--map", args.map), ("--truth", args.truth), ("--relations", args.relations)):
        if path is not None and not path.is_file():
            raise UsageError(f"{path}: {opt} file not found")
    if args.refine < 0:
        raise UsageError(f"--refine {args.refine}: must be 0 or more")
    mappers = [m for m in args.mappers.split(",") if m]
    reg = default_registry()
    for m in mappers:
        reg.load("mapper", m)  # an unknown or broken plugin fails here, before the long work
    if args.world:
        from smokenav.datasets.sim.worlds import scenario

        scenario(args.world)
    inputs = [Path(args.log)] + [p for p in (args.map, args.truth, args.relations) if p is not None]
    _check_output(args.output, inputs, args.overwrite)
    log = open_log(args.log, topics=TopicConfig().with_overrides(args.topic), options=log_options(args),
                   registry=DatasetRegistry.default(args.data))
    steps = ["estimate", "twin", "timing", "laser", "environment", "odometry"] + [f"{m} on the log and the twin"
                                                                                  for m in mappers]
    bar = None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(steps), desc="diagnose", unit="step", file=sys.stderr, leave=False)

    def say(step: str) -> None:
        if bar is not None:
            bar.set_postfix_str(step)
            bar.update(1)

    try:
        d = diagnose(log, world=args.world, map_yaml=args.map, truth=args.truth, mappers=mappers,
                     relations=args.relations, seed=args.seed, progress=say, refine_top=args.refine)
    finally:
        if bar is not None:
            bar.close()
    paths = write_report(d, args.output, twin_bag=not args.no_twin_bag)
    write_manifest(args.output / "manifest.json", {
        "kind": "diagnosis", "log_argument": args.log, "log_sha256": log.sha256, "seed": args.seed,
        "map": str(args.map) if args.map else None, "truth": str(args.truth) if args.truth else None,
        "world": args.world, "mappers": mappers, "refine": args.refine,
        "files": {k: v.name for k, v in paths.items()}})
    obj = d.as_dict()
    if args.json:
        sys.stdout.write(json.dumps(obj, sort_keys=True, separators=(",", ":")) + "\n")
    else:
        for line in obj["verdict"]:
            print(line)
        print(f"-> {paths['md']}")
    return 0
