"""Next heading velocity (the paper's section 5, Eqs. 8-9)."""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

from turnpoint_jax.types import Gains

_FAR = 1e4  # [m] stands in for an infinite distance, so that gradients stay finite


def sigmoid_field(K: Array, a: Array, d: Array) -> Array:
    """s(K, a, d) = 2 / (1 + K exp(-a d)): 2/(1+K) at d = 0, rising to 2 far away."""
    d = jnp.where(jnp.isfinite(d), d, _FAR)
    return 2.0 / (1.0 + K * jnp.exp(-jnp.clip(a * d, -50.0, 50.0)))


def next_linear_velocity(d_ci: Array, d_cg: Array, d_ct: Array, gains: Gains) -> Array:
    """v_nv = max(0, v_n + v_o - Vmax), Eqs. 8-9 re-centred as docs/method-notes.md (table row 1) reads them.

    Args:
      d_ci: (...) [m] distance from the robot to its start p_i.
      d_cg: (...) [m] distance to the goal p_g.
      d_ct: (...) [m] distance to the turning point p_t; ``inf`` means no turning point (v_o = Vmax).
      gains: velocity-field coefficients Vmax, Ki, Ka, Kg, Kd, Ktp, Kdc.

    Returns:
      (...) [m/s] next heading velocity in [0, Vmax].
    """
    v_n = gains.Vmax * (
        sigmoid_field(gains.Ki, gains.Ka, d_ci) + sigmoid_field(gains.Kg, gains.Kd, d_cg) - 3.0
    )
    v_o = gains.Vmax * (sigmoid_field(gains.Ktp, gains.Kdc, d_ct) - 1.0)
    return jnp.maximum(0.0, v_n + v_o - gains.Vmax)


def next_angular_velocity(v_nv: Array, inside_drc: Array, side: Array, gains: Gains) -> Array:
    """w_nv: 0 outside the DRC, side * v_nv / R_D on it (side +1 turns left, -1 right)."""
    return jnp.where(inside_drc, side * v_nv / gains.RD, 0.0)
