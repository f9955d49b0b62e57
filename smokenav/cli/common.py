"""Options shared by several subcommands."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from smokenav.core.log import LogOptions
from smokenav.core.scan import NoReturnPolicy


def add_data_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", metavar="DIR", default=None,
                   help="folder of the real logs (default: $SMOKENAV_DATA, else ../shared/datasets/real)")


def add_log_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--topic", action="append", default=[], metavar="NAME=VALUE",
                   help="topic or frame name override, e.g. scan=/base_scan or base_frame=base_footprint "
                        "(repeatable)")
    p.add_argument("--no-return", default="auto", metavar="ENC",
                   help="which encodings mean 'no return': auto (detect per log), none, or a comma list of "
                        "inf, nan, max-range, zero")
    p.add_argument("--max-odom-gap", type=float, default=1.0, metavar="S",
                   help="odometry samples further apart than this (seconds) count as missing (default 1.0)")


def log_options(args: argparse.Namespace) -> LogOptions:
    nr = None if args.no_return == "auto" else NoReturnPolicy.parse(args.no_return)
    return LogOptions(no_return=nr, max_odom_gap_s=args.max_odom_gap)


def _strict(obj: Any) -> Any:
    """NaN and infinities are not JSON: they become null."""
    import math

    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_strict(v) for v in obj]
    return obj


def print_json(obj: Any) -> None:
    """``--json`` output: one line of strict JSON (keys sorted; NaN as null), for pipelines that read lines."""
    json.dump(_strict(obj), sys.stdout, sort_keys=True, default=str, separators=(",", ":"))
    sys.stdout.write("\n")
