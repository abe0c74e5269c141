"""Plane geometry with gradients that stay finite at the degenerate points."""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array


def cross(a: Array, b: Array) -> Array:
    """z component of a x b for (..., 2) vectors."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def dot(a: Array, b: Array) -> Array:
    return jnp.sum(a * b, axis=-1)


def safe_norm(v: Array, eps: float = 1e-12) -> Array:
    """Euclidean norm over the last axis whose gradient is 0, not NaN, at v = 0 (double where)."""
    sq = jnp.sum(v * v, axis=-1)
    nonzero = sq > eps
    return jnp.where(nonzero, jnp.sqrt(jnp.where(nonzero, sq, 1.0)), 0.0)


def safe_atan2(y: Array, x: Array) -> Array:
    """atan2 with a finite gradient at (0, 0), where it returns 0."""
    zero = (x == 0.0) & (y == 0.0)
    return jnp.where(zero, 0.0, jnp.arctan2(y, jnp.where(zero, 1.0, x)))


def wrap_angle(a: Array) -> Array:
    """Wrap to (-pi, pi]."""
    return jnp.pi - jnp.mod(jnp.pi - a, 2.0 * jnp.pi)


def point_segment_distance(p: Array, a: Array, b: Array) -> Array:
    """Distance from points p to segments [a, b]; all (..., 2), broadcast together."""
    ab = b - a
    len2 = dot(ab, ab)
    t = jnp.clip(dot(p - a, ab) / jnp.where(len2 > 0.0, len2, 1.0), 0.0, 1.0)
    return safe_norm(p - (a + t[..., None] * ab))


def rotation(theta: Array) -> Array:
    """(..., 2, 2) rotation matrices."""
    c, s = jnp.cos(theta), jnp.sin(theta)
    return jnp.stack([jnp.stack([c, -s], -1), jnp.stack([s, c], -1)], -2)
