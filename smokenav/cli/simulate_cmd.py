"""``smokenav simulate``: write a simulated log of one of the study's worlds."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def register(sub: Any) -> None:
    p = sub.add_parser(
        "simulate", help="simulate a world and write a bag",
        description="Simulate the P3-DX robot through a world along a trial's route and write OUT.bag, the "
                    "ground-truth map (OUT_map.pgm/.yaml), the true trajectory (OUT_truth.tum) and "
                    "OUT_manifest.json. With no --effect the log is as ideal as Stage.",
        epilog="Effects compose, e.g. --effect odom-systematic:Ed=1.01,Eb=1.02 --effect latency:s=0.05. "
               "Parameters are in SI units (m, s, rad). --list-effects shows them all.")
    p.add_argument("world", metavar="WORLD", nargs="?",
                   help="mrl-arena, 1r5map, r32-arena, glass-corridor, or a generated world gen-KIND-SEED "
                        "(KIND: office, repeated-rooms, corridor, loop, clutter, hall; trials tour and twice)")
    p.add_argument("--trial", help="trial name (default: the world's first)")
    p.add_argument("--effect", action="append", default=[], metavar="SPEC", help="add an effect (repeatable)")
    p.add_argument("--no-trial-effects", action="store_true",
                   help="do not add the trial's own effects (the smoke of the smoke trials)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--laser", default="urg-240", metavar="NAME",
                   help="laser geometry: urg-240 (240 deg, 682 beams, 5.6 m; default), 180-512, utm-270 "
                        "(1081 beams, 30 m) or 360")
    p.add_argument("--fov", type=float, default=None, metavar="RAD", help="laser field of view in rad "
                   "(default: the laser's; the study used pi)")
    p.add_argument("-o", "--output", type=Path, metavar="OUT.bag", help="bag to write")
    p.add_argument("--bag-format", choices=("ros1", "ros2"), default="ros1")
    p.add_argument("--list-effects", action="store_true", help="list the effect catalogue and exit")
    p.add_argument("--list-worlds", action="store_true", help="list worlds and trials and exit")
    p.add_argument("--all", action="store_true",
                   help="simulate every trial of every world (or of WORLD) into the folder given by -o")
    p.set_defaults(func=_simulate)


def _simulate(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from smokenav.core.errors import UsageError
    from smokenav.datasets.sim.effects import describe_catalogue, parse_effect
    from smokenav.datasets.sim.generate import KINDS
    from smokenav.datasets.sim.sensors import RobotSensors, laser_model
    from smokenav.datasets.sim.simulate import simulate_trial, write_simulation
    from smokenav.datasets.sim.worlds import BUILDERS, scenario

    if args.list_effects:
        print(describe_catalogue())
        return 0
    if args.list_worlds:
        for name in BUILDERS:
            sc = scenario(name)
            print(f"{name}: {sc.world.description}")
            for t in sc.trials.values():
                extra = f" [effects: {', '.join(t.default_effects)}]" if t.default_effects else ""
                print(f"    trial {t.name}: {t.description}{extra}")
        print(f"gen-KIND-SEED: a generated world, KIND one of {', '.join(KINDS)}, any SEED >= 0; trials tour "
              "(visit the places, come back past the start) and twice (the tour driven twice)")
        return 0
    if not args.output or not (args.world or args.all):
        raise UsageError("simulate needs WORLD and -o OUT.bag, or --all -o DIR (or --list-worlds / --list-effects)")
    from smokenav.core.outputs import check_output_dir, check_output_file

    if args.all:
        check_output_dir(args.output, resumable=True)  # one bag per trial, named after it
    else:
        check_output_file(args.output, folder_ok=args.bag_format == "ros2" and not args.output.is_dir())
        if args.output.is_dir() and args.bag_format == "ros2" and not (args.output / "metadata.yaml").exists():
            raise UsageError(f"{args.output}: is a folder that is not a ROS 2 bag; give the bag's name")
    effects = tuple(parse_effect(s) for s in args.effect)
    sensors = replace(RobotSensors(), laser=laser_model(args.laser))
    if args.fov is not None:
        sensors = replace(sensors, laser=replace(sensors.laser, fov=args.fov))
    if args.all:
        jobs = [(w, t) for w in ([args.world] if args.world else list(BUILDERS)) for t in scenario(w).trials]
    else:
        jobs = [(args.world, args.trial)]
    import time

    t0 = time.monotonic()
    for k, (world, trial) in enumerate(jobs):
        if len(jobs) > 1:
            eta = "" if k == 0 else f", ETA {_minutes((time.monotonic() - t0) / k * (len(jobs) - k))}"
            print(f"[{k + 1}/{len(jobs)}] {world} trial {trial}{eta}", flush=True)
        log = simulate_trial(world, trial, effects, args.seed, sensors, trial_effects=not args.no_trial_effects)
        out = args.output / f"{world}_{log.meta['trial']}.bag" if args.all else args.output
        paths = write_simulation(log, out, args.bag_format)
        eff = ", ".join(e.NAME for e in log.config.effects) or "none (ideal)"
        print(f"{world} trial {log.meta['trial']}: {len(log.scans)} scans over {log.meta['duration_s']:.1f} s, "
              f"{log.meta['path_length_m']:.1f} m; effects: {eff}")
        for k, v in paths.items():
            print(f"  {k:<9}{v}")
    return 0


def _minutes(seconds: float) -> str:
    return f"{int(seconds // 60)}m{int(seconds % 60):02d}s"
