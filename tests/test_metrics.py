"""Suite statistics: bootstrap intervals and rates against values known without the code."""

import numpy as np
import pytest

from turnpoint_jax.metrics import bootstrap_interval, suite_statistics, wilson_interval

Z2 = 1.959963984540054**2  # the 97.5% point of the standard normal, squared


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
    # Wilson's interval for 2 of 4, by hand: centre 1/2, half-width z / (1 + z^2/4) sqrt(1/16 + z^2/64).
    half = np.sqrt(Z2) / (1 + Z2 / 4) * np.sqrt(1 / 16 + Z2 / 64)
    assert st["success"]["ci95"] == pytest.approx([0.5 - half, 0.5 + half], abs=1e-4)
    assert st["success"]["ci95"] == pytest.approx([0.1500, 0.8500], abs=1e-4)
    # Times and ratios over the two reached worlds only.
    assert st["time_to_goal_s"]["n"] == 2 and st["time_to_goal_s"]["mean"] == 15.0
    assert st["path_ratio"]["median"] == pytest.approx(1.2)
    assert st["path_length_m"]["n"] == 4


@pytest.mark.parametrize(
    ("k", "n", "expected"),
    [
        (50, 50, (50 / (50 + Z2), 1.0)),  # all reached: the lower bound is n / (n + z^2), not 1
        (4, 4, (4 / (4 + Z2), 1.0)),
        (0, 20, (0.0, Z2 / (20 + Z2))),
        (5, 10, (0.2366, 0.7634)),  # centre 1/2, half-width z / (1 + z^2/10) sqrt(1/40 + z^2/400)
    ],
)
def test_wilson_interval_against_hand_computed_values(k, n, expected):
    assert wilson_interval(k, n) == pytest.approx(expected, abs=1e-4)


def test_a_suite_that_reached_every_world_still_has_an_interval_below_one():
    st = suite_statistics([row(True, time=10.0, ratio=1.0)] * 50)
    assert st["success"]["rate"] == 1.0
    assert st["success"]["ci95"] == pytest.approx([0.9287, 1.0], abs=1e-4)  # bootstrap: [1.0, 1.0]
    assert st["collision"]["ci95"] == pytest.approx([0.0, 0.0713], abs=1e-4)
    assert wilson_interval(0, 0) is None
    with pytest.raises(ValueError):
        wilson_interval(3, 2)
