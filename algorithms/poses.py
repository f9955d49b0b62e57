"""A pose for every scan, whichever scans a mapper actually processed.

Each scan is recorded either as a *key* (a scan the mapper estimated) or as an offset from the last
key, built from the odometry increments since that key. :meth:`ScanPoses.trajectory` composes the
offsets onto the final key poses, so a graph mapper that re-optimises its keys after the fact still
gets a consistent pose at every scan stamp and relation metrics can match every relation.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from smokenav.core.geometry import Pose2D, se2_compose
from smokenav.core.trajectory import Trajectory2D


class OdometryDelta:
    """Odometry increments between consecutive calls (identity where odometry is missing)."""

    def __init__(self) -> None:
        self._last: Pose2D | None = None

    def step(self, odom: Pose2D | None) -> tuple[Pose2D, bool]:
        """The increment base(t-1)→base(t) and whether it came from odometry."""
        if odom is None:
            return Pose2D(), False
        prev, self._last = self._last, odom
        if prev is None:
            return Pose2D(), False
        return prev.between(odom), True


class ScanPoses:
    """Per-scan record: key index and offset from that key."""

    def __init__(self) -> None:
        self._stamps: list[int] = []
        self._keys: list[int] = []
        self._offsets: list[tuple[float, float, float]] = []
        self._is_key: list[bool] = []

    def __len__(self) -> int:
        return len(self._stamps)

    def key_mask(self) -> NDArray[np.bool_]:
        """Which scans were recorded as keys (the rest are offsets from a key)."""
        return np.asarray(self._is_key, dtype=bool)

    def keys(self) -> NDArray[np.int64]:
        """Each scan's key index (-1: before the first key)."""
        return np.asarray(self._keys, dtype=np.int64)

    def set_offset(self, row: int, offset: Pose2D) -> None:
        """Scan ``row``'s offset from its key replaced (a scan recorded as an offset only)."""
        if self._is_key[row]:
            raise ValueError(f"scan {row} is a key; it has no offset to set")
        self._offsets[row] = (offset.x, offset.y, offset.theta)

    def key(self, stamp_ns: int, key_index: int) -> None:
        self._stamps.append(int(stamp_ns))
        self._keys.append(key_index)
        self._offsets.append((0.0, 0.0, 0.0))
        self._is_key.append(True)

    def offset(self, stamp_ns: int, key_index: int, offset: Pose2D) -> None:
        self._stamps.append(int(stamp_ns))
        self._keys.append(key_index)
        self._offsets.append((offset.x, offset.y, offset.theta))
        self._is_key.append(False)

    def trajectory(self, key_poses: NDArray[np.float64], before_first: Pose2D = Pose2D(),
                   frame_id: str = "map") -> Trajectory2D:
        """Compose offsets onto ``key_poses`` (K, 3); key index -1 means "before the first key"."""
        keys = np.asarray(self._keys, dtype=np.int64)
        off = np.asarray(self._offsets, dtype=np.float64).reshape(-1, 3)
        kp = np.asarray(key_poses, dtype=np.float64).reshape(-1, 3)
        base = np.empty_like(off)
        first = keys < 0
        base[first] = before_first.as_array()
        if (~first).any():
            base[~first] = kp[keys[~first]]
        poses = se2_compose(base, off)
        return Trajectory2D(np.asarray(self._stamps, dtype=np.int64), poses, frame_id)


_IDENTITY = Pose2D()  # immutable, so one object serves every key (a Pose2D costs ~0.6 us to make)


class KeyedTracker:
    """The pose bookkeeping of a scan-matching mapper: odometry prediction, keys, skipped scans.

    ``predict`` gives the prior for a frame (last estimate, composed with the odometry increment when
    ``use_odometry``); ``key`` records a matched scan's estimate; ``skip`` records a scan that was not
    matched as the last estimate composed with the odometry increments since it.
    """

    def __init__(self, use_odometry: bool) -> None:
        self.use_odometry = use_odometry
        self.pose = Pose2D()
        self.keys: list[tuple[float, float, float]] = []
        self.poses = ScanPoses()
        self._since_key = _IDENTITY
        self._last_odom: Pose2D | None = None
        # the odometry at the previous frame that had some and at this one, when both exist; the increment
        # between them is composed only where it is used (each frame with ``use_odometry``, else a skipped one)
        self._pair: tuple[Pose2D, Pose2D] | None = None

    def _delta(self) -> Pose2D:
        return Pose2D() if self._pair is None else self._pair[0].between(self._pair[1])

    def predict(self, odometry: Pose2D | None) -> Pose2D:
        if odometry is None:
            self._pair = None
        else:
            self._pair = None if self._last_odom is None else (self._last_odom, odometry)
            self._last_odom = odometry
        return self.pose.compose(self._delta()) if (self.use_odometry and self._pair is not None) else self.pose

    def skip(self, stamp_ns: int) -> Pose2D:
        delta = self._delta()
        self._since_key = self._since_key.compose(delta)
        self.pose = self.pose.compose(delta)
        self.poses.offset(stamp_ns, len(self.keys) - 1, self._since_key)
        return self.pose

    def key(self, stamp_ns: int, estimate: Pose2D) -> Pose2D:
        self.pose = estimate
        self._since_key = _IDENTITY
        self.keys.append((estimate.x, estimate.y, estimate.theta))
        self.poses.key(stamp_ns, len(self.keys) - 1)
        return estimate

    def adopt(self, keys: NDArray[np.float64], pose: Pose2D) -> None:
        """Every key so far replaced (``keys`` (K, 3), one per key recorded) and the current pose set: the
        skipped scans' offsets from their keys stay."""
        if keys.shape != (len(self.keys), 3):
            raise ValueError(f"adopt needs one pose per key: {keys.shape[0]} poses for {len(self.keys)} keys")
        self.keys = [(float(k[0]), float(k[1]), float(k[2])) for k in keys]
        self.pose = pose
        self._since_key = _IDENTITY

    def trajectory(self) -> Trajectory2D:
        return self.poses.trajectory(np.array(self.keys).reshape(-1, 3))
