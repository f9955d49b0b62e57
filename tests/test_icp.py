"""The diagnosis's compiled ICP against a k-d tree reference of the same algorithm, and the memo of the
recorded scans' rotations."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from smokenav.diagnose.icp import icp
from smokenav.diagnose.timing import ICP_ITERATIONS, scan_rotations


def _reference(a: np.ndarray, b: np.ndarray, match_m: float, iterations: int) -> tuple[float, float, float] | None:
    """Point-to-point ICP (Besl & McKay 1992) with scipy's k-d tree and numpy's SVD: the diagnosis's ICP
    before it was compiled."""
    if a.shape[0] < 10 or b.shape[0] < 10:
        return None
    tree = cKDTree(a)
    R, t = np.eye(2), np.zeros(2)
    for _ in range(iterations):
        q = b @ R.T + t
        d, j = tree.query(q, distance_upper_bound=match_m)
        m = np.isfinite(d)
        if m.sum() < 10:
            return None
        p, r = q[m], a[j[m]]
        pc, rc = p.mean(0), r.mean(0)
        U, _, Vt = np.linalg.svd((p - pc).T @ (r - rc))
        dR = Vt.T @ U.T
        if np.linalg.det(dR) < 0:
            Vt[1] *= -1
            dR = Vt.T @ U.T
        R, t = dR @ R, dR @ t + (rc - dR @ pc)
        if abs(math.atan2(dR[1, 0], dR[0, 0])) < 1e-6 and float(np.hypot(*(rc - dR @ pc))) < 1e-6:
            break
    return float(t[0]), float(t[1]), math.atan2(R[1, 0], R[0, 0])


def _scan_pair(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    n = int(rng.integers(5, 700))
    ang = np.sort(rng.uniform(-2.0, 2.0, n))
    r = rng.uniform(0.5, 8.0, n) if rng.random() < 0.3 else 3.0 + np.sin(3.0 * ang) + rng.normal(0.0, 0.01, n)
    a = np.column_stack((r * np.cos(ang), r * np.sin(ang)))
    th = rng.normal(0.0, 0.05)
    c, s = math.cos(th), math.sin(th)
    b = (a - rng.normal(0.0, 0.05, 2)) @ np.array([[c, s], [-s, c]]).T + rng.normal(0.0, 0.005, a.shape)
    return a, b[rng.random(n) < 0.9]


def test_the_compiled_icp_matches_the_kd_tree_reference() -> None:
    """Same neighbours (the grid holds every point within the gate), same fit: equal to rounding on 200 random
    pairs, the few with too little overlap refused by both. A grid that missed the cells beside a query's, or a
    gate test off by one cell, pairs other points and moves the pose by millimetres or more."""
    rng = np.random.default_rng(7)
    refused = 0
    for _ in range(200):
        a, b = _scan_pair(rng)
        for gate in (0.2, 0.3):
            want, got = _reference(a, b, gate, ICP_ITERATIONS), icp(a, b, gate, ICP_ITERATIONS)
            assert (want is None) == (got is None), (want, got)
            if want is None:
                refused += 1
                continue
            assert np.allclose(got, want, rtol=0.0, atol=1e-9), (got, want)
    assert refused < 40, "most pairs overlap: the comparison is not of refusals"


def test_scan_rotations_are_remembered_by_content_not_by_identity() -> None:
    """A second call on equal scans returns the same rotations (a copy: changing it changes nothing kept);
    other scans of the same shape get their own."""
    rng = np.random.default_rng(3)
    ang = np.linspace(-2.0, 2.0, 181)
    ranges = (3.0 + np.sin(3.0 * ang)[None, :] + rng.normal(0.0, 0.01, (6, 181))).astype(np.float32)
    first = scan_rotations(ranges, ang, 10.0)
    first[:] = 99.0
    again = scan_rotations(ranges.copy(), ang.copy(), 10.0)
    assert np.all(np.abs(again) < 0.1)
    other = scan_rotations(np.roll(ranges, 7, axis=1), ang, 10.0)
    assert not np.array_equal(other, again)
