"""The ``paperlike`` kind: the layout of ``worlds/paper/paper_1a.json`` jittered, plus a few boxes."""

from __future__ import annotations

import math

import numpy as np

from turnpoint_jax.generators.common import (
    SLACK,
    START_GOAL_CLEARANCE,
    RedrawError,
    empty_layout,
    inside_polygon,
    polygon_edges,
    rotation,
    segment_dist2,
)
from turnpoint_jax.generators.family import COMMON_PARAMS, Generator, Param

# worlds/paper/paper_1a.json: (kind, geometry) of each obstacle, in a 10 m x 8 m room.
_PAPER_NORTH_BOX = ((4.3, 6.0), (5.0, 8.0))  # x0, y0 / x1, y1: stands on the north wall
_PAPER_POLYGONS = (
    ((6.1, 3.9), (7.4, 4.5), (6.7, 5.6)),  # triangle across the line near the goal
    ((1.4, 2.4), (2.5, 2.1), (3.0, 3.0), (2.4, 3.8), (1.4, 3.5)),  # pentagon
    ((5.8, 1.3), (7.0, 1.3), (7.0, 1.6), (6.1, 1.6), (6.1, 2.4), (5.8, 2.4)),  # L-shape
)
_PAPER_CIRCLES = ((8.3, 2.9, 0.3), (1.7, 5.6, 0.3))
_PAPER_WALLS = (((7.8, 6.6), (8.6, 6.1)),)  # thin plank
_PAPER_START, _PAPER_GOAL = (3.0, 7.0), (9.0, 4.0)


def _draw_paperlike(rng: np.random.Generator, p: dict) -> dict:
    width, height = 10.0, 8.0
    out = empty_layout(width, height)
    j, turn = p["jitter"], p["rotation"]

    def shift():
        return rng.uniform(-j, j, size=2)

    (bx0, by0), (bx1, by1) = _PAPER_NORTH_BOX
    bx = bx0 + rng.uniform(-j, j)
    bw = (bx1 - bx0) * rng.uniform(0.8, 1.2)
    by = by0 + rng.uniform(-j, j)
    out["obstacles"].append(np.array([[bx, by], [bx + bw, by], [bx + bw, height], [bx, height]]))
    for poly in _PAPER_POLYGONS:
        v = np.asarray(poly, np.float64)
        c = v.mean(axis=0)
        v = (v - c) @ rotation(rng.uniform(-turn, turn)).T * rng.uniform(0.8, 1.2) + c + shift()
        out["obstacles"].append(v)
    for cx, cy, r in _PAPER_CIRCLES:
        c = np.array([cx, cy]) + shift()
        out["circles"].append([c[0], c[1], r * rng.uniform(0.8, 1.2)])
    for a, b in _PAPER_WALLS:
        w = np.asarray([a, b], np.float64)
        c = w.mean(axis=0)
        out["walls"].append((w - c) @ rotation(rng.uniform(-turn, turn)).T + c + shift())
    start = np.asarray(_PAPER_START) + rng.uniform(-p["start_jitter"], p["start_jitter"], size=2)
    goal = np.asarray(_PAPER_GOAL) + rng.uniform(-p["goal_jitter"], p["goal_jitter"], size=2)
    out["start"], out["goal"] = start, goal
    existing = [seg for poly in out["obstacles"] for seg in polygon_edges(poly)] + list(out["walls"])
    circle_edges = [
        np.array([[cx - r, cy], [cx + r, cy]]) for cx, cy, r in out["circles"]
    ]  # a disc's diameter: enough for keeping boxes off it with the 0.1 m gap below plus its radius
    n_boxes = int(rng.integers(0, p["extra_boxes"] + 1))
    _place_box_clutter(rng, out, n_boxes, [start, goal], existing, circle_edges)
    out["layout"] = {"extra_boxes": n_boxes}
    return out


def _place_box_clutter(rng, out, count, avoid, segments, circle_edges) -> None:
    """Add ``count`` axis-aligned boxes (0.3-0.8 m sides) clear of the start, goal and obstacles."""
    width, height = out["bounds"][2], out["bounds"][3]
    segs = np.asarray(list(segments) + list(circle_edges), np.float64).reshape(-1, 2, 2)
    circles = np.asarray(out["circles"], np.float64).reshape(-1, 3)
    for _ in range(count):
        for _try in range(50):
            half = rng.uniform(0.15, 0.4, size=2)
            c = rng.uniform(half + 0.3, [width - half[0] - 0.3, height - half[1] - 0.3])
            radius = float(np.hypot(*half))
            if any(np.hypot(*(c - q)) < radius + START_GOAL_CLEARANCE + SLACK for q in avoid):
                continue
            if np.sqrt(segment_dist2(c[0], c[1], segs).min()) < radius + 0.3:
                continue
            if len(circles) and np.any(np.hypot(*(circles[:, :2] - c).T) < circles[:, 2] + radius + 0.3):
                continue
            if any(inside_polygon(c[0], c[1], polygon_edges(v)) for v in out["obstacles"]):
                continue
            box = np.array(
                [c - half, [c[0] + half[0], c[1] - half[1]], c + half, [c[0] - half[0], c[1] + half[1]]]
            )
            out["obstacles"].append(box)
            segs = np.concatenate([segs, polygon_edges(box)])
            break
        else:
            raise RedrawError


PAPERLIKE = Generator(
    "paperlike",
    5,
    _draw_paperlike,
    (
        Param("jitter", 0.3, "obstacles moved by up to this much along x and y [m]", 0.0, 1.0),
        Param("rotation", 0.3, "obstacles turned by up to this much [rad]", 0.0, math.pi),
        Param("start_jitter", 0.3, "start moved off (3, 7) by up to this much [m]", 0.0, 0.6),
        Param("goal_jitter", 0.4, "goal moved off (9, 4) by up to this much [m]", 0.0, 0.6),
        Param("extra_boxes", 2, "up to this many extra boxes (0.3-0.8 m)", 0, 10),
        *COMMON_PARAMS,
    ),
    "worlds/paper/paper_1a.json's 10 m x 8 m layout (north box, triangle, pentagon, L-shape, "
    "two discs, plank) jittered, scaled 0.8-1.2 and turned, plus a few boxes",
)
