"""Argument types shared by every command of the command line (``turnpoint_jax.cli`` and ``optimise.cli``).

Each is an ``argparse`` type: it returns the parsed value or raises ``argparse.ArgumentTypeError`` with the
problem, which argparse turns into one line naming the option and exit status 2.
"""

from __future__ import annotations

import argparse
import math

from turnpoint_jax.types import SimConfig
from turnpoint_jax.world import MAX_HORIZON

__all__ = ["max_time", "nonnegative_int", "positive_float", "positive_int", "positive_int_up_to"]


def max_time(text: str) -> float:
    """[s] a horizon: from one control period to ``world.MAX_HORIZON``."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    dt = SimConfig().robot.dt
    if not math.isfinite(value) or not dt <= value <= MAX_HORIZON:
        raise argparse.ArgumentTypeError(f"must be seconds in [{dt:g}, {MAX_HORIZON:g}], got {text!r}")
    return value


def positive_int(text: str) -> int:
    """A whole number > 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def positive_int_up_to(limit: int):
    """An argument type: a positive integer of at most ``limit`` (beyond it a run would not fit in memory
    or time on any machine; the limits are in the option's help)."""

    def parse(text: str) -> int:
        value = positive_int(text)
        if value > limit:
            raise argparse.ArgumentTypeError(f"expected a positive integer up to {limit:,}, got {text!r}")
        return value

    return parse


def nonnegative_int(text: str) -> int:
    """A whole number >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value
