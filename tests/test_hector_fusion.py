"""hector with odometry: along a featureless corridor, the odometry's position (weak-axis fusion); with
perfect wheels, the odometry itself (match_evidence)."""

from __future__ import annotations

import numpy as np
from corridor import corridor_runner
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
