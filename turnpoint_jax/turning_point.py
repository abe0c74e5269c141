"""The turning-point search (the paper's sections 2-3 and 4.1) as masked, fixed-iteration steps.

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
from jax.ad_checkpoint import checkpoint_name

from turnpoint_jax.corners import Groups
from turnpoint_jax.geometry import (
    cross,
    dot,
    point_segment_distance,
    safe_atan2,
    safe_norm,
    wrap_angle,
)
from turnpoint_jax.masked import last_index, next_index, pack_indices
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

#: ``jax.ad_checkpoint.checkpoint_name`` of the search's decisions (``search``).
DECISION = "turning_point_decision"

LEFT = 1  # remembered local-minimum side: escape around the scan's left end point p_le
RIGHT = -1  # escape around its right end point p_re


class Candidates(NamedTuple):
    """End points of free segments, 2K slots: K group starts, then K group ends (the point of slot i is
    the scan point of beam ``beam[i]``)."""

    side: Array  # (2K,) int32, +1 keep on the robot's left, -1 on its right
    gap: Array  # (2K,) int32 id of the free segment (beam index of the group start after the gap)
    width: Array  # (2K,) [m] distance between the free segment's two end points
    beam: Array  # (2K,) int32 beam of the point
    valid: Array  # (2K,) bool


def corridor_free(pose: Array, goal: Array, scan: Scan, cfg: SimConfig) -> Array:
    """Straight-motion test: no scan point in the corridor to the goal, and the goal in view
    (docs/method-notes.md, 'Straight motion').

    The corridor's half-width is the robot's radius plus ``margins.corridor_margin`` (0 as printed: as wide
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
    in_view = jnp.abs(bearing) <= cfg.scanner.fov / 2.0
    dist = point_segment_distance(scan.points, pose[:2], goal)
    blocked = jnp.any(scan.hit & (dist < cfg.robot.radius + cfg.margins.corridor_margin))
    return in_view & ~blocked


def passage_width(gains: Gains, cfg: SimConfig) -> Array | float:
    """[m] the narrowest passage A3 and B1 accept.

    As printed (``margins.passage_margin`` None) the robot's diameter. With a margin m: R_D + radius + m,
    since the DRC path keeps R_D from the flank it turns around and the robot's body then reaches R_D + radius
    towards the other flank (docs/margins.md, `passage_margin`). Never below the diameter.
    """
    diameter = 2.0 * cfg.robot.radius
    if cfg.margins.passage_margin is None:
        return diameter
    return jnp.maximum(diameter, gains.RD + cfg.robot.radius + cfg.margins.passage_margin)


def heading_side_ok(pose: Array, points: Array, sides: Array, gains: Gains, cfg: SimConfig) -> Array:
    """(N,) bool: candidates the side guard keeps (all of them with ``margins.side_guard`` None, as printed).

    A candidate nearer to the robot than R_D + ``margins.side_guard`` must lie on its passing side of the
    robot's heading line: on the left for side +1, on the right for side -1. Near an arm end of a U seen
    end-on, the inside of the U appears as a free segment beside the arm end, and passing the same point
    on its other side would make the robot turn back into the arm it is rounding (docs/margins.md,
    `side_guard`).

    Args:
      pose: (3,) [m, m, rad] robot pose.
      points: (N, 2) [m] candidate points.
      sides: (N,) int32 their passing sides (+1 left, -1 right).
      gains: for R_D.
      cfg: static configuration.
    """
    if cfg.margins.side_guard is None:
        return jnp.ones(sides.shape, bool)
    rel = points - pose[:2]
    near = safe_norm(rel) < gains.RD + cfg.margins.side_guard
    return ~near | (sides == _heading_side(pose, rel))


def _heading_side(pose: Array, rel: Array) -> Array:
    """(...) int32: +1 where the offsets ``rel`` (..., 2) from the robot lie left of its heading, else -1."""
    heading = jnp.stack([jnp.cos(pose[2]), jnp.sin(pose[2])])
    return jnp.where(cross(heading, rel) >= 0.0, 1, -1).astype(jnp.int32)


def free_segment_candidates(scan: Scan, groups: Groups, cfg: SimConfig) -> Candidates:
    """Both flanking points of every free segment of the scanning line (the paper's Step A1;
    docs/method-notes.md, table row 4).

    The scan points are read as x and y rows, and each half of the slots (starts, ends) is built on its
    own (K,) rows: no (2K, 2) array of points is formed.
    """
    k = scan.hit.shape[0]
    idx = jnp.arange(k, dtype=jnp.int32)
    px, py = scan.points[:, 0], scan.points[:, 1]
    # Points of the edge beams at maximum range close the free segments at the field-of-view edges.
    right_edge = _edge_point(scan, 0, cfg)
    left_edge = _edge_point(scan, k - 1, cfg)
    last_hit_before = last_index(scan.hit)
    last_hit_before = jnp.concatenate([jnp.array([-1], jnp.int32), last_hit_before[:-1]])
    first_hit_after = next_index(scan.hit)
    first_hit_after = jnp.concatenate([first_hit_after[1:], jnp.array([k], jnp.int32)])

    def width(partner: Array, found: Array, edge: Array) -> Array:  # (K,) [m] to the partner point
        mate = jnp.clip(partner, 0, k - 1)
        dx = px - jnp.where(found, px[mate], edge[0])
        dy = py - jnp.where(found, py[mate], edge[1])
        return safe_norm(jnp.stack([dx, dy]), axis=0)

    # A group start with a gap on its right (every start but one at beam 0).
    start_ok = groups.start & (idx > 0)
    start_width = width(last_hit_before, last_hit_before >= 0, right_edge)
    # A group end with a gap on its left.
    end_ok = groups.end & (idx < k - 1)
    end_width = width(first_hit_after, first_hit_after < k, left_edge)
    return Candidates(
        side=jnp.concatenate([jnp.ones(k, jnp.int32), -jnp.ones(k, jnp.int32)]),
        gap=jnp.concatenate([idx, first_hit_after]),
        width=jnp.concatenate([start_width, end_width]),
        beam=jnp.concatenate([idx, idx]),
        valid=jnp.concatenate([start_ok, end_ok]),
    )


def _edge_point(scan: Scan, beam: int, cfg: SimConfig) -> Array:
    direction = jnp.stack([jnp.cos(scan.angles[beam]), jnp.sin(scan.angles[beam])])
    origin = scan.points[beam] - scan.ranges[beam] * direction
    return origin + cfg.scanner.max_range * direction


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
    |p_c p_tt| plus a diameter (docs/method-notes.md, 'Turning point (A2-B2)'), are compared point to
    point and point to the segment joining two consecutive corners of one group on the other side. A scan
    wider than 180 degrees (``Scanner.wide``) also sees corners behind the robot, which lie on both sides
    of the line's extension backwards; only those ahead along the line (a positive projection on it)
    count there.
    ``width`` [m] replaces the diameter as the narrowest passage (``passage_width``); None: the diameter,
    as printed.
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
    the sides of the corners are held as bit sets over the candidates (bit t: candidate t's line). The
    bit sets are built one candidate at a time by elementwise ORs on x and y rows of the corners (an int32
    sum over the candidates does not vectorise on XLA:CPU); a segment is on the sides both its corners are.
    """
    diameter = 2.0 * cfg.robot.radius
    narrowest = diameter if width is None else width  # [m] passages below this are too narrow
    xy = corners.points.T  # (2, M) x and y rows: the layout that keeps the kernels vectorised
    rel = xy - pose[:2, None]  # (2, M) [m] offsets of the corners from the robot
    reach = safe_norm(rel, axis=0)  # (M,) [m]
    m = xy.shape[1]
    num = targets.shape[0]
    assert num < 32, "one bit per candidate in an int32"
    bit = jnp.left_shift(1, jnp.arange(num, dtype=jnp.int32))  # (T,)
    left = right = jnp.zeros((m,), jnp.int32)
    for t in range(num):  # bit t of corner i: the side of candidate t's line where corner i lies
        line = targets[t] - pose[:2]
        near = corners.valid & (reach < safe_norm(line) + diameter)
        if cfg.scanner.wide:  # a scan that sees behind the robot: only the corners ahead along the line
            near = near & (dot(line[:, None], rel, axis=0) > 0.0)
        on_left = jnp.where(
            corners.beam == target_beams[t], sides[t] > 0, cross(line[:, None], rel, axis=0) >= 0.0
        )
        left = left | jnp.where(near & on_left, bit[t], 0)
        right = right | jnp.where(near & ~on_left, bit[t], 0)
    # Segment j joins corners j and j+1 of one group (none after the last corner): on a side of a line
    # where both its corners are.
    left_edge = jnp.append(jnp.where(dists.linked, left[:-1] & left[1:], 0), 0)
    right_edge = jnp.append(jnp.where(dists.linked, right[:-1] & right[1:], 0), 0)
    x, y = xy[0], xy[1]
    x_next, y_next = jnp.append(x[1:], x[-1]), jnp.append(y[1:], y[-1])

    def partner(j, narrow):
        # Corner j to every corner on the other side, segment j to every corner facing it.
        pj = jnp.stack([x[j], y[j]])[:, None]
        pj_next = jnp.stack([x_next[j], y_next[j]])[:, None]
        close_pair = safe_norm(xy - pj, axis=0) < narrowest  # (M,)
        close_edge = point_segment_distance(xy, pj, pj_next, axis=0) < narrowest  # (M,)
        across = left & right[j]  # corner i on the left, corner j on the right
        facing = (left & right_edge[j]) | (right & left_edge[j])
        return narrow | jnp.where(close_pair, across, 0) | jnp.where(close_edge, facing, 0)

    # Partners past the last valid corner add nothing: the loop stops there (the batch's busiest scan,
    # under vmap), not at the capacity.
    partners = jnp.max(jnp.where(corners.valid, jnp.arange(1, m + 1), 0))
    narrow = jax.lax.fori_loop(0, partners, partner, jnp.zeros((m,), jnp.int32))
    narrow = jax.lax.reduce(narrow, jnp.int32(0), jax.lax.bitwise_or, (0,))
    return (narrow & bit) != 0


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

    An intruder is a corner nearer to the robot than the candidate, ahead along the path
    (docs/method-notes.md, 'Turning point (A2-B2)'), closer to the straight path from the robot to the
    DRC tangent point than R_D. The candidate moves to the intruder
    nearest to it, passed on the side of the path where that corner lies; with ``margins.side_guard`` set, an
    intruder nearer than R_D + side_guard is passed on the side of the robot's heading where it lies.

    The corners' offsets from the robot and their distances do not change from one replacement to the
    next and are computed once, as x and y rows.

    Args:
      pose: (3,) [m, m, rad] robot pose.
      target: (2,) [m] the candidate.
      target_beam: () int32 its beam.
      side: () int32 its passing side (+1 left, -1 right).
      corners: this step's corners (M slots).
      gains: for R_D.
      cfg: static configuration.

    Returns:
      (point (2,) [m], beam () int32, side () int32): the turning point after B2.
    """
    xy = corners.points.T  # (2, M) x and y rows
    rel = xy - pose[:2, None]  # (2, M) [m] offsets of the corners from the robot
    reach = safe_norm(rel, axis=0)  # (M,) [m]

    def body(_, carry):
        point, beam, s = carry
        via, inside = drc_tangent(pose, point, s, gains.RD)
        path = via[:2] - pose[:2]
        dist_path = point_segment_distance(xy, pose[:2, None], via[:2, None], axis=0)
        intrude = (
            corners.valid
            & (corners.beam != beam)
            & (reach < safe_norm(point - pose[:2]))
            & (dot(rel, path[:, None], axis=0) > 0.0)
            & (dist_path < gains.RD)
            & ~inside
        )
        nearest, j = _first_min(jnp.where(intrude, safe_norm(xy - point[:, None], axis=0), jnp.inf))
        move = nearest < jnp.inf  # some corner intrudes
        corner = jnp.stack([xy[0, j], xy[1, j]])
        rel_j = corner - pose[:2]
        new_side = jnp.where(cross(path, rel_j) > 0.0, 1, -1).astype(jnp.int32)
        if cfg.margins.side_guard is not None:
            near = safe_norm(rel_j) < gains.RD + cfg.margins.side_guard
            new_side = jnp.where(near, _heading_side(pose, rel_j), new_side)
        return (
            jnp.where(move, corner, point),
            jnp.where(move, corners.beam[j], beam),
            jnp.where(move, new_side, s),
        )

    return jax.lax.fori_loop(0, cfg.search.path_test_iterations, body, (target, target_beam, side))


def path_clear(pose: Array, point: Array, side: Array, scan: Scan, gains: Gains, cfg: SimConfig) -> Array:
    """Body-clearance test of a turning point (``margins.body_clearance`` set): () bool, the path is clear.

    B2 keeps R_D between the straight path to the DRC tangent point and the corners nearer than the
    turning point, but the robot's body is not a point and an obstacle's face between two corners, or a
    corner a little beyond the turning point, can come closer. The path is clear when no scan return
    ahead of the robot lies within radius + ``margins.body_clearance`` of the segment from the robot to the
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
    near_path = (
        point_segment_distance(scan.points, pose[:2], via[:2]) < cfg.robot.radius + cfg.margins.body_clearance
    )
    rounded = safe_norm(scan.points - point) < gains.RD
    blocked = scan.hit & near_path & (dot(rel, path) > 0.0) & ~rounded
    return inside | ~jnp.any(blocked)


def _quantise(length: Array) -> Array:
    """Lengths as int32 multiples of _TIE (exact ties for lengths equal to within rounding)."""
    return jnp.round(jnp.minimum(length, 1e5) / _TIE).astype(jnp.int32)


def _first_min(values: Array) -> tuple[Array, Array]:
    """Minimum of a float array along its last axis, and the first index where it is reached (int32).

    The index is ``jnp.argmin``'s for values without NaN. It is found by two plain minima (the second over
    the indices, held as floats: exact below 2**24) because XLA:CPU vectorises a float minimum but neither
    the paired value-and-index reduction of ``argmin`` nor an int32 minimum, which run 3-8x slower.
    """
    least = jnp.min(values, axis=-1)
    n = values.shape[-1]
    index = jnp.arange(n, dtype=values.dtype)
    first = jnp.min(jnp.where(values == least[..., None], index, n), axis=-1)
    return least, first.astype(jnp.int32)


def _segment_tries(gap: Array, cost: Array, alive: Array, cfg: SimConfig) -> tuple[Array, Array]:
    """A2's order of tries: the cheapest candidate, then the cheapest of the other free segments, and so on.

    Args:
      gap: (N,) int32 free segment of each candidate.
      cost: (N,) float32 quantised detour lengths (``_quantise``), as floats (exact: see ``search``).
      alive: (N,) bool candidates that may be tried.
      cfg: static configuration (``max_segment_tries``).

    Returns:
      (tries, live): (T,) int32 candidate of each try (cheapest detour, lowest slot on ties) and (T,) bool
      whether it names a candidate (False once every free segment has been tried).
    """

    def next_try(alive, _):
        least, i = _first_min(jnp.where(alive, cost, _NEVER))
        return alive & (gap != gap[i]), (i, least < _NEVER)

    _, (tries, live) = jax.lax.scan(next_try, alive, None, length=cfg.search.max_segment_tries)
    return tries, live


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
    """One turning-point decision for one robot (the paper's sections 2-3).

    Every decision of the search is piecewise constant in the scan: the turning point is always a scan
    point (a corner, an end point of a free segment or of the scan) or the goal. So the decisions are made
    on the inputs without their derivatives (``_decide``), where loops may stop once the batch is done,
    and the turning point is then read from the scan's points, which carry the derivative.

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
    decision = _decide(*jax.lax.stop_gradient((pose, goal, scan, corners, groups, memory, gains)), cfg)
    # Named, so that a rematerialised step can keep these few integers instead of recomputing them.
    beam, side, mode, memory = jax.tree.map(lambda x: checkpoint_name(x, DECISION), decision)
    return TurningPoint(
        point=jnp.where(mode == MODE_STRAIGHT, goal, scan.points[beam]),
        side=side,
        mode=mode,
        memory=memory,
    )


def _decide(
    pose: Array,
    goal: Array,
    scan: Scan,
    corners: Corners,
    groups: Groups,
    memory: Array,
    gains: Gains,
    cfg: SimConfig,
) -> tuple[Array, Array, Array, Array]:
    """``search``'s decisions: (beam of the turning point, its side, the mode, the updated memory)."""
    straight = corridor_free(pose, goal, scan, cfg) | ~jnp.any(scan.hit)
    cand = free_segment_candidates(scan, groups, cfg)
    # The two slots of a beam are one point: detours per beam, on x and y rows, serve both halves. The
    # quantised lengths are integer-valued float32 roundings below 2**30, which float32 holds exactly: as
    # floats they compare as the integers do, and their minima are vectorised (``_first_min``).
    xy = scan.points.T  # (2, K)
    beam_detour = _quantise(
        safe_norm(xy - pose[:2, None], axis=0) + safe_norm(goal[:, None] - xy, axis=0)
    ).astype(jnp.float32)
    detour = jnp.concatenate([beam_detour, beam_detour])
    width = passage_width(gains, cfg)
    alive0 = cand.valid & (cand.width > width)
    if cfg.margins.side_guard is not None:
        k = scan.hit.shape[0]
        alive0 = alive0 & jnp.concatenate(
            [
                heading_side_ok(pose, scan.points, cand.side[:k], gains, cfg),
                heading_side_ok(pose, scan.points, cand.side[k:], gains, cfg),
            ]
        )
    dists = corner_distances(corners)

    # A2-B1: candidates are tried in detour order, each failed test dropping its free segment, so the tried
    # candidates are the best of each free segment in turn whatever the tests say: pick them first, then
    # test them side by side and take the first that passes.
    tries, live = _segment_tries(cand.gap, detour, alive0, cfg)
    beams, sides = cand.beam[tries], cand.side[tries]
    narrow = passages_too_narrow(
        pose,
        scan.points[beams],
        beams,
        sides,
        corners,
        dists,
        cfg,
        None if cfg.margins.passage_margin is None else width,
    )
    accept = live & ~narrow
    if cfg.margins.body_clearance is None:
        found = jnp.any(accept)
        pick = jnp.argmax(accept)
        _, beam, side = path_test(
            pose, scan.points[beams[pick]], beams[pick], sides[pick], corners, gains, cfg
        )
    else:
        beam, side, found = _first_clear(pose, scan, corners, beams, sides, accept, gains, cfg)

    # Local minimum: the extreme returned points, on the remembered side once one is chosen.
    k = scan.hit.shape[0]
    idx = jnp.arange(k, dtype=jnp.int32)
    left_beam = jnp.max(jnp.where(scan.hit, idx, -1)).clip(0)
    right_beam = jnp.min(jnp.where(scan.hit, idx, k)).clip(max=k - 1)
    left_end, right_end = scan.points[left_beam], scan.points[right_beam]
    left_cost = _quantise(safe_norm(left_end - pose[:2]) + safe_norm(goal - left_end))
    right_cost = _quantise(safe_norm(right_end - pose[:2]) + safe_norm(goal - right_end))
    fresh = jnp.where(left_cost <= right_cost, LEFT, RIGHT)
    escape = jnp.where(memory != 0, memory, fresh).astype(jnp.int32)
    # Escaping around the left end keeps it on the robot's right, and the other way round.
    minimum_beam = jnp.where(escape == LEFT, left_beam, right_beam)
    minimum_side = -escape

    mode = jnp.where(straight, MODE_STRAIGHT, jnp.where(found, MODE_TURNING, MODE_LOCAL_MINIMUM))
    is_min = mode == MODE_LOCAL_MINIMUM
    return (
        jnp.where(is_min, minimum_beam, beam).astype(jnp.int32),
        jnp.where(is_min, minimum_side, side).astype(jnp.int32),
        mode.astype(jnp.int32),
        jnp.where(straight, 0, jnp.where(is_min, escape, memory)).astype(jnp.int32),
    )


#: Accepted tries that go through B2 and the body test side by side, per round of ``_first_clear``.
CLEAR_SLOTS = 2


def _first_clear(
    pose: Array,
    scan: Scan,
    corners: Corners,
    beams: Array,
    sides: Array,
    accept: Array,
    gains: Gains,
    cfg: SimConfig,
) -> tuple[Array, Array, Array]:
    """B2 and the body test (``margins.body_clearance``) on the tries B1 accepted, in order, until one clears.

    The accepted tries are packed in order and taken ``CLEAR_SLOTS`` at a time; the loop ends once a path
    clears or every accepted try has failed (then there is no passage: a local minimum). The first
    accepted try nearly always clears, so a batch usually runs one round instead of B2 for every try.

    Args:
      pose: (3,) robot pose.
      scan, corners: this step's scan and corners.
      beams, sides: (T,) beam and passing side of each try.
      accept: (T,) bool tries that B1 accepted.
      gains: for R_D.
      cfg: static configuration.

    Returns:
      (beam () int32, side () int32, found () bool): the turning point after B2 of the first accepted try
      whose path clears the scan.
    """
    num = accept.shape[0]
    order, _ = pack_indices(accept, num)  # accepted tries first, in try order
    count = jnp.sum(accept)
    slots = jnp.arange(CLEAR_SLOTS)

    def one(b, s):
        point, beam, side = path_test(pose, scan.points[b], b, s, corners, gains, cfg)
        return beam, side, path_clear(pose, point, side, scan, gains, cfg)

    def unfinished(carry):
        start, found, _, _ = carry
        return ~found & (start < count)

    def round_(carry):
        start, found, beam, side = carry
        at = start + slots
        pick = order[jnp.minimum(at, num - 1)]
        new_beams, new_sides, clear = jax.vmap(one)(beams[pick], sides[pick])
        clear = clear & (at < count)
        first = jnp.argmax(clear)
        return (
            start + CLEAR_SLOTS,
            jnp.any(clear),
            jnp.where(jnp.any(clear), new_beams[first], beam),
            jnp.where(jnp.any(clear), new_sides[first], side),
        )

    zero = jnp.zeros((), jnp.int32)
    _, found, beam, side = jax.lax.while_loop(
        unfinished, round_, (zero, jnp.array(False), beams[0], sides[0])
    )
    return beam, side, found


def parse_settings(text: str) -> dict[str, float | None]:
    """Planner margins named on a command line (``--settings``).

    ``text`` is a set name, "paper" (every margin off, the method as printed) or "default" (``SimConfig``'s
    defaults), optionally followed by ",FIELD=VALUE" overrides of single margins, VALUE in metres
    (seconds for ``minimum_patience``, m/s for ``turn_hold``) or "off" (the field's paper value):
    ``default,side_guard=off`` or ``paper,corridor_margin=0.05``.

    Returns:
      ``{field: value}`` for every margin field, for ``cfg.replace(**...)``.

    Raises:
      ValueError: an unknown set or field, or a value that is not a number from 0 to its limit or "off"
        (``world.MAX_HORIZON`` seconds for ``minimum_patience``, ``world.COORDINATE_LIMIT`` metres or
        metres per second for the others: they run in float32 and int32 step counts).
    """
    import math

    from turnpoint_jax.types import PAPER_SETTINGS, SETTINGS
    from turnpoint_jax.world import COORDINATE_LIMIT, MAX_HORIZON

    name, *overrides = [part.strip() for part in text.split(",")]
    if name not in SETTINGS:
        raise ValueError(f"unknown settings {name!r} (known: {', '.join(SETTINGS)})")
    values = dict(SETTINGS[name])
    given = set()
    for item in overrides:
        field, sep, raw = item.partition("=")
        field = field.strip()
        if not sep or field not in PAPER_SETTINGS:
            known = ", ".join(PAPER_SETTINGS)
            raise ValueError(f"expected FIELD=VALUE with FIELD one of {known}, got {item!r}")
        if field in given:
            raise ValueError(f"{field} given twice")
        given.add(field)
        raw = raw.strip()
        if raw == "off":
            values[field] = PAPER_SETTINGS[field]
            continue
        try:
            value = float(raw)
        except ValueError:
            value = math.nan
        limit = MAX_HORIZON if field == "minimum_patience" else COORDINATE_LIMIT
        if not 0.0 <= value <= limit:  # False for NaN too
            unit = {"minimum_patience": "seconds", "turn_hold": "m/s"}.get(field, "metres")
            raise ValueError(f"{field}: expected {unit} from 0 to {limit:g}, or 'off', got {raw!r}")
        values[field] = value
    return values


def format_settings(values: dict[str, float | None]) -> str:
    """The ``--settings`` text of planner margins ``values`` (every margin field): a set name and the
    overrides of the fields that differ from it, from whichever of "default" and "paper" needs fewer
    ("default" on a tie). ``parse_settings`` reads it back to ``values`` exactly.
    """
    from turnpoint_jax.types import SETTINGS

    texts = []
    for name in ("default", "paper"):
        base = SETTINGS[name]
        overrides = [
            f"{field}={'off' if value is None else repr(float(value))}"
            for field, value in values.items()
            if value != base[field]
        ]
        texts.append(",".join([name, *overrides]))
    return min(texts, key=lambda t: t.count(","))  # min keeps the first of equals: "default"
