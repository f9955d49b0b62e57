"""pytest-benchmark suite: the simulated twin of a log, per minute of log (``make perf``).

The diagnosis builds one twin for the log and one per candidate effect and refinement step
(:func:`smokenav.diagnose.twin.build_twin`), so a twin's cost per minute of log sets how many candidates
a diagnosis can afford. The log is the 3-minute generated office of ``test_perf_diagnose`` (URG-04LX,
682 beams at 10 Hz, P3-DX sonar ring, 20 Hz odometry). The twin is cast through the world's segments
(a known world) and through its 0.05 m occupancy grid (a map_server map, or a map estimated from the log:
what a real log's diagnosis uses); with and without an effect (range noise).
``s_per_log_minute`` in ``extra_info`` is the median round over the log's minutes.
"""

from __future__ import annotations

import functools

import pytest

from smokenav.datasets.sim.effects import parse_effect


@functools.cache
def _sim():
    from smokenav.datasets.sim.robot import DriveParams
    from smokenav.datasets.sim.simulate import simulate_trial, to_log

    sim = simulate_trial("gen-office-7", "twice", ["latency:s=0.05", "odom-systematic:Ed=1.004"],
                         drive_params=DriveParams(max_duration_s=180.0))
    return sim, to_log(sim)


@pytest.mark.parametrize("effect", ["", "range-noise"])
@pytest.mark.parametrize("world", ["segments", "grid"])
def test_twin_per_log_minute(benchmark, world: str, effect: str) -> None:
    from smokenav.datasets.sim.gridworld import GridWorld
    from smokenav.diagnose.twin import build_twin

    sim, log = _sim()
    w = sim.world if world == "segments" else GridWorld("gen-office-7", sim.world.ground_truth_map(0.05))
    effects = (parse_effect(effect),) if effect else ()
    build_twin(log, w, sim.truth, effects)  # compile the ray casters outside the timing
    twin, cover = benchmark.pedantic(build_twin, args=(log, w, sim.truth, effects), rounds=3, iterations=1)
    minutes = log.duration_s / 60.0
    benchmark.extra_info.update(log_minutes=minutes, scans=len(twin.scans),
                                s_per_log_minute=benchmark.stats.stats.median / minutes)
    # the twin covers the log: a scan at every scan stamp of the path's span
    assert cover.scans_outside == 0 and len(twin.scans) == cover.scans == len(log)
