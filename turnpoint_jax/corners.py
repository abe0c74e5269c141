"""Groups of the scanning line and their corner points (METHOD.md A1).

Consecutive returns closer than ``break_distance`` form a group. Corners come from the iterative end-point
fit, written as a fixed number of rounds: in each round every piece of every group (the run of points
between two consecutive corners) is split at its point farthest from the chord, if that point is farther
than ``split_threshold``. Rounds split all pieces at once, so ``split_iterations`` rounds give up to
``2**rounds - 1`` splits per group, with no recursion and no data-dependent shapes.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from turnpoint_jax.geometry import cross, safe_norm
from turnpoint_jax.types import Corners, Scan, SimConfig


class Groups(NamedTuple):
    """Group structure of one scan, per beam."""

    start: Array  # (K,) bool, first point of a group
    end: Array  # (K,) bool, last point of a group
    group: Array  # (K,) int32 beam index where the beam's group starts (-1 where no return)


def find_groups(scan: Scan, cfg: SimConfig) -> Groups:
    """Split the returns of a scan into groups at range jumps and at beams with no return."""
    hit = scan.hit
    gap = safe_norm(scan.points[1:] - scan.points[:-1]) > cfg.break_distance  # (K-1,)
    prev_hit = jnp.concatenate([jnp.array([False]), hit[:-1]])
    next_hit = jnp.concatenate([hit[1:], jnp.array([False])])
    jump_before = jnp.concatenate([jnp.array([True]), gap])
    jump_after = jnp.concatenate([gap, jnp.array([True])])
    start = hit & (~prev_hit | jump_before)
    end = hit & (~next_hit | jump_after)
    idx = jnp.arange(hit.shape[0], dtype=jnp.int32)
    group = jax.lax.cummax(jnp.where(start, idx, -1), axis=0)
    return Groups(start=start, end=end, group=jnp.where(hit, group, -1))


def _chord_distance(p: Array, a: Array, b: Array) -> Array:
    """Distance from p to the line through a and b (to a itself when a == b); all (K, 2)."""
    ab = b - a
    length = safe_norm(ab)
    line = jnp.abs(cross(ab, p - a)) / jnp.where(length > 0.0, length, 1.0)
    return jnp.where(length > 0.0, line, safe_norm(p - a))


def corner_mask(scan: Scan, groups: Groups, cfg: SimConfig) -> Array:
    """(K,) bool: beams whose points are corners (group ends and iterative end-point fit splits)."""
    k = scan.hit.shape[0]
    idx = jnp.arange(k, dtype=jnp.int32)

    def split_round(corner, _):
        prev_c = jax.lax.cummax(jnp.where(corner, idx, -1), axis=0)
        next_c = jax.lax.cummin(jnp.where(corner, idx, k), axis=0, reverse=True)
        inside = scan.hit & ~corner & (prev_c >= 0) & (next_c < k)
        pa = scan.points[jnp.clip(prev_c, 0, k - 1)]
        pb = scan.points[jnp.clip(next_c, 0, k - 1)]
        dist = jnp.where(inside, _chord_distance(scan.points, pa, pb), -1.0)
        piece = jnp.clip(prev_c, 0, k - 1)
        piece_max = jax.ops.segment_max(dist, piece, num_segments=k)
        is_max = inside & (dist >= piece_max[piece]) & (dist > cfg.split_threshold)
        # Ties split at the first farthest point of the piece.
        first = jax.ops.segment_min(jnp.where(is_max, idx, k), piece, num_segments=k)
        return corner | (is_max & (idx == first[piece])), None

    corner0 = groups.start | groups.end
    corner, _ = jax.lax.scan(split_round, corner0, None, length=cfg.split_iterations)
    return corner


def extract_corners(scan: Scan, cfg: SimConfig) -> tuple[Corners, Groups]:
    """Corner points of a scan packed in scan order into ``cfg.max_corners`` slots.

    Corners beyond the capacity are dropped (the farthest-left ones); ``max_corners`` should exceed the
    corner count of the busiest scan expected.
    """
    groups = find_groups(scan, cfg)
    mask = corner_mask(scan, groups, cfg)
    (beam,) = jnp.nonzero(mask, size=cfg.max_corners, fill_value=0)
    beam = beam.astype(jnp.int32)
    valid = jnp.arange(cfg.max_corners) < jnp.sum(mask)
    corners = Corners(
        points=scan.points[beam],
        beam=beam,
        group=jnp.where(valid, groups.group[beam], -1),
        valid=valid,
    )
    return corners, groups
