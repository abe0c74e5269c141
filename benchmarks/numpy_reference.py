"""A plain-numpy reading of the scanner and of one control step, vectorised over worlds (float64).

It follows the paper as docs/method-notes.md reads it and the documented choices of the JAX modules
(``raycast``, ``corners``, ``turning_point``, ``velocity``, ``control``, ``robot``, ``rollout.step``) with
numpy's own idioms: running extrema are ``np.maximum.accumulate``, argmins are ``np.argmin`` along an
axis, and every loop is over a small static count (obstacles, split rounds, tries, corners) with the
worlds as the vector axis.
It serves two purposes: the speed baseline of ``turnpoint bench`` (run in the same process), and an
independent check of the JAX step (``tests/test_numpy_reference.py``).

Arrays carry a leading world axis B. A world is a dict of numpy arrays (``world_arrays``), a state a
dict with the ``SimState`` fields the step needs (``state_arrays``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from turnpoint_jax.types import MODE_LOCAL_MINIMUM, MODE_STRAIGHT, MODE_TURNING, SimConfig

LEFT, RIGHT = 1, -1  # remembered local-minimum sides (as turning_point.LEFT / RIGHT)
_TIE = 1e-4  # [m] detour lengths are compared in whole steps of this size (turning_point._TIE)
_NEVER = 2**30
_SAME_POINT = 0.05  # [m] a turning point this close to the last one is the same one (rollout)
_EXP_CLIP = 10.0  # control.heading_gain's clip of |e3|
_FAR = 1e4  # velocity.sigmoid_field's stand-in for an infinite distance
_PARALLEL_EPS = 1e-12


def world_arrays(world) -> dict[str, np.ndarray]:
    """A batched ``World`` (leading axis B) as a dict of float64 / bool numpy arrays."""
    out = {}
    for name, value in zip(world._fields, world, strict=True):
        a = np.asarray(value)
        out[name] = a if a.dtype == bool else a.astype(np.float64)
    return out


def state_arrays(state) -> dict[str, np.ndarray]:
    """A batched ``SimState`` of the turning-point planner as one flat dict of numpy arrays (floats as
    float64): the robot's and the metrics' fields, the planner's remembered side (``memory``) and the key."""
    fields = {**state.robot._asdict(), **state.metrics._asdict()}
    fields.update(memory=state.planner.memory, key=state.key)
    out = {}
    for name, value in fields.items():
        a = np.asarray(value)
        out[name] = a.astype(np.float64) if np.issubdtype(a.dtype, np.floating) else a
    return out


def gains_dict(gains) -> dict[str, float]:
    """``Gains`` (scalars) as Python floats."""
    return {k: float(v) for k, v in zip(gains._fields, gains, strict=True)}


# ---------------------------------------------------------------------------------------------
# Small geometry on (..., 2) arrays.


def _norm(v: np.ndarray) -> np.ndarray:
    return np.sqrt(v[..., 0] ** 2 + v[..., 1] ** 2)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]


def _wrap(a: np.ndarray) -> np.ndarray:
    """Wrap to (-pi, pi]."""
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def _atan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.arctan2(y, x)  # numpy's atan2(0, 0) is 0, as geometry.safe_atan2


def _point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points p to segments [a, b] (2-vectors on the last axis, broadcast)."""
    ab = b - a
    len2 = _dot(ab, ab)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(len2 > 0.0, _dot(p - a, ab) / np.where(len2 > 0.0, len2, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    return _norm(p - (a + t[..., None] * ab))


def _take(a: np.ndarray, index: np.ndarray) -> np.ndarray:
    """a[b, index[b, ...]] for a (B, n, ...) array and a (B, ...) integer index."""
    b = np.arange(a.shape[0]).reshape((-1,) + (1,) * (index.ndim - 1))
    return a[b, index]


def _last_index(mask: np.ndarray) -> np.ndarray:
    """(B, n) index of the last True at or before each position (-1 where none)."""
    idx = np.arange(mask.shape[-1])
    return np.maximum.accumulate(np.where(mask, idx, -1), axis=-1)


def _next_index(mask: np.ndarray) -> np.ndarray:
    """(B, n) index of the first True at or after each position (n where none)."""
    n = mask.shape[-1]
    idx = np.arange(n)
    return np.minimum.accumulate(np.where(mask, idx, n)[..., ::-1], axis=-1)[..., ::-1]


# ---------------------------------------------------------------------------------------------
# The scanner (docs/method-notes.md, 'Sensor and scan').


def beam_offsets(cfg: SimConfig) -> np.ndarray:
    """(K,) [rad] beam angles relative to the heading, the robot's right first."""
    if cfg.scanner.num_beams == 1:
        return np.zeros(1)
    return np.linspace(-cfg.scanner.fov / 2.0, cfg.scanner.fov / 2.0, cfg.scanner.num_beams)


def raycast(pose: np.ndarray, world: dict[str, np.ndarray], cfg: SimConfig) -> dict[str, np.ndarray]:
    """Scans of B robots, one per world: exact ray/segment and ray/circle intersections (no noise).

    Args:
      pose: (B, 3) [m, m, rad].
      world: ``world_arrays`` of B worlds.
      cfg: beams, field of view, max range.

    Returns:
      ``{"ranges": (B, K), "hit": (B, K), "angles": (B, K), "points": (B, K, 2)}``.
    """
    angles = pose[:, 2:3] + beam_offsets(cfg)[None, :]  # (B, K)
    dx, dy = np.cos(angles), np.sin(angles)
    ox, oy = pose[:, 0:1], pose[:, 1:2]
    best = np.full(angles.shape, np.inf)
    seg = world["segments"]
    # One obstacle at a time over every world and beam: (B, K) arrays, no (B, K, S) block.
    for j in range(seg.shape[1]):
        ax, ay = seg[:, j, 0, 0:1], seg[:, j, 0, 1:2]
        ex, ey = seg[:, j, 1, 0:1] - ax, seg[:, j, 1, 1:2] - ay
        wx, wy = ax - ox, ay - oy
        # o + t d = a + u e  <=>  t d - u e = a - o, by Cramer's rule.
        det = dx * ey - dy * ex
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (wx * ey - wy * ex) / det
            u = (wx * dy - wy * dx) / det
        ok = world["segment_valid"][:, j : j + 1] & (np.abs(det) > _PARALLEL_EPS)
        ok &= (t >= 0.0) & (u >= 0.0) & (u <= 1.0)
        best = np.where(ok & (t < best), t, best)
    circ = world["circles"]
    for j in range(circ.shape[1]):
        px, py = ox - circ[:, j, 0:1], oy - circ[:, j, 1:2]
        c = px * px + py * py - circ[:, j, 2:3] ** 2
        b = dx * px + dy * py
        disc = b * b - c
        root = np.sqrt(np.maximum(disc, 0.0))
        t = np.where(c > 0.0, -b - root, -b + root)  # entering from outside, leaving from inside
        ok = world["circle_valid"][:, j : j + 1] & (disc >= 0.0) & (t >= 0.0)
        best = np.where(ok & (t < best), t, best)
    hit = best < cfg.scanner.max_range
    ranges = np.where(hit, best, cfg.scanner.max_range)
    points = np.stack([ox + ranges * dx, oy + ranges * dy], axis=-1)
    return {"ranges": ranges, "hit": hit, "angles": angles, "points": points}


# ---------------------------------------------------------------------------------------------
# Groups and corners (the paper's Step A1).


def find_groups(scan: dict[str, np.ndarray], cfg: SimConfig) -> dict[str, np.ndarray]:
    """Group starts, ends and ids (B, K): consecutive returns closer than the break distance."""
    hit, p = scan["hit"], scan["points"]
    b = hit.shape[0]
    gap = _norm(p[:, 1:] - p[:, :-1]) > cfg.search.break_distance
    false, true = np.zeros((b, 1), bool), np.ones((b, 1), bool)
    prev_hit = np.concatenate([false, hit[:, :-1]], axis=1)
    next_hit = np.concatenate([hit[:, 1:], false], axis=1)
    start = hit & (~prev_hit | np.concatenate([true, gap], axis=1))
    end = hit & (~next_hit | np.concatenate([gap, true], axis=1))
    return {"start": start, "end": end, "group": np.where(hit, _last_index(start), -1)}


def corner_mask(scan: dict[str, np.ndarray], groups: dict[str, np.ndarray], cfg: SimConfig) -> np.ndarray:
    """(B, K) corners: group ends and the splits of ``cfg.search.split_iterations`` rounds of end-point fit.

    In a round every piece (the returns strictly between two consecutive corners) is split at its point
    farthest from the chord joining its corners, if that point is farther than ``split_threshold``; the
    first farthest point where several tie.
    """
    hit, p = scan["hit"], scan["points"]
    b, k = hit.shape
    corner = groups["start"] | groups["end"]
    for _ in range(cfg.search.split_iterations):
        prev_c, next_c = _last_index(corner), _next_index(corner)
        inside = hit & ~corner & (prev_c >= 0) & (next_c < k)
        a = _take(p, np.clip(prev_c, 0, k - 1))
        c = _take(p, np.clip(next_c, 0, k - 1))
        chord = c - a
        length = _norm(chord)
        with np.errstate(invalid="ignore", divide="ignore"):
            line = np.abs(_cross(chord, p - a)) / np.where(length > 0.0, length, 1.0)
        dist = np.where(length > 0.0, line, _norm(p - a))
        dist = np.where(inside & (dist > cfg.search.split_threshold), dist, -1.0)
        # Pieces are runs of beams in scan order, numbered by their first corner (prev_c, nondecreasing),
        # so a running maximum of (piece, distance) restarts at each piece; at a piece's last point it is
        # the piece's farthest distance, first reached where the running maximum rises to it.
        key = (prev_c + 1) * 64.0 + dist  # distances are below 32 m: pieces never overlap
        running = np.maximum.accumulate(key, axis=1)
        rises = key > np.concatenate([np.full((b, 1), -np.inf), running[:, :-1]], axis=1)
        piece_max = _take(running, np.clip(next_c - 1, 0, k - 1))
        corner = corner | ((dist > 0.0) & rises & (key == piece_max))
    return corner


def extract_corners(
    scan: dict[str, np.ndarray], cfg: SimConfig
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Corners packed in scan order into ``cfg.search.max_corners`` slots (points, beam, group, valid)."""
    groups = find_groups(scan, cfg)
    mask = corner_mask(scan, groups, cfg)
    b, k = mask.shape
    m = cfg.search.max_corners
    # Stable sort puts the corners' beams first, in scan order.
    order = np.argsort(~mask, axis=1, kind="stable")[:, :m]
    if order.shape[1] < m:
        order = np.concatenate([order, np.zeros((b, m - order.shape[1]), order.dtype)], axis=1)
    valid = np.arange(m)[None, :] < mask.sum(axis=1, keepdims=True)
    beam = np.where(valid, order, 0)
    corners = {
        "points": _take(scan["points"], beam),
        "beam": beam,
        "group": np.where(valid, _take(groups["group"], beam), -1),
        "valid": valid,
    }
    return corners, groups


# ---------------------------------------------------------------------------------------------
# The turning-point search (the paper's sections 2-3; docs/method-notes.md, 'Straight motion' and
# 'Turning point (A2-B2)').


def _quantise(length: np.ndarray) -> np.ndarray:
    return np.round(np.minimum(length, 1e5) / _TIE).astype(np.int64)


def _heading_side(pose: np.ndarray, rel: np.ndarray) -> np.ndarray:
    """+1 where offsets rel (B, ..., 2) lie left of the heading of pose (B, 3), else -1."""
    heading = np.stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])], axis=-1)
    heading = heading.reshape((heading.shape[0],) + (1,) * (rel.ndim - 2) + (2,))
    return np.where(_cross(heading, rel) >= 0.0, 1, -1)


def _passage_width(gains: dict[str, float], cfg: SimConfig) -> float:
    diameter = 2.0 * cfg.robot.radius
    if cfg.margins.passage_margin is None:
        return diameter
    return max(diameter, gains["RD"] + cfg.robot.radius + cfg.margins.passage_margin)


def drc_tangent(
    pose: np.ndarray, centre: np.ndarray, side: np.ndarray, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """Via pose (B, 3) on the DRC of ``centre`` (B, 2) passed on ``side`` (B,), and ``inside`` (B,)."""
    rel = centre - pose[:, :2]
    d = _norm(rel)
    phi = _atan2(rel[:, 1], rel[:, 0])
    inside = d <= radius
    alpha = np.arcsin(np.clip(radius / np.where(d > 0.0, d, 1.0), 0.0, 1.0))
    heading = phi - side * alpha
    reach = np.sqrt(np.maximum(d * d - radius * radius, 0.0))
    tangent = pose[:, :2] + reach[:, None] * np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    out = phi + np.pi
    on_circle = centre + radius * np.stack([np.cos(out), np.sin(out)], axis=-1)
    xy = np.where(inside[:, None], on_circle, tangent)
    th = _wrap(np.where(inside, out + side * (np.pi / 2.0), heading))
    return np.concatenate([xy, th[:, None]], axis=1), inside


def _passages_too_narrow(pose, targets, target_beams, sides, corners, narrowest, cfg) -> np.ndarray:
    """(B, T) B1: a corner on one side of the line p_c p_tt closer than ``narrowest`` to a corner or a
    corner-to-corner segment of one group on the other side (corners nearer than |p_c p_tt| + diameter).
    """
    diameter = 2.0 * cfg.robot.radius
    p, valid = corners["points"], corners["valid"]  # (B, M, 2), (B, M)
    rel = p - pose[:, None, :2]
    line = targets - pose[:, None, :2]  # (B, T, 2)
    near = valid[:, None, :] & (_norm(rel)[:, None, :] < _norm(line)[:, :, None] + diameter)  # (B, T, M)
    own = corners["beam"][:, None, :] == target_beams[:, :, None]
    left = np.where(own, (sides > 0)[:, :, None], _cross(line[:, :, None, :], rel[:, None, :, :]) >= 0.0)
    on_left, on_right = near & left, near & ~left
    linked = valid[:, :-1] & valid[:, 1:] & (corners["group"][:, :-1] == corners["group"][:, 1:])
    pad = np.zeros(on_left.shape[:2] + (1,), bool)
    seg_left = np.concatenate([linked[:, None] & on_left[:, :, :-1] & on_left[:, :, 1:], pad], axis=2)
    seg_right = np.concatenate([linked[:, None] & on_right[:, :, :-1] & on_right[:, :, 1:], pad], axis=2)
    # Corner i to corner j, and corner i to segment j (corners j and j+1), for every world: (B, M, M).
    pair = _norm(p[:, :, None, :] - p[:, None, :, :]) < narrowest
    p_next = np.concatenate([p[:, 1:], p[:, -1:]], axis=1)
    edge = _point_segment(p[:, :, None, :], p[:, None, :, :], p_next[:, None, :, :]) < narrowest
    across = on_left[:, :, :, None] & on_right[:, :, None, :] & pair[:, None]
    facing = (on_left[:, :, :, None] & seg_right[:, :, None, :]) | (
        on_right[:, :, :, None] & seg_left[:, :, None, :]
    )
    return np.any(across | (facing & edge[:, None]), axis=(2, 3))


def _path_test(pose, point, beam, side, corners, gains, cfg):
    """B2 on (B,) candidates: move to the intruding corner nearest the candidate, at most N times."""
    rd = gains["RD"]
    p, valid = corners["points"], corners["valid"]
    rel = p - pose[:, None, :2]
    for _ in range(cfg.search.path_test_iterations):
        via, inside = drc_tangent(pose, point, side, rd)
        path = via[:, :2] - pose[:, :2]
        dist_path = _point_segment(p, pose[:, None, :2], via[:, None, :2])
        intrude = (
            valid
            & (corners["beam"] != beam[:, None])
            & (_norm(rel) < _norm(point - pose[:, :2])[:, None])
            & (_dot(rel, path[:, None, :]) > 0.0)
            & (dist_path < rd)
            & ~inside[:, None]
        )
        j = np.argmin(np.where(intrude, _norm(p - point[:, None, :]), np.inf), axis=1)
        move = intrude.any(axis=1)
        rel_j = _take(rel, j)
        new_side = np.where(_cross(path, rel_j) > 0.0, 1, -1)
        if cfg.margins.side_guard is not None:
            close = _norm(rel_j) < rd + cfg.margins.side_guard
            new_side = np.where(close, _heading_side(pose, rel_j[:, None, :])[:, 0], new_side)
        point = np.where(move[:, None], _take(p, j), point)
        beam = np.where(move, _take(corners["beam"], j), beam)
        side = np.where(move, new_side, side)
    return point, beam, side


def search(pose, goal, scan, corners, groups, memory, gains, cfg) -> dict[str, np.ndarray]:
    """The turning point (the goal in straight mode), its side, the mode and the memory, each (B, ...)."""
    hit, pts = scan["hit"], scan["points"]
    b, k = hit.shape
    idx = np.arange(k)
    # Straight motion (the paper's section 2; docs/method-notes.md, 'Straight motion'): the goal in view
    # and the corridor to it free.
    bearing = _wrap(_atan2(goal[:, 1] - pose[:, 1], goal[:, 0] - pose[:, 0]) - pose[:, 2])
    in_view = np.abs(bearing) <= cfg.scanner.fov / 2.0
    dist = _point_segment(pts, pose[:, None, :2], goal[:, None, :])
    blocked = np.any(hit & (dist < cfg.robot.radius + cfg.margins.corridor_margin), axis=1)
    straight = (in_view & ~blocked) | ~hit.any(axis=1)

    # Candidates: both flanks of every free segment (Step A1; docs/method-notes.md, table row 4); K group
    # starts then K group ends.
    def edge_point(beam):
        ang = scan["angles"][:, beam]
        d = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
        origin = pts[:, beam] - scan["ranges"][:, beam : beam + 1] * d
        return origin + cfg.scanner.max_range * d

    before = np.concatenate([np.full((b, 1), -1), _last_index(hit)[:, :-1]], axis=1)
    after = np.concatenate([_next_index(hit)[:, 1:], np.full((b, 1), k)], axis=1)
    start_partner = np.where(
        (before >= 0)[..., None], _take(pts, np.clip(before, 0, k - 1)), edge_point(0)[:, None]
    )
    end_partner = np.where(
        (after < k)[..., None], _take(pts, np.clip(after, 0, k - 1)), edge_point(k - 1)[:, None]
    )
    cand_pts = np.concatenate([pts, pts], axis=1)
    cand_side = np.concatenate([np.ones((b, k), int), -np.ones((b, k), int)], axis=1)
    cand_gap = np.concatenate([np.broadcast_to(idx, (b, k)), after], axis=1)
    cand_beam = np.concatenate([np.broadcast_to(idx, (b, k))] * 2, axis=1)
    width = _norm(cand_pts - np.concatenate([start_partner, end_partner], axis=1))
    cand_valid = np.concatenate([groups["start"] & (idx > 0), groups["end"] & (idx < k - 1)], axis=1)

    # A2-A3: detour order over wide-enough free segments; a failed test drops the whole free segment.
    detour = _quantise(_norm(cand_pts - pose[:, None, :2]) + _norm(goal[:, None, :] - cand_pts))
    narrowest = _passage_width(gains, cfg)
    alive = cand_valid & (width > narrowest)
    if cfg.margins.side_guard is not None:
        rel = cand_pts - pose[:, None, :2]
        close = _norm(rel) < gains["RD"] + cfg.margins.side_guard
        alive &= ~close | (cand_side == _heading_side(pose, rel))
    tries, live = [], []
    for _ in range(cfg.search.max_segment_tries):
        i = np.argmin(np.where(alive, detour, _NEVER), axis=1)
        tries.append(i)
        live.append(alive.any(axis=1))
        alive = alive & (cand_gap != _take(cand_gap, i)[:, None])
    tries, live = np.stack(tries, axis=1), np.stack(live, axis=1)  # (B, T)
    # B1 on the tried candidates; the first that passes is taken.
    b1_width = 2.0 * cfg.robot.radius if cfg.margins.passage_margin is None else narrowest
    narrow = _passages_too_narrow(
        pose, _take(cand_pts, tries), _take(cand_beam, tries), _take(cand_side, tries), corners, b1_width, cfg
    )
    accept = live & ~narrow
    found = accept.any(axis=1)
    pick = np.where(found, _take(tries, np.argmax(accept, axis=1)), 0)
    point, _, side = _path_test(
        pose, _take(cand_pts, pick), _take(cand_beam, pick), _take(cand_side, pick), corners, gains, cfg
    )

    # Local minimum: the extreme returned points, the remembered side once one is chosen (weight method).
    left_end = _take(pts, np.clip(np.max(np.where(hit, idx, -1), axis=1), 0, None))
    right_end = _take(pts, np.clip(np.min(np.where(hit, idx, k), axis=1), None, k - 1))
    left_cost = _quantise(_norm(left_end - pose[:, :2]) + _norm(goal - left_end))
    right_cost = _quantise(_norm(right_end - pose[:, :2]) + _norm(goal - right_end))
    escape = np.where(memory != 0, memory, np.where(left_cost <= right_cost, LEFT, RIGHT))
    minimum_point = np.where((escape == LEFT)[:, None], left_end, right_end)

    mode = np.where(straight, MODE_STRAIGHT, np.where(found, MODE_TURNING, MODE_LOCAL_MINIMUM))
    is_min = mode == MODE_LOCAL_MINIMUM
    return {
        "point": np.where(straight[:, None], goal, np.where(is_min[:, None], minimum_point, point)),
        "side": np.where(is_min, -escape, side),
        "mode": mode,
        "memory": np.where(straight, 0, np.where(is_min, escape, memory)),
    }


# ---------------------------------------------------------------------------------------------
# Velocity field, controller, robot (the paper's sections 4-5; docs/method-notes.md, 'Robot').


def _field(K: float, a: float, d: np.ndarray) -> np.ndarray:
    d = np.where(np.isfinite(d), d, _FAR)
    return 2.0 / (1.0 + K * np.exp(-np.clip(a * d, -50.0, 50.0)))


def plan(pose, memory, scan, world, gains, cfg) -> dict[str, np.ndarray]:
    """Search, next via pose and the next heading velocities (v_nv, w_nv) of B robots."""
    corners, groups = extract_corners(scan, cfg)
    tp = search(pose, world["goal"], scan, corners, groups, memory, gains, cfg)
    straight = tp["mode"] == MODE_STRAIGHT
    to_goal = world["goal"] - pose[:, :2]
    goal_via = np.concatenate([world["goal"], _atan2(to_goal[:, 1], to_goal[:, 0])[:, None]], axis=1)
    drc_via, inside = drc_tangent(pose, tp["point"], tp["side"], gains["RD"])
    via = np.where(straight[:, None], goal_via, drc_via)
    d_ct = np.where(straight, np.inf, _norm(tp["point"] - pose[:, :2]))
    g = gains
    d_ci, d_cg = _norm(pose[:, :2] - world["start"][:, :2]), _norm(to_goal)
    v_n = g["Vmax"] * (_field(g["Ki"], g["Ka"], d_ci) + _field(g["Kg"], g["Kd"], d_cg) - 3.0)
    v_o = g["Vmax"] * (_field(g["Ktp"], g["Kdc"], d_ct) - 1.0)
    v_nv = np.maximum(0.0, v_n + v_o - g["Vmax"])
    w_nv = np.where(inside & ~straight, tp["side"] * v_nv / g["RD"], 0.0)
    return {"via": via, "v_nv": v_nv, "w_nv": w_nv, **tp}


def clearance(position: np.ndarray, world: dict[str, np.ndarray], radius: float) -> np.ndarray:
    """(B,) signed distance between the robot's disc and the nearest obstacle."""
    seg = world["segments"]
    d = _point_segment(position[:, None, :], seg[:, :, 0], seg[:, :, 1])
    d = np.where(world["segment_valid"], d, np.inf).min(axis=1)
    c = world["circles"]
    dc = _norm(position[:, None, :] - c[:, :, :2]) - c[:, :, 2]
    dc = np.where(world["circle_valid"], dc, np.inf).min(axis=1)
    return np.minimum(d, dc) - radius


def step(
    state: dict[str, np.ndarray], world: dict[str, np.ndarray], gains: dict[str, float], cfg: SimConfig
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """One control period of B robots (``rollout.step`` for the turning-point planner, no range noise).

    Args:
      state: ``state_arrays`` of a batched ``SimState`` (the PRNG key is passed through).
      world: ``world_arrays`` of the B worlds.
      gains: ``gains_dict`` of one set of ``Gains``.
      cfg: static configuration (``cfg.planner`` "tps", no noise: ``cfg.noisy()`` false).

    Returns:
      (new state, record): the record holds this step's ``mode``, ``turning_point``, ``via``, ``v_nv``,
      ``v`` and ``w``.
    """
    if cfg.noisy() or cfg.planner != "tps":
        raise ValueError("the numpy reference covers the noise-free turning-point planner only")
    pose = state["pose"]
    scan = raycast(pose, world, cfg)
    p = plan(pose, state["memory"], scan, world, gains, cfg)
    # Tracking error (Eq. 2) and control law (Eq. 4).
    dx, dy = p["via"][:, 0] - pose[:, 0], p["via"][:, 1] - pose[:, 1]
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    e1, e2 = c * dx + s * dy, -s * dx + c * dy
    e3 = _wrap(p["via"][:, 2] - pose[:, 2])
    heading_gain = gains["k3"] * np.exp(np.minimum(np.abs(e3), _EXP_CLIP)) + gains["k4"]
    v_cmd = gains["k1"] * e1 + p["v_nv"] * np.cos(e3)
    w_cmd = p["w_nv"] + gains["k2"] * p["v_nv"] * e2 + p["v_nv"] * heading_gain * np.sin(e3)
    # Acceleration limits over one period, then the speed limits.
    dv, dw = cfg.robot.a_max * cfg.robot.dt, cfg.robot.alpha_max * cfg.robot.dt
    v = np.clip(np.clip(v_cmd, state["v"] - dv, state["v"] + dv), cfg.robot.v_min, gains["Vmax"])
    w = np.clip(np.clip(w_cmd, state["w"] - dw, state["w"] + dw), -cfg.robot.w_max, cfg.robot.w_max)
    # Exact arc: chord v dt sinc(w dt / 2) along the mean heading.
    half = 0.5 * w * cfg.robot.dt
    chord = v * cfg.robot.dt * np.sinc(half / np.pi)
    mid = pose[:, 2] + half
    new_pose = np.stack(
        [
            pose[:, 0] + chord * np.cos(mid),
            pose[:, 1] + chord * np.sin(mid),
            _wrap(pose[:, 2] + w * cfg.robot.dt),
        ],
        axis=1,
    )
    clear = clearance(new_pose[:, :2], world, cfg.robot.radius)
    collided = clear < 0.0
    reached = ~collided & (_norm(new_pose[:, :2] - world["goal"]) <= world["goal_radius"])
    steps = state["steps"] + 1
    t = steps * cfg.robot.dt
    mode = p["mode"]
    avoiding = mode != MODE_STRAIGHT
    new_point = avoiding & ~(_norm(p["point"] - state["last_turning_point"]) <= _SAME_POINT)
    new = {
        "pose": new_pose,
        "v": v,
        "w": w,
        "memory": p["memory"],
        "steps": steps,
        "t": t,
        "done": collided | reached | (steps >= cfg.num_steps),
        "reached": reached,
        "collided": collided,
        "time_to_goal": t,
        "path_length": state["path_length"] + np.abs(v) * cfg.robot.dt,
        "min_clearance": np.minimum(state["min_clearance"], clear),
        "turning_steps": state["turning_steps"] + (mode == MODE_TURNING),
        "local_minimum_steps": state["local_minimum_steps"] + (mode == MODE_LOCAL_MINIMUM),
        "local_minima": state["local_minima"] + ((mode == MODE_LOCAL_MINIMUM) & (state["memory"] == 0)),
        "escapes": state["escapes"] + ((state["memory"] != 0) & (p["memory"] == 0)),
        "turning_points": state["turning_points"] + new_point,
        "last_turning_point": np.where(avoiding[:, None], p["point"], state["last_turning_point"]),
        "key": state["key"],
    }
    done = state["done"]
    for name, value in new.items():
        old = state[name]
        new[name] = np.where(done.reshape((-1,) + (1,) * (np.ndim(old) - 1)), old, value)
    record = {"mode": mode, "turning_point": p["point"], "via": p["via"], "v_nv": p["v_nv"], "v": v, "w": w}
    return new, record


def rollout_steps(state, world, gains, cfg, steps: int) -> dict[str, np.ndarray]:
    """``steps`` control periods of B robots from ``state`` (numpy dicts); the final state."""
    for _ in range(steps):
        state, _ = step(state, world, gains, cfg)
    return state


def describe() -> dict[str, Any]:
    """What the reference is, for benchmark reports."""
    return {"implementation": "numpy float64, vectorised over worlds", "numpy": np.__version__}


__all__ = [
    "beam_offsets",
    "clearance",
    "describe",
    "drc_tangent",
    "extract_corners",
    "find_groups",
    "gains_dict",
    "plan",
    "raycast",
    "rollout_steps",
    "search",
    "state_arrays",
    "step",
    "world_arrays",
]
