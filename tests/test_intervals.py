"""The t-interval over seeds and the results tables' cell, by hand."""
import math

import pytest

from framework.intervals import interval_cell, t_band, t_interval


def test_the_t_interval_by_hand():
    # 1, 2, 3: mean 2, sample std 1; t_{0.975, 2} = 4.303, so the half-width is 4.303 / sqrt(3) = 2.484
    mean, half, n = t_interval([1.0, 2.0, 3.0])
    assert (mean, n) == (2.0, 3) and half == pytest.approx(4.302653 / math.sqrt(3), rel=1e-6)
    # five seeds: t_{0.975, 4} = 2.776; 0, 0, 0, 0, 5 have mean 1 and sample std sqrt(5) = sqrt(n): half-width t
    assert t_interval([0, 0, 0, 0, 5])[1] == pytest.approx(2.776445, rel=1e-6)
    assert t_band([1.0, 2.0, 3.0]) == pytest.approx((2 - 2.484138, 2 + 2.484138), rel=1e-6)


def test_missing_values_are_left_out_and_a_lone_value_has_no_interval():
    assert t_interval([1.0, float("nan"), 3.0])[2] == 2
    mean, half, n = t_interval([4.0])
    assert (mean, n) == (4.0, 1) and math.isnan(half)
    assert t_interval([])[2] == 0


def test_the_cell_names_its_interval_its_n_and_too_few_seeds():
    assert interval_cell([1.0, 2.0, 3.0]) == "2.0 +- 2.5 (95% t, n=3: 1.0, 2.0, 3.0)"
    assert interval_cell([1.0, 2.0, 3.0], seeds=False) == "2.0 +- 2.5 (95% t, n=3)"
    # two seeds: t_{0.975, 1} = 12.71, sample std 0.707: 1.5 +- 6.4, and the cell says it has under 3
    assert interval_cell([1.0, 2.0]) == "1.5 +- 6.4 (95% t, n=2, under 3 seeds: 1.0, 2.0)"
    assert interval_cell([4.0]) == "4.0 (n=1, under 3 seeds, no interval)"
    assert interval_cell([float("nan")]) == "-"
    assert interval_cell([1.0, 2.0, 3.0], 2, seeds=False, kind="std") == "2.00 +- 1.00 (std, n=3)"
    with pytest.raises(ValueError, match="kind must be one of ci, std"):
        interval_cell([1.0], kind="se")
