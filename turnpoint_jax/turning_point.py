"""The turning-point search (METHOD.md sections 2-4) as masked, fixed-iteration steps.

Candidates are the end points of free segments, one slot per beam and flank:
* a group's first point (a gap on its right, lower beam indices) is passed with the point on the robot's
  left: side +1, the robot circles it counter-clockwise;
* a group's last point (a gap on its left) is passed on the robot's right: side -1, clockwise.
Each candidate knows its free segment (``gap``) and the segment's width. A2-A3 pick the cheapest detour
among wide-enough segments, B1 drops the segment if the passage across the line to it is too narrow and
tries the next one (at most ``max_segment_tries``), B2 replaces the candidate by intruding corners (at most
``path_test_iterations`` times). With no passage, the local-minimum rule takes an end point of the scan,
on the remembered side (the weight method).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from turnpoint_jax.corners import Groups
from turnpoint_jax.geometry import (
    cross,
    dot,
    point_segment_distance,
    safe_atan2,
    safe_norm,
    wrap_angle,
)
from turnpoint_jax.masked import last_index, next_index
from turnpoint_jax.types import (
    MODE_LOCAL_MINIMUM,
    MODE_STRAIGHT,
    MODE_TURNING,
    Corners,
    Gains,
    Scan,
    SimConfig,
    TurningPoint,
)

# Detour lengths are compared in whole steps of this size, ties broken by beam order: a symmetric world
# then gives the same choice whatever float rounding the batch's vectorisation produces.
_TIE = 1e-4  # [m]
_NEVER = 2**30  # quantised cost of a dropped candidate

LEFT = 1  # remembered local-minimum side: escape around the scan's left end point p_le
RIGHT = -1  # escape around its right end point p_re


class Candidates(NamedTuple):
    """End points of free segments, 2K slots: K group starts, then K group ends."""

    points: Array  # (2K, 2) [m]
    side: Array  # (2K,) int32, +1 keep on the robot's left, -1 on its right
    gap: Array  # (2K,) int32 id of the free segment (beam index of the group start after the gap)
    width: Array  # (2K,) [m] distance between the free segment's two end points
    beam: Array  # (2K,) int32 beam of the point
    valid: Array  # (2K,) bool


def corridor_free(pose: Array, goal: Array, scan: Scan, cfg: SimConfig) -> Array:
    """Straight-motion test: no scan point in the corridor to the goal, and the goal in view (9.2).

    The corridor's half-width is the robot's radius plus ``cfg.corridor_margin`` (0 as printed: as wide
    as the robot).

    Args:
      pose: (3,) [m, m, rad] robot pose.
      goal: (2,) [m] goal position.
      scan: this step's scan (K beams).
      cfg: static configuration.

    Returns:
      () bool, the robot may drive straight to the goal.
    """
    bearing = wrap_angle(safe_atan2(goal[1] - pose[1], goal[0] - pose[0]) - pose[2])
    in_view = jnp.abs(bearing) <= cfg.fov / 2.0
    dist = point_segment_distance(scan.points, pose[:2], goal)
    blocked = jnp.any(scan.hit & (dist < cfg.radius + cfg.corridor_margin))
    return in_view & ~blocked


def passage_width(gains: Gains, cfg: SimConfig) -> Array | float:
    """[m] the narrowest passage A3 and B1 accept.

    As printed (``cfg.passage_margin`` None) the robot's diameter. With a margin m: R_D + radius + m, since
    the DRC path keeps R_D from the flank it turns around and the robot's body then reaches R_D + radius
    towards the other flank (METHOD.md 9.3). Never below the diameter.
    """
    diameter = 2.0 * cfg.radius
    if cfg.passage_margin is None:
        return diameter
    return jnp.maximum(diameter, gains.RD + cfg.radius + cfg.passage_margin)


def heading_side_ok(pose: Array, points: Array, sides: Array, gains: Gains, cfg: SimConfig) -> Array:
    """(N,) bool: candidates the side guard keeps (all of them with ``cfg.side_guard`` None, as printed).

    A candidate nearer to the robot than R_D + ``cfg.side_guard`` must lie on its passing side of the
    robot's heading line: on the left for side +1, on the right for side -1. Near an arm end of a U seen
    end-on, the inside of the U appears as a free segment beside the arm end, and passing the same point
    on its other side would make the robot turn back into the arm it is rounding (METHOD.md 9.3).

    Args:
      pose: (3,) [m, m, rad] robot pose.
      points: (N, 2) [m] candidate points.
      sides: (N,) int32 their passing sides (+1 left, -1 right).
      gains: for R_D.
      cfg: static configuration.
    """
    if cfg.side_guard is None:
        return jnp.ones(sides.shape, bool)
    rel = points - pose[:2]
    near = safe_norm(rel) < gains.RD + cfg.side_guard
    return ~near | (sides == _heading_side(pose, rel))


def _heading_side(pose: Array, rel: Array) -> Array:
    """(...) int32: +1 where the offsets ``rel`` (..., 2) from the robot lie left of its heading, else -1."""
    heading = jnp.stack([jnp.cos(pose[2]), jnp.sin(pose[2])])
    return jnp.where(cross(heading, rel) >= 0.0, 1, -1).astype(jnp.int32)


def free_segment_candidates(scan: Scan, groups: Groups, cfg: SimConfig) -> Candidates:
    """Both flanking points of every free segment of the scanning line (METHOD.md A1, 8.4)."""
    k = scan.hit.shape[0]
    idx = jnp.arange(k, dtype=jnp.int32)
    # Points of the edge beams at maximum range close the free segments at the field-of-view edges.
    right_edge = _edge_point(scan, 0, cfg)
    left_edge = _edge_point(scan, k - 1, cfg)
    last_hit_before = last_index(scan.hit)
    last_hit_before = jnp.concatenate([jnp.array([-1], jnp.int32), last_hit_before[:-1]])
    first_hit_after = next_index(scan.hit)
    first_hit_after = jnp.concatenate([first_hit_after[1:], jnp.array([k], jnp.int32)])

    # A group start with a gap on its right (every start but one at beam 0).
    start_ok = groups.start & (idx > 0)
    start_partner = jnp.where(
        (last_hit_before >= 0)[:, None],
        scan.points[jnp.clip(last_hit_before, 0, k - 1)],
        right_edge,
    )
    # A group end with a gap on its left.
    end_ok = groups.end & (idx < k - 1)
    end_partner = jnp.where(
        (first_hit_after < k)[:, None], scan.points[jnp.clip(first_hit_after, 0, k - 1)], left_edge
    )
    points = jnp.concatenate([scan.points, scan.points])
    partners = jnp.concatenate([start_partner, end_partner])
    return Candidates(
        points=points,
        side=jnp.concatenate([jnp.ones(k, jnp.int32), -jnp.ones(k, jnp.int32)]),
        gap=jnp.concatenate([idx, first_hit_after]),
        width=safe_norm(points - partners),
        beam=jnp.concatenate([idx, idx]),
        valid=jnp.concatenate([start_ok, end_ok]),
    )


def _edge_point(scan: Scan, beam: int, cfg: SimConfig) -> Array:
    direction = jnp.stack([jnp.cos(scan.angles[beam]), jnp.sin(scan.angles[beam])])
    origin = scan.points[beam] - scan.ranges[beam] * direction
    return origin + cfg.max_range * direction


class CornerDistances(NamedTuple):
    """Corner structure shared by every B1 test of a step."""

    linked: Array  # (M-1,) bool, corners j and j+1 are consecutive corners of one group


def corner_distances(corners: Corners) -> CornerDistances:
    linked = corners.valid[:-1] & corners.valid[1:] & (corners.group[:-1] == corners.group[1:])
    return CornerDistances(linked=linked)


def passage_too_narrow(
    pose: Array,
    target: Array,
    target_beam: Array,
    side: Array,
    corners: Corners,
    dists: CornerDistances,
    cfg: SimConfig,
    width: Array | float | None = None,
) -> Array:
    """B1 robot entrance test: smallest distance across the line p_c p_tt below the robot diameter.

    Corners on the two sides of the line (the candidate itself on its own side), nearer than
    |p_c p_tt| plus a diameter (9.2), are compared point to point and point to the segment joining
    two consecutive corners of one group on the other side. ``width`` [m] replaces the diameter as the
    narrowest passage (``passage_width``); None: the diameter, as printed.
    """
    narrow = passages_too_narrow(
        pose, target[None], target_beam[None], side[None], corners, dists, cfg, width
    )
    return narrow[0]


def passages_too_narrow(
    pose: Array,
    targets: Array,
    target_beams: Array,
    sides: Array,
    corners: Corners,
    dists: CornerDistances,
    cfg: SimConfig,
    width: Array | float | None = None,
) -> Array:
    """(T,) ``passage_too_narrow`` for T candidates (targets (T, 2), target_beams and sides (T,)) at once.

    The smallest distance across a line is below the diameter when any distance across it is. Distances
    are taken one partner corner j at a time, in a loop that computes the distances to corner j and to
    segment j once, in one fused kernel with no (M, M) block, and tests them for every candidate at once:
    the sides of the corners are held as bit sets over the candidates (bit t: candidate t's line).
    """
    diameter = 2.0 * cfg.radius
    narrowest = diameter if width is None else width  # [m] passages below this are too narrow
    p = corners.points
    m = p.shape[0]
    num = targets.shape[0]
    assert num < 32, "one bit per candidate in an int32"

    def sides_of(target, target_beam, side):
        line = target - pose[:2]
        rel = p - pose[:2]
        near = corners.valid & (safe_norm(rel) < safe_norm(line) + diameter)
        left = jnp.where(corners.beam == target_beam, side > 0, cross(line, rel) >= 0.0)
        return near & left, near & ~left

    a_left, a_right = jax.vmap(sides_of)(targets, target_beams, sides)  # (T, M)
    # Segment j joins corners j and j+1 (none after the last corner).
    no_segment = jnp.zeros_like(a_left[:, :1])
    seg_left = jnp.concatenate([dists.linked & a_left[:, :-1] & a_left[:, 1:], no_segment], axis=1)
    seg_right = jnp.concatenate([dists.linked & a_right[:, :-1] & a_right[:, 1:], no_segment], axis=1)
    bit = jnp.left_shift(1, jnp.arange(num, dtype=jnp.int32))[:, None]  # (T, 1)

    def bits(mask: Array) -> Array:  # (T, M) bool -> (M,) int32, bit t from row t
        return jnp.sum(jnp.where(mask, bit, 0), axis=0, dtype=jnp.int32)

    left, right, left_edge, right_edge = bits(a_left), bits(a_right), bits(seg_left), bits(seg_right)
    x, y = p[:, 0], p[:, 1]  # x and y rows: the layout that keeps the loop's kernel vectorised
    x_next, y_next = jnp.append(x[1:], x[-1]), jnp.append(y[1:], y[-1])

    def partner(j, narrow):
        # Corner j to every corner on the other side, segment j to every corner facing it.
        pt = jnp.stack([x, y])
        pj = jnp.stack([x[j], y[j]])[:, None]
        pj_next = jnp.stack([x_next[j], y_next[j]])[:, None]
        close_pair = safe_norm(pt - pj, axis=0) < narrowest  # (M,)
        close_edge = point_segment_distance(pt, pj, pj_next, axis=0) < narrowest  # (M,)
        across = left & right[j]  # corner i on the left, corner j on the right
        facing = (left & right_edge[j]) | (right & left_edge[j])
        return narrow | jnp.where(close_pair, across, 0) | jnp.where(close_edge, facing, 0)

    narrow = jax.lax.fori_loop(0, m, partner, jnp.zeros((m,), jnp.int32))
    narrow = jax.lax.reduce(narrow, jnp.int32(0), jax.lax.bitwise_or, (0,))
    return (narrow & bit[:, 0]) != 0


def drc_tangent(pose: Array, centre: Array, side: Array, radius: Array) -> tuple[Array, Array]:
    """Tangent from the robot to the DRC, leaving the centre on ``side`` (+1 left, -1 right).

    Returns:
      (via_pose (3,), inside): the tangent point with the tangent's direction, and whether the robot is
      on or inside the circle, where the via pose is the robot's projection on the circle, heading along
      the circle in the direction of the turn.
    """
    rel = centre - pose[:2]
    d = safe_norm(rel)
    phi = safe_atan2(rel[1], rel[0])
    inside = d <= radius
    # arcsin' and sqrt' are infinite at the circle: the double where keeps the gradient finite there
    # (a plain where would multiply that infinity by a zero cotangent) and leaves the values unchanged.
    ratio = jnp.clip(radius / jnp.where(d > 0.0, d, 1.0), 0.0, 1.0)
    interior = ratio < 1.0
    alpha = jnp.where(interior, jnp.arcsin(jnp.where(interior, ratio, 0.0)), jnp.pi / 2.0)
    heading = phi - side * alpha
    sq = d * d - radius * radius
    outside = sq > 0.0
    reach = jnp.where(outside, jnp.sqrt(jnp.where(outside, sq, 1.0)), 0.0)
    tangent = pose[:2] + reach * jnp.stack([jnp.cos(heading), jnp.sin(heading)])
    # On the circle: nearest point of the circle, moving counter-clockwise for side +1.
    out = phi + jnp.pi  # direction from the centre to the robot
    on_circle = centre + radius * jnp.stack([jnp.cos(out), jnp.sin(out)])
    circle_heading = out + side * (jnp.pi / 2.0)
    via_xy = jnp.where(inside, on_circle, tangent)
    via_heading = wrap_angle(jnp.where(inside, circle_heading, heading))
    return jnp.concatenate([via_xy, via_heading[None]]), inside


def path_test(
    pose: Array,
    target: Array,
    target_beam: Array,
    side: Array,
    corners: Corners,
    gains: Gains,
    cfg: SimConfig,
) -> tuple[Array, Array, Array]:
    """B2: move the candidate to intruding corners until the tangent path clears every corner by R_D.

    An intruder is a corner nearer to the robot than the candidate, ahead along the path (9.2), closer to
    the straight path from the robot to the DRC tangent point than R_D. The candidate moves to the intruder
    nearest to it, passed on the side of the path where that corner lies; with ``cfg.side_guard`` set, an
    intruder nearer than R_D + side_guard is passed on the side of the robot's heading where it lies.
    """

    def body(_, carry):
        point, beam, s = carry
        via, inside = drc_tangent(pose, point, s, gains.RD)
        path = via[:2] - pose[:2]
        rel = corners.points - pose[:2]
        dist_path = point_segment_distance(corners.points, pose[:2], via[:2])
        intrude = (
            corners.valid
            & (corners.beam != beam)
            & (safe_norm(rel) < safe_norm(point - pose[:2]))
            & (dot(rel, path) > 0.0)
            & (dist_path < gains.RD)
            & ~inside
        )
        j = jnp.argmin(jnp.where(intrude, safe_norm(corners.points - point), jnp.inf))
        move = jnp.any(intrude)
        new_side = jnp.where(cross(path, rel[j]) > 0.0, 1, -1).astype(jnp.int32)
        if cfg.side_guard is not None:
            near = safe_norm(rel[j]) < gains.RD + cfg.side_guard
            new_side = jnp.where(near, _heading_side(pose, rel[j]), new_side)
        return (
            jnp.where(move, corners.points[j], point),
            jnp.where(move, corners.beam[j], beam),
            jnp.where(move, new_side, s),
        )

    return jax.lax.fori_loop(0, cfg.path_test_iterations, body, (target, target_beam, side))


def path_clear(pose: Array, point: Array, side: Array, scan: Scan, gains: Gains, cfg: SimConfig) -> Array:
    """Body-clearance test of a turning point (``cfg.body_clearance`` set): () bool, the path is clear.

    B2 keeps R_D between the straight path to the DRC tangent point and the corners nearer than the
    turning point, but the robot's body is not a point and an obstacle's face between two corners, or a
    corner a little beyond the turning point, can come closer. The path is clear when no scan return
    ahead of the robot lies within radius + ``cfg.body_clearance`` of the segment from the robot to the
    tangent point, returns within R_D of the turning point (the obstacle being rounded, which the DRC
    itself keeps away) excepted. On or inside the DRC the path is the circle and the test passes.

    Args:
      pose: (3,) [m, m, rad] robot pose.
      point: (2,) [m] turning point after B2.
      side: () int32 its passing side.
      scan: this step's scan.
      gains: for R_D.
      cfg: static configuration.
    """
    via, inside = drc_tangent(pose, point, side, gains.RD)
    path = via[:2] - pose[:2]
    rel = scan.points - pose[:2]
    near_path = point_segment_distance(scan.points, pose[:2], via[:2]) < cfg.radius + cfg.body_clearance
    rounded = safe_norm(scan.points - point) < gains.RD
    blocked = scan.hit & near_path & (dot(rel, path) > 0.0) & ~rounded
    return inside | ~jnp.any(blocked)


def _quantise(length: Array) -> Array:
    """Lengths as int32 multiples of _TIE (exact ties for lengths equal to within rounding)."""
    return jnp.round(jnp.minimum(length, 1e5) / _TIE).astype(jnp.int32)


def search(
    pose: Array,
    goal: Array,
    scan: Scan,
    corners: Corners,
    groups: Groups,
    memory: Array,
    gains: Gains,
    cfg: SimConfig,
) -> TurningPoint:
    """One turning-point decision for one robot (METHOD.md sections 2-3).

    Args:
      pose: (3,) robot pose.
      goal: (2,) goal position.
      scan, corners, groups: this step's scan and its segmentation.
      memory: () int32 remembered local-minimum side (0 none, LEFT or RIGHT).
      gains: for R_D.
      cfg: static configuration.

    Returns:
      The turning point (the goal in straight mode), its side, the mode and the updated memory.
    """
    straight = corridor_free(pose, goal, scan, cfg) | ~jnp.any(scan.hit)
    cand = free_segment_candidates(scan, groups, cfg)
    detour = _quantise(safe_norm(cand.points - pose[:2]) + safe_norm(goal - cand.points))
    width = passage_width(gains, cfg)
    alive0 = cand.valid & (cand.width > width)
    if cfg.side_guard is not None:
        alive0 = alive0 & heading_side_ok(pose, cand.points, cand.side, gains, cfg)
    dists = corner_distances(corners)

    # A2-B1: candidates are tried in detour order, each failed test dropping its free segment, so the tried
    # candidates are the best of each free segment in turn whatever the tests say: pick them first, then
    # test them side by side and take the first that passes.
    def next_try(alive, _):
        i = jnp.argmin(jnp.where(alive, detour, _NEVER))
        return alive & (cand.gap != cand.gap[i]), (i, jnp.any(alive))

    _, (tries, live) = jax.lax.scan(next_try, alive0, None, length=cfg.max_segment_tries)
    narrow = passages_too_narrow(
        pose,
        cand.points[tries],
        cand.beam[tries],
        cand.side[tries],
        corners,
        dists,
        cfg,
        None if cfg.passage_margin is None else width,
    )
    accept = live & ~narrow
    if cfg.body_clearance is None:
        found = jnp.any(accept)
        pick = jnp.where(found, tries[jnp.argmax(accept)], 0)
        point, _, side = path_test(
            pose, cand.points[pick], cand.beam[pick], cand.side[pick], corners, gains, cfg
        )
    else:
        # B2 for every tried candidate, then the first whose path clears the scan; if none does, there
        # is no passage (a local minimum).
        points, _, sides = jax.vmap(
            lambda t: path_test(pose, cand.points[t], cand.beam[t], cand.side[t], corners, gains, cfg)
        )(tries)
        clear = jax.vmap(lambda q, s: path_clear(pose, q, s, scan, gains, cfg))(points, sides)
        first = jnp.argmax(accept & clear)
        point, side = points[first], sides[first]
        found = jnp.any(accept & clear)

    # Local minimum: the extreme returned points, on the remembered side once one is chosen.
    k = scan.hit.shape[0]
    idx = jnp.arange(k)
    left_end = scan.points[jnp.max(jnp.where(scan.hit, idx, -1)).clip(0)]
    right_end = scan.points[jnp.min(jnp.where(scan.hit, idx, k)).clip(max=k - 1)]
    left_cost = _quantise(safe_norm(left_end - pose[:2]) + safe_norm(goal - left_end))
    right_cost = _quantise(safe_norm(right_end - pose[:2]) + safe_norm(goal - right_end))
    fresh = jnp.where(left_cost <= right_cost, LEFT, RIGHT)
    escape = jnp.where(memory != 0, memory, fresh).astype(jnp.int32)
    minimum_point = jnp.where(escape == LEFT, left_end, right_end)
    # Escaping around the left end keeps it on the robot's right, and the other way round.
    minimum_side = -escape

    mode = jnp.where(straight, MODE_STRAIGHT, jnp.where(found, MODE_TURNING, MODE_LOCAL_MINIMUM))
    is_min = mode == MODE_LOCAL_MINIMUM
    return TurningPoint(
        point=jnp.where(straight, goal, jnp.where(is_min, minimum_point, point)),
        side=jnp.where(is_min, minimum_side, side).astype(jnp.int32),
        mode=mode.astype(jnp.int32),
        memory=jnp.where(straight, 0, jnp.where(is_min, escape, memory)).astype(jnp.int32),
    )


def parse_settings(text: str) -> dict[str, float | None]:
    """Planner margins named on a command line (``--settings``).

    ``text`` is a set name, "paper" (every margin off, the method as printed) or "default" (``SimConfig``'s
    defaults), optionally followed by ",FIELD=VALUE" overrides of single margins, VALUE in metres
    (seconds for ``minimum_patience``, m/s for ``turn_hold``) or "off" (the field's paper value):
    ``default,side_guard=off`` or ``paper,corridor_margin=0.05``.

    Returns:
      ``{field: value}`` for every margin field, for ``dataclasses.replace(cfg, **...)``.

    Raises:
      ValueError: an unknown set or field, or a value that is not a finite number >= 0 or "off".
    """
    import math

    from turnpoint_jax.types import PAPER_SETTINGS, SETTINGS

    name, *overrides = [part.strip() for part in text.split(",")]
    if name not in SETTINGS:
        raise ValueError(f"unknown settings {name!r} (known: {', '.join(SETTINGS)})")
    values = dict(SETTINGS[name])
    for item in overrides:
        field, sep, raw = item.partition("=")
        field = field.strip()
        if not sep or field not in PAPER_SETTINGS:
            known = ", ".join(PAPER_SETTINGS)
            raise ValueError(f"expected FIELD=VALUE with FIELD one of {known}, got {item!r}")
        raw = raw.strip()
        if raw == "off":
            values[field] = PAPER_SETTINGS[field]
            continue
        try:
            value = float(raw)
        except ValueError:
            value = math.nan
        if not math.isfinite(value) or value < 0.0:
            unit = {"minimum_patience": "seconds", "turn_hold": "m/s"}.get(field, "metres")
            raise ValueError(f"{field}: expected {unit} >= 0 or 'off', got {raw!r}")
        values[field] = value
    return values
