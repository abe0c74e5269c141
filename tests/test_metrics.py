"""Suite statistics: bootstrap intervals and rates against values known without the code."""

import numpy as np
import pytest

from turnpoint_jax.metrics import bootstrap_interval, suite_statistics


def test_interval_of_a_constant_is_the_constant():
    assert bootstrap_interval([2.5] * 7) == pytest.approx((2.5, 2.5))


def test_interval_of_the_mean_covers_the_sample_mean_and_shrinks_with_n():
    rng = np.random.default_rng(1)
    small = rng.normal(10.0, 2.0, 20)
    large = rng.normal(10.0, 2.0, 2000)
    lo_s, hi_s = bootstrap_interval(small)
    lo_l, hi_l = bootstrap_interval(large)
    assert lo_s < small.mean() < hi_s and lo_l < large.mean() < hi_l
    # The standard error is sigma / sqrt(n): the 95% interval is about 3.9 sigma / sqrt(n) wide.
    assert hi_l - lo_l == pytest.approx(3.92 * 2.0 / np.sqrt(2000), rel=0.15)
    assert hi_s - lo_s > 5 * (hi_l - lo_l)


def test_interval_is_deterministic_and_none_for_no_values():
    x = [1.0, 4.0, 2.0, 8.0]
    assert bootstrap_interval(x) == bootstrap_interval(x)
    assert bootstrap_interval([]) is None


def row(reached, collided=False, time=None, ratio=None):
    return {
        "reached": reached,
        "collided": collided,
        "timed_out": not reached and not collided,
        "time_to_goal_s": time,
        "path_ratio": ratio,
        "path_length_m": 5.0,
    }


def test_rates_and_reached_only_statistics():
    rows = [row(True, time=10.0, ratio=1.1), row(True, time=20.0, ratio=1.3), row(False, True), row(False)]
    st = suite_statistics(rows)
    assert st["n"] == 4
    assert st["success"]["rate"] == 0.5 and st["collision"]["rate"] == 0.25 and st["timeout"]["rate"] == 0.25
    lo, hi = st["success"]["ci95"]
    assert 0.0 <= lo <= 0.5 <= hi <= 1.0
    # Times and ratios over the two reached worlds only.
    assert st["time_to_goal_s"]["n"] == 2 and st["time_to_goal_s"]["mean"] == 15.0
    assert st["path_ratio"]["median"] == pytest.approx(1.2)
    assert st["path_length_m"]["n"] == 4
