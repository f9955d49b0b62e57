"""Stamped planar trajectories and the TUM file format.

TUM lines are ``timestamp tx ty tz qx qy qz qw`` with the stamp in seconds,
as read by evo. Stamps are kept as int64 nanoseconds and written with nine
decimals, so a write/read round trip is exact.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .arrays import frozen_array
from .errors import LogError
from .geometry import Pose2D, quaternion_from_yaw, wrap_angles, yaw_from_quaternion
from .io import atomic_write_text


def stamp_to_text(ns: int) -> str:
    """Seconds with nine decimals, exactly representing ``ns``."""
    sign = "-" if ns < 0 else ""
    ns = abs(int(ns))
    return f"{sign}{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}"


INT64_MAX = 2**63 - 1


def text_to_stamp(text: str) -> int:
    """Parse seconds (decimal or exponent notation) to integer nanoseconds; ValueError for anything else,
    including a time that does not fit 64-bit nanoseconds."""
    t = text.strip()
    if "e" in t.lower():
        v = float(t) * 1e9
        if not math.isfinite(v) or abs(v) > INT64_MAX:
            raise ValueError(f"not a time stamp: {text!r}")
        return round(v)
    neg = t.startswith("-")
    t = t.lstrip("+-")
    whole, _, frac = t.partition(".")
    if not (whole or frac) or not (whole or "0").isdigit() or (frac and not frac.isdigit()):
        raise ValueError(f"not a time stamp: {text!r}")
    frac9 = (frac + "000000000")[:9]
    ns = int(whole or "0") * 1_000_000_000 + int(frac9)
    if len(frac) > 9 and int(frac[9]) >= 5:
        ns += 1
    if ns > INT64_MAX:
        raise ValueError(f"time stamp out of range: {text!r}")
    return -ns if neg else ns


@dataclass(frozen=True, slots=True, eq=False)
class Trajectory2D:
    """Stamped poses (int64 ns, (N, 3) x, y, theta) in one frame."""

    stamps_ns: NDArray[np.int64]
    poses: NDArray[np.float64]
    frame_id: str = "map"

    def __post_init__(self) -> None:
        s = frozen_array(self.stamps_ns, np.int64, (-1,))
        p = frozen_array(self.poses, np.float64, (-1, 3))
        if s.shape[0] != p.shape[0]:
            raise ValueError(f"Trajectory2D: {s.shape[0]} stamps but {p.shape[0]} poses")
        object.__setattr__(self, "stamps_ns", s)
        object.__setattr__(self, "poses", p)

    def __len__(self) -> int:
        return int(self.stamps_ns.shape[0])

    def __getitem__(self, i: int) -> tuple[int, Pose2D]:
        return int(self.stamps_ns[i]), Pose2D.from_array(self.poses[i])

    @property
    def duration_s(self) -> float:
        return 0.0 if len(self) < 2 else float(self.stamps_ns[-1] - self.stamps_ns[0]) * 1e-9

    def path_length(self) -> float:
        if len(self) < 2:
            return 0.0
        return float(np.hypot(*np.diff(self.poses[:, :2], axis=0).T).sum())

    def to_tum(self, path: str | os.PathLike[str]) -> Path:
        """Write a TUM file atomically; returns the path."""
        lines = []
        for s, (x, y, th) in zip(self.stamps_ns.tolist(), self.poses.tolist(), strict=True):
            qx, qy, qz, qw = quaternion_from_yaw(th)
            lines.append(
                f"{stamp_to_text(s)} {x:.9f} {y:.9f} 0.000000000 "
                f"{qx:.9f} {qy:.9f} {qz:.12f} {qw:.12f}"
            )
        return atomic_write_text(Path(path), "\n".join(lines) + ("\n" if lines else ""))

    @staticmethod
    def from_tum(path: str | os.PathLike[str], frame_id: str = "map") -> Trajectory2D:
        """Read a TUM file; lines starting with '#' are comments."""
        p = Path(path)
        try:
            text = p.read_text()
        except OSError as exc:
            raise LogError(f"cannot read: {exc.strerror or exc}", file=p) from None
        stamps: list[int] = []
        poses: list[tuple[float, float, float]] = []
        for lineno, line in enumerate(text.splitlines(), 1):
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            parts = line.replace(",", " ").split()
            if len(parts) != 8:
                raise LogError(
                    f"line {lineno}: expected 8 columns (t x y z qx qy qz qw), got {len(parts)}",
                    file=p,
                )
            try:
                s = text_to_stamp(parts[0])
                x, y, _z, qx, qy, qz, qw = (float(v) for v in parts[1:])
            except ValueError:
                raise LogError(f"line {lineno}: not a number", file=p) from None
            if not all(math.isfinite(v) for v in (x, y, qx, qy, qz, qw)):
                raise LogError(f"line {lineno}: non-finite pose", file=p)
            stamps.append(s)
            poses.append((x, y, yaw_from_quaternion(qx, qy, qz, qw)))
        arr = np.array(poses, dtype=np.float64).reshape(-1, 3)
        if arr.size:
            arr[:, 2] = wrap_angles(arr[:, 2])
        return Trajectory2D(np.array(stamps, dtype=np.int64), arr, frame_id)
