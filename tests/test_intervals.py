"""The shared intervals: Wilson for rates, the normal approximation for means."""

import math

import numpy as np

from videoworld.stats import mean_interval, wilson


def test_wilson_brackets_the_rate_and_stays_in_range():
    for k, n in ((0, 10), (3, 10), (10, 10), (50, 100)):
        lo, hi = wilson(k, n)
        assert 0.0 <= lo <= k / n <= hi <= 1.0
    lo, hi = wilson(0, 30)
    assert lo == 0.0 and abs(hi - 0.1135) < 1e-3  # the "0% [0, 11]" of a 30-episode row
    assert all(math.isnan(x) for x in wilson(0, 0))


def test_mean_interval_is_the_normal_approximation():
    v = [0, 1, 2, 5, 3, 0, 0, 4]
    lo, hi = mean_interval(v)
    h = 1.96 * np.std(v, ddof=1) / math.sqrt(len(v))
    assert math.isclose(lo, np.mean(v) - h) and math.isclose(hi, np.mean(v) + h)
    assert mean_interval([2.0]) == (2.0, 2.0) and mean_interval([3, 3, 3]) == (3.0, 3.0)
    assert all(math.isnan(x) for x in mean_interval([]))
