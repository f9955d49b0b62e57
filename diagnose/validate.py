"""Validation of "where" on logs whose effect is withheld from the diagnoser.

``smokenav diagnose-validate --kind stages`` (or ``python -m smokenav.diagnose.validate``) draws N trials:
a world (the study's and generated ``gen-KIND-SEED`` worlds), a laser geometry, one catalogue effect with a
magnitude drawn from its typical real range (or none), and a seed. Each is simulated with the effect, and
diagnosed against a twin built from the same world and true path, without being told the effect. It prints
the confusion of the effect's stage against the stage ranked first, and the false alarms on effect-free logs.

With ``--world-model grid`` the twin's world is the ground-truth map at 0.05 m (a map_server map is all a
user may have), so the tolerances are the grid's.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Iterator
from dataclasses import dataclass, replace

import numpy as np
from smokenav.datasets.sim.effects import parse_effect
from smokenav.datasets.sim.generate import KINDS
from smokenav.datasets.sim.gridworld import GridWorld
from smokenav.datasets.sim.robot import DriveParams, drive
from smokenav.datasets.sim.sensors import LASER_MODELS, RobotSensors
from smokenav.datasets.sim.simulate import SimConfig, simulate, to_log
from smokenav.datasets.sim.world import SmokeZone
from smokenav.datasets.sim.worlds import scenario

from .valsummary import headline, summarise
from .where import where

# effect name -> the stage a diagnosis should name
EFFECT_STAGE = {
    "odom-systematic": "odometry", "odom-random": "odometry",
    "latency": "timing", "time-offset": "timing", "motion-distortion": "timing", "stamp-jitter": "timing",
    "scan-drop": "timing",
    "range-bias": "laser", "range-noise": "laser", "mixed-pixels": "laser", "dropout": "laser",
    "mount-offset": "laser",
    "smoke": "environment", "glass": "environment", "moving-people": "environment",
    "moved-furniture": "environment",
}


# the statistic an effect can only be seen through, where it needs something of the log (turning, a known sweep)
EFFECT_KEY = {"latency": "scan-odometry lag", "time-offset": "scan-odometry lag", "motion-distortion": "sweep skew"}

# effects "which" can name, with the name it gives them (latency is the positive time offset)
WHICH_NAMES = {"odom-systematic": "odom-systematic", "odom-random": "odom-random", "latency": "time-offset", "time-offset": "time-offset",
               "range-bias": "range-bias", "range-noise": "range-noise", "mixed-pixels": "mixed-pixels",
               "dropout": "dropout", "mount-offset": "mount-offset", "motion-distortion": "motion-distortion",
               "stamp-jitter": "stamp-jitter", "scan-drop": "scan-drop", "moving-people": "moving-people",
               "moved-furniture": "moved-furniture"}
# the value of each parameter at which the effect does nothing, and the magnitude its typical range reaches
NEUTRAL = {"Ed": 1.0, "Eb": 1.0, "scale": 1.0}
TYPICAL = {  # (effect, parameter) -> the largest magnitude its typical real range reaches
    ("odom-systematic", "Ed"): 0.01, ("odom-systematic", "Eb"): 0.03,
    ("odom-random", "a1"): 0.04, ("odom-random", "a2"): 0.01, ("odom-random", "a3"): 0.01,
    ("odom-random", "a4"): 0.01, ("time-offset", "s"): 0.3, ("latency", "s"): 0.3,
    ("range-bias", "bias"): 0.03, ("range-bias", "scale"): 0.01,
    ("range-noise", "sigma0"): 0.03, ("range-noise", "sigma1"): 0.01, ("mixed-pixels", "p"): 0.8,
    ("dropout", "p"): 0.01, ("dropout", "p_grazing"): 1.0, ("mount-offset", "x"): 0.03,
    ("mount-offset", "y"): 0.03, ("mount-offset", "yaw"): 0.03, ("stamp-jitter", "sigma"): 0.03,
    ("scan-drop", "p"): 0.1, ("moving-people", "n"): 10, ("moving-people", "speed"): 1.5,
    ("moving-people", "radius"): 0.3, ("moved-furniture", "n"): 4, ("moved-furniture", "shift"): 2.0}


@dataclass(frozen=True, slots=True)
class Case:
    name: str
    world: str
    trial: str | None
    laser: str
    effect: str  # "" for none
    stage: str  # "" for none
    seed: int


def _sign(rng: np.random.Generator) -> float:
    return 1.0 if rng.random() < 0.5 else -1.0


# per effect and parameter: (low, high, random sign, added to the draw, decimals) of its typical real range; the
# draw is offset + sign * uniform(low, high)
DRAWS: dict[str, dict[str, tuple[float, float, bool, float, int]]] = {
    "odom-systematic": {"Ed": (0.002, 0.01, True, 1.0, 4), "Eb": (0.0, 0.03, True, 1.0, 4)},
    "latency": {"s": (0.03, 0.3, False, 0.0, 3)},
    "time-offset": {"s": (0.03, 0.3, True, 0.0, 3)},
    "stamp-jitter": {"sigma": (0.005, 0.03, False, 0.0, 4)},
    "scan-drop": {"p": (0.01, 0.1, False, 0.0, 3)},
    "range-bias": {"bias": (0.01, 0.03, True, 0.0, 4), "scale": (0.0, 0.01, True, 1.0, 4)},
    "range-noise": {"sigma0": (0.005, 0.03, False, 0.0, 4), "sigma1": (0.0, 0.01, False, 0.0, 4)},
    "mixed-pixels": {"p": (0.2, 0.8, False, 0.0, 3)},
    "dropout": {"p": (0.001, 0.01, False, 0.0, 4), "p_grazing": (0.5, 1.0, False, 0.0, 3)},
    "mount-offset": {"x": (0.005, 0.03, True, 0.0, 4), "y": (0.0, 0.03, True, 0.0, 4),
                     "yaw": (0.005, 0.03, True, 0.0, 4)},
    "glass": {"p_pass": (0.3, 0.95, False, 0.0, 3)},
    "moving-people": {"n": (0.5, 10.49, False, 0.0, 0), "speed": (0.5, 1.5, False, 0.0, 3),
                      "radius": (0.15, 0.3, False, 0.0, 3)},
    "moved-furniture": {"n": (0.5, 4.49, False, 0.0, 0), "shift": (0.3, 2.0, False, 0.0, 3),
                        "turn": (0.0, 0.7, False, 0.0, 3)},
}
# kinds of generated world with furniture to move
FURNISHED = ("office", "repeated-rooms", "clutter")


def draw_effect(rng: np.random.Generator, name: str) -> str:
    """A catalogue spec of ``name`` with parameters drawn from their typical real ranges."""
    if name == "odom-random":  # rotation and translation families scaled apart, each ratio off the default too
        u = lambda a, b: float(rng.uniform(a, b))
        kr, kt = u(0.3, 2.0), u(0.3, 2.0)
        return (f"odom-random:a1={0.02 * kr * u(0.6, 1.5):.5f},a2={0.005 * kr:.5f},a3={0.005 * kt:.5f},"
                f"a4={0.005 * kt * u(0.6, 1.5):.5f}")
    if name not in DRAWS:
        return name
    parts = []
    for key, (lo, hi, signed, offset, decimals) in DRAWS[name].items():
        sign = _sign(rng) if signed else 1.0
        parts.append(f"{key}={offset + sign * float(rng.uniform(lo, hi)):.{decimals}f}")
    return f"{name}:{','.join(parts)}"


def cases(count: int, seed: int) -> Iterator[Case]:
    rng = np.random.default_rng(seed)
    effects = [*EFFECT_STAGE, ""]
    study = [("mrl-arena", None), ("r32-arena", "clean"), ("1r5map", "1")]
    for n in range(count):
        eff = effects[n % len(effects)]
        if eff == "glass":
            world, trial = "glass-corridor", str(rng.choice(["1", "2"]))
        elif eff == "moved-furniture":
            world, trial = f"gen-{FURNISHED[int(rng.integers(len(FURNISHED)))]}-{int(rng.integers(10_000))}", "tour"
        elif rng.random() < 0.25:
            world, trial = study[int(rng.integers(len(study)))]
        else:  # a generated world of its own for every case
            world, trial = f"gen-{KINDS[int(rng.integers(len(KINDS)))]}-{int(rng.integers(10_000))}", "tour"
        laser = list(LASER_MODELS)[int(rng.integers(len(LASER_MODELS)))]
        spec = draw_effect(rng, eff) if eff else ""
        yield Case(f"{n}:{world}/{laser}/{spec or 'none'}", world, trial, laser, spec, EFFECT_STAGE.get(eff, ""),
                   int(rng.integers(2**31)))


def run_case(c: Case, world_model: str, duration_s: float) -> dict[str, object]:
    sc = scenario(c.world)
    tr = sc.trial(c.trial)
    motion = drive(tr.start, tr.waypoints, DriveParams(max_duration_s=duration_s))
    zones: tuple[SmokeZone, ...] = ()
    effects = [parse_effect(c.effect)] if c.effect else []
    if c.effect == "smoke":
        rng = np.random.default_rng(c.seed)
        zs = []
        for _ in range(int(rng.integers(1, 3))):
            cx, cy = motion.poses[int(rng.integers(motion.poses.shape[0])), :2]
            w, h = rng.uniform(2.0, 5.0, size=2)
            zs.append(SmokeZone(cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2,
                                extinction=float(math.exp(rng.uniform(math.log(0.3), math.log(4.0)))),
                                t_on=0.0, rise_s=float(rng.uniform(0.0, 20.0))))
        zones = tuple(zs)
    sensors = replace(RobotSensors(sonar=None), laser=LASER_MODELS[c.laser])
    sim = simulate(sc.world, motion, zones, SimConfig(sensors, tuple(effects), c.seed))
    log = to_log(sim)
    twin_world = GridWorld(c.world, sc.world.ground_truth_map(0.05)) if world_model == "grid" else sc.world
    r = where(log, twin_world, sim.truth, seed=0)
    ranked = r.stage_scores()
    significant = [s for s, _, sig in ranked if sig]
    top = significant[0] if significant else ""
    key = EFFECT_KEY.get(c.effect.partition(":")[0])
    observable = key is None or any(s.name == key and math.isfinite(s.difference) for s in r.statistics)
    return {"case": c.name, "stage": c.stage, "named": top, "significant": significant,
            "scores": {s: round(v, 2) for s, v, _ in ranked}, "ok": top == c.stage, "observable": observable}


def parameter_errors(true_spec: str, fitted: dict[str, float]) -> dict[str, float]:
    """Per parameter, |fitted - true| over the size of the true effect (its distance from doing nothing), the
    size floored at a quarter of the typical magnitude so that a parameter drawn near zero is not divided by
    nothing."""
    effect = parse_effect(true_spec)
    eff = effect.resolved()
    out = {}
    for k, v in fitted.items():
        typical = TYPICAL.get((effect.NAME, k))
        if k not in eff or typical is None:
            continue
        t = float(eff[k])
        size = max(abs(t - NEUTRAL.get(k, 0.0)), 0.25 * typical)
        out[k] = abs(v - t) / size
    return out


def which_cases(count: int, seed: int, names: list[str] | None = None) -> Iterator[Case]:
    """Single-effect cases over every effect "which" can name (or ``names``), each with its own world, laser and
    magnitude."""
    rng = np.random.default_rng(seed)
    names = names or list(WHICH_NAMES)
    for n in range(count):
        eff = names[n % len(names)]
        kinds = FURNISHED if eff == "moved-furniture" else KINDS
        world, trial = f"gen-{kinds[int(rng.integers(len(kinds)))]}-{int(rng.integers(10_000, 20_000))}", "tour"
        laser = list(LASER_MODELS)[int(rng.integers(len(LASER_MODELS)))]
        spec = draw_effect(rng, eff)
        yield Case(f"{n}:{world}/{laser}/{spec}", world, trial, laser, spec, EFFECT_STAGE[eff], int(rng.integers(2**31)))


def pair_cases(count: int, seed: int) -> Iterator[Case]:
    """Two withheld effects per case, from two different stages (odometry, timing, laser, environment), so that each is seen
    through statistics of its own; ``Case.effect`` holds both specs joined by ';'."""
    rng = np.random.default_rng(seed)
    by_stage: dict[str, list[str]] = {}
    for e in WHICH_NAMES:
        if e != "latency":  # time-offset covers it
            by_stage.setdefault(EFFECT_STAGE[e], []).append(e)
    stages = sorted(by_stage)
    for n in range(count):
        a, b = rng.choice(len(stages), size=2, replace=False)
        ea = by_stage[stages[a]][int(rng.integers(len(by_stage[stages[a]])))]
        eb = by_stage[stages[b]][int(rng.integers(len(by_stage[stages[b]])))]
        kinds = FURNISHED if "moved-furniture" in (ea, eb) else KINDS
        world = f"gen-{kinds[int(rng.integers(len(kinds)))]}-{int(rng.integers(20_000, 30_000))}"
        laser = list(LASER_MODELS)[int(rng.integers(len(LASER_MODELS)))]
        spec = f"{draw_effect(rng, ea)};{draw_effect(rng, eb)}"
        yield Case(f"{n}:{world}/{laser}/{spec}", world, "tour", laser, spec, "", int(rng.integers(2**31)))


def run_pair_case(c: Case, duration_s: float, world_model: str = "segments", refine_top: int = 1
                  ) -> dict[str, object]:
    """The selected set of a two-effect case against the two withheld effects, with each one's parameter error."""
    from .select import select
    from .which import rank

    sc = scenario(c.world)
    tr = sc.trial(c.trial)
    motion = drive(tr.start, tr.waypoints, DriveParams(max_duration_s=duration_s))
    sensors = replace(RobotSensors(sonar=None), laser=LASER_MODELS[c.laser])
    specs = c.effect.split(";")
    sim = simulate(sc.world, motion, (), SimConfig(sensors, tuple(parse_effect(x) for x in specs), c.seed))
    log = to_log(sim)
    world = GridWorld(c.world, sc.world.ground_truth_map(0.05)) if world_model == "grid" else sc.world
    w = where(log, world, sim.truth, seed=0)
    ranked = rank(log, world, sim.truth, w, seed=0, refine_top=refine_top)
    es = select(log, world, sim.truth, w, ranked, seed=0)
    got = {m.name: m for m in es.members}
    want = [WHICH_NAMES[x.partition(":")[0]] for x in specs]
    observable = [EFFECT_KEY.get(x.partition(":")[0]) is None
                  or any(s.name == EFFECT_KEY[x.partition(":")[0]] and math.isfinite(s.difference) for s in w.statistics)
                  for x in specs]
    errs = {n: parameter_errors(x, got[n].params) for n, x in zip(want, specs, strict=True) if n in got}
    return {"case": c.name, "effects": want, "observable": observable, "selected": list(got),
            "found": [n in got for n in want], "extra": [n for n in got if n not in want],
            "param_error": errs, "share": es.share,
            "shapley_share": {m.name: v / es.discrepancy_before if es.discrepancy_before else 0.0
                              for m, v in zip(es.members, es.shapley, strict=True)}}


def run_which_case(c: Case, duration_s: float, mappers: tuple[str, ...], world_model: str = "segments",
                   refine_top: int = 1, reference: str = "truth") -> dict[str, object]:
    """The case diagnosed blind: the effect ranked first, its parameter errors, and the gap each mapper's ATE
    has between the log and the ideal twin, before and with the top effect in the twin.

    With ``reference="estimate"`` the diagnoser is given neither the world nor the path, as on a real log
    without ground truth (:func:`~.diagnosis.diagnose` estimates both); the gaps are then left out, since an
    ATE against the estimate is not the mapper's error."""
    from .gap import mapper_gaps
    from .twin import build_twin
    from .which import rank

    sc = scenario(c.world)
    tr = sc.trial(c.trial)
    motion = drive(tr.start, tr.waypoints, DriveParams(max_duration_s=duration_s))
    sensors = replace(RobotSensors(sonar=None), laser=LASER_MODELS[c.laser])
    sim = simulate(sc.world, motion, (), SimConfig(sensors, (parse_effect(c.effect),), c.seed))
    log = to_log(sim)
    if reference == "estimate":
        from smokenav.core.log import Log

        from .diagnosis import diagnose

        blind = Log(log.source, format=log.format, odometry=log.odometry, odometry_source=log.odometry_source,
                    laser_mount=log.laser_mount, laser_mount_source=log.laser_mount_source)
        d = diagnose(blind, mappers=(), refine_top=refine_top)
        w, ranked, mappers = d.where, list(d.effects), ()
        world = None
    else:
        world = GridWorld(c.world, sc.world.ground_truth_map(0.05)) if world_model == "grid" else sc.world
        w = where(log, world, sim.truth, seed=0)
        ranked = rank(log, world, sim.truth, w, seed=0, refine_top=refine_top)
    want = WHICH_NAMES[c.effect.partition(":")[0]]
    key = EFFECT_KEY.get(c.effect.partition(":")[0])
    observable = key is None or any(s.name == key and math.isfinite(s.difference) for s in w.statistics)
    top = ranked[0].candidate if ranked else None
    errs = parameter_errors(c.effect, top.params) if top is not None and top.name == want else {}
    row: dict[str, object] = {"case": c.name, "effect": want, "named": top.name if top else "",
                              "ok": top is not None and top.name == want, "params": top.params if top else {},
                              "param_error": errs, "share": ranked[0].share if ranked else 0.0,
                              "refined": ranked[0].refinement is not None if ranked else False,
                              "on_bound": list(top.on_bound) if top is not None else [],
                              "observable": observable}
    if mappers and top is not None and world is not None:
        twin_log = to_log(w.twin)
        runs: dict = {}
        gt = sc.world.ground_truth_map()
        before = mapper_gaps(mappers, log, twin_log, sim.truth, w.twin.truth, gt, gt, runs=runs)
        eff_twin, _ = build_twin(log, world, sim.truth, (top.effect(),), seed=1)
        after = mapper_gaps(mappers, log, to_log(eff_twin), sim.truth, eff_twin.truth, gt, gt, runs=runs)
        row["gaps"] = {f"{b.mapper}/{m}": {"before": b.metrics_log[m] - b.metrics_twin[m],
                                           "after": a.metrics_log[m] - a.metrics_twin[m]}
                       for b, a in zip(before, after, strict=True) for m in b.metrics_log
                       if m in b.metrics_twin and m in a.metrics_twin}
    return row


def pairs_main(args: argparse.Namespace) -> int:
    rows = []
    part, _, parts = args.shard.partition("/")
    for n, c in enumerate(pair_cases(args.trials, args.seed)):
        if n % int(parts) != int(part):
            continue
        row = run_pair_case(c, args.duration, args.world_model)
        rows.append(row)
        print(json.dumps(row, default=float) if args.json else
              f"{row['case']}: selected {row['selected']} (found {row['found']}, observable {row['observable']}) "
              f"errors {row['param_error']}", flush=True)
    print("\n" + headline(summarise("pairs", rows)))
    return 0


def which_main(args: argparse.Namespace) -> int:
    rows = []
    mappers = tuple(m for m in args.mappers.split(",") if m)
    part, _, parts = args.shard.partition("/")
    only = [e for e in args.effects.split(",") if e] or None
    for e in only or ():
        if e not in WHICH_NAMES:
            raise SystemExit(f"--effects: {e!r} is not one of {', '.join(WHICH_NAMES)}")
    for n, c in enumerate(which_cases(args.trials, args.seed, only)):
        if n % int(parts) != int(part):
            continue
        row = run_which_case(c, args.duration, mappers, args.world_model)
        rows.append(row)
        print(json.dumps(row, default=float) if args.json else
              f"{'ok ' if row['ok'] else 'BAD'} {row['case']}: named {row['named']} {row['params']} "
              f"errors {row['param_error']} gaps {row.get('gaps')}", flush=True)
    print("\n" + headline(summarise("which", rows)))
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m smokenav.diagnose.validate", description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=36)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--world-model", choices=("segments", "grid"), default="segments")
    ap.add_argument("--duration", type=float, default=120.0, help="seconds of each route (default 120)")
    ap.add_argument("--json", action="store_true", help="one JSON line per case")
    ap.add_argument("--which", action="store_true", help="validate 'which' instead: single-effect cases, the "
                    "effect ranked first, its parameter error and the gap closed")
    ap.add_argument("--mappers", default="karto,odometry",
                    help="with --which: mappers whose ATE and kNN gaps are closed (comma list)")
    ap.add_argument("--effects", default="", metavar="A,B", help="with --which: only these effects (default all)")
    ap.add_argument("--shard", default="0/1", metavar="I/N", help="with --which: run only cases I, I+N, ... (to "
                    "spread one draw over N processes)")
    ap.add_argument("--pairs", action="store_true", help="with --which: two withheld effects per case, scored by "
                    "the selected set")
    args = ap.parse_args(argv)
    if args.which and args.pairs:
        return pairs_main(args)
    if args.which:
        return which_main(args)
    rows = []
    for c in cases(args.trials, args.seed):
        row = run_case(c, args.world_model, args.duration)
        rows.append(row)
        tag = "ok " if row["ok"] else "BAD" if row["observable"] else "n/o"
        print(json.dumps(row) if args.json else f"{tag} {row['case']}: expected "
              f"{row['stage'] or 'none'}, named {row['named'] or 'none'} {row['scores']}", flush=True)
    stages = ["odometry", "timing", "laser", "environment", ""]
    print("\nexpected \\ named: " + "  ".join(s or "none" for s in stages))
    for e in stages:
        counts = [sum(1 for r in rows if r["observable"] and r["stage"] == e and r["named"] == n) for n in stages]
        print(f"{e or 'none':>12}: " + "  ".join(f"{c:>4}" for c in counts))
    seen = [r for r in rows if r["observable"]]
    ok = sum(1 for r in seen if r["ok"])
    print(f"right: {ok}/{len(seen)} of the cases whose effect the log can show "
          f"({len(rows) - len(seen)} not observable: the log never turned, or has no sweep time)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
