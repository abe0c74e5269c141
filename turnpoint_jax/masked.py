"""Fixed-shape building blocks over masked 1-D arrays (running extrema, packing), fast under vmap.

``jax.lax.cummax`` lowers to a windowed reduction that costs O(n^2) on CPU; a parallel prefix
(``associative_scan``) costs O(n log n) and vmaps into wide vector operations.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import Array


def running_max(x: Array) -> Array:
    """Inclusive prefix maximum along the last axis."""
    return jax.lax.associative_scan(jnp.maximum, x, axis=x.ndim - 1)


def running_min_reverse(x: Array) -> Array:
    """Inclusive suffix minimum along the last axis (the minimum of x[i:])."""
    return jax.lax.associative_scan(jnp.minimum, x, axis=x.ndim - 1, reverse=True)


def last_index(mask: Array) -> Array:
    """(n,) index of the last True at or before each position (-1 where none)."""
    idx = jnp.arange(mask.shape[-1], dtype=jnp.int32)
    return running_max(jnp.where(mask, idx, -1))


def next_index(mask: Array) -> Array:
    """(n,) index of the first True at or after each position (n where none)."""
    n = mask.shape[-1]
    idx = jnp.arange(n, dtype=jnp.int32)
    return running_min_reverse(jnp.where(mask, idx, n))


def pack_indices(mask: Array, size: int) -> tuple[Array, Array]:
    """Indices of the first ``size`` True entries of a 1-D mask, in order, and their validity."""
    (index,) = jnp.nonzero(mask, size=size, fill_value=0)
    valid = jnp.arange(size) < jnp.sum(mask)
    return index.astype(jnp.int32), valid
