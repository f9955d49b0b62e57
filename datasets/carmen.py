"""Import CARMEN logs (FLASER, ROBOTLASER1, RAWLASER1, ODOM lines; plain or .gz) to bags.

Message formats follow CARMEN's logger (carmen/src/logger): the stamp of a
line is its ``ipc_timestamp`` (seconds). FLASER carries the laser pose and the
odometry pose; their difference is the laser mounting written to /tf_static.
A FLASER scan of n beams covers 180 degrees from -90 degrees
(increment pi/(n-1)), the convention of the Freiburg-benchmark bags.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from smokenav.core.errors import LogError, warn_log
from smokenav.core.geometry import Pose2D, wrap_angle
from smokenav.core.scan import LaserScan, ScanGeometry
from smokenav.core.trajectory import text_to_stamp

from .bag_writer import BagWriter
from .textlog import check_bag_stamp, iter_lines


@dataclass(frozen=True, slots=True)
class CarmenOptions:
    """Laser limits CARMEN's FLASER lines do not carry (metres)."""

    range_min: float = 0.1
    range_max: float = 80.0  # SICK LMS; the log's no-return value (81.83, 81.91) lies beyond it
    fov: float = math.pi  # FLASER: 180 degrees
    laser_frame: str = "laser"


@dataclass(frozen=True, slots=True)
class _Scan:
    stamp_ns: int
    ranges: np.ndarray
    geometry: ScanGeometry
    laser: Pose2D | None  # laser pose in odom
    odom: Pose2D | None  # robot odometry pose


def _floats(tok: list[str], a: int, b: int) -> list[float]:
    out = [float(v) for v in tok[a:b]]
    if len(out) != b - a:
        raise ValueError(f"expected {b - a} numbers from column {a + 1}, found {len(out)}")
    if not all(math.isfinite(v) for v in out):
        raise ValueError("non-finite pose or geometry value")
    return out


def _parse_flaser(tok: list[str], opts: CarmenOptions) -> _Scan:
    n = int(tok[1])
    r = np.array(tok[2 : 2 + n], dtype=np.float32)
    if r.size != n:
        raise ValueError(f"{n} readings declared, {r.size} present")
    x, y, th, ox, oy, oth = _floats(tok, 2 + n, 8 + n)
    stamp = check_bag_stamp(text_to_stamp(tok[8 + n]))
    g = ScanGeometry(n, -opts.fov / 2.0, opts.fov / max(n - 1, 1), opts.range_min, opts.range_max,
                     frame_id=opts.laser_frame)
    return _Scan(stamp, r, g, Pose2D(x, y, th), Pose2D(ox, oy, oth))


def _parse_laser_block(tok: list[str], opts: CarmenOptions) -> tuple[ScanGeometry, np.ndarray, int]:
    """ROBOTLASER1/RAWLASER1 head: type start_angle fov resolution max_range accuracy remission_mode n ..."""
    start, fov, res, rmax = _floats(tok, 2, 6)
    n = int(tok[8])
    r = np.array(tok[9 : 9 + n], dtype=np.float32)
    if r.size != n:
        raise ValueError(f"{n} readings declared, {r.size} present")
    nrem = int(tok[9 + n])
    inc = res if res > 0 else fov / max(n - 1, 1)
    g = ScanGeometry(n, start, inc, opts.range_min, rmax if rmax > 0 else opts.range_max,
                     frame_id=opts.laser_frame)
    return g, r, 10 + n + nrem


def _parse_robotlaser(tok: list[str], opts: CarmenOptions) -> _Scan:
    g, r, k = _parse_laser_block(tok, opts)
    lx, ly, lth, rx, ry, rth = _floats(tok, k, k + 6)
    stamp = check_bag_stamp(text_to_stamp(tok[k + 11]))
    return _Scan(stamp, r, g, Pose2D(lx, ly, lth), Pose2D(rx, ry, rth))


def _parse_rawlaser(tok: list[str], opts: CarmenOptions) -> _Scan:
    g, r, k = _parse_laser_block(tok, opts)
    return _Scan(check_bag_stamp(text_to_stamp(tok[k])), r, g, None, None)


_SCAN_PARSERS: dict[str, Callable[[list[str], CarmenOptions], _Scan]] = {
    "FLASER": _parse_flaser,
    "ROBOTLASER1": _parse_robotlaser,
    "RAWLASER1": _parse_rawlaser,
}


def import_carmen(src: str | Path, out: str | Path, opts: CarmenOptions = CarmenOptions(),
                  fmt: str = "ros1") -> Path:
    """Convert a CARMEN log to a bag; returns the bag path."""
    src = Path(src)
    scans: list[_Scan] = []
    odom: list[tuple[int, Pose2D, float, float]] = []
    skipped: dict[str, int] = {}
    kind_used: str | None = None
    for lineno, line in iter_lines(src):
        tok = line.split()
        if not tok or tok[0].startswith("#"):
            continue
        kind = tok[0]
        try:
            if kind in _SCAN_PARSERS:
                if kind_used is None:
                    kind_used = kind
                if kind != kind_used:
                    skipped[kind] = skipped.get(kind, 0) + 1
                    continue
                scans.append(_SCAN_PARSERS[kind](tok, opts))
            elif kind == "ODOM":
                x, y, th, tv, rv = _floats(tok, 1, 6)
                odom.append((check_bag_stamp(text_to_stamp(tok[7])), Pose2D(x, y, th), tv, rv))
            else:
                skipped[kind] = skipped.get(kind, 0) + 1
        except (ValueError, IndexError) as exc:
            raise LogError(f"line {lineno}: malformed {kind} ({exc})", file=src, field=kind) from None
    if not scans:
        raise LogError("no laser lines (FLASER, ROBOTLASER1 or RAWLASER1)", file=src)
    if skipped:
        warn_log("skipped lines: " + ", ".join(f"{k} x{v}" for k, v in sorted(skipped.items())), file=src)
    return _write(src, out, scans, odom, fmt)


def _mounting(scans: list[_Scan], src: Path) -> Pose2D:
    rel = np.array([[*(s.odom.between(s.laser).as_array())] for s in scans
                    if s.odom is not None and s.laser is not None]).reshape(-1, 3)
    if rel.size == 0:
        return Pose2D.identity()
    med = np.median(rel, axis=0)
    spread = np.abs(rel - med).max(axis=0)
    if spread[0] > 0.01 or spread[1] > 0.01 or spread[2] > 0.01:
        warn_log(f"laser pose relative to odometry varies by up to {spread[0]:.3f} m, {spread[1]:.3f} m, "
                 f"{spread[2]:.3f} rad (corrected laser poses?); using the median as the mounting", file=src,
                 field="FLASER x y theta")
    return Pose2D(float(med[0]), float(med[1]), wrap_angle(float(med[2])))


def _write(src: Path, out: str | Path, scans: list[_Scan], odom: list[tuple[int, Pose2D, float, float]],
           fmt: str) -> Path:
    mount = _mounting(scans, src)
    # snap a mounting that is zero to rounding
    if abs(mount.x) < 1e-9 and abs(mount.y) < 1e-9 and abs(mount.theta) < 1e-9:
        mount = Pose2D.identity()
    w = BagWriter(out, fmt)
    first = min(s.stamp_ns for s in scans)
    w.tf_static(first, w.topics.base_frame, scans[0].geometry.frame_id, mount)
    for s in scans:
        w.scan(LaserScan(s.stamp_ns, s.ranges, s.geometry))
        if s.odom is not None:
            w.odometry(s.stamp_ns, s.odom)
    for stamp, p, tv, rv in odom:
        w.odometry(stamp, p, tv, rv)
    return w.close()
