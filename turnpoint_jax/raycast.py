"""The laser scanner: exact ray/segment and ray/circle intersection (METHOD.md section 1).

One scan is the closed-form intersection of every beam with every segment and circle followed by a
masked min. The beams' running minimum is carried over the obstacles, a block of them at a time, so that
each block is one fused elementwise kernel over the beams (and the batch, under vmap) with no
(beams, obstacles) array in memory. Beam directions are kept as separate x and y rows: an interleaved
(K, 2) array would make that kernel read with a stride of two and lose its vectorisation.
Ranges are differentiable in the pose: the min selects the obstacle, the closed form gives the slope.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from turnpoint_jax.types import Scan, SimConfig, World

_PARALLEL_EPS = 1e-12  # |d x e| below this: the beam is parallel to the segment and misses it
_BLOCK = 16  # obstacles tested in one fused kernel per loop iteration


def beam_offsets(cfg: SimConfig) -> np.ndarray:
    """(K,) [rad] beam angles relative to the heading, from the robot's right (-fov/2) to its left."""
    if cfg.num_beams == 1:
        return np.zeros(1)
    return np.linspace(-cfg.fov / 2.0, cfg.fov / 2.0, cfg.num_beams)


def _running_min(hits: Callable[..., Array], params: Sequence[Array], init: Array) -> Array:
    """(K,) minimum of ``init`` and of ``hits(*p) -> (K,)`` over the obstacles.

    ``params`` are (n,) arrays, one value per obstacle. The loop runs over blocks of ``_BLOCK``
    obstacles (fewer: one block of them all), each block one fused kernel that updates the carried (K,)
    minimum. Unrolling every obstacle into one kernel instead is no faster, compiles for longer, and
    lets XLA copy that whole chain into each consumer of the ranges. The last block is padded with
    copies of the last obstacle (a repeated obstacle does not change a minimum).
    """
    n = params[0].shape[0]
    if n == 0:
        return init
    size = min(n, _BLOCK)
    pad = -n % size
    blocks = [jnp.concatenate([p, jnp.repeat(p[-1:], pad)]).reshape(-1, size) for p in params]

    def block(i, t):
        rows = [b[i] for b in blocks]
        for j in range(size):
            t = jnp.minimum(t, hits(*(r[j] for r in rows)))
        return t

    return jax.lax.fori_loop(0, blocks[0].shape[0], block, init)


def _segment_hits(ox: Array, oy: Array, dx: Array, dy: Array, world: World, init: Array) -> Array:
    """(K,) distance along each unit beam (dx, dy) from (ox, oy) to the nearest valid segment, or init."""
    ax, ay = world.segments[:, 0, 0], world.segments[:, 0, 1]  # (S,)
    # An invalid segment gets a zero direction: every beam is parallel to it and misses it.
    ex = jnp.where(world.segment_valid, world.segments[:, 1, 0] - ax, 0.0)
    ey = jnp.where(world.segment_valid, world.segments[:, 1, 1] - ay, 0.0)
    wx, wy = ax - ox, ay - oy
    num_t = wx * ey - wy * ex  # (S,) independent of the beam

    def hits(ex, ey, wx, wy, num_t):
        # o + t d = a + u e: t = num_t / denom along the beam, u = num_u / denom along the segment. The
        # tests t >= 0 and 0 <= u <= 1 are made on the numerators, with the signs flipped to make the
        # denominator positive: one division, for the t of the hit.
        denom = dx * ey - dy * ex  # (K,)
        num_u = wx * dy - wy * dx  # (K,)
        positive = denom > 0.0
        size = jnp.abs(denom)
        nt = jnp.where(positive, num_t, -num_t)
        nu = jnp.where(positive, num_u, -num_u)
        hit = (size > _PARALLEL_EPS) & (nt >= 0.0) & (nu >= 0.0) & (nu <= size)
        return jnp.where(hit, nt / jnp.where(hit, size, 1.0), jnp.inf)

    return _running_min(hits, (ex, ey, wx, wy, num_t), init)


def _circle_hits(ox: Array, oy: Array, dx: Array, dy: Array, world: World, init: Array) -> Array:
    """(K,) distance along each unit beam to the nearest valid circle, or init."""
    px, py = ox - world.circles[:, 0], oy - world.circles[:, 1]  # (C,) centre to origin
    r = world.circles[:, 2]
    c = px * px + py * py - r * r  # (C,) negative inside the circle

    def hits(px, py, c, valid):
        b = dx * px + dy * py  # (K,): d . (o - centre)
        disc = b * b - c
        ok = disc >= 0.0
        root = jnp.sqrt(jnp.where(ok, disc, 0.0))
        # Nearest non-negative root: entering the circle from outside, or leaving it from inside.
        t = jnp.where(c > 0.0, -b - root, -b + root)
        return jnp.where(ok & (t >= 0.0) & valid, t, jnp.inf)

    return _running_min(hits, (px, py, c, world.circle_valid), init)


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
    dx, dy = c * oc - s * os_, s * oc + c * os_  # (K,)
    ox, oy = pose[0], pose[1]
    t = jnp.full(dx.shape, jnp.inf, dx.dtype)
    t = _segment_hits(ox, oy, dx, dy, world, t)
    t = _circle_hits(ox, oy, dx, dy, world, t)
    hit = t < cfg.max_range
    ranges = jnp.where(hit, t, cfg.max_range)
    if cfg.range_noise_std > 0.0:
        if key is None:
            raise ValueError("range_noise_std > 0 needs a PRNG key")
        noise = cfg.range_noise_std * jax.random.normal(key, ranges.shape, ranges.dtype)
        ranges = jnp.where(hit, jnp.clip(ranges + noise, 0.0, cfg.max_range), ranges)
    points = jnp.stack([ox + ranges * dx, oy + ranges * dy], axis=-1)
    return Scan(ranges=ranges, hit=hit, angles=pose[2] + offsets, points=points)
