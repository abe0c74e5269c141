"""Differential-drive robot: actuator limits, exact unicycle motion and disc collision."""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

from turnpoint_jax.geometry import point_segment_distance, safe_norm, wrap_angle
from turnpoint_jax.types import SimConfig, World

_STRAIGHT_EPS = 1e-6  # [rad/s] below this |w| the arc is integrated as a straight line


def saturate(
    v_cmd: Array, w_cmd: Array, v_prev: Array, w_prev: Array, v_max: Array, cfg: SimConfig
) -> tuple[Array, Array]:
    """Apply the acceleration limits over one period, then the speed limits."""
    dv = cfg.a_max * cfg.dt
    dw = cfg.alpha_max * cfg.dt
    v = jnp.clip(v_cmd, v_prev - dv, v_prev + dv)
    w = jnp.clip(w_cmd, w_prev - dw, w_prev + dw)
    return jnp.clip(v, cfg.v_min, v_max), jnp.clip(w, -cfg.w_max, cfg.w_max)


def integrate(pose: Array, v: Array, w: Array, dt: float) -> Array:
    """Exact unicycle motion over dt with constant (v, w): an arc, or a line when w ~ 0."""
    x, y, th = pose[0], pose[1], pose[2]
    turning = jnp.abs(w) > _STRAIGHT_EPS
    w_safe = jnp.where(turning, w, 1.0)
    th1 = th + w * dt
    arc_x = v / w_safe * (jnp.sin(th1) - jnp.sin(th))
    arc_y = -v / w_safe * (jnp.cos(th1) - jnp.cos(th))
    # Second-order expansion of the arc for tiny |w|, which is exact in the limit and smooth at 0.
    mid = th + 0.5 * w * dt
    line_x = v * dt * jnp.cos(mid)
    line_y = v * dt * jnp.sin(mid)
    dx = jnp.where(turning, arc_x, line_x)
    dy = jnp.where(turning, arc_y, line_y)
    return jnp.stack([x + dx, y + dy, wrap_angle(th1)])


def clearance(position: Array, world: World, radius: float) -> Array:
    """Signed distance between the robot's disc and the nearest obstacle (negative: overlap)."""
    a, b = world.segments[:, 0, :], world.segments[:, 1, :]
    seg = jnp.where(world.segment_valid, point_segment_distance(position, a, b), jnp.inf)
    circ = safe_norm(position - world.circles[:, :2]) - world.circles[:, 2]
    circ = jnp.where(world.circle_valid, circ, jnp.inf)
    return jnp.minimum(jnp.min(seg), jnp.min(circ)) - radius
