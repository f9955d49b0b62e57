"""Tests that tell SLAM from dead reckoning: on a log whose odometry drifts as a real robot's does, each
SLAM mapper must beat the odometry baseline by at least 2x on ATE.

The mapper tests on ideal logs are passed by the odometry baseline as well, since there the odometry is the
truth. Here the log carries ``REAL_ROBOT`` (catalogue magnitudes, see ``datasets/sim/worlds.py``), and the
test first checks that the log is hard enough: the baseline's ATE is at least 3x what the mapper reaches on
the ideal log of the same route. ``SMOKENAV_TEST_SWAP_MAPPER=odometry`` runs every case with another mapper
in place of the one named, to show that the tests fail without SLAM.

Not tested here, and why:
- ``coreslam``: as tinySLAM (``odometry_fusion`` off, ``latency`` 0) BreezySLAM's random-mutation search (its
  default, sigmas 0.1 m / 20 deg) draws from far too wide a distribution to find the sub-degree heading
  corrections a wheelbase error needs, and tracks the odometry (ATE 0.18 m against the baseline's 0.21 m on
  trial 2). With its defaults, fused with the odometry and drawing 8 scans late, it beats dead reckoning on all
  three trials but by 2x only on trial 2 (0.062 / 0.074 / 0.088 m against 0.098 / 0.207 / 0.140), so a 2x bound
  would pass it on the trial this file uses and fail it on the others. The study, too, found Core the worst
  mapper in the arena by an order of magnitude (Table 4.1: 11.8 cells against 0.4-1.5).
- hector without odometry in a corridor (the study saw it fail there); the arena is not a corridor, so hector
  is tested.
"""

from __future__ import annotations

import functools
import os

import pytest

from smokenav.algorithms.plugins import default_registry
from smokenav.algorithms.runner import Stage, run_mapper
from smokenav.datasets.sim.simulate import simulate_trial, to_log
from smokenav.datasets.sim.worlds import REAL_ROBOT
from smokenav.metrics.trajectory import ate

TRIAL = "2"  # the loop reversed; trials 1 and 3 give the same verdicts (see the module docstring's figures)


@functools.lru_cache(maxsize=2)
def _trial(real: bool):
    sim = simulate_trial("mrl-arena", TRIAL, effects=list(REAL_ROBOT) if real else [], seed=0)
    return sim, to_log(sim)


@functools.lru_cache(maxsize=16)
def _ate(name: str, real: bool) -> float:
    cls = default_registry().load("mapper", name)
    sim, log = _trial(real)
    res = run_mapper(log, Stage(name, cls, cls.Params()), 0)
    return ate(res.output.trajectory, sim.truth).translation_m.rmse


@pytest.mark.parametrize("name", ["hector", "gmapping", "karto", "lago"])
def test_slam_beats_dead_reckoning_on_a_log_with_real_odometry_drift(name) -> None:
    mapper = os.environ.get("SMOKENAV_TEST_SWAP_MAPPER", name)
    odometry = _ate("odometry", True)
    floor = _ate(mapper, False)  # what the mapper reaches when the odometry is the truth (floored at a
    # tenth of a 0.05 m cell, 0.005 m, so that a mapper which returns the ideal odometry exactly sets no bar of 0)
    assert odometry >= 3.0 * max(floor, 0.005), f"the log is too easy: odometry {odometry:.3f} m, ideal {floor:.3f} m"
    got = _ate(mapper, True)
    assert 2.0 * got <= odometry, f"{mapper}: ATE {got:.3f} m against dead reckoning's {odometry:.3f} m"


def test_the_studys_real_trials_carry_the_real_robot_effects() -> None:
    """The suites' "-real" datasets are the REAL_ROBOT log tested above, not weaker copies of it."""
    from smokenav.bench.suite import load_suite

    for suite in ("study", "quick"):
        real = [d for d in {r.dataset for r in load_suite(suite).runs()} if d.label.endswith("-real")]
        assert real, suite
        for d in real:
            assert d.log.split("+", 1)[1] == "+".join(REAL_ROBOT), (suite, d.log)
