"""``smokenav log info`` and ``smokenav log import``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .common import add_data_option, add_log_options, log_options, print_json


def register(sub: Any) -> None:
    p = sub.add_parser("log", help="inspect and import logs", description="Inspect and import logs.")
    lsub = p.add_subparsers(dest="log_command", metavar="SUBCOMMAND", required=True)

    info = lsub.add_parser("info", help="summarise a log",
                           description="Summarise a bag, a CARMEN/tinySLAM file or a named dataset: topics, "
                                       "counts, duration, laser geometry, no-return convention, odometry.")
    info.add_argument("log", metavar="LOG", help="bag path, text log path or dataset name")
    info.add_argument("--json", action="store_true", help="print JSON")
    add_log_options(info)
    add_data_option(info)
    info.set_defaults(func=_info)

    imp = lsub.add_parser("import", help="convert a CARMEN or tinySLAM log to a bag",
                          description="Convert a CARMEN (.clf, .log, .gz) or tinySLAM (.dat, .dat.gz) log to a "
                                      "ROS bag in the layout smokenav reads.")
    imp.add_argument("file", metavar="FILE", type=Path)
    imp.add_argument("-o", "--output", required=True, type=Path, metavar="OUT.bag")
    imp.add_argument("--format", choices=("auto", "carmen", "tinyslam"), default="auto",
                     help="input format (default: from the file name)")
    imp.add_argument("--bag-format", choices=("ros1", "ros2"), default="ros1",
                     help="output bag flavour (default ros1)")
    imp.add_argument("--range-min", type=float, default=None, metavar="M",
                     help="CARMEN: laser range_min in m (FLASER lines carry none; default 0.1)")
    imp.add_argument("--range-max", type=float, default=None, metavar="M",
                     help="CARMEN: laser range_max in m (default 80, the SICK LMS; no-return readings lie beyond)")
    imp.set_defaults(func=_import)


def _info(args: argparse.Namespace) -> int:
    from smokenav.core.errors import LogWarning
    from smokenav.datasets.info import format_info, log_info
    from smokenav.datasets.open import open_log
    from smokenav.datasets.registry import DatasetRegistry
    from smokenav.datasets.topics import TopicConfig

    import warnings

    with warnings.catch_warnings():  # they are part of the summary below, not repeated on stderr
        warnings.simplefilter("ignore", LogWarning)
        log = open_log(args.log, topics=TopicConfig().with_overrides(args.topic), options=log_options(args),
                       registry=DatasetRegistry.default(args.data))
        info = log_info(log)
    if args.json:
        print_json(info.as_dict())
    else:
        print(format_info(info))
    return 0


def _import(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from smokenav.datasets.carmen import CarmenOptions
    from smokenav.datasets.importers import import_log

    from smokenav.core.outputs import check_output_file

    check_output_file(args.output, [args.file], folder_ok=args.bag_format == "ros2")
    opts = CarmenOptions()
    if args.range_min is not None:
        opts = replace(opts, range_min=args.range_min)
    if args.range_max is not None:
        opts = replace(opts, range_max=args.range_max)
    out = import_log(args.file, args.output, args.format, args.bag_format, carmen=opts)
    print(f"wrote {out}")
    return 0
