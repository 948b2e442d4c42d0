from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from lpmtool.experiments.stats import MeanCI, mean_ci, ratio


def test_mean_ci_matches_the_t_interval():
    x = [4.1, 4.5, 4.3, 4.8, 4.2, 4.4]
    r = mean_ci(x)
    lo, hi = stats.t.interval(0.95, len(x) - 1, loc=np.mean(x), scale=stats.sem(x))
    assert r.n == 6
    assert r.mean == pytest.approx(np.mean(x))
    assert r.low == pytest.approx(lo) and r.high == pytest.approx(hi)


def test_mean_ci_small_samples_are_undefined_not_zero():
    assert math.isnan(mean_ci([]).mean)
    one = mean_ci([2.0])
    assert one.mean == 2.0 and math.isnan(one.half_width)
    assert one.format() == "2.00 ± n/a"


def test_mean_ci_ignores_nan_and_constant_samples_have_zero_width():
    r = mean_ci([1.0, float("nan"), 1.0, 1.0])
    assert (r.mean, r.half_width, r.n) == (1.0, 0.0, 3)


def test_format_and_scaling_use_the_papers_notation():
    assert MeanCI(0.214, 0.012, 5).scaled(1000).format(0) == "214 ± 12"
    assert MeanCI(4.4, 0.05, 5).format() == "4.40 ± 0.05"


def test_ratio_guards_division():
    assert ratio(5.03, 1.20) == pytest.approx(4.19, abs=0.01)
    assert math.isnan(ratio(1.0, 0.0))
