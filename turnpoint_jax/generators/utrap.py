"""The ``utrap`` kind: a U-shaped trap across the start-goal line, open toward the start."""

from __future__ import annotations

import math

import numpy as np

from turnpoint_jax.generators.common import (
    SLACK,
    START_GOAL_CLEARANCE,
    THICKNESS,
    RedrawError,
    convex_polygons,
    draw_style,
    empty_layout,
    polygon_edges,
    rotation,
    segment_dist2,
)
from turnpoint_jax.generators.family import COMMON_PARAMS, STYLE_PARAM, Generator, Param, room_params


def _convex_polygon(rng: np.random.Generator, across: float) -> np.ndarray:
    """(n, 2) convex polygon of 3-7 vertices centred on the origin, at most ``across`` wide."""
    v, n, _ = convex_polygons(rng, np.array([across]))
    return v[0, : n[0]]


def _random_shape(rng, circle_fraction: float, size_lo: float, size_hi: float):
    """A disc or a convex polygon centred on the origin, ``size_lo``-``size_hi`` across.

    Returns:
        ("circle", diameter) or ("polygon", (n, 2) vertices). [m]
    """
    if rng.random() < circle_fraction:
        return "circle", rng.uniform(size_lo, size_hi)
    return "polygon", _convex_polygon(rng, rng.uniform(size_lo, size_hi))


def _place_clutter(rng, out: dict, count: int, avoid: list[np.ndarray], extra_segments, size_hi=0.8):
    """Add ``count`` small discs/polygons that keep clear of the start, goal, each other and walls."""
    width, height = out["bounds"][2], out["bounds"][3]
    taken: list[tuple[np.ndarray, float]] = []
    segs = np.asarray(extra_segments, np.float64).reshape(-1, 2, 2)
    for _ in range(count):
        for _try in range(50):
            kind, shape = _random_shape(rng, 0.4, 0.2, size_hi)
            radius = shape * 0.5 if kind == "circle" else float(np.max(np.hypot(shape[:, 0], shape[:, 1])))
            c = rng.uniform([radius, radius], [width - radius, height - radius])
            if any(np.hypot(*(c - p)) < radius + START_GOAL_CLEARANCE + SLACK for p in avoid):
                continue
            if any(np.hypot(*(c - q)) < radius + rq + 0.1 for q, rq in taken):
                continue
            if len(segs) and np.sqrt(segment_dist2(c[0], c[1], segs).min()) < radius + 0.1:
                continue
            taken.append((c, radius))
            if kind == "circle":
                out["circles"].append([c[0], c[1], radius])
            else:
                out["obstacles"].append(shape + c)
            break
        else:
            raise RedrawError


def _draw_utrap(rng: np.random.Generator, p: dict) -> dict:
    width, height = p["room_width"], p["room_height"]
    out = empty_layout(width, height)
    style = draw_style(rng, p["style"])
    w = rng.uniform(p["u_width_min"], p["u_width_max"])  # inner width
    d = rng.uniform(p["u_depth_min"], p["u_depth_max"])  # inner depth
    t = THICKNESS if style == "thick" else 0.0
    off = rng.uniform(-p["offset"], p["offset"])  # U's centre line off the start-goal line
    a = rng.uniform(0.8, 2.0)  # start to the U's mouth
    b = rng.uniform(0.8, 2.0)  # U's bottom to the goal
    angle = rng.uniform(-p["max_angle"], p["max_angle"])  # start-goal axis
    # Local frame: start-goal axis +x, the U's mouth at x = 0 opening toward -x (the start).
    y_lo, y_hi = off - 0.5 * w, off + 0.5 * w
    if style == "thick":
        u_local = np.array(
            [[0, y_lo - t], [d + t, y_lo - t], [d + t, y_hi + t], [0, y_hi + t],
             [0, y_hi], [d, y_hi], [d, y_lo], [0, y_lo]]
        )  # fmt: skip
    else:
        u_local = np.array([[0, y_hi], [d, y_hi], [d, y_lo], [0, y_lo]])
    start_local = np.array([-a, 0.0])
    goal_local = np.array([d + t + b, 0.0])
    mid = 0.5 * (start_local + goal_local)
    rot = rotation(angle)
    u_pts = (u_local - mid) @ rot.T
    ends = (np.array([start_local, goal_local]) - mid) @ rot.T
    # Centre the drawing anywhere that keeps the U 0.7 m and the ends 0.6 m off the room walls.
    lo = np.maximum(0.7 - u_pts.min(axis=0), 0.6 - ends.min(axis=0))
    hi = np.minimum(
        [width - 0.7, height - 0.7] - u_pts.max(axis=0), [width - 0.6, height - 0.6] - ends.max(axis=0)
    )
    if np.any(lo > hi):
        raise RedrawError
    centre = rng.uniform(lo, hi)
    u_pts = u_pts + centre
    out["start"], out["goal"] = ends[0] + centre, ends[1] + centre
    if style == "thick":
        out["obstacles"].append(u_pts)
        u_segments = polygon_edges(u_pts)
    else:
        u_segments = np.stack([u_pts[:-1], u_pts[1:]], axis=1)
        out["walls"].extend(u_segments)
    _place_clutter(rng, out, p["clutter"], [out["start"], out["goal"]], u_segments)
    out["layout"] = {
        "inner_width": w,
        "depth": d,
        "axis_angle": angle,
        "offset": off,
        "style": style,
        "u_vertices": u_pts,
    }
    return out


UTRAP = Generator(
    "utrap",
    2,
    _draw_utrap,
    (
        Param("u_width_min", 1.2, "smallest inner width of the U [m]", 0.8, 6.0),
        Param("u_width_max", 3.0, "largest inner width of the U [m]", 0.8, 6.0),
        Param("u_depth_min", 1.0, "smallest inner depth of the U [m]", 0.5, 5.0),
        Param("u_depth_max", 3.0, "largest inner depth of the U [m]", 0.5, 5.0),
        Param(
            "max_angle",
            math.pi,
            "start-goal axis drawn in [-max_angle, max_angle] [rad]",
            0.0,
            math.pi,
        ),
        Param(
            "offset",
            0.3,
            "the U's centre line lies up to this far off the start-goal line [m]",
            0.0,
            1.0,
        ),
        Param("clutter", 0, "number of small random obstacles added", 0, 30),
        STYLE_PARAM,
        *room_params(10.0, 8.0),
        *COMMON_PARAMS,
    ),
    "a U-shaped trap across the start-goal line, open toward the start, which stands 0.8-2 m "
    "before its mouth; the goal is 0.8-2 m behind its bottom",
    (("u_width_min", "u_width_max"), ("u_depth_min", "u_depth_max")),
)
