"""The log: the time-ordered stream of laser frames a mapper consumes.

A :class:`Log` is built from a :class:`ScanSource` (a bag on disk, or arrays
in memory) plus the small streams read up front: odometry, ground truth, the
sonar ring, the smoke sensor and the static laser mounting. Iterating a log
yields one :class:`Frame` per laser scan, in stamp order, reading scans lazily
so that a long log never needs all its scans in memory at once.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from .errors import LogError, UsageError
from .geometry import Pose2D
from .io import sha256_file
from .scan import (
    LaserScan,
    NoReturnPolicy,
    NoReturnReport,
    ScanGeometry,
    detect_no_return,
    normalize_ranges,
)
from .tracks import (
    ConfidenceTrack,
    PoseTrack,
    ScalarTrack,
    SmokeSample,
    SonarReading,
    SonarTrack,
    latest_index,
    nearest_index,
)

NS = 1_000_000_000


@dataclass(frozen=True, slots=True)
class LogOptions:
    """How a log is turned into frames (all times in seconds)."""

    no_return: NoReturnPolicy | None = None  # None: detect per log
    max_odom_gap_s: float = 1.0  # bracketing odometry further apart than this is reported as a gap
    max_odom_extrapolation_s: float = 0.05  # hold the end pose this far outside the track
    max_sensor_age_s: float = 1.0  # a sonar/smoke sample older than this is not attached
    detection_sample_scans: int = 400  # scans sampled to detect the no-return convention


class BeamSource:
    """Codes of :attr:`Frame.beam_source`: where each beam of a filtered scan came from."""

    LASER = 0
    SONAR = 1
    DROPPED = 2
    NAMES = ("laser", "sonar", "dropped")


@dataclass(frozen=True, slots=True, eq=False)
class Frame:
    """One laser scan with everything known at its stamp.

    Besides the latest sonar reading and smoke sample, a frame carries every sonar reading and smoke
    sample stamped since the previous scan (``sonar_new``, ``smoke_new``, in stamp order: over a log,
    each sample reaches exactly one frame) and the sonar reading nearest in time to the scan, before
    or after it (``sonar_nearest``, as ROS's approximate-time synchroniser pairs them). Filters fill
    ``beam_source`` (one :class:`BeamSource` code per beam) and may fill ``beam_confidence`` (the
    probability, per beam, that a kept return is a real surface).
    """

    index: int
    scan: LaserScan  # normalised ranges (hit / +inf no return / NaN invalid)
    odometry: Pose2D | None  # odom→base_link interpolated at scan.stamp_ns; None outside the odometry
    laser_mount: Pose2D  # base_link→laser (from /tf_static)
    odometry_gap_s: float = 0.0  # time between the two odometry samples interpolated
    sonar: SonarReading | None = None  # latest ring reading at or before the stamp
    smoke: SmokeSample | None = None  # latest smoke-density sample at or before the stamp
    ground_truth: Pose2D | None = None  # map→base_link (simulated logs)
    sonar_new: tuple[SonarReading, ...] = ()  # readings stamped in (previous scan, this scan]
    smoke_new: tuple[SmokeSample, ...] = ()  # samples stamped in (previous scan, this scan]
    sonar_nearest: SonarReading | None = None  # nearest reading in time (either side), within max_sensor_age_s
    beam_source: NDArray[np.uint8] | None = None  # per beam: BeamSource code (None: untouched laser)
    beam_confidence: NDArray[np.float32] | None = None  # per beam: P(real surface), where a filter knows it

    @property
    def stamp_ns(self) -> int:
        return self.scan.stamp_ns

    def source_counts(self) -> NDArray[np.int64]:
        """Beams from the laser, from the sonar, dropped (:class:`BeamSource` order); all laser if untouched."""
        if self.beam_source is None:
            return np.array([self.scan.geometry.beams, 0, 0], dtype=np.int64)
        return np.bincount(self.beam_source, minlength=3)[:3].astype(np.int64)

    def laser_weight(self) -> float:
        """The laser beams' summed confidence: what a confidence-weighted mapper takes of them (their count
        when the filter gives no confidence)."""
        laser = (np.ones(self.scan.geometry.beams, dtype=bool) if self.beam_source is None
                 else self.beam_source == BeamSource.LASER)
        if self.beam_confidence is None:
            return float(laser.sum())
        return float(np.clip(self.beam_confidence[laser], 0.0, 1.0).sum())


def _confidence_for(track: ConfidenceTrack | None, at: dict[int, int], scan: LaserScan) -> NDArray[np.float32] | None:
    if track is None:
        return None
    k = at.get(scan.stamp_ns)
    if k is None or track.values[k].shape[0] != scan.geometry.beams:
        return None
    return track.values[k]


@dataclass(frozen=True, slots=True)
class TopicSummary:
    topic: str
    msgtype: str
    count: int


@runtime_checkable
class ScanSource(Protocol):
    """Where raw scans come from. Scans are yielded sorted by stamp."""

    @property
    def stamps_ns(self) -> NDArray[np.int64]: ...

    def __len__(self) -> int: ...

    def iter_scans(self) -> Iterator[LaserScan]: ...

    def sample(self, count: int) -> list[LaserScan]: ...


@dataclass(frozen=True, slots=True, eq=False)
class ArrayScanSource:
    """Scans held in memory (simulator output, tests)."""

    scans: tuple[LaserScan, ...]

    def __post_init__(self) -> None:
        order = sorted(range(len(self.scans)), key=lambda i: self.scans[i].stamp_ns)
        object.__setattr__(self, "scans", tuple(self.scans[i] for i in order))

    @property
    def stamps_ns(self) -> NDArray[np.int64]:
        return np.array([s.stamp_ns for s in self.scans], dtype=np.int64)

    def __len__(self) -> int:
        return len(self.scans)

    def iter_scans(self) -> Iterator[LaserScan]:
        return iter(self.scans)

    def sample(self, count: int) -> list[LaserScan]:
        idx = np.unique(np.linspace(0, len(self.scans) - 1, num=min(count, len(self.scans))).astype(int))
        return [self.scans[i] for i in idx] if self.scans else []


@dataclass(frozen=True, slots=True, eq=False)
class ShiftedScanSource:
    """Another source's scans with ``shift_ns`` added to every stamp (a clock-offset correction)."""

    base: ScanSource
    shift_ns: int

    @property
    def stamps_ns(self) -> NDArray[np.int64]:
        return self.base.stamps_ns + np.int64(self.shift_ns)

    def __len__(self) -> int:
        return len(self.base)

    def _moved(self, s: LaserScan) -> LaserScan:
        return LaserScan(s.stamp_ns + self.shift_ns, s.ranges, s.geometry, s.intensities)

    def iter_scans(self) -> Iterator[LaserScan]:
        return (self._moved(s) for s in self.base.iter_scans())

    def sample(self, count: int) -> list[LaserScan]:
        return [self._moved(s) for s in self.base.sample(count)]


@dataclass(frozen=True, slots=True, eq=False)
class WindowScanSource:
    """Another source's scans stamped in [first_ns, last_ns]."""

    base: ScanSource
    first_ns: int
    last_ns: int

    def _inside(self, stamps: NDArray[np.int64]) -> NDArray[np.bool_]:
        return (stamps >= self.first_ns) & (stamps <= self.last_ns)

    @property
    def stamps_ns(self) -> NDArray[np.int64]:
        s = self.base.stamps_ns
        return s[self._inside(s)]

    def __len__(self) -> int:
        return int(self._inside(self.base.stamps_ns).sum())

    def iter_scans(self) -> Iterator[LaserScan]:
        return (s for s in self.base.iter_scans() if self.first_ns <= s.stamp_ns <= self.last_ns)

    def sample(self, count: int) -> list[LaserScan]:
        n = len(self)
        keep = set(np.unique(np.linspace(0, n - 1, num=min(count, n)).astype(int)).tolist()) if n else set()
        return [s for i, s in enumerate(self.iter_scans()) if i in keep]


@dataclass(frozen=True, slots=True, eq=False)
class ScanArrays:
    """A whole log as arrays, for bulk use (needs a constant beam count)."""

    stamps_ns: NDArray[np.int64]  # (N,)
    ranges: NDArray[np.float32]  # (N, B), normalised
    geometry: ScanGeometry
    odometry: NDArray[np.float64]  # (N, 3), NaN where missing
    odometry_valid: NDArray[np.bool_]
    ground_truth: NDArray[np.float64] | None


@dataclass(eq=False)
class Log:
    """A laser log ready for mapping. Build it with :func:`smokenav.datasets.open_log`."""

    source: ScanSource
    path: Path | None = None
    format: str = "memory"
    odometry: PoseTrack | None = None
    odometry_source: str | None = None
    ground_truth: PoseTrack | None = None
    sonar: SonarTrack | None = None
    smoke: ScalarTrack | None = None
    confidence: ConfidenceTrack | None = None  # per-beam confidence of a filtered log, matched by scan stamp
    laser_mount: Pose2D = Pose2D()
    laser_mount_source: str = "none"
    topics: tuple[TopicSummary, ...] = ()
    options: LogOptions = LogOptions()
    warnings: list[str] = field(default_factory=list)
    _no_return: NoReturnReport | None = field(default=None, init=False, repr=False)
    _odom_at_scans: tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.int64]] | None = field(
        default=None, init=False, repr=False
    )
    _sha256: str | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if len(self.source) == 0:
            raise LogError("log has no laser scans", file=self.path)

    def with_scan_time_shift(self, offset_s: float) -> Log:
        """This log with every scan restamped at stamp - ``offset_s``: the correction of a scan clock that runs
        ``offset_s`` ahead of the odometry's (a positive offset is latency, scans stamped after they were
        measured; ``smokenav diagnose`` fits it). Odometry, ground truth and the other sensors keep their stamps,
        so each scan pairs with the odometry of the moment it was measured. The log itself is not changed."""
        if not math.isfinite(offset_s):
            raise UsageError(f"scan time shift must be a finite number of seconds, got {offset_s}")
        shift = -int(round(offset_s * NS))
        if shift == 0:
            return self
        conf = self.confidence
        if conf is not None:
            conf = ConfidenceTrack(conf.stamps_ns + np.int64(shift), conf.values)
        return replace(self, source=ShiftedScanSource(self.source, shift), confidence=conf,
                       warnings=[*self.warnings, f"scan stamps shifted by {-offset_s:+.4f} s (--time-shift)"])

    def time_window(self, first_ns: int, last_ns: int, margin_s: float = 1.0) -> Log:
        """The scans stamped in [first_ns, last_ns], with the other tracks kept ``margin_s`` beyond (so the
        window's first and last scans still interpolate odometry and ground truth)."""
        n = int(((self.scan_stamps_ns >= first_ns) & (self.scan_stamps_ns <= last_ns)).sum())
        if n == 0:
            raise UsageError(f"{self.path or 'log'}: no scans between {first_ns / NS:.3f} and {last_ns / NS:.3f} s")
        m = int(margin_s * NS)
        lo, hi = first_ns - m, last_ns + m

        def cut(track: Any) -> Any:
            if track is None:
                return None
            k = (track.stamps_ns >= lo) & (track.stamps_ns <= hi)
            if isinstance(track, PoseTrack):
                return replace(track, stamps_ns=track.stamps_ns[k], poses=track.poses[k])
            if isinstance(track, SonarTrack):
                return SonarTrack(track.stamps_ns[k], track.points[k], track.ring)
            if isinstance(track, ScalarTrack):
                return ScalarTrack(track.stamps_ns[k], track.values[k])
            return ConfidenceTrack(track.stamps_ns[k], tuple(v for v, keep in zip(track.values, k, strict=True)
                                                             if keep))

        return replace(self, source=WindowScanSource(self.source, first_ns, last_ns), odometry=cut(self.odometry),
                       ground_truth=cut(self.ground_truth), sonar=cut(self.sonar), smoke=cut(self.smoke),
                       confidence=cut(self.confidence),
                       warnings=[*self.warnings, f"scans from {first_ns / NS:.3f} to {last_ns / NS:.3f} s only"])

    # --- sizes and stamps ---------------------------------------------------
    def __len__(self) -> int:
        return len(self.source)

    @property
    def scan_stamps_ns(self) -> NDArray[np.int64]:
        return self.source.stamps_ns

    @property
    def duration_s(self) -> float:
        s = self.scan_stamps_ns
        return float(s[-1] - s[0]) / NS if s.size > 1 else 0.0

    @property
    def sha256(self) -> str | None:
        """SHA-256 of the log file (None for in-memory logs)."""
        if self._sha256 is None and self.path is not None:
            self._sha256 = sha256_file(self.path)
        return self._sha256

    @property
    def geometry(self) -> ScanGeometry:
        """Geometry of the first scan."""
        return self.source.sample(1)[0].geometry

    @property
    def no_return(self) -> NoReturnReport:
        """How this log encodes missing returns, and the policy applied."""
        if self._no_return is None:
            samples = self.source.sample(self.options.detection_sample_scans)
            self._no_return = detect_no_return(
                ((s.ranges, s.geometry) for s in samples), override=self.options.no_return
            )
        return self._no_return

    # --- odometry at scans --------------------------------------------------
    def odometry_at_scans(self) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.int64]]:
        """(N, 3) odometry poses at the scan stamps, their validity, and the bracketing gap (ns)."""
        if self._odom_at_scans is None:
            n = len(self)
            if self.odometry is None:
                self._odom_at_scans = (
                    np.full((n, 3), np.nan), np.zeros(n, dtype=bool), np.zeros(n, dtype=np.int64)
                )
            else:
                self._odom_at_scans = self.odometry.interpolate(
                    self.scan_stamps_ns,
                    max_extrapolation_ns=int(self.options.max_odom_extrapolation_s * NS),
                )
        return self._odom_at_scans

    def ground_truth_at_scans(self) -> tuple[NDArray[np.float64], NDArray[np.bool_]] | None:
        if self.ground_truth is None:
            return None
        poses, ok, _ = self.ground_truth.interpolate(
            self.scan_stamps_ns, max_extrapolation_ns=int(self.options.max_odom_extrapolation_s * NS)
        )
        return poses, ok

    # --- iteration ----------------------------------------------------------
    def __iter__(self) -> Iterator[Frame]:
        policy = self.no_return.policy
        stamps = self.scan_stamps_ns
        odom, odom_ok, odom_gap = self.odometry_at_scans()
        gt = self.ground_truth_at_scans()
        age = int(self.options.max_sensor_age_s * NS)
        sonar, smoke = self.sonar, self.smoke
        sonar_idx = latest_index(sonar.stamps_ns, stamps, age) if sonar else None
        sonar_near = nearest_index(sonar.stamps_ns, stamps, age) if sonar else None
        smoke_idx = latest_index(smoke.stamps_ns, stamps, age) if smoke else None
        # samples stamped in (previous scan, this scan]; the first scan also takes everything before it
        sonar_upto = np.searchsorted(sonar.stamps_ns, stamps, side="right") if sonar else None
        smoke_upto = np.searchsorted(smoke.stamps_ns, stamps, side="right") if smoke else None
        readings: dict[int, SonarReading] = {}
        conf = self.confidence
        conf_at = conf.by_stamp() if conf is not None else {}

        def reading(j: int) -> SonarReading:
            assert sonar is not None
            if j not in readings:
                if len(readings) > 64:
                    readings.clear()
                readings[j] = sonar.reading(j)
            return readings[j]

        for i, raw in enumerate(self.source.iter_scans()):
            if i >= stamps.shape[0]:
                raise LogError("more scans than indexed (log changed while reading?)", file=self.path)
            scan = LaserScan(
                raw.stamp_ns, normalize_ranges(raw.ranges, raw.geometry, policy), raw.geometry, raw.intensities
            )
            latest_sonar = nearest_sonar = None
            sonar_new: tuple[SonarReading, ...] = ()
            if sonar is not None and sonar_idx is not None and sonar_near is not None and sonar_upto is not None:
                if sonar_idx[i] >= 0:
                    latest_sonar = reading(int(sonar_idx[i]))
                if sonar_near[i] >= 0:
                    nearest_sonar = reading(int(sonar_near[i]))
                lo = int(sonar_upto[i - 1]) if i else 0
                sonar_new = tuple(reading(j) for j in range(lo, int(sonar_upto[i])))
            latest_smoke = None
            smoke_new: tuple[SmokeSample, ...] = ()
            if smoke is not None and smoke_idx is not None and smoke_upto is not None:
                if smoke_idx[i] >= 0:
                    j = int(smoke_idx[i])
                    latest_smoke = SmokeSample(int(smoke.stamps_ns[j]), float(smoke.values[j]))
                lo = int(smoke_upto[i - 1]) if i else 0
                smoke_new = tuple(SmokeSample(int(smoke.stamps_ns[j]), float(smoke.values[j]))
                                  for j in range(lo, int(smoke_upto[i])))
            gtp = None
            if gt is not None and gt[1][i]:
                gtp = Pose2D.from_array(gt[0][i])
            yield Frame(
                index=i,
                scan=scan,
                odometry=Pose2D.from_array(odom[i]) if odom_ok[i] else None,
                laser_mount=self.laser_mount,
                odometry_gap_s=float(odom_gap[i]) / NS,
                sonar=latest_sonar,
                smoke=latest_smoke,
                ground_truth=gtp,
                sonar_new=sonar_new,
                smoke_new=smoke_new,
                sonar_nearest=nearest_sonar,
                beam_confidence=_confidence_for(conf, conf_at, scan),
            )

    def arrays(self) -> ScanArrays:
        """Read the whole log into arrays (for bulk use; needs a constant beam count)."""
        first = self.geometry
        ranges = np.empty((len(self), first.beams), dtype=np.float32)
        n = 0
        for f in self:
            if f.scan.geometry.beams != first.beams:
                raise LogError(
                    f"scan {f.index} has {f.scan.geometry.beams} beams, the first has {first.beams}; "
                    "arrays() needs a constant beam count",
                    file=self.path,
                    field="ranges",
                )
            ranges[n] = f.scan.ranges
            n += 1
        odom, ok, _ = self.odometry_at_scans()
        gt = self.ground_truth_at_scans()
        return ScanArrays(
            self.scan_stamps_ns.copy(), ranges[:n], first, odom.copy(), ok.copy(), None if gt is None else gt[0]
        )

    def odometry_rate_hz(self) -> float | None:
        """Mean odometry rate (samples per second over the odometry's span)."""
        return None if self.odometry is None else _mean_rate(self.odometry.stamps_ns)

    def scan_rate_hz(self) -> float | None:
        """Mean scan rate (scans per second over the log's span)."""
        return _mean_rate(self.scan_stamps_ns)


def _mean_rate(stamps: NDArray[np.int64]) -> float | None:
    if stamps.size < 2 or stamps[-1] == stamps[0]:
        return None
    return float((stamps.size - 1) * NS / (stamps[-1] - stamps[0]))


def fov_deg(g: ScanGeometry) -> float:
    return math.degrees(g.fov)
