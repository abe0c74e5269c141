"""The laser scanner: exact ray/segment and ray/circle intersection (METHOD.md section 1).

One scan is a (num_beams, num_segments) and a (num_beams, num_circles) block of closed-form
intersections followed by a masked min, so it fuses into one kernel and vmaps over robots and worlds.
Ranges are differentiable in the pose: the min selects the obstacle, the closed form gives the slope.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from turnpoint_jax.geometry import cross
from turnpoint_jax.types import Scan, SimConfig, World

_PARALLEL_EPS = 1e-12  # |d x e| below this: the beam is parallel to the segment and misses it


def beam_offsets(cfg: SimConfig) -> np.ndarray:
    """(K,) [rad] beam angles relative to the heading, from the robot's right (-fov/2) to its left."""
    if cfg.num_beams == 1:
        return np.zeros(1)
    return np.linspace(-cfg.fov / 2.0, cfg.fov / 2.0, cfg.num_beams)


def _segment_hits(origin: Array, dirs: Array, world: World) -> Array:
    """(K,) distance along each unit beam to the nearest valid segment (inf where none)."""
    a = world.segments[:, 0, :]  # (S, 2)
    e = world.segments[:, 1, :] - a  # (S, 2)
    w = a - origin  # (S, 2)
    num_t = cross(w, e)  # (S,) independent of the beam
    denom = cross(dirs[:, None, :], e[None, :, :])  # (K, S)
    ok = jnp.abs(denom) > _PARALLEL_EPS
    safe = jnp.where(ok, denom, 1.0)
    t = num_t[None, :] / safe
    u = cross(w[None, :, :], dirs[:, None, :]) / safe
    hit = ok & (t >= 0.0) & (u >= 0.0) & (u <= 1.0) & world.segment_valid[None, :]
    return jnp.min(jnp.where(hit, t, jnp.inf), axis=1)


def _circle_hits(origin: Array, dirs: Array, world: World) -> Array:
    """(K,) distance along each unit beam to the nearest valid circle (inf where none)."""
    oc = origin - world.circles[:, :2]  # (C, 2)
    r = world.circles[:, 2]
    b = dirs @ oc.T  # (K, C): d . (o - c)
    c = jnp.sum(oc * oc, axis=-1) - r * r  # (C,)
    disc = b * b - c[None, :]
    ok = disc >= 0.0
    root = jnp.sqrt(jnp.where(ok, disc, 0.0))
    # Nearest non-negative root: entering the circle from outside, or leaving it from inside.
    t = jnp.where(c[None, :] > 0.0, -b - root, -b + root)
    hit = ok & (t >= 0.0) & world.circle_valid[None, :]
    return jnp.min(jnp.where(hit, t, jnp.inf), axis=1)


def raycast(pose: Array, world: World, cfg: SimConfig, key: Array | None = None) -> Scan:
    """Scan of one robot in one world.

    Args:
      pose: (3,) [m, m, rad] robot pose; the scanner sits at the robot's centre.
      world: one world (no batch axis).
      cfg: static configuration (beams, field of view, range, noise).
      key: PRNG key for Gaussian range noise; required when ``cfg.range_noise_std > 0``.

    Returns:
      The scan in the world frame. Beams with no return within ``max_range`` read ``max_range``.
    """
    offsets = jnp.asarray(beam_offsets(cfg), pose.dtype)
    # Beam directions by rotating the fixed offsets: two trig calls per robot, not per beam.
    c, s = jnp.cos(pose[2]), jnp.sin(pose[2])
    oc, os_ = jnp.cos(offsets), jnp.sin(offsets)
    dirs = jnp.stack([c * oc - s * os_, s * oc + c * os_], axis=-1)  # (K, 2)
    origin = pose[:2]
    t = jnp.minimum(_segment_hits(origin, dirs, world), _circle_hits(origin, dirs, world))
    hit = t < cfg.max_range
    ranges = jnp.where(hit, t, cfg.max_range)
    if cfg.range_noise_std > 0.0:
        if key is None:
            raise ValueError("range_noise_std > 0 needs a PRNG key")
        noise = cfg.range_noise_std * jax.random.normal(key, ranges.shape, ranges.dtype)
        ranges = jnp.where(hit, jnp.clip(ranges + noise, 0.0, cfg.max_range), ranges)
    points = origin + ranges[:, None] * dirs
    return Scan(ranges=ranges, hit=hit, angles=pose[2] + offsets, points=points)
