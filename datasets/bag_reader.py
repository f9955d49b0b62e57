"""Read ROS1 and ROS2 bags into a :class:`~smokenav.core.log.Log` (rosbags' AnyReader).

One pass indexes the bag: scan stamps are parsed from the raw messages'
header.stamp (never the bag receive time), a sample of scans is decoded to
detect the no-return convention, and the small streams (odometry or /tf,
/tf_static, sonar, smoke, ground truth) are decoded in full. Scans are then
decoded lazily, once per iteration of the log, in stamp order.
"""

from __future__ import annotations

import dataclasses
import heapq
import re
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rosbags.highlevel import AnyReader

from smokenav.core.errors import DataNotFoundError, LogError, SmokenavError, warn_log
from smokenav.core.geometry import Pose2D
from smokenav.core.log import Log, LogOptions, TopicSummary
from smokenav.core.scan import LaserScan, ScanGeometry
from smokenav.core.tracks import ConfidenceTrack, PoseTrack, ScalarTrack, SonarRing, SonarTrack

from .msgs import (
    LASERSCAN,
    ODOMETRY,
    clean_frame,
    geometry_from_msg,
    pose_from_msg,
    stamp_ns,
    typestore,
)
from .topics import TopicConfig

_STAMP_ROS1 = struct.Struct("<II")  # uint32 sec, uint32 nsec
_STAMP_CDR_LE = struct.Struct("<iI")  # int32 sec, uint32 nanosec
_STAMP_CDR_BE = struct.Struct(">iI")


def _bag_paths(path: Path) -> list[Path]:
    if not path.exists():
        raise DataNotFoundError(f"{path}: no such file or directory")
    if path.is_file() and path.suffix in (".db3", ".mcap"):
        return [path.parent]  # a ROS2 bag is its directory
    return [path]


def _open(path: Path) -> AnyReader:
    try:
        reader = AnyReader(_bag_paths(path), default_typestore=typestore(ros2=False))
        reader.open()
    except (DataNotFoundError, LogError):
        raise
    except Exception as exc:  # noqa: BLE001 - rosbags raises many types on broken files
        raise LogError(f"not a readable ROS bag ({_brief(exc)})", file=path) from None
    return reader


def _brief(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def _raw_stamp(raw: bytes | memoryview, ros2: bool) -> int:
    """header.stamp of a serialised message whose first field is a std_msgs/Header."""
    if len(raw) < 12:
        raise ValueError(f"message of {len(raw)} bytes is too short for a header")
    if ros2:
        big = raw[1] == 0  # CDR encapsulation: 0x0000 big endian, 0x0001 little endian
        sec, nsec = (_STAMP_CDR_BE if big else _STAMP_CDR_LE).unpack_from(raw, 4)
    else:
        sec, nsec = _STAMP_ROS1.unpack_from(raw, 4)  # after the uint32 seq
    return int(sec) * 1_000_000_000 + int(nsec)


def _guarded(reader: AnyReader, conns: list[Any], path: Path, topic: str | None
             ) -> Iterator[tuple[Any, int, bytes]]:
    """reader.messages(), with any failure of the bag itself turned into a one-line LogError."""
    it = reader.messages(connections=conns)
    n = 0
    while True:
        try:
            item = next(it)
        except StopIteration:
            return
        except Exception as exc:  # noqa: BLE001 - rosbags raises many types on broken files
            raise LogError(f"bag is corrupt after message {n} ({_brief(exc)})", file=path, topic=topic) from None
        n += 1
        yield item


@dataclass
class _ScanChecker:
    """Per-iteration checks of scan messages; each odd thing is reported once."""

    path: Path
    topic: str
    quiet: bool = False
    reported: set[str] = field(default_factory=set)  # shared across iterations of one log
    sink: list[str] | None = None  # the log's warning list
    first: ScanGeometry | None = None

    def once(self, key: str, message: str, fld: str) -> None:
        if key not in self.reported and not self.quiet:
            self.reported.add(key)
            text = warn_log(message + " (reported once)", file=self.path, topic=self.topic, field=fld)
            if self.sink is not None:
                self.sink.append(text)

    def scan(self, msg: Any, index: int) -> LaserScan:
        try:
            g, rev, declared = geometry_from_msg(msg)
        except ValueError as exc:
            fld, _, why = str(exc).partition(": ")
            raise LogError(f"scan {index}: {why}", file=self.path, topic=self.topic, field=fld) from None
        ranges = np.asarray(msg.ranges, dtype=np.float32)
        inten = np.asarray(msg.intensities, dtype=np.float32) if len(msg.intensities) else None
        if inten is not None and inten.shape[0] != ranges.shape[0]:
            self.once("intensities", f"scan {index}: {inten.shape[0]} intensities for {ranges.shape[0]} ranges; "
                      "intensities dropped", "intensities")
            inten = None
        if rev:
            self.once("reversed", "negative angle_increment: beams reversed to counter-clockwise order",
                      "angle_increment")
            ranges = ranges[::-1].copy()
            inten = None if inten is None else inten[::-1].copy()
        if declared is not None and declared != g.beams:
            self.once("length", f"scan {index} has {g.beams} ranges but angle_min/angle_max/angle_increment "
                      f"imply {declared}; using the ranges with angle_min and angle_increment", "ranges")
        if self.first is None:
            self.first = g
        elif not g.same_layout(self.first):
            self.once("geometry", f"scan {index} changes the scan geometry ({g.beams} beams) from the first "
                      f"scan's ({self.first.beams} beams)", "angle_increment")
        if ranges.size and np.isnan(ranges).all():
            self.once("allnan", f"scan {index} has no valid range (all NaN)", "ranges")
        stamp = stamp_ns(msg.header.stamp)
        return LaserScan(stamp, ranges, g, inten)


class BagScanSource:
    """Scans of one topic of a bag, decoded lazily in stamp order."""

    def __init__(self, path: Path, topic: str, stamps_bag_order: NDArray[np.int64],
                 warnings: list[str] | None = None) -> None:
        self.path = path
        self.topic = topic
        self.warnings = [] if warnings is None else warnings
        self._reported: set[str] = set()
        self._order = np.argsort(stamps_bag_order, kind="stable")
        self._rank = np.empty_like(self._order)
        self._rank[self._order] = np.arange(self._order.size)
        self._stamps = np.ascontiguousarray(stamps_bag_order[self._order])
        self._stamps.flags.writeable = False
        self._sample_cache: dict[int, list[LaserScan]] = {}

    @property
    def stamps_ns(self) -> NDArray[np.int64]:
        return self._stamps

    def __len__(self) -> int:
        return int(self._stamps.shape[0])

    def _messages(self, wanted: set[int] | None = None) -> Iterator[tuple[int, LaserScan]]:
        checker = _ScanChecker(self.path, self.topic, reported=self._reported, sink=self.warnings)
        reader = _open(self.path)
        try:
            conns = [c for c in reader.connections if c.topic == self.topic]
            for i, (conn, _t, raw) in enumerate(_guarded(reader, conns, self.path, self.topic)):
                if wanted is not None and i not in wanted:
                    continue
                try:
                    msg = reader.deserialize(raw, conn.msgtype)
                except Exception as exc:  # noqa: BLE001
                    raise LogError(f"scan {i} cannot be decoded ({_brief(exc)})",
                                   file=self.path, topic=self.topic) from None
                yield i, checker.scan(msg, i)
        finally:
            reader.close()

    def iter_scans(self) -> Iterator[LaserScan]:
        """Scans in stamp order; out-of-order scans wait in a buffer only as long as needed."""
        nxt = 0
        heap: list[tuple[int, int, LaserScan]] = []
        for i, scan in self._messages():
            if i >= self._rank.size:
                raise LogError("more scans than indexed (bag changed while reading?)", file=self.path,
                               topic=self.topic)
            r = int(self._rank[i])
            if r == nxt:
                yield scan
                nxt += 1
                while heap and heap[0][0] == nxt:
                    yield heapq.heappop(heap)[2]
                    nxt += 1
            else:
                heapq.heappush(heap, (r, i, scan))
        while heap:
            yield heapq.heappop(heap)[2]

    def sample(self, count: int) -> list[LaserScan]:
        """Up to ``count`` scans spread evenly over the log; the first is the earliest scan."""
        count = max(1, min(count, len(self)))
        if count not in self._sample_cache:
            idx = sample_indices(len(self), count, int(self._order[0]))
            self._sample_cache[count] = self.order_sample([s for _, s in self._messages(wanted=idx)])
        return self._sample_cache[count]

    def stamp_rank(self, bag_index: int) -> int:
        """Position in stamp order (the frame index) of the scan that is ``bag_index``-th in the bag."""
        return int(self._rank[bag_index])

    def order_sample(self, scans: list[LaserScan]) -> list[LaserScan]:
        return sorted(scans, key=lambda s: s.stamp_ns)

    def prime_sample(self, count: int, scans: list[LaserScan]) -> None:
        """Keep a sample decoded by the indexing pass (same indices as :meth:`sample` would pick)."""
        self._sample_cache[max(1, min(count, len(self)))] = self.order_sample(scans)


def sample_indices(n: int, count: int, earliest: int) -> set[int]:
    """Bag-order indices of an even sample of ``count`` of ``n`` scans, plus the earliest scan."""
    idx = {int(v) for v in np.linspace(0, n - 1, num=max(1, min(count, n))).astype(np.int64)}
    idx.add(earliest)
    return idx


@dataclass
class _Streams:
    """What the indexing pass collects besides scan stamps."""

    scan_stamps: list[int] = field(default_factory=list)
    odom: list[tuple[int, float, float, float]] = field(default_factory=list)
    odom_frames: set[tuple[str, str]] = field(default_factory=set)
    tf_odom: list[tuple[int, float, float, float]] = field(default_factory=list)
    static: dict[tuple[str, str], Pose2D] = field(default_factory=dict)
    sonar: list[tuple[int, NDArray[np.float64]]] = field(default_factory=list)
    smoke: list[tuple[int, float]] = field(default_factory=list)
    gt: list[tuple[int, float, float, float]] = field(default_factory=list)
    confidence: list[tuple[int, NDArray[np.float32]]] = field(default_factory=list)
    stamps_from_bag_time: set[str] = field(default_factory=set)
    samples: list[tuple[int, LaserScan]] = field(default_factory=list)


def _mount_chain(static: dict[tuple[str, str], Pose2D], base: str, target: str) -> Pose2D | None:
    """base→target through the static transform tree (edges usable both ways)."""
    if base == target:
        return Pose2D.identity()
    adj: dict[str, list[tuple[str, Pose2D]]] = {}
    for (parent, child), p in static.items():
        adj.setdefault(parent, []).append((child, p))
        adj.setdefault(child, []).append((parent, p.inverse()))
    seen = {base}
    frontier = [(base, Pose2D.identity())]
    while frontier:
        nxt = []
        for frame, pose in frontier:
            for other, edge in adj.get(frame, []):
                if other in seen:
                    continue
                q = pose.compose(edge)
                if other == target:
                    return q
                seen.add(other)
                nxt.append((other, q))
        frontier = nxt
    return None


def _decode(reader: AnyReader, raw: Any, conn: Any, path: Path, what: str) -> Any:
    try:
        return reader.deserialize(raw, conn.msgtype)
    except Exception as exc:  # noqa: BLE001
        raise LogError(f"{what} cannot be decoded ({_brief(exc)})", file=path, topic=conn.topic) from None


def _index(path: Path, reader: AnyReader, topics: TopicConfig, sample_count: int
           ) -> tuple[_Streams, dict[str, Any]]:
    by_topic: dict[str, list[Any]] = {}
    for c in reader.connections:
        by_topic.setdefault(c.topic, []).append(c)
    if topics.scan not in by_topic:
        avail = ", ".join(sorted(by_topic)) or "none"
        raise LogError(f"laser topic not in bag (topics: {avail})", file=path, topic=topics.scan)
    scan_types = {c.msgtype for c in by_topic[topics.scan]}
    if scan_types != {LASERSCAN}:
        raise LogError(f"expected {LASERSCAN}, found {', '.join(sorted(scan_types))}", file=path,
                       topic=topics.scan)
    have_odom = topics.odom in by_topic and {c.msgtype for c in by_topic[topics.odom]} == {ODOMETRY}
    if topics.odom in by_topic and not have_odom:
        warn_log(f"not {ODOMETRY}; ignored", file=path, topic=topics.odom)
    wanted = [topics.scan, topics.tf_static, topics.sonar, topics.smoke, topics.ground_truth]
    conf_topic = topics.confidence_topic
    have_conf = conf_topic in by_topic and {c.msgtype for c in by_topic[conf_topic]} == {LASERSCAN}
    if conf_topic in by_topic and not have_conf:
        warn_log(f"not {LASERSCAN}; per-beam confidences ignored", file=path, topic=conf_topic)
    if have_conf:
        wanted.append(conf_topic)
    wanted.append(topics.odom if have_odom else topics.tf)
    conns = [c for t in wanted if t in by_topic for c in by_topic[t]]
    s = _Streams()
    n_scans = int(sum(c.msgcount for c in by_topic[topics.scan]))
    # the bag index gives the count; sample evenly, and the first message stands in for the earliest
    wanted_samples = sample_indices(n_scans, sample_count, 0) if n_scans else set()
    checker = _ScanChecker(path, topics.scan, quiet=True)
    odom_frame, base = topics.odom_frame, topics.base_frame
    ros2 = bool(reader.is2)
    for conn, bag_t, raw in _guarded(reader, conns, path, None):
        t = conn.topic
        if t == topics.scan:
            k = len(s.scan_stamps)
            try:
                s.scan_stamps.append(_raw_stamp(raw, ros2))
            except (ValueError, struct.error) as exc:
                raise LogError(f"scan {k}: {exc}", file=path, topic=t, field="header.stamp") from None
            if k in wanted_samples:
                s.samples.append((k, checker.scan(_decode(reader, raw, conn, path, f"scan {k}"), k)))
        elif t == topics.odom and have_odom:
            m = _decode(reader, raw, conn, path, "odometry")
            p = pose_from_msg(m.pose.pose)
            s.odom.append((stamp_ns(m.header.stamp), p.x, p.y, p.theta))
            s.odom_frames.add((clean_frame(m.header.frame_id), clean_frame(m.child_frame_id)))
        elif t == topics.tf:
            m = _decode(reader, raw, conn, path, "tf message")
            for tr in m.transforms:
                if clean_frame(tr.header.frame_id) == odom_frame and clean_frame(tr.child_frame_id) == base:
                    p = pose_from_msg(tr.transform)
                    s.tf_odom.append((stamp_ns(tr.header.stamp), p.x, p.y, p.theta))
        elif t == topics.tf_static:
            m = _decode(reader, raw, conn, path, "static tf message")
            for tr in m.transforms:
                key = (clean_frame(tr.header.frame_id), clean_frame(tr.child_frame_id))
                s.static[key] = pose_from_msg(tr.transform)
        elif t == topics.sonar:
            m = _decode(reader, raw, conn, path, "sonar reading")
            if not hasattr(m, "points"):
                raise LogError(f"expected sensor_msgs/PointCloud, found {conn.msgtype}", file=path, topic=t)
            pts = np.array([[float(q.x), float(q.y)] for q in m.points], dtype=np.float64).reshape(-1, 2)
            s.sonar.append((stamp_ns(m.header.stamp), pts))
        elif t == topics.smoke:
            m = _decode(reader, raw, conn, path, "smoke sample")
            if not hasattr(m, "data"):
                raise LogError(f"expected std_msgs/Float32, found {conn.msgtype}", file=path, topic=t)
            if hasattr(m, "header"):
                ts = stamp_ns(m.header.stamp)
            else:  # std_msgs/Float32 has no header: the bag time is all there is
                ts = int(bag_t)
                s.stamps_from_bag_time.add(t)
            s.smoke.append((ts, float(m.data)))
        elif t == conf_topic and have_conf:
            m = _decode(reader, raw, conn, path, "beam confidence")
            c = np.asarray(m.intensities, dtype=np.float32)
            if c.shape[0] != len(m.ranges) or not np.isfinite(c).all() or (c < 0).any() or (c > 1).any():
                raise LogError(f"confidence {len(s.confidence)}: needs one value in [0, 1] per range "
                               f"({c.shape[0]} for {len(m.ranges)} ranges)", file=path, topic=t, field="intensities")
            s.confidence.append((stamp_ns(m.header.stamp), c[::-1].copy() if float(m.angle_increment) < 0 else c))
        elif t == topics.ground_truth:
            m = _decode(reader, raw, conn, path, "ground truth")
            if not hasattr(m, "pose"):
                raise LogError(f"expected {ODOMETRY}, found {conn.msgtype}", file=path, topic=t)
            p = pose_from_msg(m.pose.pose)
            s.gt.append((stamp_ns(m.header.stamp), p.x, p.y, p.theta))
    meta = {"by_topic": by_topic, "have_odom": have_odom}
    return s, meta


def _pose_track(
    rows: list[tuple[int, float, float, float]], path: Path, topic: str, what: str, parent: str, child: str
) -> PoseTrack | None:
    if not rows:
        return None
    a = np.array(rows, dtype=np.float64)
    stamps = np.array([r[0] for r in rows], dtype=np.int64)
    poses = a[:, 1:4]
    bad = ~np.isfinite(poses).all(axis=1)
    if bad.any():
        warn_log(f"{int(bad.sum())} {what} poses are not finite and were dropped", file=path, topic=topic,
                 field="pose")
        stamps, poses = stamps[~bad], poses[~bad]
    d = np.diff(stamps)
    if (d < 0).any():
        warn_log(f"{int((d < 0).sum())} {what} stamps go backwards; sorted", file=path, topic=topic,
                 field="header.stamp")
    return PoseTrack(stamps, poses, parent, child) if stamps.size else None


def _message_count(connection: Any, path: Path, topic: str) -> int:
    """A connection's message count as the bag's index gives it (a ROS 2 bag's metadata.yaml can say anything)."""
    try:
        n = int(connection.msgcount)
    except (TypeError, ValueError, OverflowError):
        raise LogError(f"message count {connection.msgcount!r} is not a whole number", file=path, topic=topic,
                       field="message_count") from None
    if n < 0:
        raise LogError(f"message count {n} is negative", file=path, topic=topic, field="message_count")
    return n


def open_bag(
    path: str | Path,
    topics: TopicConfig = TopicConfig(),
    options: LogOptions = LogOptions(),
    sonar_ring: SonarRing | None = None,
) -> Log:
    """Open a ROS1 (.bag) or ROS2 (directory, .db3, .mcap) bag as a :class:`Log`."""
    path = Path(path)
    reader = _open(path)
    try:
        streams, meta = _index(path, reader, topics, options.detection_sample_scans)
        fmt = "ros2" if reader.is2 else "ros1"
        summaries = tuple(
            TopicSummary(t, ",".join(sorted({c.msgtype for c in cs})), sum(_message_count(c, path, t) for c in cs))
            for t, cs in sorted(meta["by_topic"].items())
        )
    except SmokenavError:
        raise
    except (TypeError, ValueError, KeyError, AttributeError) as exc:  # a ROS 2 bag's metadata of the wrong types
        raise LogError(f"malformed bag metadata ({_brief(exc)})", file=path) from None
    finally:
        reader.close()
    if not streams.scan_stamps:
        raise LogError("laser topic has no messages (empty log)", file=path, topic=topics.scan)
    warnings: list[str] = []
    stamps = np.array(streams.scan_stamps, dtype=np.int64)
    d = np.diff(stamps)
    if (d < 0).any():
        warnings.append(warn_log(f"{int((d < 0).sum())} scan stamps go backwards; scans are read in stamp order",
                                 file=path, topic=topics.scan, field="header.stamp"))
    if (d == 0).any():
        warnings.append(warn_log(f"{int((d == 0).sum())} scans repeat the previous stamp", file=path,
                                 topic=topics.scan, field="header.stamp"))
    source = BagScanSource(path, topics.scan, stamps, warnings)
    earliest = int(np.argmin(stamps))
    if len(streams.samples) and earliest == 0 and len(stamps) == int(sum(
            c.count for c in summaries if c.topic == topics.scan)):
        source.prime_sample(options.detection_sample_scans, [sc for _, sc in streams.samples])
        source.prime_sample(1, [streams.samples[0][1]])

    if meta["have_odom"]:
        odom = _pose_track(streams.odom, path, topics.odom, "odometry", topics.odom_frame, topics.base_frame)
        odom_src = f"topic:{topics.odom}"
        frames = {f"{a}->{b}" for a, b in streams.odom_frames}
        if frames and frames != {f"{topics.odom_frame}->{topics.base_frame}"}:
            warnings.append(warn_log(f"odometry frames are {', '.join(sorted(frames))}, expected "
                                     f"{topics.odom_frame}->{topics.base_frame}", file=path, topic=topics.odom,
                                     field="header.frame_id"))
    else:
        odom = _pose_track(streams.tf_odom, path, topics.tf, "tf odometry", topics.odom_frame, topics.base_frame)
        odom_src = f"tf:{topics.tf}" if odom is not None else None
    if odom is None:
        warnings.append(warn_log(f"no odometry ({topics.odom} or {topics.odom_frame}->{topics.base_frame} on "
                                 f"{topics.tf}); frames carry none", file=path, topic=topics.odom))

    first = source.sample(1)[0]
    laser_frame = first.geometry.frame_id
    mount = _mount_chain(streams.static, topics.base_frame, laser_frame)
    mount_src = f"tf_static:{topics.tf_static}"
    if mount is None:
        mount = Pose2D.identity()
        mount_src = "assumed identity"
        warnings.append(warn_log(f"no transform {topics.base_frame}->{laser_frame}; laser mounting assumed at "
                                 "the base origin", file=path, topic=topics.tf_static, field="transforms"))

    gt = _pose_track(streams.gt, path, topics.ground_truth, "ground truth", "map", topics.base_frame)
    sonar = None
    if streams.sonar:
        k = {p.shape[0] for _, p in streams.sonar}
        if len(k) != 1:
            warnings.append(warn_log(f"sonar readings have varying point counts {sorted(k)}; sonar ignored",
                                     file=path, topic=topics.sonar, field="points"))
        else:
            ring = sonar_ring or _ring_from_static(streams.static, topics, k.pop(), path, warnings)
            sonar = SonarTrack(
                np.array([t for t, _ in streams.sonar], dtype=np.int64),
                np.stack([p for _, p in streams.sonar]),
                ring,
            )
    smoke = None
    if streams.smoke:
        vals = np.array([v for _, v in streams.smoke])
        if not np.isfinite(vals).all():
            warnings.append(warn_log(f"{int((~np.isfinite(vals)).sum())} smoke samples are not finite; dropped",
                                     file=path, topic=topics.smoke, field="data"))
        ok = np.isfinite(vals)
        smoke = ScalarTrack(np.array([t for t, _ in streams.smoke], dtype=np.int64)[ok], vals[ok])
    confidence = None
    if streams.confidence:
        confidence = ConfidenceTrack(np.array([t for t, _ in streams.confidence], dtype=np.int64),
                                     tuple(c for _, c in streams.confidence))
        missing = int((~np.isin(stamps, confidence.stamps_ns)).sum())
        if missing:
            warnings.append(warn_log(f"{missing} of {stamps.size} scans have no confidence message with their stamp; "
                                     "their beams count fully", file=path, topic=topics.confidence_topic,
                                     field="header.stamp"))
    log = Log(
        source=source,
        path=path,
        format=fmt,
        odometry=odom,
        odometry_source=odom_src,
        ground_truth=gt,
        sonar=sonar,
        smoke=smoke,
        confidence=confidence,
        laser_mount=mount,
        laser_mount_source=mount_src,
        topics=summaries,
        options=options,
        warnings=warnings,
    )
    _check_odometry_coverage(log, path, topics)
    return log


_SONAR_FRAME = re.compile(r"^sonar_?(\d+)$")


def _ring_from_static(static: dict[tuple[str, str], Pose2D], topics: TopicConfig, points: int, path: Path,
                      warnings: list[str]) -> SonarRing:
    """The sonar ring: transducer mounts from /tf_static frames ``sonar_0``, ``sonar_1``, ... where the log
    has one per point of a reading, else the P3-DX front ring (cone, range and no-echo convention are
    not in any ROS message: they are the P3-DX's unless the user gives a ring)."""
    default = SonarRing.p3dx_front()
    frames = sorted({f for pair in static for f in pair if _SONAR_FRAME.match(f)},
                    key=lambda f: int(_SONAR_FRAME.match(f).group(1)))  # type: ignore[union-attr]
    if frames:
        mounts = [_mount_chain(static, topics.base_frame, f) for f in frames]
        if len(frames) == points and all(m is not None for m in mounts):
            return dataclasses.replace(default, transducers=tuple(m for m in mounts if m is not None),
                                       source=f"tf_static:{topics.tf_static}")
        warnings.append(warn_log(f"{len(frames)} sonar frames for readings of {points} points; the P3-DX ring "
                                 "is assumed", file=path, topic=topics.tf_static, field="transforms"))
    elif points != len(default):
        warnings.append(warn_log(f"sonar readings have {points} points and no sonar frames are on /tf_static; "
                                 f"the {len(default)}-transducer P3-DX ring cannot describe them (give a ring)",
                                 file=path, topic=topics.sonar, field="points"))
    return default


def _check_odometry_coverage(log: Log, path: Path, topics: TopicConfig) -> None:
    if log.odometry is None:
        return
    _, ok, gap = log.odometry_at_scans()
    topic = log.odometry_source.split(":", 1)[-1] if log.odometry_source else topics.odom
    t0 = log.scan_stamps_ns[0]
    if not ok.all():
        out = np.flatnonzero(~ok)
        log.warnings.append(warn_log(
            f"odometry does not cover {out.size} of {len(log)} scans (first at "
            f"{(log.scan_stamps_ns[out[0]] - t0) / 1e9:.1f} s into the log); those frames carry none",
            file=path, topic=topic, field="header.stamp"))
    long = np.flatnonzero(gap > int(log.options.max_odom_gap_s * 1e9))
    if long.size:
        log.warnings.append(warn_log(
            f"odometry missing for stretches: {long.size} of {len(log)} scans lie in gaps longer than "
            f"{log.options.max_odom_gap_s:g} s (longest {gap.max() / 1e9:.2f} s, first at "
            f"{(log.scan_stamps_ns[long[0]] - t0) / 1e9:.1f} s into the log); their odometry is interpolated "
            "across the gap", file=path, topic=topic, field="header.stamp"))
