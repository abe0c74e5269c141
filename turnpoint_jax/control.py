"""Tracking controller of the next via pose (the paper's section 4, Eqs. 2-7).

All functions broadcast over leading axes: ``e`` is (..., 3) and each gain is a scalar or (...) array.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

from turnpoint_jax.geometry import safe_exp, wrap_angle
from turnpoint_jax.types import Gains

_EXP_CLIP = 10.0  # |e3| <= pi in use; the clip keeps exp and its gradient finite for any input


def tracking_error(pose: Array, via_pose: Array) -> Array:
    """Eq. 2: the via pose's offset in the robot frame, e = T(theta_c) (p_nv - p_c).

    Args:
      pose: (..., 3) robot pose (x_c, y_c, theta_c) [m, m, rad].
      via_pose: (..., 3) next via pose (x_nv, y_nv, theta_nv) [m, m, rad].

    Returns:
      (..., 3) error (e1, e2, e3) [m, m, rad] with e3 wrapped to (-pi, pi].
    """
    dx = via_pose[..., 0] - pose[..., 0]
    dy = via_pose[..., 1] - pose[..., 1]
    c, s = jnp.cos(pose[..., 2]), jnp.sin(pose[..., 2])
    e1 = c * dx + s * dy
    e2 = -s * dx + c * dy
    e3 = wrap_angle(via_pose[..., 2] - pose[..., 2])
    return jnp.stack([e1, e2, e3], axis=-1)


def heading_gain(e3: Array, gains: Gains) -> Array:
    """k3 exp(|e3|) + k4, the factor of sin(e3) in Eq. 4 (docs/method-notes.md, table row 2)."""
    return gains.k3 * safe_exp(jnp.abs(e3), _EXP_CLIP) + gains.k4


def control_law(e: Array, v_nv: Array, w_nv: Array, gains: Gains) -> tuple[Array, Array]:
    """Eq. 4: v = k1 e1 + v_nv cos e3, w = w_nv + k2 v_nv e2 + v_nv (k3 exp|e3| + k4) sin e3.

    Args:
      e: (..., 3) tracking error from ``tracking_error``.
      v_nv: (...) [m/s] linear velocity of the via pose.
      w_nv: (...) [rad/s] angular velocity of the via pose.
      gains: controller gains k1..k4.

    Returns:
      (v, w): (...) [m/s], (...) [rad/s], unsaturated.
    """
    e1, e2, e3 = e[..., 0], e[..., 1], e[..., 2]
    v = gains.k1 * e1 + v_nv * jnp.cos(e3)
    w = w_nv + gains.k2 * v_nv * e2 + v_nv * heading_gain(e3, gains) * jnp.sin(e3)
    return v, w


def error_dynamics(e: Array, v: Array, w: Array, v_nv: Array, w_nv: Array) -> Array:
    """Open-loop error dynamics of the unicycle (the paper's Eq. 3): de/dt, (..., 3)."""
    e1, e2, e3 = e[..., 0], e[..., 1], e[..., 2]
    de1 = w * e2 - v + v_nv * jnp.cos(e3)
    de2 = -w * e1 + v_nv * jnp.sin(e3)
    de3 = w_nv - w
    return jnp.stack([de1, de2, de3], axis=-1)


def lyapunov(e: Array, gains: Gains) -> Array:
    """Eq. 6: V = (e1^2 + e2^2) / 2 + (1 - cos e3) / k2, shape (...)."""
    return 0.5 * (e[..., 0] ** 2 + e[..., 1] ** 2) + (1.0 - jnp.cos(e[..., 2])) / gains.k2


def lyapunov_derivative(e: Array, v_nv: Array, gains: Gains) -> Array:
    """Eq. 7: dV/dt = -k1 e1^2 - (v_nv / k2) (k3 exp|e3| + k4) sin^2 e3 along the closed loop."""
    e1, e3 = e[..., 0], e[..., 2]
    return -gains.k1 * e1**2 - (v_nv / gains.k2) * heading_gain(e3, gains) * jnp.sin(e3) ** 2
