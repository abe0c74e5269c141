"""The ``rooms`` kind: offices along a corridor, each with a door onto it; start and goal in two of them."""

from __future__ import annotations

import numpy as np

from turnpoint_jax.generators.common import (
    START_GOAL_CLEARANCE,
    THICKNESS,
    RedrawError,
    draw_style,
    empty_layout,
    wall_pieces,
)
from turnpoint_jax.generators.family import COMMON_PARAMS, STYLE_PARAM, Generator, Param, room_params


def _split(rng, total: float, k: int, minimum: float) -> np.ndarray:
    """k random lengths of at least ``minimum`` that add up to ``total``."""
    return minimum + rng.dirichlet(np.ones(k)) * (total - k * minimum)


def _door(rng, lo: float, hi: float, p: dict) -> tuple[float, float] | None:
    """A door (from, to) on [lo, hi], 0.3 m of wall at either side; None when it does not fit."""
    width = rng.uniform(p["door_min"], p["door_max"])
    if hi - lo < width + 0.6:
        return None
    a = rng.uniform(lo + 0.3, hi - 0.3 - width)
    return a, a + width


def _cut(lo: float, hi: float, doors: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The wall intervals of [lo, hi] left between the doors."""
    pieces, at = [], lo
    for a, b in sorted(doors):
        pieces.append((at, a))
        at = b
    pieces.append((at, hi))
    return [(a, b) for a, b in pieces if b - a > 1e-3]


def _draw_rooms(rng: np.random.Generator, p: dict) -> dict:
    width, height = p["room_width"], p["room_height"]
    out = empty_layout(width, height)
    style = draw_style(rng, p["style"])
    corridor = rng.uniform(1.4, 2.0)
    y_mid = 0.5 * height + rng.uniform(-0.075, 0.075) * height
    y_lo, y_hi = y_mid - 0.5 * corridor, y_mid + 0.5 * corridor
    rows = ((0.0, y_lo, y_lo), (y_hi, height, y_hi))  # (from, to, corridor wall) per row of offices
    min_room = 2.0
    rooms, pieces = [], []
    for r0, r1, wall_y in rows:
        k = int(rng.integers(p["rooms_min"], p["rooms_max"] + 1))
        k = min(k, int(width // min_room))
        xs = np.concatenate([[0.0], np.cumsum(_split(rng, width, k, min_room))])
        xs[-1] = width
        doors = []
        for i in range(k):
            door = _door(rng, xs[i], xs[i + 1], p)
            if door is None:
                raise RedrawError
            doors.append(door)
            rooms.append([xs[i], r0, xs[i + 1], r1])
        pieces += [((a, wall_y), (b, wall_y)) for a, b in _cut(0.0, width, doors)]
        for x in xs[1:-1]:  # partitions between neighbouring offices
            inner = []
            if rng.random() < p["inner_doors"]:
                door = _door(rng, r0, r1, p)
                inner = [door] if door is not None else []
            pieces += [((x, a), (x, b)) for a, b in _cut(r0, r1, inner)]
    wall_pieces(pieces, style, out)
    i_start, i_goal = rng.choice(len(rooms), size=2, replace=False)
    keep = START_GOAL_CLEARANCE + 0.5 * THICKNESS
    for key, i in (("start", i_start), ("goal", i_goal)):
        x0, y0, x1, y1 = rooms[i]
        if x1 - x0 <= 2 * keep or y1 - y0 <= 2 * keep:
            raise RedrawError
        out[key] = rng.uniform([x0 + keep, y0 + keep], [x1 - keep, y1 - keep])
    out["layout"] = {
        "style": style,
        "corridor": [y_lo, y_hi],
        "rooms": rooms,
        "start_room": int(i_start),
        "goal_room": int(i_goal),
    }
    return out


ROOMS = Generator(
    "rooms",
    4,
    _draw_rooms,
    (
        Param("door_min", 0.9, "narrowest door [m]", 0.6, 2.0),
        Param("door_max", 1.4, "widest door [m]", 0.6, 2.0),
        Param("rooms_min", 2, "fewest offices on each side of the corridor", 1, 10),
        Param("rooms_max", 4, "most offices on each side (at most one per 2 m of width)", 1, 10),
        Param("inner_doors", 0.3, "probability of a door between neighbouring offices", 0.0, 1.0),
        STYLE_PARAM,
        *room_params(10.0, 8.0),
        *COMMON_PARAMS,
    ),
    "offices (at least 2 m wide) on both sides of a 1.4-2.0 m corridor along x, each with a door "
    "onto it; start and goal in different offices, 0.6 m clear of their walls",
    (("door_min", "door_max"), ("rooms_min", "rooms_max")),
)
