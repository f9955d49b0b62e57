"""Paired seed comparisons in the report: the verdict follows the paired differences, not the means."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from smokenav.reports.paired import paired
from smokenav.reports.report import _paired_chains


def test_a_consistent_small_gain_is_found_under_seed_spread_larger_than_it() -> None:
    rng = np.random.default_rng(3)
    a = rng.normal(10.0, 2.0, 12)  # seed-to-seed spread 2
    b = a - 0.3 + rng.normal(0.0, 0.05, 12)  # every seed 0.3 better
    c = paired(a, b)
    assert c.verdict == "better" and c.hi < 0 < 2.0 and c.wins == 12 and c.p_value < 0.01
    assert paired(b, a).verdict == "worse"


def test_unpaired_noise_is_no_difference_whatever_the_means() -> None:
    rng = np.random.default_rng(4)
    a, b = rng.normal(10.0, 2.0, 10), rng.normal(10.0, 2.0, 10)
    c = paired(a, b)
    assert c.mean_a != c.mean_b and c.lo < 0 < c.hi and c.verdict == "no difference"


def test_identical_runs_and_bad_input() -> None:
    a = np.array([1.0, 2.0, 3.0])
    c = paired(a, a.copy())
    assert (c.diff, c.lo, c.hi, c.wins, c.losses, c.verdict) == (0.0, 0.0, 0.0, 0, 0, "no difference")
    assert paired(a[:1], a[:1]).verdict == "too few seeds"
    nan = paired(np.array([1.0, np.nan, 3.0, 4.0]), np.array([0.5, 1.0, np.inf, 3.5]))
    assert nan.n == 2 and nan.diff == -0.5
    with pytest.raises(ValueError, match="equal 1-D shapes"):
        paired(a, a[:2])


@settings(deadline=None)
@given(st.lists(st.floats(-1e3, 1e3), min_size=2, max_size=15), st.floats(-100, 100), st.integers(0, 2**31))
def test_interval_brackets_the_mean_difference_and_moves_with_a_shift(values: list[float], shift: float,
                                                                      seed: int) -> None:
    a = np.array(values)
    b = a[::-1] + shift
    c = paired(a, b, seed=seed)
    d = b - a
    assert c.lo - 1e-9 <= c.diff <= c.hi + 1e-9 and c.lo >= d.min() - 1e-9 and c.hi <= d.max() + 1e-9
    moved = paired(a, b + 1.0, seed=seed)
    assert moved.lo == pytest.approx(c.lo + 1.0, abs=1e-6) and moved.hi == pytest.approx(c.hi + 1.0, abs=1e-6)
    assert paired(a, b, seed=seed) == c, "seeded: the same interval every time"


def test_the_report_pairs_chains_by_seed_not_by_row_order() -> None:
    rows = []
    for seed in range(6):
        base = 5.0 + seed  # seed spread far larger than the effect
        rows += [{"dataset": "d", "mapper_label": "gm", "filters": "-", "seed": seed, "knn_error_cells": base,
                  "ate_rmse_m": 1.0},
                 {"dataset": "d", "mapper_label": "gm", "filters": "f", "seed": 5 - seed,  # rows in reverse seed order
                  "knn_error_cells": 5.0 + (5 - seed) - 0.5, "ate_rmse_m": 1.0}]
    tab = _paired_chains(pd.DataFrame(rows))
    knn = tab[tab["value"] == "knn_error_cells"].iloc[0]
    assert (knn["A"], knn["B"], knn["seeds"], knn["B_is"]) == ("alone", "f", 6, "better")
    assert knn["B_minus_A"] == pytest.approx(-0.5) and knn["wins_losses"] == "6/0"
    assert tab[tab["value"] == "ate_rmse_m"].iloc[0]["B_is"] == "no difference"
