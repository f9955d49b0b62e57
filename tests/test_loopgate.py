"""The loop gate: a closure is tested against the scan chain and the odometry, whose noise it learns."""

from __future__ import annotations

import math

import numpy as np
from smokenav.algorithms.loopgate import LoopGate, compound


def _walk(n: int, rng: np.random.Generator, odo_sd: tuple[float, float]) -> tuple[LoopGate, np.ndarray]:
    """A robot driving a 0.2 m-step square-ish loop: true increments, scan matches with 1 cm / 0.01 rad noise
    and loose covariances (the matcher's own: 3 cm, 0.02 rad), odometry with the given noise per step."""
    gate = LoopGate(16.27)  # chi^2(3) at 0.999
    true = []
    for i in range(n):
        turn = 0.15 if i % 25 == 24 else 0.0
        true.append(np.array([0.2, 0.0, turn]))
    scan_cov = np.diag([0.03**2, 0.03**2, 0.02**2])
    for z in true:
        zs = z + rng.normal(0.0, [0.01, 0.01, 0.01])
        zo = z + rng.normal(0.0, [odo_sd[0], odo_sd[0], odo_sd[1]])
        gate.add(zs, scan_cov, zo)
    pose, _ = compound(true, [np.zeros((3, 3))] * n)
    return gate, pose


def test_a_closure_one_room_off_is_refused_when_the_odometry_is_good() -> None:
    """The scan chain alone (its loose covariance over 200 steps) would let a 2.5 m jump through; the
    odometry, whose small noise the gate learns from the same edges, does not."""
    rng = np.random.default_rng(0)
    gate, truth = _walk(200, rng, (0.002, 0.001))
    cov = np.diag([0.02**2, 0.02**2, 0.01**2])
    _, chain_cov = compound(gate.z[1:], gate.cov[1:])
    false = truth + np.array([2.5, 0.0, 0.0])
    d = false - compound(gate.z[1:], gate.cov[1:])[0]
    assert float(d @ np.linalg.pinv(chain_cov + cov) @ d) < 16.27, "the scan chain alone would accept it"
    assert gate.test(0, 200, truth, cov)
    assert not gate.test(0, 200, false, cov)
    noise = gate.noise()
    # learned per 0.2 m step: the scan match's 0.01 rad and the odometry's 0.001 together, nothing more
    assert noise is not None and 0.008 < math.sqrt(noise.var_r * 0.2) < 0.015


def test_a_true_closure_after_poor_odometry_is_accepted() -> None:
    """Odometry that slips (5 cm, 0.03 rad per 0.2 m step) witnesses little: the learned noise says so, and a
    true closure passes however far the odometry alone has drifted."""
    rng = np.random.default_rng(1)
    gate, truth = _walk(200, rng, (0.05, 0.03))
    cov = np.diag([0.02**2, 0.02**2, 0.01**2])
    odo_end, _ = compound([o for o in gate.odo[1:]], [np.zeros((3, 3))] * 200)
    assert np.hypot(*(odo_end - truth)[:2]) > 1.0, "the odometry alone is far off"
    assert gate.test(0, 200, truth, cov)
    assert gate.refused == 0


def test_systematic_odometry_error_is_learned_not_held_against_a_true_closure() -> None:
    """Wheels 3 % long and a heading drift: the residual's median per unit of motion is taken out of the
    odometry's prediction, so the true closure passes and one 1.5 m off does not."""
    rng = np.random.default_rng(2)
    gate = LoopGate(16.27)
    true = [np.array([0.2, 0.0, 0.15 if i % 25 == 24 else 0.0]) for i in range(200)]
    for z in true:
        gate.add(z + rng.normal(0.0, 0.005, 3), np.diag([0.03**2, 0.03**2, 0.02**2]),
                 np.array([z[0] * 1.03, z[1], z[2] + 0.004]) + rng.normal(0.0, [0.001, 0.001, 0.0005]))
    truth, _ = compound(true, [np.zeros((3, 3))] * 200)
    cov = np.diag([0.02**2, 0.02**2, 0.01**2])
    assert gate.test(0, 200, truth, cov)
    assert not gate.test(0, 200, truth + np.array([0.0, 1.5, 0.0]), cov)


def test_compounding_matches_a_monte_carlo_of_the_chain() -> None:
    rng = np.random.default_rng(3)
    incs = [np.array([0.3, 0.05, 0.05])] * 30
    covs = [np.diag([0.01**2, 0.02**2, 0.01**2])] * 30
    mean, cov = compound(incs, covs)
    draws = []
    for _ in range(4000):
        noisy = [z + rng.multivariate_normal(np.zeros(3), q) for z, q in zip(incs, covs, strict=True)]
        draws.append(compound(noisy, [np.zeros((3, 3))] * 30)[0])
    d = np.array(draws)
    assert np.allclose(d.mean(axis=0), mean, atol=0.02)
    assert np.allclose(np.cov(d.T), cov, rtol=0.15, atol=1e-4)


def test_too_few_odometry_samples_leave_the_scan_chain_as_the_only_witness() -> None:
    gate, _ = _walk(5, np.random.default_rng(4), (0.002, 0.001))
    assert gate.noise() is None
    rel, cov = gate.witnesses(0, 5)
    want, want_cov = compound(gate.z[1:], gate.cov[1:])
    assert np.allclose(rel, want) and np.allclose(cov, want_cov)


def test_corridor_drift_of_the_matches_is_not_learned_as_odometry_error() -> None:
    """Perfect odometry, and a corridor for 70 % of the way where the match's response is flat along x (its
    variance 1 m² there) and slips 2 cm back each step. Each residual component counts by the match's precision
    in it, so neither the bias nor the noise takes in the slip; unweighted, both would."""
    rng = np.random.default_rng(3)
    gate = LoopGate(16.27)
    for i in range(200):
        z = np.array([0.2, 0.0, 0.0])
        corridor = i % 10 < 7
        zs = z + np.array([-0.02 if corridor else 0.0, 0.0, 0.0]) + rng.normal(0.0, [0.002, 0.002, 0.001])
        cov = np.diag([1.0 if corridor else 0.01**2, 0.01**2, 0.005**2])
        gate.add(zs, cov, z)
    noise = gate.noise()
    assert noise is not None
    assert abs(noise.bias[0]) < 0.01, noise.bias  # per metre; the slip alone is 0.1
    assert math.sqrt(noise.var_x) < 0.02 and math.sqrt(noise.var_y) < 0.02, noise

    plain = np.median([(o - z)[0] / 0.2 for z, o in zip(gate.z[1:], gate.odo[1:], strict=True)])
    assert plain > 0.05, "without the weights the slip would read as wheels 10 % short"


def _corridor_walk(resolved_every: int) -> LoopGate:
    """200 steps of 0.2 m down a corridor: the odometry's along-track noise 2 cm a step (slipping wheels), its
    lateral noise 1 mm; the match resolves the lateral position on every step (2 mm) and the along-track one only
    on every ``resolved_every``-th (an end wall in range; 0: never), its variance 1 m² elsewhere."""
    rng = np.random.default_rng(5)
    gate = LoopGate(16.27)
    for i in range(200):
        z = np.array([0.2, 0.0, 0.0])
        along = resolved_every > 0 and i % resolved_every == 0
        zs = z + rng.normal(0.0, [0.002, 0.002, 0.001])
        gate.add(zs, np.diag([0.002**2 if along else 1.0, 0.002**2, 0.001**2]),
                 z + rng.normal(0.0, [0.02, 0.001, 0.0005]))
    return gate


def test_along_track_and_lateral_odometry_noise_are_learned_apart() -> None:
    """Along a corridor the match resolves the lateral position always and the along-track one seldom: each axis
    learns from the matches that resolve it, so the along-track noise is not the lateral one's (pooled, the many
    lateral residuals would set both, and the fusion would trust slipping wheels along the corridor)."""
    noise = _corridor_walk(6).noise()
    assert noise is not None
    assert 0.014 < math.sqrt(noise.var_x * 0.2) < 0.028, noise  # 2 cm a step
    assert math.sqrt(noise.var_y * 0.2) < 0.004, noise  # 1 mm a step, with the match's 2 mm
    along = noise.along(np.array([1.0, 0.0]))
    assert along == noise.var_x and noise.along(np.array([0.0, 1.0])) == noise.var_y
    assert math.isclose(noise.along(np.array([math.sqrt(0.5), math.sqrt(0.5)])), 0.5 * (noise.var_x + noise.var_y))


def test_an_axis_no_match_resolves_is_taken_as_noisy_as_the_other() -> None:
    noise = _corridor_walk(0).noise()
    assert noise is not None and noise.var_x == noise.var_y
