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
from turnpoint_jax.masked import last_index, next_index, pack_indices, running_max
from turnpoint_jax.types import Corners, Scan, SimConfig

_DIST_SCALE = 32.0  # [m] chord distances are below twice the 8 m range; larger ones clip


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
    group = last_index(start)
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
    levels = (2**31 - 1) // (k + 2) - 1  # distance levels per piece that keep the key in int32

    def split_round(corner, _):
        prev_c = last_index(corner)
        next_c = next_index(corner)
        inside = scan.hit & ~corner & (prev_c >= 0) & (next_c < k)
        pa = scan.points[jnp.clip(prev_c, 0, k - 1)]
        pb = scan.points[jnp.clip(next_c, 0, k - 1)]
        dist = jnp.where(inside, _chord_distance(scan.points, pa, pb), 0.0)
        # Farthest point of each piece without a scatter: an integer key that orders pieces first and
        # distances (quantised to a few micrometres) second, so a running max restarts at every piece;
        # the key at a piece's last point is the piece's maximum.
        piece = jnp.cumsum(corner.astype(jnp.int32))
        quant = jnp.clip(dist / _DIST_SCALE, 0.0, 1.0) * levels
        key = piece * (levels + 1) + quant.astype(jnp.int32)
        running = running_max(key)
        piece_max = running[jnp.clip(next_c - 1, 0, k - 1)]
        is_max = inside & (key == piece_max) & (dist > cfg.split_threshold)
        # Ties split at the first farthest point of the piece.
        seen = jnp.cumsum(is_max.astype(jnp.int32))
        first = is_max & (seen - seen[jnp.clip(prev_c, 0, k - 1)] == 1)
        return corner | first, None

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
    beam, valid = pack_indices(mask, cfg.max_corners)
    corners = Corners(
        points=scan.points[beam],
        beam=beam,
        group=jnp.where(valid, groups.group[beam], -1),
        valid=valid,
    )
    return corners, groups
