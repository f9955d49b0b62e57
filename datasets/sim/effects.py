"""The catalogue of real-world effects, each off by default, each with physical parameters.

An effect is a frozen dataclass; its fields are its parameters, in SI units,
with help text, unit and a typical real value in the field metadata. Effects
compose: the simulator calls each hook in stage order. Specs on the command
line look like ``odom-systematic:Ed=1.01,Eb=1.02`` or ``latency:s=0.05``.
"""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field, fields
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from smokenav.core.errors import UsageError
from smokenav.core.geometry import Pose2D

FloatArray = NDArray[np.float64]


def param(default: Any, help: str, unit: str, typical: str = "") -> Any:  # noqa: A002
    return field(default=default, metadata={"help": help, "unit": unit, "typical": typical})


@dataclass
class BeamState:
    """One scan's beams as the effects see them (mutable: effects update it in turn)."""

    ranges: FloatArray  # metres; inf = no return
    segment: NDArray[np.int64]  # segment hit per beam (-1 none)
    cos_incidence: FloatArray  # |cos| of the incidence angle of that hit
    origin: FloatArray  # (N, 2) world position of the laser at each beam's time
    angles: FloatArray  # (N,) world direction of each beam
    d_opaque: FloatArray  # distance to the nearest non-transparent surface
    seg_opaque: NDArray[np.int64]
    t: float  # seconds since the start
    range_min: float
    range_max: float
    dropped: NDArray[np.bool_] | None = None  # beams that returned nothing for a physical reason


@dataclass
class SonarState:
    ranges: FloatArray  # (8,) metres from each transducer, max_range = no echo
    alternatives: FloatArray  # (8,) multipath path length where the central ray reflects specularly (inf if none)
    max_range: float


@dataclass(frozen=True)
class Effect:
    """Base: every hook is the identity; an effect overrides the ones it changes."""

    NAME: ClassVar[str] = ""
    STAGE: ClassVar[int] = 50
    SUMMARY: ClassVar[str] = ""

    def actual_mount(self, nominal: Pose2D) -> Pose2D:
        return nominal

    def latency_s(self) -> float:
        return 0.0

    def distorts_motion(self) -> bool:
        return False

    def scan_clock(self, scan_t: FloatArray, rng: np.random.Generator) -> tuple[NDArray[np.bool_], FloatArray]:
        """Which scans reach the log, and how far each one's stamp is off its nominal time (s)."""
        return np.ones(scan_t.shape, dtype=bool), np.zeros(scan_t.shape)

    def changes_scan_clock(self) -> bool:
        return type(self).scan_clock is not Effect.scan_clock

    def odometry_step(self, ds: FloatArray, dth: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Systematic change of the true wheel-arc increments of every integration step."""
        return ds, dth

    def odometry_noise(self, rot1: FloatArray, trans: FloatArray, rot2: FloatArray, rng: np.random.Generator
                       ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Random change of each published odometry increment (rot1, trans, rot2)."""
        return rot1, trans, rot2

    def laser(self, s: BeamState, rng: np.random.Generator, ctx: Any) -> None:
        """Change a scan's ranges in place."""

    def sonar(self, s: SonarState, rng: np.random.Generator) -> None:
        """Change a sonar ring reading in place."""

    def smoke_sensor(self, values: FloatArray, dt: float, rng: np.random.Generator) -> FloatArray:
        """Change the smoke-density sensor's readings (one every ``dt`` seconds)."""
        return values

    def resolved(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class OdomSystematic(Effect):
    """UMBmark systematic odometry error (Borenstein & Feng 1996): wheel-diameter ratio and wheelbase ratio."""

    NAME: ClassVar[str] = "odom-systematic"
    SUMMARY: ClassVar[str] = "unequal wheel diameters (Ed) and a wrong wheelbase (Eb) bend the odometry"
    Ed: float = param(1.005, "ratio of right to left wheel diameter", "1", "1.001-1.01")
    Eb: float = param(1.0, "ratio of actual to nominal wheelbase", "1", "0.97-1.03")
    half_axle: float = param(0.1905, "nominal half wheel separation", "m", "P3-DX 0.1905")

    def odometry_step(self, ds: FloatArray, dth: FloatArray) -> tuple[FloatArray, FloatArray]:
        b_true = self.half_axle * self.Eb
        s_r = ds + b_true * dth  # true wheel arcs
        s_l = ds - b_true * dth
        # the odometer assumes equal diameters D: right wheel is D*2Ed/(Ed+1), left D*2/(Ed+1)
        s_r_est = s_r * (self.Ed + 1.0) / (2.0 * self.Ed)
        s_l_est = s_l * (self.Ed + 1.0) / 2.0
        return 0.5 * (s_r_est + s_l_est), (s_r_est - s_l_est) / (2.0 * self.half_axle)


@dataclass(frozen=True)
class OdomRandom(Effect):
    """Random odometry error of the odometry motion model (Thrun et al. 2005, Table 5.6; as in AMCL)."""

    NAME: ClassVar[str] = "odom-random"
    SUMMARY: ClassVar[str] = "zero-mean noise on each odometry increment, growing with rotation and translation"
    a1: float = param(0.02, "rotation variance per rotation^2", "1", "0.01-0.05")
    a2: float = param(0.005, "rotation variance per translation^2", "rad^2/m^2", "0.001-0.01")
    a3: float = param(0.005, "translation variance per translation^2", "1", "0.001-0.01")
    a4: float = param(0.005, "translation variance per rotation^2", "m^2/rad^2", "0.001-0.01")

    def odometry_noise(self, rot1: FloatArray, trans: FloatArray, rot2: FloatArray, rng: np.random.Generator
                       ) -> tuple[FloatArray, FloatArray, FloatArray]:
        s1 = np.sqrt(self.a1 * rot1**2 + self.a2 * trans**2)
        st = np.sqrt(self.a3 * trans**2 + self.a4 * (rot1**2 + rot2**2))
        s2 = np.sqrt(self.a1 * rot2**2 + self.a2 * trans**2)
        return (rot1 + rng.normal(size=rot1.shape) * s1, trans + rng.normal(size=trans.shape) * st,
                rot2 + rng.normal(size=rot2.shape) * s2)


@dataclass(frozen=True)
class Glass(Effect):
    """Glass is transparent to the laser: beams pass with probability p_pass, else return from the pane."""

    NAME: ClassVar[str] = "glass"
    STAGE: ClassVar[int] = 10
    SUMMARY: ClassVar[str] = "laser beams pass through glass or misread it; the sonar still reflects"
    p_pass: float = param(0.8, "probability that a beam passes through a pane", "1", "0.5-0.95")
    sigma: float = param(0.03, "range noise of a return from the pane itself", "m", "0.01-0.1")

    def laser(self, s: BeamState, rng: np.random.Generator, ctx: Any) -> None:
        on_glass = (s.segment >= 0) & ctx.transparent[np.maximum(s.segment, 0)]
        through = on_glass & (rng.random(s.ranges.shape) < self.p_pass)
        s.ranges = np.where(through, s.d_opaque, s.ranges)
        s.segment = np.where(through, s.seg_opaque, s.segment)
        s.cos_incidence = np.where(through, ctx.cos_of(s.angles, s.seg_opaque), s.cos_incidence)
        misread = on_glass & ~through
        s.ranges = np.where(misread, s.ranges + rng.normal(size=s.ranges.shape) * self.sigma, s.ranges)


@dataclass(frozen=True)
class Smoke(Effect):
    """Beer–Lambert extinction of laser beams by the world's smoke zones; the sonar is immune."""

    NAME: ClassVar[str] = "smoke"
    STAGE: ClassVar[int] = 20
    SUMMARY: ClassVar[str] = "beams are extinguished in smoke: an early return, or no return at all"
    p_return: float = param(0.7, "fraction of extinguished beams that report the scattering distance", "1",
                            "0.5-0.9 for a URG-04LX in dense smoke")

    def laser(self, s: BeamState, rng: np.random.Generator, ctx: Any) -> None:
        from .smoke import extinction_distance, zone_array

        zones = zone_array(ctx.smoke_zones, s.t)
        if zones.shape[0] == 0:
            return
        tau = rng.exponential(size=s.ranges.shape)
        limit = np.minimum(s.ranges, s.range_max)
        d = extinction_distance(s.origin[:, 0], s.origin[:, 1], s.angles, zones, tau, limit)
        ext = np.isfinite(d) & (d < limit)
        ret = ext & (rng.random(s.ranges.shape) < self.p_return)
        s.ranges = np.where(ret, d, np.where(ext, np.inf, s.ranges))
        drop = ext & ~ret
        s.dropped = drop if s.dropped is None else (s.dropped | drop)
        s.segment = np.where(ext, -1, s.segment)


@dataclass(frozen=True)
class MovingPeople(Effect):
    """People walking near the robot's route (:mod:`.people`): beams that meet one return from the person,
    in front of the mapped surface, at a place that moves from scan to scan. The laser only (the sonar ring
    does not see them)."""

    NAME: ClassVar[str] = "moving-people"
    STAGE: ClassVar[int] = 15
    SUMMARY: ClassVar[str] = "people walk past: short returns from moving legs and bodies in front of the walls"
    n: int = param(3, "people walking", "1", "1-10 in an occupied office or lab")
    speed: float = param(1.0, "walking speed", "m/s", "0.5-1.5")
    radius: float = param(0.2, "radius of a person at the laser's height (legs and body as one circle)", "m",
                          "0.15-0.3")

    def __post_init__(self) -> None:
        if self.speed < 0 or self.radius <= 0:
            raise UsageError(f"effect moving-people: speed {self.speed} must be >= 0 and radius {self.radius} > 0")

    def laser(self, s: BeamState, rng: np.random.Generator, ctx: Any) -> None:
        from .people import draw_walkers, hit_distances

        key = ("moving-people", self)
        walkers = ctx.state.get(key)
        if walkers is None:  # drawn once, at the first scan, from this effect's own stream
            walkers = draw_walkers(ctx.world, ctx.route, self.n, self.speed, self.radius, rng)
            ctx.state[key] = walkers
        if walkers.a.shape[0] == 0:
            return
        d = hit_distances(s.origin, s.angles, walkers.at(s.t), self.radius)
        hit = d < s.ranges
        s.ranges = np.where(hit, d, s.ranges)
        s.segment = np.where(hit, -1, s.segment)
        s.cos_incidence = np.where(hit, 1.0, s.cos_incidence)


@dataclass(frozen=True)
class MovedFurniture(Effect):
    """Furniture moved since the map was made (:mod:`.furniture`): up to ``n`` free-standing pieces near the
    route stand ``shift`` metres away, turned by up to ``turn``, in the world the log saw; the map, and so a
    twin, has them where they were. New surfaces where the map has none, and map surfaces that are gone.
    Needs a world of segments. The laser only (the sonar ring sees the mapped layout)."""

    NAME: ClassVar[str] = "moved-furniture"
    STAGE: ClassVar[int] = 5
    SUMMARY: ClassVar[str] = "furniture moved since the map was made: surfaces the map lacks, and mapped ones gone"
    n: int = param(2, "pieces moved", "1", "1-5")
    shift: float = param(1.0, "how far each piece moved", "m", "0.3-2")
    turn: float = param(0.5, "largest turn of a piece about its centre (the diagnosis tells turns apart up to pi/4)", "rad", "0-0.8")
    max_size: float = param(1.5, "largest piece (diagonal of its outline) that counts as furniture", "m", "1-2")
    # not a catalogue parameter: the moves a diagnosis fitted, (mapped centre x, y, shift dx, dy, turn) per piece
    # (m, rad), which replace the random draw of n, shift and turn
    moves: tuple[tuple[float, float, float, float, float], ...] = ()

    def __post_init__(self) -> None:
        if self.shift < 0 or self.turn < 0 or self.max_size <= 0:
            raise UsageError(f"effect moved-furniture: shift {self.shift} and turn {self.turn} must be >= 0 "
                             f"and max_size {self.max_size} > 0")

    def laser(self, s: BeamState, rng: np.random.Generator, ctx: Any) -> None:
        from .furniture import move_furniture, place_furniture
        from .world import World

        key = ("moved-furniture", self)
        moved = ctx.state.get(key)
        if moved is None:  # moved once, at the first scan, from this effect's own stream
            if not isinstance(ctx.world, World):
                raise UsageError("effect moved-furniture needs a world of segments (a map has no pieces to move)")
            moved = ctx.state[key] = (place_furniture(ctx.world, self.moves, self.max_size) if self.moves else
                                      move_furniture(ctx.world, ctx.route, self.n, self.shift, self.turn,
                                                     self.max_size, rng))
        world, which = moved
        if not which:
            return
        d_all, i_all, d_op, i_op = world.cast(s.origin, s.angles, 1e4)
        s.ranges, s.segment, s.d_opaque, s.seg_opaque = d_all.copy(), i_all, d_op, i_op
        s.cos_incidence = world.cos_incidence(s.angles, i_all)


@dataclass(frozen=True)
class MixedPixels(Effect):
    """Mixed pixels at depth edges: a beam straddling an edge reads a range between both surfaces."""

    NAME: ClassVar[str] = "mixed-pixels"
    STAGE: ClassVar[int] = 30
    SUMMARY: ClassVar[str] = "phantom points between foreground and background at depth edges"
    jump: float = param(0.3, "range difference between neighbouring beams that marks an edge", "m", "0.1-0.5")
    p: float = param(0.5, "probability that an edge beam is mixed", "1", "0.2-0.8")

    def laser(self, s: BeamState, rng: np.random.Generator, ctx: Any) -> None:
        r = s.ranges
        nxt = np.roll(r, -1)
        nxt[-1] = r[-1]
        edge = np.isfinite(r) & np.isfinite(nxt) & (np.abs(nxt - r) > self.jump)
        mix = edge & (rng.random(r.shape) < self.p)
        w = rng.random(r.shape)
        s.ranges = np.where(mix, w * r + (1.0 - w) * nxt, r)


@dataclass(frozen=True)
class RangeBias(Effect):
    """Systematic range error: r' = scale * r + bias."""

    NAME: ClassVar[str] = "range-bias"
    STAGE: ClassVar[int] = 40
    SUMMARY: ClassVar[str] = "ranges scaled and offset"
    bias: float = param(0.01, "range offset", "m", "-0.02-0.02")
    scale: float = param(1.0, "range scale factor", "1", "0.99-1.01")

    def laser(self, s: BeamState, rng: np.random.Generator, ctx: Any) -> None:
        s.ranges = np.where(np.isfinite(s.ranges), self.scale * s.ranges + self.bias, s.ranges)


@dataclass(frozen=True)
class RangeNoise(Effect):
    """Gaussian range noise with a standard deviation growing with range: sigma(d) = sigma0 + sigma1 * d."""

    NAME: ClassVar[str] = "range-noise"
    STAGE: ClassVar[int] = 50
    SUMMARY: ClassVar[str] = "zero-mean range noise"
    sigma0: float = param(0.01, "noise at zero range", "m", "URG-04LX: 0.01 up to 1 m")
    sigma1: float = param(0.005, "noise growth with range", "m/m", "URG-04LX: about 0.01 beyond 1 m")

    def laser(self, s: BeamState, rng: np.random.Generator, ctx: Any) -> None:
        fin = np.isfinite(s.ranges)
        noise = rng.normal(size=s.ranges.shape) * (self.sigma0 + self.sigma1 * np.where(fin, s.ranges, 0.0))
        s.ranges = np.where(fin, s.ranges + noise, s.ranges)


@dataclass(frozen=True)
class Dropout(Effect):
    """Missing returns: a base rate, the material's own rate, and grazing incidence."""

    NAME: ClassVar[str] = "dropout"
    STAGE: ClassVar[int] = 60
    SUMMARY: ClassVar[str] = "beams return nothing on dark materials and at grazing incidence"
    p: float = param(0.005, "base dropout probability", "1", "0.001-0.01")
    grazing: float = param(math.radians(70.0), "incidence angle from which dropouts grow", "rad", "1.1-1.4")
    p_grazing: float = param(0.8, "dropout probability at 90 degrees incidence", "1", "0.5-1")

    def laser(self, s: BeamState, rng: np.random.Generator, ctx: Any) -> None:
        hit = np.isfinite(s.ranges) & (s.segment >= 0)
        inc = np.arccos(np.clip(s.cos_incidence, 0.0, 1.0))
        ramp = np.clip((inc - self.grazing) / max(math.pi / 2 - self.grazing, 1e-9), 0.0, 1.0)
        pm = ctx.laser_dropout[np.maximum(s.segment, 0)]
        prob = 1.0 - (1.0 - self.p) * (1.0 - pm) * (1.0 - self.p_grazing * ramp)
        drop = hit & (rng.random(s.ranges.shape) < prob)
        s.ranges = np.where(drop, np.inf, s.ranges)
        s.dropped = drop if s.dropped is None else (s.dropped | drop)


@dataclass(frozen=True)
class NoReturnEncoding(Effect):
    """How the driver reports a beam that saw nothing: inf (REP 117), max, max+1, zero or nan."""

    NAME: ClassVar[str] = "no-return"
    STAGE: ClassVar[int] = 90
    SUMMARY: ClassVar[str] = "no-return readings written as range_max, range_max + 1, 0 or NaN"
    encoding: str = param("max", "inf, max, above, zero or nan", "", "Hokuyo: zero; Freiburg logs: above")

    def __post_init__(self) -> None:
        if self.encoding not in ("inf", "max", "above", "zero", "nan"):
            raise UsageError(f"no-return: encoding must be inf, max, above, zero or nan, not {self.encoding!r}")

    def laser(self, s: BeamState, rng: np.random.Generator, ctx: Any) -> None:
        value = {"inf": np.inf, "max": s.range_max, "above": s.range_max + 1.0, "zero": 0.0,
                 "nan": np.nan}[self.encoding]
        s.ranges = np.where(np.isposinf(s.ranges), value, s.ranges)


@dataclass(frozen=True)
class MotionDistortion(Effect):
    """Each beam is measured at its own time (time_increment apart) while the robot moves."""

    NAME: ClassVar[str] = "motion-distortion"
    SUMMARY: ClassVar[str] = "the sweep skews while the robot moves (67 ms for a 240-degree URG sweep)"

    def distorts_motion(self) -> bool:
        return True


@dataclass(frozen=True)
class Latency(Effect):
    """The scan's header stamp is later than the time it was measured."""

    NAME: ClassVar[str] = "latency"
    SUMMARY: ClassVar[str] = "scan stamps lag the measurement"
    s: float = param(0.02, "delay from measurement to stamp", "s", "urg_node: about 0.02")

    def latency_s(self) -> float:
        return self.s


@dataclass(frozen=True)
class TimeOffset(Effect):
    """The scan clock is off the odometry's by ``s``, of either sign: positive is latency (stamped after the
    measurement), negative a scan stamped before it was taken (two machines' clocks, a driver that stamps at
    the request). ``latency`` is the positive case."""

    NAME: ClassVar[str] = "time-offset"
    SUMMARY: ClassVar[str] = "scan stamps off the odometry's clock by s, either sign"
    s: float = param(-0.05, "scan stamp minus measurement time", "s", "-0.3-0.3")

    def latency_s(self) -> float:
        return self.s


@dataclass(frozen=True)
class StampJitter(Effect):
    """Each scan's stamp is off its measurement time by zero-mean Gaussian noise (a driver that stamps when it
    reads the serial or USB buffer), clipped at 0.45 of the period so stamps stay in order."""

    NAME: ClassVar[str] = "stamp-jitter"
    SUMMARY: ClassVar[str] = "scan stamps scattered around the measurement times"
    sigma: float = param(0.01, "standard deviation of the stamp error", "s", "0.005-0.03")

    def scan_clock(self, scan_t: FloatArray, rng: np.random.Generator) -> tuple[NDArray[np.bool_], FloatArray]:
        period = float(np.median(np.diff(scan_t))) if scan_t.size > 1 else 0.1
        off = np.clip(rng.normal(0.0, self.sigma, scan_t.shape), -0.45 * period, 0.45 * period)
        return np.ones(scan_t.shape, dtype=bool), off


@dataclass(frozen=True)
class ScanDrop(Effect):
    """Scans lost between the laser and the log (a full buffer, a slow recorder), each with probability p."""

    NAME: ClassVar[str] = "scan-drop"
    SUMMARY: ClassVar[str] = "scans missing from the log"
    p: float = param(0.05, "probability that a scan is lost", "1", "0.01-0.1")

    def scan_clock(self, scan_t: FloatArray, rng: np.random.Generator) -> tuple[NDArray[np.bool_], FloatArray]:
        keep = rng.random(scan_t.shape) >= self.p
        if keep.size:
            keep[0] = True  # the log starts with a scan
        return keep, np.zeros(scan_t.shape)


@dataclass(frozen=True)
class MountOffset(Effect):
    """The laser sits elsewhere than /tf_static says."""

    NAME: ClassVar[str] = "mount-offset"
    SUMMARY: ClassVar[str] = "the true laser mounting differs from the published one"
    x: float = param(0.02, "forward offset", "m", "0.005-0.03")
    y: float = param(0.0, "leftward offset", "m", "0.005-0.03")
    yaw: float = param(math.radians(1.0), "yaw offset", "rad", "0.005-0.03")

    def actual_mount(self, nominal: Pose2D) -> Pose2D:
        return nominal.compose(Pose2D(self.x, self.y, self.yaw))


@dataclass(frozen=True)
class SonarSpecular(Effect):
    """Soft specular misses: the echo fades out over a band below the critical angle."""

    NAME: ClassVar[str] = "sonar-specular"
    SUMMARY: ClassVar[str] = "random sonar misses near the critical angle and on smooth surfaces"
    p: float = param(0.05, "probability of a miss at any incidence", "1", "0.01-0.1")

    def sonar(self, s: SonarState, rng: np.random.Generator) -> None:
        miss = rng.random(s.ranges.shape) < self.p
        s.ranges = np.where(miss, s.max_range, s.ranges)


@dataclass(frozen=True)
class SonarMultipath(Effect):
    """A pulse reflected away specularly comes back over a longer path."""

    NAME: ClassVar[str] = "sonar-multipath"
    SUMMARY: ClassVar[str] = "sonar reads the length of a bounce path instead of no echo"
    p: float = param(0.3, "probability that a specular miss returns over the bounce path", "1", "0.1-0.5")

    def sonar(self, s: SonarState, rng: np.random.Generator) -> None:
        cand = (s.ranges >= s.max_range) & np.isfinite(s.alternatives) & (s.alternatives < s.max_range)
        use = cand & (rng.random(s.ranges.shape) < self.p)
        s.ranges = np.where(use, s.alternatives, s.ranges)


@dataclass(frozen=True)
class SonarCrosstalk(Effect):
    """A transducer hears its neighbour's echo."""

    NAME: ClassVar[str] = "sonar-crosstalk"
    SUMMARY: ClassVar[str] = "sonar reads a neighbouring transducer's shorter echo"
    p: float = param(0.05, "probability per transducer and reading", "1", "0.01-0.1")

    def sonar(self, s: SonarState, rng: np.random.Generator) -> None:
        r = s.ranges.copy()
        for i in range(r.size):
            if rng.random() < self.p:
                nb = [j for j in (i - 1, i + 1) if 0 <= j < r.size]
                j = nb[int(rng.integers(len(nb)))]
                r[i] = min(r[i], s.ranges[j])
        s.ranges = r


@dataclass(frozen=True)
class SmokeSensorLag(Effect):
    """First-order lag of the smoke/gas sensor, fast to rise and slow to decay (the study's alcohol sensor),
    plus Gaussian read noise (absolute and relative; readings never go below zero). A time constant of 0
    follows the input at once; with both 0 and no noise the sensor is ideal."""

    NAME: ClassVar[str] = "smoke-sensor-lag"
    SUMMARY: ClassVar[str] = "the smoke sensor reads late and noisily: seconds to rise, a minute or more to decay"
    tau_up: float = param(3.0, "time constant while the reading rises", "s", "1-5")
    tau_down: float = param(90.0, "time constant while the reading falls", "s", "60-180")
    noise: float = param(0.0, "read noise, standard deviation", "1/m", "0.02-0.1")
    noise_rel: float = param(0.0, "read noise growing with the reading, standard deviation per unit", "1", "0.02-0.1")

    def smoke_sensor(self, values: FloatArray, dt: float, rng: np.random.Generator) -> FloatArray:
        out = np.empty_like(values)
        y = 0.0
        for k, u in enumerate(values):
            tau = self.tau_up if u > y else self.tau_down
            y = u if tau <= 0 else y + (u - y) * (1.0 - math.exp(-dt / tau))
            out[k] = y
        if self.noise > 0 or self.noise_rel > 0:
            out = np.maximum(out + rng.normal(size=out.shape) * (self.noise + self.noise_rel * out), 0.0)
        return out


CATALOGUE: dict[str, type[Effect]] = {
    c.NAME: c
    for c in (OdomSystematic, OdomRandom, RangeNoise, RangeBias, Dropout, MixedPixels, NoReturnEncoding,
              MotionDistortion, Latency, TimeOffset, StampJitter, ScanDrop, MountOffset, Smoke, Glass, MovingPeople,
              MovedFurniture,
              SonarSpecular, SonarMultipath, SonarCrosstalk, SmokeSensorLag)
}


def parse_effect(spec: str) -> Effect:
    """``name`` or ``name:key=value,key=value`` → an Effect (values in the field's SI unit)."""
    name, _, rest = spec.strip().partition(":")
    cls = CATALOGUE.get(name)
    if cls is None:
        raise UsageError(f"unknown effect {name!r}; effects: {', '.join(CATALOGUE)}")
    kwargs: dict[str, Any] = {}
    known = {f.name: f for f in fields(cls) if "help" in f.metadata}
    for pair in filter(None, (p.strip() for p in rest.split(","))):
        key, sep, value = pair.partition("=")
        if not sep or key not in known:
            raise UsageError(f"effect {name}: unknown parameter {key!r}; parameters: {', '.join(known) or 'none'}")
        default = known[key].default
        try:
            kwargs[key] = value if isinstance(default, str) else float(value)
        except ValueError:
            raise UsageError(f"effect {name}: {key}={value!r} is not a number") from None
        if isinstance(default, int) and not isinstance(default, bool):
            if not float(kwargs[key]).is_integer() or kwargs[key] < 0:
                raise UsageError(f"effect {name}: {key}={value!r} must be a whole number of 0 or more")
            kwargs[key] = int(kwargs[key])
    return cls(**kwargs)


def describe_catalogue() -> str:
    """A text table of every effect and parameter, for ``smokenav simulate --list-effects``."""
    lines = []
    for name, cls in CATALOGUE.items():
        lines.append(f"{name}: {cls.SUMMARY}")
        for f in fields(cls):
            if "help" not in f.metadata:  # set by code, not by a spec
                continue
            default = f.default if f.default is not MISSING else None
            md = f.metadata
            lines.append(f"    {f.name} = {_shown(default, md.get('unit', ''))}  {md.get('help', '')}"
                         + (f" (typical {md['typical']})" if md.get("typical") else ""))
    return "\n".join(lines)


def _shown(value: object, unit: str) -> str:
    """A default as a person reads it: 4 significant digits, the unit (none for a ratio), an angle also in
    degrees."""
    if isinstance(value, float):
        text = f"{value:.4g}"
        if unit == "rad":
            return f"{text} rad ({math.degrees(value):.1f} deg)"
    else:
        text = str(value)
    return f"{text} {unit}" if unit and unit != "1" else text
