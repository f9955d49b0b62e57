"""The featureless corridor the weak-axis fusion tests share: gen-corridor-2, route ``tour``, URG-04LX, wheel
noise at the catalogue's defaults (``odom-random``); and the same runner for any simulated trial."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

from smokenav.algorithms.params import base_params
from smokenav.algorithms.runner import Stage, run_mapper
from smokenav.datasets.sim.sensors import LASER_MODELS, RobotSensors
from smokenav.datasets.sim.simulate import simulate_trial, to_log
from smokenav.metrics.trajectory import ate


def corridor_runner() -> Callable[..., tuple[float, Mapping[str, Any]]]:
    """``run(MapperClass, **params)`` -> (ATE RMSE m, the run's info) on the corridor, simulated once."""
    sim = simulate_trial("gen-corridor-2", "tour", ["odom-random"],
                         sensors=replace(RobotSensors(sonar=None), laser=LASER_MODELS["urg-240"]))
    log = to_log(sim)

    def run(cls: type, **kw: Any) -> tuple[float, Mapping[str, Any]]:
        p = replace(base_params(cls, None, cls.name), **kw)
        r = run_mapper(log, Stage(cls.name, cls, p), 0)
        return ate(r.output.trajectory, sim.truth).translation_m.rmse, r.output.info

    return run


def trial_runner(world: str, trial: str, effects: list[str], laser: str | None = None
                 ) -> tuple[Callable[..., tuple[float, Mapping[str, Any]]], int]:
    """``run(MapperClass, params)`` -> (ATE RMSE m, the run's info) on one simulated trial (default sensors, or
    the catalogue's ``laser``; seed 0), simulated once, and the log's scan count."""
    sensors = RobotSensors() if laser is None else RobotSensors(laser=LASER_MODELS[laser])
    sim = simulate_trial(world, trial, effects, seed=0, sensors=sensors)
    log = to_log(sim)

    def run(cls: type, params: Any) -> tuple[float, Mapping[str, Any]]:
        out = run_mapper(log, Stage(cls.name, cls, params), seed=0).output
        return ate(out.trajectory, sim.truth).translation_m.rmse, out.info

    return run, len(log)
