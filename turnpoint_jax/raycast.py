"""The laser scanner: exact ray/segment and ray/circle intersection (METHOD.md section 1).

One scan is the closed-form intersection of every beam with every segment and circle followed by a
masked min, computed as a loop over the obstacles that carries the beams' running minimum, so that each
pass is one fused kernel over the beams (and the batch, under vmap).
Ranges are differentiable in the pose: the min selects the obstacle, the closed form gives the slope.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from turnpoint_jax.geometry import cross, dot
from turnpoint_jax.types import Scan, SimConfig, World

_PARALLEL_EPS = 1e-12  # |d x e| below this: the beam is parallel to the segment and misses it
_SEGMENTS_PER_PASS = 4  # segments tested in one fused kernel per loop iteration


def beam_offsets(cfg: SimConfig) -> np.ndarray:
    """(K,) [rad] beam angles relative to the heading, from the robot's right (-fov/2) to its left."""
    if cfg.num_beams == 1:
        return np.zeros(1)
    return np.linspace(-cfg.fov / 2.0, cfg.fov / 2.0, cfg.num_beams)


def _running_min_over(items: list[Array], hits, dirs: Array, per_pass: int, fill) -> Array:
    """(K,) minimum over items of ``hits(item) -> (K,)``, looping over the items ``per_pass`` at a time.

    ``items`` are arrays with a leading item axis (padded here with ``fill`` to a whole number of passes,
    padding that must not hit). The loop carries the (K,) running minimum, so each pass is one fused
    elementwise kernel over the beams: XLA:CPU does not fuse a reduction with the work that produces its
    operand, so a ``min`` over a (K, items) block would write the block to memory and read it back.
    """
    pad = -items[0].shape[0] % per_pass
    items = [
        jnp.pad(x, [(0, pad)] + [(0, 0)] * (x.ndim - 1), constant_values=f).reshape(
            (-1, per_pass) + x.shape[1:]
        )
        for x, f in zip(items, fill, strict=True)
    ]

    def one_pass(i, t):
        rows = [x[i] for x in items]
        for j in range(per_pass):
            t = jnp.minimum(t, hits(*(r[j] for r in rows)))
        return t

    return jax.lax.fori_loop(0, items[0].shape[0], one_pass, jnp.full(dirs.shape[:1], jnp.inf, dirs.dtype))


def _segment_hits(origin: Array, dirs: Array, world: World) -> Array:
    """(K,) distance along each unit beam to the nearest valid segment (inf where none)."""
    a = world.segments[:, 0, :]  # (S, 2)
    e = world.segments[:, 1, :] - a  # (S, 2)
    w = a - origin  # (S, 2)
    num_t = cross(w, e)  # (S,) independent of the beam

    def hits(e, w, num_t, valid):
        # t = num_t / denom along the beam, u = num_u / denom along the segment. The tests t >= 0 and
        # 0 <= u <= 1 are made on the numerators with the signs flipped to make the denominator positive:
        # one division, for the t of the hit.
        denom = cross(dirs, e)  # (K,)
        num_u = cross(w, dirs)  # (K,)
        positive = denom > 0.0
        size = jnp.abs(denom)
        nt = jnp.where(positive, num_t, -num_t)
        nu = jnp.where(positive, num_u, -num_u)
        hit = valid & (size > _PARALLEL_EPS) & (nt >= 0.0) & (nu >= 0.0) & (nu <= size)
        return jnp.where(hit, nt / jnp.where(hit, size, 1.0), jnp.inf)

    return _running_min_over(
        [e, w, num_t, world.segment_valid], hits, dirs, _SEGMENTS_PER_PASS, [0.0, 0.0, 0.0, False]
    )


def _circle_hits(origin: Array, dirs: Array, world: World) -> Array:
    """(K,) distance along each unit beam to the nearest valid circle (inf where none)."""
    oc = origin - world.circles[:, :2]  # (C, 2)
    r = world.circles[:, 2]
    c = dot(oc, oc) - r * r  # (C,)

    def hits(oc, c, valid):
        b = dot(dirs, oc)  # (K,): d . (o - c)
        disc = b * b - c
        ok = disc >= 0.0
        root = jnp.sqrt(jnp.where(ok, disc, 0.0))
        # Nearest non-negative root: entering the circle from outside, or leaving it from inside.
        t = jnp.where(c > 0.0, -b - root, -b + root)
        return jnp.where(ok & (t >= 0.0) & valid, t, jnp.inf)

    return _running_min_over([oc, c, world.circle_valid], hits, dirs, 1, [0.0, 0.0, False])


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
