"""The ``random`` kind: convex polygons and discs scattered over a room, kept off a hidden route."""

from __future__ import annotations

import math

import numpy as np

from turnpoint_jax.generators.common import (
    FEASIBILITY_CELL,
    SLACK,
    START_GOAL_CLEARANCE,
    RedrawError,
    convex_polygons,
    empty_layout,
    segment_dist2,
)
from turnpoint_jax.generators.family import COMMON_PARAMS, Generator, Param, room_params


def _draw_random(rng: np.random.Generator, p: dict) -> dict:
    width, height = p["room_width"], p["room_height"]
    out = empty_layout(width, height)
    start = np.array([rng.uniform(0.6, 1.6), rng.uniform(1.0, height - 1.0)])
    goal = np.array([width - rng.uniform(0.6, 1.6), rng.uniform(1.0, height - 1.0)])
    out["start"], out["goal"] = start, goal
    keep = START_GOAL_CLEARANCE + SLACK
    target = p["density"] * width * height
    if p["corridor"] == "on":
        # A hidden route start -> 2 random via points -> goal that obstacles keep clear of by the
        # robot's radius, the margin and a cell, so the flood fill finds it: every draw is feasible.
        via = rng.uniform([0.6, 0.6], [width - 0.6, height - 0.6], size=(2, 2))
        route = np.array([start, via[0], via[1], goal])
        route_segments = np.stack([route[:-1], route[1:]], axis=1)
        route_keep = p["robot_radius"] + p["margin"] + FEASIBILITY_CELL + SLACK
    area = 0.0
    placed = np.empty((0, 3))  # x, y, bounding radius [m]
    budget, tries, batch = 1000 + int(100 * target), 0, 64
    while area < target:
        if tries > budget:
            raise RedrawError  # cannot pack this density without overlaps
        tries += batch
        # Candidates in batches: kind, bounding radius (a polygon's vertices lie on it), centre.
        is_disc = rng.random(batch) < p["circle_fraction"]
        disc_radius = rng.uniform(0.1, 0.5, batch)
        across = rng.uniform(0.2, 1.0, batch)
        radius = np.where(is_disc, disc_radius, 0.5 * across)
        cx = rng.uniform(radius, width - radius)
        cy = rng.uniform(radius, height - radius)
        ok = (np.hypot(cx - start[0], cy - start[1]) >= radius + keep) & (
            np.hypot(cx - goal[0], cy - goal[1]) >= radius + keep
        )
        if p["corridor"] == "on":
            ok &= segment_dist2(cx, cy, route_segments).min(axis=0) >= (radius + route_keep) ** 2
        if len(placed):  # bounding discs must not overlap the placed ones...
            d2 = (cx[:, None] - placed[:, 0]) ** 2 + (cy[:, None] - placed[:, 1]) ** 2
            ok &= np.all(d2 >= (radius[:, None] + placed[:, 2]) ** 2, axis=1)
        # Shapes only for the candidates left; then greedily in order, each must not overlap an
        # earlier candidate of this batch that was taken.
        areas = math.pi * disc_radius**2
        row = np.zeros(batch, int)
        polys = np.flatnonzero(ok & ~is_disc)
        shapes, counts, poly_area = convex_polygons(rng, across[polys])
        areas[polys], row[polys] = poly_area, np.arange(len(polys))
        clash = (cx[:, None] - cx) ** 2 + (cy[:, None] - cy) ** 2 < (radius[:, None] + radius) ** 2
        taken = []
        for k in np.flatnonzero(ok):
            a = float(areas[k])
            if area + a - target > target - area:
                continue  # would overshoot by more than it fills: wait for a smaller one
            if taken and clash[k, taken].any():
                continue
            taken.append(k)
            area += a
            x, y = float(cx[k]), float(cy[k])
            if is_disc[k]:
                out["circles"].append([x, y, float(radius[k])])
            else:
                out["obstacles"].append(shapes[row[k], : counts[row[k]]] + (x, y))
            if area >= target:
                break
        placed = np.concatenate([placed, np.stack([cx[taken], cy[taken], radius[taken]], axis=1)])
    out["layout"] = {"covered_area": area, "density": area / (width * height)}
    if p["corridor"] == "on":
        out["layout"]["corridor"] = route
    return out


RANDOM = Generator(
    "random",
    1,
    _draw_random,
    (
        Param("density", 0.12, "fraction of the room's area covered by obstacles", 0.0, 0.25),
        Param("circle_fraction", 0.4, "probability that an obstacle is a disc", 0.0, 1.0),
        Param(
            "corridor",
            "on",
            "keep a random route via 2 points clear, so dense rooms stay "
            "passable (off: plain rejection of blocked draws, fine up to density ~0.15)",
            choices=("on", "off"),
        ),  # fmt: skip
        *room_params(10.0, 8.0),
        *COMMON_PARAMS,
    ),
    "convex polygons (3-7 vertices on a circle 0.2-1.0 m across, squashed by up to half) and discs "
    "(radius 0.1-0.5 m), not "
    "overlapping, at least 0.6 m from the start (x 0.6-1.6 m from the west wall) and the goal "
    "(0.6-1.6 m from the east wall), until their area reaches density",
)
