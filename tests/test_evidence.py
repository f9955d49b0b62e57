"""The witness's rule (:mod:`smokenav.algorithms.evidence`) and the tile tables it keeps its maps in."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from smokenav.algorithms.evidence import EvidenceRule, MatchEvidence, RecentMaps
from smokenav.algorithms.kernels.sharedgrid import TILE
from smokenav.algorithms.poses import KeyedTracker
from smokenav.algorithms.tilemaps import grow_tables
from smokenav.core.geometry import Pose2D


def test_the_odometry_is_trusted_only_from_the_warm_up_and_while_both_averages_are_under_the_threshold() -> None:
    ev = MatchEvidence(EvidenceRule(1.0, memory=4, warmup=3))
    assert [ev.judge(0.5), ev.judge(0.5)] == [False, False], "not before the warm-up"
    assert ev.judge(0.5) and ev.updates == 3 and ev.trusted_updates == 1
    assert not ev.judge(40.0), "one large z lifts the recent average over 1 (capped at 10: (3 * 0.5 + 10) / 4)"
    assert ev.value == pytest.approx((0.5 * 3 + 10.0) / 4)
    # back to small z: trusted again exactly where both the recent average and the whole run's mean are under 1
    for _ in range(30):
        before = (ev.value, ev.total, ev.updates)
        if ev.judge(0.1):
            break
    else:
        raise AssertionError("never trusted again")
    assert ev.value < 1.0 and ev.total < ev.updates
    assert before[0] >= 1.0 or before[1] >= before[2], before
    assert ev.trusted_updates == 2


def test_a_stretch_that_sees_too_little_does_not_trust_wheels_seen_to_err() -> None:
    """The whole run's mean: 20 updates at z 3, then zeros: the recent average is under 1 after 11 of them,
    yet the odometry is not trusted until the whole run's mean falls under 1, at the 61st update."""
    ev = MatchEvidence(EvidenceRule(1.0))
    trusted = [ev.judge(3.0) for _ in range(20)] + [ev.judge(0.0) for _ in range(45)]
    assert ev.value < 1.0
    assert trusted.index(True) == 60, trusted.index(True)


def test_a_zero_threshold_never_trusts() -> None:
    ev = MatchEvidence(EvidenceRule(0.0))
    assert not any(ev.judge(0.0) for _ in range(50))


@pytest.mark.parametrize("bad", [dict(threshold=-1.0), dict(memory=0), dict(warmup=0), dict(cap=0.0),
                                 dict(window=0)])
def test_a_rule_out_of_range_is_refused(bad) -> None:
    with pytest.raises(ValueError, match="evidence rule"):
        EvidenceRule(**{"threshold": 1.0, **bad})


@given(st.integers(1, 12), st.integers(1, 200))
def test_the_older_recent_map_always_holds_between_window_and_twice_window_updates(window, updates) -> None:
    """Updates 0 .. n-1 are added to both maps after :meth:`RecentMaps.due` resets one; before update n the
    older map holds n - since[older] scans: all of them while n <= window, else window + 1 to 2 * window."""
    rm = RecentMaps(window)
    for u in range(updates):
        rm.due(u) if u > 0 else None
    held = updates - rm.since[rm.older]
    assert (held == updates) if updates <= window else (window < held <= 2 * window), (rm.since, held)


def test_adopting_replaces_every_key_and_the_pose_but_refuses_a_path_of_another_length() -> None:
    t = KeyedTracker(True)
    for k in range(3):
        t.key(k, Pose2D(0.1 * k, 0.0, 0.0))
    with pytest.raises(ValueError, match="one pose per key"):
        t.adopt(np.zeros((2, 3)), Pose2D())
    t.adopt(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.5]]), Pose2D(2.0, 0.0, 0.5))
    assert t.pose == Pose2D(2.0, 0.0, 0.5)
    np.testing.assert_array_equal(t.trajectory().poses[:, 0], [0.0, 1.0, 2.0])


@given(st.floats(-50, 50), st.floats(-50, 50), st.floats(0, 30), st.floats(0, 30))
def test_grown_tables_hold_the_box_and_keep_every_tile_where_it_was(x, y, w, h) -> None:
    res = 0.05
    side = TILE * res
    tables = np.arange(2 * 3 * 4, dtype=np.int32).reshape(2, 3, 4)
    box = (x, y, x + w, y + h)
    grown = grow_tables(tables, (0.0, 0.0), res, box)
    if grown is None:
        assert x >= side and y >= side and x + w <= 4 * side - side and y + h <= 3 * side - side
        return
    new, (ox, oy) = grown
    assert ox <= x - side and oy <= y - side
    assert ox + new.shape[2] * side >= x + w + side and oy + new.shape[1] * side >= y + h + side
    dx, dy = int(round(-ox / side)), int(round(-oy / side))
    np.testing.assert_array_equal(new[:, dy:dy + 3, dx:dx + 4], tables)
    assert (new == -1).sum() == new.size - tables.size
