"""pytest-benchmark suite: ``smokenav diagnose`` on a 3-minute log (``make perf``).

The log is a generated office (``gen-office-7``, the tour driven for 180 s; URG-04LX, P3-DX ring) with
latency and odometry error, simulated once. Two diagnoses are timed, one round each (wall time, all of it:
twin, statistics, mappers on log and twin, report): against its world with the default mappers (gmapping,
karto), and with no ground truth at all (the estimate adds the candidates' runs). Both include the fitting:
every candidate's twin, the leader's refinement by simulation, the stepwise set with its Shapley subsets and
the mappers rerun with the top effect and with the set. The budget is fifteen minutes of wall time on the
2-core machine (issue 14); the set must hold both, the odometry error and the latency (a time offset), with
ground truth and without. Without it, the estimated path runs on the scans' clock, and until the odometry was
read a lag earlier against it the lag scored as odometry noise and the set was ``odom-random`` alone.
"""

from __future__ import annotations

import functools
import time
from pathlib import Path

import pytest

from smokenav.core.log import Log

BUDGET_S = 900.0


@functools.cache
def _log() -> Log:
    from smokenav.datasets.sim.robot import DriveParams
    from smokenav.datasets.sim.simulate import simulate_trial, to_log

    sim = simulate_trial("gen-office-7", "twice", ["latency:s=0.05", "odom-systematic:Ed=1.004"],
                         drive_params=DriveParams(max_duration_s=180.0))
    return to_log(sim)


@pytest.mark.parametrize("reference", ["world", "none"])
def test_diagnose_a_three_minute_log(benchmark, tmp_path: Path, reference: str) -> None:
    from smokenav.diagnose.diagnosis import diagnose
    from smokenav.diagnose.report import write_report

    log = _log()
    if reference == "none":  # the estimate, as on a real log without ground truth
        log = Log(log.source, format=log.format, odometry=log.odometry, odometry_source=log.odometry_source,
                  laser_mount=log.laser_mount, laser_mount_source=log.laser_mount_source)
    world = "gen-office-7" if reference == "world" else None

    found: list[str] = []

    def go() -> float:
        t = time.perf_counter()
        d = diagnose(log, world=world)
        write_report(d, tmp_path / reference)
        found.extend(c.name for c in (d.effect_set.members if d.effect_set is not None else ()))
        return time.perf_counter() - t

    wall = benchmark.pedantic(go, rounds=1, iterations=1)
    benchmark.extra_info["effects"] = found
    assert "odom-systematic" in found and "time-offset" in found, found
    benchmark.extra_info["log_s"] = log.duration_s
    assert log.duration_s >= 175.0
    assert wall <= BUDGET_S, f"diagnose took {wall:.0f} s on a {log.duration_s:.0f} s log (budget {BUDGET_S:.0f} s)"
