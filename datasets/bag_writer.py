"""Write logs as ROS1 (or ROS2) bags in the layout the reader expects.

Topics: /scan, /odom with /tf (odom→base_link), /tf_static (base_link→laser),
/sonar, /smoke_density and /ground_truth. Messages are written in time order
(ties broken by topic, then by the order they were added), so the same input
always gives the same bytes.
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import Writer as Writer2

from smokenav.core.errors import UsageError
from smokenav.core.geometry import Pose2D
from smokenav.core.scan import LaserScan

from .msgs import FLOAT32, LASERSCAN, ODOMETRY, POINTCLOUD, TFMESSAGE, MessageFactory, typestore
from .topics import TopicConfig


@dataclass(order=True)
class _Pending:
    stamp_ns: int
    topic_rank: int
    seq: int
    topic: str = field(compare=False)
    msgtype: str = field(compare=False)
    data: bytes = field(compare=False)


def _remove(path: Path) -> None:
    if path.is_dir():
        shutil.rmtree(path)
    elif path.exists():
        path.unlink()


class BagWriter:
    """Buffered writer: add messages in any order, they are sorted when the bag closes.

    ``fmt`` is ``"ros1"`` (a .bag file) or ``"ros2"`` (a bag directory, sqlite3).
    """

    _RANK = {"tf_static": 0, "odom": 1, "tf": 2, "ground_truth": 3, "sonar": 4, "smoke": 5, "scan": 6}

    def __init__(
        self, path: str | Path, fmt: str = "ros1", topics: TopicConfig = TopicConfig(), compression: str = "bz2"
    ) -> None:
        if fmt not in ("ros1", "ros2"):
            raise UsageError(f"bag format must be ros1 or ros2, not {fmt!r}")
        if compression not in ("bz2", "lz4", "none"):
            raise UsageError(f"bag compression must be bz2, lz4 or none, not {compression!r}")
        self.compression = compression
        self.path = Path(path)
        self.fmt = fmt
        self.topics = topics
        self.store = typestore(ros2=fmt == "ros2")
        self.make = MessageFactory(self.store)
        self._pending: list[_Pending] = []
        self._seq: dict[str, int] = {}

    def message(self, key: str, receive_ns: int, msgtype: str, msg: Any) -> None:
        """Add any message on the topic named by ``key`` (a TopicConfig field) at bag time ``receive_ns``."""
        self._add(key, receive_ns, msgtype, msg)

    def _add(self, key: str, stamp_ns: int, msgtype: str, msg: Any) -> None:
        topic = getattr(self.topics, key)
        data = (self.store.serialize_ros1(msg, msgtype) if self.fmt == "ros1"
                else self.store.serialize_cdr(msg, msgtype))
        self._pending.append(
            _Pending(int(stamp_ns), self._RANK[key], len(self._pending), topic, msgtype, bytes(data)))

    def _next_seq(self, key: str) -> int:
        n = self._seq.get(key, 0)
        self._seq[key] = n + 1
        return n

    # --- message kinds ------------------------------------------------------
    def scan(self, scan: LaserScan, receive_ns: int | None = None) -> None:
        """A LaserScan stamped ``scan.stamp_ns``, received at ``receive_ns`` (default: the stamp)."""
        t = scan.stamp_ns if receive_ns is None else receive_ns
        self._add("scan", t, LASERSCAN, self.make.laser_scan(scan, self._next_seq("scan")))

    def odometry(self, stamp_ns: int, pose: Pose2D, v: float = 0.0, w: float = 0.0, tf: bool = True) -> None:
        """/odom (nav_msgs/Odometry) and, unless ``tf`` is False, the same pose on /tf."""
        t = self.topics
        self._add("odom", stamp_ns, ODOMETRY,
                  self.make.odometry(stamp_ns, t.odom_frame, t.base_frame, pose, v, w, self._next_seq("odom")))
        if tf:
            self.tf(stamp_ns, t.odom_frame, t.base_frame, pose)

    def tf(self, stamp_ns: int, parent: str, child: str, pose: Pose2D) -> None:
        tr = self.make.transform_stamped(stamp_ns, parent, child, pose)
        self._add("tf", stamp_ns, TFMESSAGE, self.make.tf_message([tr]))

    def tf_static(self, stamp_ns: int, parent: str, child: str, pose: Pose2D) -> None:
        tr = self.make.transform_stamped(stamp_ns, parent, child, pose)
        self._add("tf_static", stamp_ns, TFMESSAGE, self.make.tf_message([tr]))

    def ground_truth(self, stamp_ns: int, pose: Pose2D, v: float = 0.0, w: float = 0.0) -> None:
        msg = self.make.odometry(stamp_ns, "map", self.topics.base_frame, pose, v, w,
                                 self._next_seq("ground_truth"))
        self._add("ground_truth", stamp_ns, ODOMETRY, msg)

    def sonar(self, stamp_ns: int, points_base: np.ndarray) -> None:
        msg = self.make.point_cloud(stamp_ns, self.topics.base_frame, points_base, self._next_seq("sonar"))
        self._add("sonar", stamp_ns, POINTCLOUD, msg)

    def smoke(self, stamp_ns: int, extinction_per_m: float) -> None:
        """std_msgs/Float32 has no header: the bag receive time carries the stamp."""
        self._add("smoke", stamp_ns, FLOAT32, self.make.float32(extinction_per_m))

    # --- output -------------------------------------------------------------
    def close(self) -> Path:
        """Sort and write everything; returns the bag path."""
        self._pending.sort()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # written under its own name in a private folder beside it, then moved into place: a ROS 2 bag's data
        # file and metadata keep the bag's name, and concurrent writers of one path never share a file
        stage = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".partial", dir=self.path.parent))
        try:
            self._write(stage / self.path.name)
            _remove(self.path)
            (stage / self.path.name).rename(self.path)
        finally:
            shutil.rmtree(stage, ignore_errors=True)
        self._pending.clear()
        return self.path

    def _write(self, tmp: Path) -> None:
        writer: Any = Writer1(tmp) if self.fmt == "ros1" else Writer2(tmp, version=8)
        if self.fmt == "ros1" and self.compression != "none":
            writer.set_compression(Writer1.CompressionFormat[self.compression.upper()])
        conns: dict[tuple[str, str], Any] = {}
        with writer:
            for p in self._pending:
                key = (p.topic, p.msgtype)
                if key not in conns:
                    kw: dict[str, Any] = {"typestore": self.store}
                    if self.fmt == "ros1" and p.topic == self.topics.tf_static:
                        kw["latching"] = 1
                    conns[key] = writer.add_connection(p.topic, p.msgtype, **kw)
                writer.write(conns[key], p.stamp_ns, p.data)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None
    ) -> None:
        if et is None:
            self.close()
