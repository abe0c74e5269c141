"""Suite statistics over per-world rows: rates, means, medians and their 95% intervals.

Host-side numpy. A rate (success, collision, time-out) carries a Wilson score interval, which stays
honest at 0 and at 1: 50 of 50 worlds reached is [0.929, 1.0], where a percentile bootstrap gives the
empty-looking [1.0, 1.0] (no resample can hold a failure that the sample lacks). Means and medians carry
percentile bootstrap intervals over worlds with a fixed seed, so the same rows give the same report.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from statistics import NormalDist
from typing import Any

import numpy as np

BOOTSTRAP_SAMPLES = 2000
BOOTSTRAP_SEED = 0
CONFIDENCE = 0.95


def bootstrap_interval(
    values: Sequence[float] | np.ndarray,
    statistic: Callable[[np.ndarray], np.ndarray] = np.mean,
    *,
    samples: int = BOOTSTRAP_SAMPLES,
    seed: int = BOOTSTRAP_SEED,
    confidence: float = CONFIDENCE,
) -> tuple[float, float] | None:
    """Percentile bootstrap interval of ``statistic`` over ``values`` (None for no values).

    ``statistic`` takes a (samples, n) array and reduces its last axis.
    """
    x = np.asarray(values, np.float64)
    if x.size == 0:
        return None
    rng = np.random.default_rng(seed)
    draws = x[rng.integers(0, x.size, size=(samples, x.size))]
    stats = statistic(draws, axis=-1)
    alpha = (1.0 - confidence) / 2.0
    lo, hi = np.quantile(stats, [alpha, 1.0 - alpha])
    return float(lo), float(hi)


def wilson_interval(successes: int, n: int, *, confidence: float = CONFIDENCE) -> tuple[float, float] | None:
    """Wilson score interval of a rate of ``successes`` in ``n`` trials (None for no trials).

    E. B. Wilson, "Probable inference, the law of succession, and statistical inference", J. Am. Stat.
    Assoc. 22 (1927): the ``p`` whose normal test at ``confidence`` does not reject ``successes / n``.
    """
    if n == 0:
        return None
    if not 0 <= successes <= n:
        raise ValueError(f"successes must be in 0..{n}, got {successes}")
    z = NormalDist().inv_cdf(0.5 + confidence / 2.0)
    p, z2 = successes / n, z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * np.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    # At 0 and n the bounds are exactly 0 and 1; elsewhere they are clipped against rounding.
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return float(lo), float(hi)


def _stat_block(values: list[float], *, digits: int = 4) -> dict[str, Any]:
    if not values:
        return {"n": 0, "mean": None, "median": None, "mean_ci95": None, "median_ci95": None}
    x = np.asarray(values, np.float64)
    mean_ci = bootstrap_interval(x, np.mean)
    median_ci = bootstrap_interval(x, np.median)
    return {
        "n": int(x.size),
        "mean": round(float(np.mean(x)), digits),
        "median": round(float(np.median(x)), digits),
        "mean_ci95": [round(v, digits) for v in mean_ci],
        "median_ci95": [round(v, digits) for v in median_ci],
    }


def _rate_block(flags: list[bool]) -> dict[str, Any]:
    if not flags:
        return {"rate": None, "ci95": None}
    x = np.asarray(flags, bool)
    ci = wilson_interval(int(x.sum()), int(x.size))
    return {"rate": round(float(x.mean()), 4), "ci95": [round(v, 4) for v in ci]}


# Per-world fields summarised over a suite, and over which worlds (None: all of them).
_STATISTICS = (
    ("time_to_goal_s", "reached"),
    ("path_length_m", None),
    ("path_ratio", "reached"),
    ("time_ratio", "reached"),
    ("mean_speed_mps", None),
    ("speed_ratio", None),
    ("min_clearance_m", None),
    ("turning_points", None),
    ("local_minima", None),
    ("angular_accel_mean_radps2", None),
    ("barn_score", None),
)


def suite_statistics(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Rates with intervals, and mean / median / intervals of every numeric per-world field."""
    out: dict[str, Any] = {"n": len(rows)}
    for key, name in (("reached", "success"), ("collided", "collision"), ("timed_out", "timeout")):
        out[name] = _rate_block([bool(r[key]) for r in rows])
    for key, only in _STATISTICS:
        values = [float(r[key]) for r in rows if r.get(key) is not None and (only is None or r.get(only))]
        if values or any(key in r for r in rows):
            out[key] = _stat_block(values)
    return out
