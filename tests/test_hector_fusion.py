"""hector with odometry: along a featureless corridor, the odometry's position (weak-axis fusion); with
perfect wheels, the odometry itself (match_evidence)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from corridor import corridor_runner, trial_runner
from smokenav.algorithms.hector import HectorMapper
from smokenav.algorithms.odometry import OdometryMapper


def test_along_a_featureless_corridor_hector_with_odometry_keeps_the_odometric_position() -> None:
    """gen-corridor-2 (walls without features, URG-04LX, wheel noise at the catalogue's defaults): hector's
    Gauss-Newton match slides along the corridor even when the odometry seeds it, and ends far worse than
    the odometry. With ``weak_axis_fusion`` the position along the scan's weak axis is the variance-weighted
    mean of the match's and the odometric one, the odometry's noise learned from the matches at map updates
    (odometry 0.84 m, bare 7.94 m, fused 0.077 m)."""
    run = corridor_runner()
    odometry, _ = run(OdometryMapper)
    bare, info = run(HectorMapper, use_odometry=True, weak_axis_fusion=False)
    assert info["degenerate_scans"] == 0
    fused, info = run(HectorMapper, use_odometry=True, weak_axis_fusion=True)
    assert info["degenerate_scans"] > 0
    assert info["odometry_noise"]["samples"] >= 10, "the odometry's noise is learned, not left at its prior"
    assert fused < 0.25 * odometry and fused < 0.1 * bare, (fused, odometry, bare)
    _, info = run(HectorMapper, use_odometry=False, weak_axis_fusion=True)
    assert info["degenerate_scans"] == 0 and "odometry_noise" not in info, "no odometry: nothing to fuse"


def test_hector_keeps_perfect_wheels_and_its_matches_past_noisy_ones() -> None:
    """``match_evidence``. On the ideal mrl-arena a match on the odometry's own recent map gains over the
    odometric pose no more than fitting noise does, so at the evidence's first judgement hector takes the
    witness's path and map (the warm-up's matches leave nothing: ATE under 1 mm where every scan matched leaves
    3.6 mm) and every later map update is on the odometry, unmatched. With the catalogue's default wheel noise the
    matches keep proving better, none is replaced, and the run is the one without the witness, bit for bit
    (ATE 0.0041 m against dead reckoning's 0.028)."""
    from smokenav.algorithms.evidence import EvidenceRule
    from smokenav.algorithms.hector import HectorParams
    from smokenav.algorithms.runner import Stage, run_mapper
    from smokenav.datasets.sim.simulate import simulate_trial, to_log
    from smokenav.metrics.trajectory import ate

    def run(log, **kw):
        return run_mapper(log, Stage("hector", HectorMapper, HectorParams(use_odometry=True, **kw)), seed=0).output

    warmup = EvidenceRule(HectorParams().match_evidence).warmup
    for effects in ([], ["odom-random"]):
        sim = simulate_trial("mrl-arena", "1", effects, seed=0)
        log = to_log(sim)
        out = run(log)
        info = out.info
        bare = run(log, match_evidence=0.0)
        assert "match_evidence" not in bare.info
        if not effects:
            judged = info["evidence_updates"]
            assert info["witness_adopted"] and info["odometric_updates"] == judged - (warmup - 1) > 5, info
            assert ate(out.trajectory, sim.truth).translation_m.rmse < 1e-3
            assert ate(bare.trajectory, sim.truth).translation_m.rmse > 2e-3, "the test must fail without the witness"
        else:
            assert info["odometric_updates"] == 0 and info["match_evidence"] > HectorParams().match_evidence, info
            assert not info["witness_adopted"]
            np.testing.assert_array_equal(out.trajectory.poses, bare.trajectory.poses)
            odo = run_mapper(log, Stage("odometry", OdometryMapper, OdometryMapper.Params()), seed=0).output
            assert (ate(out.trajectory, sim.truth).translation_m.rmse
                    < 0.5 * ate(odo.trajectory, sim.truth).translation_m.rmse)


def _fusing_hector(**kw):
    from smokenav.algorithms.api import SensorSetup
    from smokenav.algorithms.degeneracy import TURN_GATE_CHI2
    from smokenav.algorithms.hector import HectorParams
    from smokenav.core.scan import ScanGeometry

    # no map here: every point of the synthetic scans counts (mapped_information off); the turn gate alone
    params = HectorParams(use_odometry=True, **{"turn_gate": TURN_GATE_CHI2, "mapped_information": False,
                                                "heading_fusion": False, **kw})
    return HectorMapper(params, SensorSetup(ScanGeometry(16, 0.0, 0.1, 0.1, 30.0)))


_WALL = np.column_stack([np.linspace(-0.5, 0.5, 16), np.full(16, 2.0)])  # one wall: the scan is weak along x
_CORNER = np.vstack([np.column_stack([np.full(64, 2.0), np.linspace(-0.5, 0.5, 64)]),  # two walls seen well: not weak
                     np.column_stack([np.linspace(-0.5, 0.5, 64), np.full(64, 2.0)])])


def test_a_degenerate_scans_match_that_turns_beyond_the_odometry_is_refused_until_the_odometry_could_have() -> None:
    """``turn_gate`` (off by default). On a scan of one wall (weak along it) the match's heading must be within
    the chi^2 gate of the odometry's heading variance since the last match taken, plus a converged match's; a
    match spun 0.3 rad off a 5 cm step is refused whole and the pose is the odometric one, a 4 mrad one is taken.
    A refused turn widens the gate by one step's variance each scan, so a real turn the odometry missed is taken
    once the odometry could have missed it; a scan that is not degenerate is not gated and closes the sum."""
    from smokenav.algorithms.degeneracy import MATCH_VAR_R, PRIOR_VAR_R, TURN_GATE_CHI2
    from smokenav.algorithms.loopgate import motion_units
    from smokenav.core.geometry import Pose2D

    predicted = Pose2D(0.05, 0.0, 0.0)  # the odometry's 5 cm step from the last pose (the origin)
    m = _fusing_hector()
    out = m._fuse(predicted, Pose2D(0.05, 0.01, 0.3), _WALL)
    assert (out.x, out.y, out.theta) == (predicted.x, predicted.y, predicted.theta) and m.refused_turns == 1
    small = _fusing_hector()
    out = small._fuse(predicted, Pose2D(0.05, 0.01, 0.004), _WALL)
    assert out.theta == 0.004 and abs(out.y - 0.01) < 1e-4 and small.refused_turns == 0, "the match across the wall"
    off = _fusing_hector(turn_gate=0.0)
    assert off._fuse(predicted, Pose2D(0.05, 0.01, 0.3), _WALL).theta == 0.3 and off.refused_turns == 0

    turn = 0.1
    step = PRIOR_VAR_R * motion_units(predicted.as_array())
    needed = next(k for k in range(1, 1000) if turn * turn <= TURN_GATE_CHI2 * (k * step + MATCH_VAR_R))
    assert needed > 3
    m = _fusing_hector()
    thetas = [m._fuse(predicted, Pose2D(0.05, 0.0, turn), _WALL).theta for _ in range(needed)]
    assert thetas == [0.0] * (needed - 1) + [turn] and m.refused_turns == needed - 1
    m = _fusing_hector()
    for _ in range(needed - 1):
        m._fuse(predicted, Pose2D(0.05, 0.0, turn), _WALL)
    assert m._fuse(predicted, Pose2D(0.05, 0.0, 0.3), _CORNER).theta == 0.3 and m.degenerate_scans == needed - 1, \
        "a precise match is not gated"
    assert m._fuse(predicted, Pose2D(0.05, 0.0, turn), _WALL).theta == 0.0, "and it closed the sum"


def test_a_scans_heading_is_fused_with_the_odometrys_as_a_kalman_filter_has_it() -> None:
    """``heading_fusion``. One short wall's 16 points fix the heading poorly (its variance R from the scan's
    surfaces), the odometry's 5 cm step adds Q to the last heading's variance. The first scan's match weighs
    Q / (Q + R); over a run of such scans the variance settles where the Riccati recursion does,
    P⁻ = (Q + √(Q² + 4QR)) / 2, and the match then weighs P⁻ / (P⁻ + R), several times a fixed gain's. A scan
    that fixes the heading better than the prediction is taken whole, and its variance is then its own."""
    from smokenav.algorithms.degeneracy import PRIOR_VAR_R, degeneracy, heading_variance
    from smokenav.algorithms.loopgate import motion_units
    from smokenav.core.geometry import Pose2D

    predicted = Pose2D(0.05, 0.0, 0.0)
    from smokenav.algorithms.hector import HectorParams

    assert HectorParams().heading_fusion, "on by default"
    m = _fusing_hector(turn_gate=0.0, heading_fusion=True)
    r = heading_variance(degeneracy(_WALL, heading=True), m.p.map_resolution)
    q = PRIOR_VAR_R * motion_units(predicted.as_array())
    weights = [m._fuse(predicted, Pose2D(0.05, 0.0, 0.1), _WALL).theta / 0.1 for _ in range(60)]
    assert weights[0] == pytest.approx(q / (q + r), rel=1e-9)
    p = 0.5 * (q + math.sqrt(q * q + 4.0 * q * r))
    assert weights[-1] == pytest.approx(p / (p + r), rel=1e-6)
    assert weights[-1] > 3.0 * weights[0] and all(b >= a for a, b in zip(weights, weights[1:], strict=False))
    assert m.fused_headings == 60
    assert m._fuse(predicted, Pose2D(0.05, 0.0, 0.3), _CORNER).theta == 0.3, "a precise match's heading, whole"
    assert m._heading_var == pytest.approx(heading_variance(degeneracy(_CORNER, heading=True), m.p.map_resolution))
    assert m.fused_headings == 60
    off = _fusing_hector(turn_gate=0.0)
    assert off._fuse(predicted, Pose2D(0.05, 0.0, 0.1), _WALL).theta == 0.1


def test_in_an_open_hall_a_match_on_a_few_points_of_one_wall_does_not_spin_hector() -> None:
    """gen-hall-4 (a hall wider than the URG-04LX's 5.6 m, the tour, the catalogue's wheel noise). As
    hector_mapping matches (plain Gauss-Newton, every point counted), a wall just come into range pulls the match
    along the wall the robot follows, and a few points of one wall spin it onto another: hector ends worse than
    dead reckoning (2.67 m against 0.51 m). At the defaults the weak axis's information counts only points on
    surfaces the map holds (``mapped_information``) and each step must go downhill (``line_search`` auto), and the
    matches correct the wheels (0.042 m); ``turn_gate`` on the plain form refuses the spins instead (the heading
    filter, ``heading_fusion``, alone on the plain form leaves 1.86 m: it does not stop the slide)."""
    from smokenav.algorithms.degeneracy import TURN_GATE_CHI2
    from smokenav.algorithms.hector import HectorParams

    err, _ = trial_runner("gen-hall-4", "tour", ["odom-random"])
    odometry, _ = err(OdometryMapper, OdometryMapper.Params())
    plain = dict(use_odometry=True, mapped_information=False, line_search="off", heading_fusion=False)
    bare, info0 = err(HectorMapper, HectorParams(**plain))
    assert "refused_turns" not in info0, "off by default"
    assert bare > odometry, "matched as hector_mapping does, hector must end worse than the odometry here, or the " \
        "test shows nothing"
    default, _ = err(HectorMapper, HectorParams(use_odometry=True))
    assert default < 0.25 * odometry, (default, odometry, bare)
    gated, info = err(HectorMapper, HectorParams(**plain, turn_gate=TURN_GATE_CHI2))
    assert info["refused_turns"] > 0
    assert gated < 0.25 * odometry, (gated, odometry, bare)


def test_in_a_featureless_corridor_perfect_wheels_are_trusted_and_a_slide_along_it_is_no_evidence() -> None:
    """gen-corridor-2, route ``tour``, URG-04LX, ideal odometry. The witness's climb on the odometry's own recent
    map slides back along the corridor (0.2-1.3 m) to lay beam ends on the older scans' sub-cell hit means, and
    that gain alone kept the evidence near 1, so hector matched and drifted (0.0485 m, 15 of 62 updates on the
    odometry). Judged at the pose the weak-axis fusion makes of it, its lead along the scan's weak axis cut to
    its share, the slide is no evidence: hector takes the perfect wheels."""
    from smokenav.algorithms.hector import HectorParams

    err, _ = trial_runner("gen-corridor-2", "tour", [], laser="urg-240")
    ate_m, info = err(HectorMapper, HectorParams(use_odometry=True))
    assert info["witness_adopted"] and info["odometric_updates"] > 0.8 * info["evidence_updates"], info
    assert ate_m < 1e-3, ate_m
