"""Which catalogue effect explains the gap: direct estimates from the stage statistics, each tried in the twin.

Every stage statistic that differs significantly is turned into the parameters of the catalogue effect that
produces it, in the effect's own units:

- ``odom-systematic``: UMBmark (Borenstein & Feng 1996) to first order, the heading drift per metre c is
  -(Ed - 1) / (2 b) and the rotation scale error k is Eb - 1, with b the nominal half axle;
- ``time-offset``: the scan-odometry lag, of either sign (``latency`` is its positive case, the same effect);
- ``stamp-jitter``: the scan stamp error, the spread of the stamps' errors that the scans' own rotation
  shows (:mod:`.timing`); failing that, the spread of the scan periods over sqrt 2 (independent stamp errors),
  unless the scan stamp error's 95 % interval lies wholly below it: an irregular clock may stamp every scan
  right, and where the log turns enough the scans say so;
- ``scan-drop``: the share of missing scans;
- ``motion-distortion``: a sweep skew near one;
- ``range-bias``, ``mount-offset``: the joint laser fit's bias, scale and mount;
- ``range-noise``: sigma(r) = sigma0 + sigma1 r fitted to the noise by range;
- ``dropout``: the frontal dropout rate, and the grazing excess over the mean of the catalogue's ramp
  (0 at its 70 degree onset, 1 at 90 degrees) across the twin's grazing hits;
- ``mixed-pixels``: the mixed-pixel rate at depth edges over the share of the catalogue's uniformly weighted
  mixed pixels the statistic counts (0.6);
- ``moving-people``: the radius and walking speed from the shadows people cast (:mod:`.people`), and the
  count from the excess of unexpected obstacles over what :data:`PEOPLE_PROBE` walkers of that size give in
  :data:`PEOPLE_PROBES` twins, calibrated once more at the count so found (the share of beams a walker
  shadows depends on the route and the building, which no formula knows; the share per walker falls slowly
  as walkers shadow each other).

The confidence interval of a parameter is the statistic's 95 % interval carried through the same formula.
Each candidate is then simulated in a twin, whose statistics against the ideal twin are measured exactly as
the log's were (so a noise effect is compared as noise, not subtracted), and the candidates are ranked by how
much of the total discrepancy (the sum of the statistics' scores) each leaves unexplained. The leader's
parameters are then refined by simulation (:mod:`.refine`, indirect inference with common random numbers)
and it is ranked again with them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from smokenav.datasets.sim.effects import Effect, parse_effect
from smokenav.datasets.sim.gridworld import GridWorld
from smokenav.datasets.sim.world import World

from smokenav.core.geometry import Pose2D
from smokenav.core.log import Log
from smokenav.core.trajectory import Trajectory2D

from .bounds import on_bound
from .compare import Statistic
from .handeye import NAMES as HAND_EYE
from .where import Restate, Where, where

if TYPE_CHECKING:
    from .refine import Refinement

HALF_AXLE_M = 0.1905  # the P3-DX's; the effect's own default
MIXED_COUNTED = 0.6  # share of the catalogue's mixed pixels that the statistic counts (margin 20 % each side)
PEOPLE_PROBE = 4  # walkers in each calibration twin of moving-people
PEOPLE_PROBES = 2  # calibration twins, each with its own walkers (one draw's share varies by about 13 %)
MIN_SHADOWS = 10  # person-like shadows a log needs before moving-people is a candidate
MIN_WALK_MPS = 0.1  # slower shadows are fixed objects the map lacks, not people

Probe = Callable[[str], float]  # effect spec -> the mean "unexpected obstacles" difference of twins carrying it


@dataclass(frozen=True, slots=True)
class Candidate:
    name: str  # as `smokenav simulate --list-effects` prints it
    params: dict[str, float]
    ci: dict[str, tuple[float, float]]
    source: tuple[str, ...]  # the statistics it comes from
    # (param, anchor, factor): param = factor x anchor, where the statistics pin down fewer numbers than the
    # effect has parameters (odom-random's four variances from two noise statistics)
    tied: tuple[tuple[str, str, float], ...] = ()
    # moved-furniture: the pieces' fitted moves (mapped centre x, y, shift dx, dy, turn), which a twin carries
    # instead of a random draw; the spec alone gives the draw
    moves: tuple[tuple[float, float, float, float, float], ...] = ()

    @property
    def spec(self) -> str:
        body = ",".join(f"{k}={v:.6g}" for k, v in self.params.items())
        return f"{self.name}:{body}" if body else self.name

    @property
    def on_bound(self) -> tuple[str, ...]:
        """The parameters that ended on an edge of their plausible range (:mod:`.bounds`): the effect does
        not explain the log from inside it, and their interval does not hold."""
        return on_bound(self.params)

    def effect(self) -> Effect:
        """The catalogue effect a twin carries for this candidate."""
        e = parse_effect(self.spec)
        return replace(e, moves=self.moves) if self.moves else e  # type: ignore[call-arg]


@dataclass(frozen=True, eq=False)
class Ranked:
    candidate: Candidate
    discrepancy_before: float
    discrepancy_after: float
    stages_after: list[tuple[str, float, bool]] = field(default_factory=list)
    refinement: Refinement | None = None  # how the parameters were refined by simulation (None: direct only)

    @property
    def share(self) -> float:
        return (self.discrepancy_before - self.discrepancy_after) / self.discrepancy_before \
            if self.discrepancy_before > 0 else 0.0

    def as_dict(self) -> dict[str, object]:
        c = self.candidate
        return {"name": c.name, "params": c.params, "ci": {k: list(v) for k, v in c.ci.items()},
                "share": self.share, "source": list(c.source), "discrepancy_after": self.discrepancy_after,
                "on_bound": list(c.on_bound),
                "refinement": self.refinement.as_dict() if self.refinement is not None else None,
                **({"moves": [{"from": [x, y], "shift": [dx, dy], "turn": t} for x, y, dx, dy, t in c.moves]}
                   if c.moves else {})}


def _hand_eye_mount(w: Where, st: list[Statistic | None]) -> Candidate:
    """The mount error δ behind an estimate's hand-eye offset X = m0 δ m0⁻¹ (m0 the published mount,
    :mod:`.handeye`; a component the route did not identify, None, held at zero), with each component's
    interval from its statistic's alone."""
    m0 = w.twin.mount
    mid = [v.difference if v is not None else 0.0 for v in st]

    def delta(x: float, y: float, yaw: float) -> Pose2D:
        return m0.inverse().compose(Pose2D(x, y, yaw)).compose(m0)

    d = delta(*mid)
    ci: dict[str, tuple[float, float]] = {}
    for j, (k, attr) in enumerate((("x", "x"), ("y", "y"), ("yaw", "theta"))):
        v = st[j]
        ends = []
        for e in ((v.ci_low, v.ci_high) if v is not None else (0.0, 0.0)):
            parts = list(mid)
            parts[j] = e
            ends.append(float(getattr(delta(*parts), attr)))
        ci[k] = (min(ends), max(ends))
    return Candidate("mount-offset", {"x": d.x, "y": d.y, "yaw": d.theta}, ci,
                     tuple(n for n, v in zip(HAND_EYE, st, strict=True) if v is not None))


def discrepancy(stats: tuple[Statistic, ...]) -> float:
    """The total discrepancy: the sum of the statistics' scores (each in standard errors beyond tolerance)."""
    return float(sum(s.score for s in stats if math.isfinite(s.score)))


def _by(w: Where) -> dict[str, Statistic]:
    return {s.name: s for s in w.statistics}


def _mean_grazing_ramp(w: Where, onset_deg: float = 70.0) -> float:
    """The mean of the catalogue's dropout ramp (0 at ``onset_deg``, 1 at 90 degrees) over the twin's hits at or
    beyond the onset: the grazing excess is p_grazing times it."""
    p = w.pair
    inc = np.degrees(np.arccos(np.clip(p.cos_incidence[p.twin_hit()], 0.0, 1.0)))
    g = inc[inc >= onset_deg]
    return float(np.clip(((g - onset_deg) / (90.0 - onset_deg)).mean(), 1e-3, 1.0)) if g.size else 0.5


def candidates(w: Where, probe: Probe | None = None, world: World | GridWorld | None = None) -> list[Candidate]:
    """Direct estimates of the catalogue effects the significant statistics point at (``moving-people`` only
    with a ``probe``, which calibrates its count by simulation; ``moved-furniture`` only with the twin's
    ``world`` of segments, whose pieces it looks for)."""
    s = _by(w)
    out: list[Candidate] = []

    def sig(name: str) -> bool:
        return name in s and s[name].significant and math.isfinite(s[name].difference)

    def ci(st: Statistic, f: Callable[[float], float]) -> tuple[float, float]:
        a, b = f(st.ci_low), f(st.ci_high)
        return (min(a, b), max(a, b))

    if sig("heading drift per metre") or sig("rotation scale error"):
        c, k = s["heading drift per metre"], s["rotation scale error"]
        out.append(Candidate("odom-systematic", {"Ed": 1.0 - 2 * HALF_AXLE_M * c.difference,
                                                 "Eb": 1.0 + k.difference},
                             {"Ed": ci(c, lambda v: 1.0 - 2 * HALF_AXLE_M * v), "Eb": ci(k, lambda v: 1.0 + v)},
                             ("heading drift per metre", "rotation scale error")))
    if (sig("translation noise") or sig("rotation noise")) and w.odometry is not None:
        out.append(_odom_random(w, s["translation noise"], s["rotation noise"]))
    if sig("scan-odometry lag"):
        lag = s["scan-odometry lag"]
        out.append(Candidate("time-offset", {"s": lag.difference}, {"s": ci(lag, lambda v: v)},
                             ("scan-odometry lag",)))
    e = s.get("scan stamp error")
    if sig("scan stamp error") and e is not None and e.difference > 0:  # the scans say the stamps are wrong
        out.append(Candidate("stamp-jitter", {"sigma": math.sqrt(max(e.real**2 - e.twin**2, 0.0))},
                             {"sigma": ci(e, lambda v: max(v, 0.0))}, ("scan stamp error",)))
    elif sig("scan stamp jitter"):  # an irregular clock: stamp errors unless the scans rule them out
        j = s["scan stamp jitter"]
        implied = max(j.difference, 0.0) / math.sqrt(2.0)
        if e is None or not math.isfinite(e.ci_high) or e.ci_high >= implied:
            out.append(Candidate("stamp-jitter", {"sigma": implied},
                                 {"sigma": ci(j, lambda v: max(v, 0.0) / math.sqrt(2.0))}, ("scan stamp jitter",)))
    if sig("dropped scans"):
        dr = s["dropped scans"]
        out.append(Candidate("scan-drop", {"p": float(np.clip(dr.difference, 0.0, 1.0))},
                             {"p": ci(dr, lambda v: float(np.clip(v, 0.0, 1.0)))}, ("dropped scans",)))
    if sig("sweep skew") and s["sweep skew"].difference > 0.5:
        out.append(Candidate("motion-distortion", {}, {}, ("sweep skew",)))
    fit = w.laser.fit
    if sig("range bias") or sig("range scale error"):
        b, sc = s["range bias"], s["range scale error"]
        out.append(Candidate("range-bias", {"bias": fit[0], "scale": 1.0 + fit[1]},
                             {"bias": ci(b, lambda v: v), "scale": ci(sc, lambda v: 1.0 + v)},
                             ("range bias", "range scale error")))
    if any(sig(n) for n in ("mount x offset", "mount y offset", "mount yaw offset")):
        names = ("mount x offset", "mount y offset", "mount yaw offset")
        out.append(Candidate("mount-offset", {"x": fit[2], "y": fit[3], "yaw": fit[4]},
                             {k: ci(s[n], lambda v: v) for k, n in zip(("x", "y", "yaw"), names, strict=True)},
                             names))
    if any(sig(n) for n in HAND_EYE) and not any(c.name == "mount-offset" for c in out):
        out.append(_hand_eye_mount(w, [s.get(n) for n in HAND_EYE]))
    if sig("range noise sigma") and len(w.laser.sigma_by_range) >= 1:
        bins = w.laser.sigma_by_range
        r = np.array([(lo + min(hi, 2 * lo + 2)) / 2 for lo, hi, _, _ in bins])
        sg = np.array([x for _, _, x, _ in bins])
        wts = np.array([n for *_, n in bins], dtype=float)
        if r.size >= 2:
            A = np.column_stack((np.ones_like(r), r)) * np.sqrt(wts)[:, None]
            s0, s1 = np.linalg.lstsq(A, sg * np.sqrt(wts), rcond=None)[0]
        else:
            s0, s1 = float(sg[0]), 0.0
        s0, s1 = max(float(s0), 0.0), max(float(s1), 0.0)
        n = s["range noise sigma"]
        scale = (lambda v: v / n.real) if n.real > 0 else (lambda v: 1.0)
        out.append(Candidate("range-noise", {"sigma0": s0, "sigma1": s1},
                             {"sigma0": ci(n, lambda v: s0 * scale(v)), "sigma1": ci(n, lambda v: s1 * scale(v))},
                             ("range noise sigma",)))
    if sig("dropout rate") or sig("grazing dropout excess"):
        d, g = s["dropout rate"], s["grazing dropout excess"]
        frontal = next((rate for lo, _, rate, _, _ in w.laser.dropout_by_incidence if lo == 0.0), d.real)
        ramp = _mean_grazing_ramp(w)
        inv = lambda v: float(np.clip(v / ramp, 0.0, 1.0))
        rel = (lambda v: float(np.clip(frontal * v / d.real, 0, 1))) if d.real > 0 else (lambda v: frontal)
        out.append(Candidate("dropout", {"p": float(np.clip(frontal, 0.0, 1.0)), "p_grazing": inv(g.difference)},
                             {"p": ci(d, rel), "p_grazing": ci(g, inv)},
                             ("dropout rate", "grazing dropout excess")))
    if sig("mixed-pixel rate at depth edges"):
        m = s["mixed-pixel rate at depth edges"]
        # the effect draws the mixing weight uniformly: 60 % of mixed beams land over 20 % of the jump from
        # both sides, which is what the statistic counts
        inv = lambda v: float(np.clip(v / MIXED_COUNTED, 0.0, 1.0))
        out.append(Candidate("mixed-pixels", {"p": inv(m.difference)}, {"p": ci(m, inv)},
                             ("mixed-pixel rate at depth edges",)))
    if sig("unexpected obstacles") and probe is not None and s["unexpected obstacles"].difference > 0:
        c = _moving_people(w, s["unexpected obstacles"], probe)
        if c is not None:
            out.append(c)
    if isinstance(world, World):  # pieces gone are judged per piece: a global share dilutes one seen briefly
        c = _moved_furniture(w, world)
        if c is not None:
            out.append(c)
    for c in out:
        parse_effect(c.spec)  # every candidate is a valid catalogue spec
    return out


def _moving_people(w: Where, u: Statistic, probe: Probe) -> Candidate | None:
    """moving-people: size and speed from the log's shadows, the count calibrated by ``probe``."""
    from .people import shadows

    sh = shadows(w.pair)
    if sh.runs < MIN_SHADOWS or not sh.speed_mps >= MIN_WALK_MPS:
        return None
    radius = float(np.clip(sh.radius_m, 0.05, 1.0))
    speed = float(np.clip(sh.speed_mps, 0.0, 3.0))
    spec = lambda k: f"moving-people:n={k},speed={speed:.4g},radius={radius:.4g}"
    per = probe(spec(PEOPLE_PROBE)) / PEOPLE_PROBE
    if not per > 0:
        return None
    n = max(1, int(round(max(u.difference, 0.0) / per)))
    if n != PEOPLE_PROBE:  # walkers shadow each other: the share per walker falls as they grow in number, so
        again = probe(spec(n)) / n  # calibrate once more at the count found
        if again > 0:
            per = again
            n = max(1, int(round(max(u.difference, 0.0) / per)))
    count = lambda v: max(v, 0.0) / per
    return Candidate("moving-people", {"n": float(n), "speed": speed, "radius": radius},
                     {"n": (count(u.ci_low), count(u.ci_high)), "speed": sh.speed_ci, "radius": sh.radius_ci},
                     ("unexpected obstacles",))


def _moved_furniture(w: Where, world: World) -> Candidate | None:
    """moved-furniture from the pieces found moved (:mod:`.furniture`): their count, the median distance they
    moved and twice their mean turn (the effect turns each uniformly up to ``turn``); the twin carries the
    fitted moves themselves."""
    from .furniture import GONE, moved_pieces

    moves = moved_pieces(w.pair, world)
    seen = [m for m in moves if math.isfinite(m.turn)]
    if not seen:  # a piece read past but found nowhere is as likely glass or dropouts as furniture
        return None
    dist = np.array([m.distance for m in seen])
    shift = float(np.median(dist)) if dist.size else 1.0
    turn = float(np.clip(2.0 * np.mean([abs(m.turn) for m in seen]), 0.0, math.pi / 4)) if seen else 0.5
    sure = sum(m.gone >= 2.0 * GONE for m in moves)
    return Candidate("moved-furniture", {"n": float(len(moves)), "shift": shift, "turn": turn},
                     {"n": (float(sure), float(len(moves))),
                      "shift": (float(dist.min()), float(dist.max())) if dist.size else (0.0, math.inf),
                      "turn": (0.0, math.pi / 4)},
                     ("missing surfaces", "unexpected obstacles"),
                     moves=tuple((m.centre[0], m.centre[1], m.shift[0], m.shift[1], m.turn) for m in seen))


def people_probe(log: Log, world: World | GridWorld, path: Trajectory2D, w: Where, seed: int = 0) -> Probe:
    """A :data:`Probe` of twins of ``log`` (each with its own draw of the effect) against ``w``'s ideal twin,
    measured as :func:`~.environment.environment_statistics` measured the log."""
    from smokenav.datasets.sim.simulate import to_log

    from .environment import environment_statistics, hot_beams
    from .pairing import pair
    from .twin import build_twin

    def probe(spec: str) -> float:
        vals = []
        for h in range(PEOPLE_PROBES):
            twin, _ = build_twin(log, world, path, (parse_effect(spec),), seed=seed + 101 + h)
            p = pair(to_log(twin), w.twin, world, path)
            stats, _ = environment_statistics(p, seed, hot_beams(p))
            vals.extend(x.difference for x in stats if x.name == "unexpected obstacles")
        return float(np.mean(vals)) if vals else math.nan

    return probe


def _odom_random(w: Where, t: Statistic, r: Statistic) -> Candidate:
    """odom-random from the excess noise per square root of travel and turn (Thrun et al. 2005, Table 5.6 model).

    The simulator draws the model's noise on a differential drive's arc (rot1 = rot2 = half the increment's turn
    theta, :func:`smokenav.datasets.sim.simulate._noisy_chain`), so an increment of length delta has heading
    variance a1 theta^2 / 2 + 2 a2 delta^2 and translation variance a3 delta^2 + a4 theta^2 / 2. With a4 = a3 and
    a1 = 4 a2 (the catalogue's default ratios: two statistics pin down two numbers), the variance per metre plus
    radian of the twin's odometry is 2 a2 sum(delta^2 + theta^2) / sum(delta + |theta|) and
    a3 sum(delta^2 + theta^2 / 2) / sum(delta + |theta|) over its increments (sums of squares, not mean
    increments: the model's variance grows with an increment's square), and the excess variance of the log's
    noise statistics over the twin's gives a2 and a3."""
    delta, theta = _increments(w)
    travel = max(float(delta.sum() + theta.sum()), 1e-9)
    per_a2 = 2.0 * float((delta**2).sum() + (theta**2).sum()) / travel
    per_a3 = float((delta**2).sum() + 0.5 * (theta**2).sum()) / travel

    def excess(st: Statistic, v: float) -> float:
        return max((st.twin + v) ** 2 - st.twin**2, 0.0) if math.isfinite(st.twin) else max(v, 0.0) ** 2

    a3 = lambda v: excess(t, v) / max(per_a3, 1e-9)
    a2 = lambda v: excess(r, v) / max(per_a2, 1e-9)
    ci = lambda st, f: (f(st.ci_low), f(st.ci_high)) if math.isfinite(st.ci_low) else (f(st.difference),) * 2
    lo3, hi3 = ci(t, a3)
    lo2, hi2 = ci(r, a2)
    p3, p2 = a3(t.difference), a2(r.difference)
    return Candidate("odom-random", {"a1": 4.0 * p2, "a2": p2, "a3": p3, "a4": p3},
                     {"a1": (4.0 * lo2, 4.0 * hi2), "a2": (lo2, hi2), "a3": (lo3, hi3), "a4": (lo3, hi3)},
                     ("translation noise", "rotation noise"), (("a1", "a2", 4.0), ("a4", "a3", 1.0)))


def _increments(w: Where) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The twin's odometry increments: lengths (m) and absolute turns (rad)."""
    from smokenav.datasets.sim.simulate import to_log

    odo = to_log(w.twin).odometry
    if odo is None or len(odo.stamps_ns) < 3:  # no odometry to scale by: a 1 cm / 0.01 rad increment
        return np.full(1, 0.01), np.full(1, 0.01)
    d = np.diff(odo.poses, axis=0)
    return np.hypot(d[:, 0], d[:, 1]), np.abs(np.angle(np.exp(1j * d[:, 2])))


def _on_clock(cands: tuple[Candidate, ...]) -> bool:
    """Whether a twin carrying these candidates runs on its own (nominal) scan clock."""
    return any(parse_effect(c.spec).changes_scan_clock() for c in cands)


def remaining(real: tuple[Statistic, ...], simulated: tuple[Statistic, ...], clock: bool = False) -> float:
    """The discrepancy left when the twin carries an effect: per statistic, the log's difference from the ideal
    twin against the effected twin's difference from it, beyond the tolerance, in their joint standard error.

    A twin replays the log's stamps, so its stamp statistics are the log's whatever it carries; unless its
    effects act on the scan clock (``clock``: the twin then runs on the nominal clock) they count as zero, what
    the twin's own clock would give."""
    from .where import STAMP_STATISTICS

    sim = {(s.stage, s.name): (s if clock or s.name not in STAMP_STATISTICS else replace(s, real=s.twin, ci_low=0.0, ci_high=0.0, se=0.0))
           for s in simulated}
    total = 0.0
    for r in real:
        e = sim.get((r.stage, r.name))
        if e is None or not math.isfinite(r.difference):
            total += r.score if math.isfinite(r.score) else 0.0
            continue
        d = abs(r.difference - (e.difference if math.isfinite(e.difference) else 0.0))
        excess = max(0.0, d - r.tolerance)
        se = math.sqrt(r.se**2 + (e.se if math.isfinite(e.se) else 0.0) ** 2 + (r.tolerance / 10) ** 2 + r.spread**2)
        total += excess / max(se, 1e-12) if excess > 0 else 0.0
    return total


def rank(log: Log, world: World | GridWorld, path: Trajectory2D, w: Where, seed: int = 0,
         progress: Callable[[str], None] | None = None, refine_top: int = 1, restate: Restate | None = None
         ) -> list[Ranked]:
    """Each candidate simulated in the twin, measured against the ideal twin exactly as the log was (``restate``:
    how, where that differs from :func:`~.where.where`), and compared with the log's figures; most explanatory
    (least discrepancy left) first."""
    from smokenav.datasets.sim.simulate import to_log

    from .refine import refine
    from .twin import build_twin

    say = progress or (lambda _s: None)
    before = discrepancy(w.statistics)
    out = []
    for c in candidates(w, people_probe(log, world, path, w, seed), world):
        say(f"twin with {c.name}")
        effected, _ = build_twin(log, world, path, (c.effect(),), seed=seed + 1)
        w2 = where(to_log(effected), world, path, seed=seed)
        if restate is not None:
            w2 = restate(effected, w2)
        out.append(Ranked(c, before, remaining(w.statistics, w2.statistics, _on_clock((c,))), w2.stage_scores()))
    out.sort(key=lambda r: r.discrepancy_after)
    for i in range(min(refine_top, len(out))):  # the leaders refined by simulation, then ranked again
        r = refine(log, world, path, w, out[i].candidate, seed=seed, progress=say)
        if r.twin is not None:
            tw = r.twin
            if restate is not None:  # the refined twin measured as the log was, too
                effected, _ = build_twin(log, world, path, (r.candidate.effect(),), seed=seed + 1)
                tw = restate(effected, where(to_log(effected), world, path, seed=seed, calibrate=False))
            out[i] = Ranked(r.candidate, before, remaining(w.statistics, tw.statistics, _on_clock((r.candidate,))),
                            tw.stage_scores(), r)
    return sorted(out, key=lambda r: r.discrepancy_after)
