"""Import the CoreSLAM/tinySLAM ``.dat`` logs (Steux & El Hamzaoui, ICARCV 2010) to bags.

One line per scan: [0] stamp (µs), [2]/[3] left/right wheel encoder counts,
[24:706] 682 URG-04LX ranges in mm (0 = no return). Odometry integrates the
differential drive of the authors' rover with BreezySLAM's constants: wheel
radius 77 mm, half axle 165 mm, and counts × 180/2000 degrees in BreezySLAM's
formulas, which equal 2000 counts per wheel revolution in the standard model.
Beams follow CoreSLAM: 240 degrees from -120 degrees, 240/681 degrees apart;
the laser sits 145 mm ahead of the axle (BreezySLAM's URG04LX offset).
Ranges are written as measured (0 stays 0): reading the bag detects the
"zero" no-return convention.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from smokenav.core.errors import LogError
from smokenav.core.geometry import Pose2D, wrap_angle
from smokenav.core.scan import LaserScan, ScanGeometry

from .bag_writer import BagWriter
from .textlog import check_bag_stamp, iter_lines


@dataclass(frozen=True, slots=True)
class TinySlamOptions:
    """The rover and laser of the tinySLAM logs (SI units)."""

    wheel_radius: float = 0.077  # m
    half_axle: float = 0.165  # m
    counts_per_rev: float = 2000.0
    beams: int = 682
    fov: float = math.radians(240.0)
    range_min: float = 0.02  # m; URG-04LX error codes are below 20 mm
    range_max: float = 5.6  # m
    scan_time: float = 0.1  # s, 10 Hz
    time_increment: float = 0.1 / 1024  # s per step of the 1024-step revolution
    laser_x: float = 0.145  # m ahead of the axle
    first_range_column: int = 24


def import_tinyslam(src: str | Path, out: str | Path, opts: TinySlamOptions = TinySlamOptions(),
                    fmt: str = "ros1") -> Path:
    """Convert a tinySLAM .dat (or .dat.gz) log to a bag; returns the bag path."""
    src = Path(src)
    geom = ScanGeometry(
        beams=opts.beams,
        angle_min=-opts.fov / 2.0,
        angle_increment=opts.fov / (opts.beams - 1),
        range_min=opts.range_min,
        range_max=opts.range_max,
        time_increment=opts.time_increment,
        scan_time=opts.scan_time,
        frame_id="laser",
    )
    c0 = opts.first_range_column
    rows: list[tuple[int, int, int, np.ndarray]] = []
    for lineno, line in iter_lines(src):
        tok = line.split()
        if not tok:
            continue
        if len(tok) < c0 + opts.beams:
            raise LogError(f"line {lineno}: {len(tok)} columns, need {c0 + opts.beams}", file=src,
                           field="ranges")
        try:
            stamp_us, left, right = int(tok[0]), int(tok[2]), int(tok[3])
            mm = np.array(tok[c0 : c0 + opts.beams], dtype=np.int64)
        except ValueError:
            raise LogError(f"line {lineno}: not an integer", file=src) from None
        if (mm < 0).any():
            raise LogError(f"line {lineno}: negative range", file=src, field="ranges")
        if max(abs(left), abs(right)) >= 2**53:
            raise LogError(f"line {lineno}: wheel count out of range", file=src, field="odometry")
        try:
            check_bag_stamp(stamp_us * 1000)
        except ValueError as exc:
            raise LogError(f"line {lineno}: {exc}", file=src, field="stamp") from None
        rows.append((stamp_us * 1000, left, right, (mm / 1000.0).astype(np.float32)))
    if not rows:
        raise LogError("no scans", file=src)
    w = BagWriter(out, fmt)
    w.tf_static(rows[0][0], w.topics.base_frame, "laser", Pose2D(opts.laser_x, 0.0, 0.0))
    k = 2.0 * math.pi / opts.counts_per_rev
    x = y = th = 0.0
    prev: tuple[int, int, int] | None = None
    for stamp, left, right, ranges in rows:
        v = om = 0.0
        if prev is not None:
            dl = (left - prev[1]) * k * opts.wheel_radius
            dr = (right - prev[2]) * k * opts.wheel_radius
            ds = 0.5 * (dl + dr)
            dth = (dr - dl) / (2.0 * opts.half_axle)
            x += ds * math.cos(th + 0.5 * dth)
            y += ds * math.sin(th + 0.5 * dth)
            th = wrap_angle(th + dth)
            dt = (stamp - prev[0]) * 1e-9
            if dt > 0:
                v, om = ds / dt, dth / dt
        prev = (stamp, left, right)
        w.scan(LaserScan(stamp, ranges, geom))
        w.odometry(stamp, Pose2D(x, y, th), v, om)
    return w.close()
