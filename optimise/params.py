"""Bounded parameterisation of the tuned gains: raw, unconstrained reals -> gains inside documented bounds.

Each tuned gain g with bounds [lo, hi] (0 < lo < hi) is written as

    g = exp(log lo + sigmoid(raw) * (log hi - log lo))

so every value of ``raw`` (any real, including +-1e30) gives a gain in [lo, hi], always > 0: the Lyapunov
argument of the controller (the paper's Eqs. 4-7) needs k1..k4 > 0, and every velocity-field coefficient
keeps the sign and range its role needs (the table of bounds, with reasons, is in ``optimise/README.md``).
Working in log space makes one raw unit a relative change, so gains of very different sizes (k2 ~ 30,
k3 ~ 1) take steps of the same size.

The robot's own limits (Vmax, radius, angular and acceleration limits) are never tuned: Vmax stays in the
``Gains`` it came from, the others live in ``SimConfig``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from turnpoint_jax.robots import MIN_RD_CLEARANCE
from turnpoint_jax.types import Gains

#: Tuned fields in their fixed order (the raw vector's layout). RD is tuned only on request.
CONTROLLER = ("k1", "k2", "k3", "k4")
VELOCITY = ("Ki", "Ka", "Kg", "Kd", "Ktp", "Kdc")
BASE_FIELDS = CONTROLLER + VELOCITY
RD_FIELD = "RD"

#: [lo, hi] of every tunable field except RD (whose bounds follow the robot radius, ``rd_bounds``).
BOUNDS: dict[str, tuple[float, float]] = {
    "k1": (0.05, 20.0),  # [1/s]
    "k2": (0.1, 1.0e4),  # [1/m^2]
    "k3": (0.01, 100.0),  # [1/m]
    "k4": (0.01, 400.0),  # [1/m]
    "Ki": (0.01, 0.99),  # [-]
    "Ka": (0.5, 50.0),  # [1/m]
    "Kg": (0.01, 0.99),  # [-]
    "Kd": (0.5, 50.0),  # [1/m]
    "Ktp": (0.01, 10.0),  # [-]
    "Kdc": (0.5, 50.0),  # [1/m]
}
RD_MARGIN = (MIN_RD_CLEARANCE, 1.0)  # [m] RD in [radius + 0.05, radius + 1.0]


def rd_bounds(radius: float) -> tuple[float, float]:
    """[lo, hi] of R_D for a robot of ``radius`` [m]: the DRC must keep the disc off the corner."""
    return (radius + RD_MARGIN[0], radius + RD_MARGIN[1])


class Space(NamedTuple):
    """Which gains are tuned, and their bounds (host-side, static)."""

    fields: tuple[str, ...]  # names of the tuned Gains fields, the raw vector's order
    lo: tuple[float, ...]  # lower bounds, same order
    hi: tuple[float, ...]  # upper bounds, same order

    @property
    def size(self) -> int:
        return len(self.fields)


def make_space(*, tune_rd: bool = False, radius: float = 0.25) -> Space:
    """The tuned fields (k1..k4, Ki..Kdc, and RD with ``tune_rd``) with their bounds."""
    fields = BASE_FIELDS + ((RD_FIELD,) if tune_rd else ())
    bounds = [BOUNDS[f] if f != RD_FIELD else rd_bounds(radius) for f in fields]
    return Space(fields, tuple(float(b[0]) for b in bounds), tuple(float(b[1]) for b in bounds))


def _representable(bounds: tuple[float, ...], dtype, *, up: bool = False) -> np.ndarray:
    """The bounds in ``dtype``, rounded inwards: the nearest value of that type inside [lo, hi]."""
    exact = np.asarray(bounds, np.float64)
    cast = exact.astype(dtype)
    outside = cast.astype(np.float64) < exact if up else cast.astype(np.float64) > exact
    toward = np.asarray(np.inf if up else -np.inf, dtype)
    return np.where(outside, np.nextafter(cast, toward), cast)


def to_gains(raw: Array, base: Gains, space: Space) -> Gains:
    """Gains from a raw vector: tuned fields from ``raw``, the others (Vmax, RD unless tuned) from ``base``.

    Args:
      raw: (D,) unconstrained reals, D = ``space.size``; its dtype sets the gains' dtype.
      base: gains supplying the untuned fields.
      space: tuned fields and bounds.

    Returns:
      ``Gains`` of scalars, each tuned field in [lo, hi].
    """
    lo = jnp.log(jnp.asarray(space.lo, raw.dtype))
    hi = jnp.log(jnp.asarray(space.hi, raw.dtype))
    value = jnp.exp(lo + jax.nn.sigmoid(raw) * (hi - lo))
    # exp(log lo) can round a hair outside [lo, hi]; the clip only touches those last bits.
    value = jnp.clip(value, _representable(space.lo, raw.dtype, up=True), _representable(space.hi, raw.dtype))
    tuned = dict(zip(space.fields, (value[i] for i in range(space.size)), strict=True))
    return Gains(
        **{f: tuned[f] if f in tuned else jnp.asarray(getattr(base, f), raw.dtype) for f in Gains._fields}
    )


class BoundsError(ValueError):
    """Start gains outside the tuning bounds."""


def from_gains(gains: Gains, space: Space, *, source: str = "gains") -> np.ndarray:
    """The raw vector (D,) float64 that ``to_gains`` maps back to ``gains`` (the start of a run).

    Raises:
      BoundsError: a tuned gain is not strictly inside its bounds (one line naming it).
    """
    raw = []
    for f, lo, hi in zip(space.fields, space.lo, space.hi, strict=True):
        g = float(getattr(gains, f))
        if not lo < g < hi:
            raise BoundsError(f"{source}: {f}: {g:g} is outside the tuning bounds ({lo:g}, {hi:g})")
        u = (math.log(g) - math.log(lo)) / (math.log(hi) - math.log(lo))
        raw.append(math.log(u) - math.log1p(-u))
    return np.asarray(raw, np.float64)
