"""Differential-drive robot: actuator limits, exact unicycle motion and disc collision."""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

from turnpoint_jax.geometry import point_segment_distance, safe_norm, wrap_angle
from turnpoint_jax.types import SimConfig, World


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
    """Exact unicycle motion over dt with constant (v, w).

    The arc's chord has length v dt sinc(w dt / 2) along the mean heading th + w dt / 2; this form is
    exact for every w, has no division, and keeps its float32 precision as w -> 0.
    """
    half = 0.5 * w * dt
    chord = v * dt * jnp.sinc(half / jnp.pi)  # jnp.sinc(x) = sin(pi x) / (pi x)
    mid = pose[2] + half
    return jnp.stack(
        [pose[0] + chord * jnp.cos(mid), pose[1] + chord * jnp.sin(mid), wrap_angle(pose[2] + w * dt)]
    )


def clearance(position: Array, world: World, radius: float) -> Array:
    """Signed distance between the robot's disc and the nearest obstacle (negative: overlap)."""
    a, b = world.segments[:, 0, :], world.segments[:, 1, :]
    seg = jnp.where(world.segment_valid, point_segment_distance(position, a, b), jnp.inf)
    circ = safe_norm(position - world.circles[:, :2]) - world.circles[:, 2]
    circ = jnp.where(world.circle_valid, circ, jnp.inf)
    return jnp.minimum(jnp.min(seg), jnp.min(circ)) - radius
