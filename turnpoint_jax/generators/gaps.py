"""The ``gaps`` kind: a wall across the room, a gap narrower than the robot on the start-goal line and a
wide one elsewhere."""

from __future__ import annotations

import math

import numpy as np

from turnpoint_jax.generators.common import THICKNESS, RedrawError, draw_style, empty_layout, wall_pieces
from turnpoint_jax.generators.family import COMMON_PARAMS, STYLE_PARAM, Generator, Param, room_params


def _line_in_box(p0: np.ndarray, u: np.ndarray, width: float, height: float) -> tuple[float, float]:
    """Parameters s_lo < s_hi where the line p0 + s u enters and leaves the room."""
    s_lo, s_hi = -np.inf, np.inf
    for k, size in ((0, width), (1, height)):
        if abs(u[k]) < 1e-12:
            continue
        s0, s1 = sorted(((0.0 - p0[k]) / u[k], (size - p0[k]) / u[k]))
        s_lo, s_hi = max(s_lo, s0), min(s_hi, s1)
    return float(s_lo), float(s_hi)


def _draw_gaps(rng: np.random.Generator, p: dict) -> dict:
    width, height = p["room_width"], p["room_height"]
    out = empty_layout(width, height)
    style = draw_style(rng, p["style"])
    orientation = (
        p["orientation"] if p["orientation"] != "any" else str(rng.choice(["vertical", "horizontal"]))
    )
    tilt = rng.uniform(-p["max_tilt"], p["max_tilt"])
    base = 0.5 * math.pi if orientation == "vertical" else 0.0
    u = np.array([math.cos(base + tilt), math.sin(base + tilt)])  # along the wall
    n = np.array([u[1], -u[0]]) if orientation == "vertical" else np.array([-u[1], u[0]])  # start -> goal
    across = width if orientation == "vertical" else height  # room size along the normal
    p0 = np.array([0.5 * width, 0.5 * height]) + n * rng.uniform(-0.1, 0.1) * across
    s_lo, s_hi = _line_in_box(p0, u, width, height)
    length = s_hi - s_lo
    g_narrow = rng.uniform(p["narrow_min"], p["narrow_max"])
    g_wide = rng.uniform(p["wide_min"], p["wide_max"])
    s_narrow = rng.uniform(s_lo + 0.25 * length, s_hi - 0.25 * length)
    # The wide gap: at least 1 m of wall from the narrow one, and 0.2 m of wall at the room's side.
    sep = 0.5 * (g_narrow + g_wide) + 1.0
    intervals = [
        (s_lo + 0.2 + 0.5 * g_wide, s_narrow - sep),
        (s_narrow + sep, s_hi - 0.2 - 0.5 * g_wide),
    ]
    lengths = np.array([max(0.0, b - a) for a, b in intervals])
    if lengths.sum() <= 0.0:
        raise RedrawError
    k = int(rng.choice(2, p=lengths / lengths.sum()))
    s_wide = rng.uniform(*intervals[k])
    gaps = sorted([(s_narrow, g_narrow), (s_wide, g_wide)])
    # Pieces reach past the room's sides so a tilted 0.1 m rectangle leaves no sliver at the wall.
    ext = 0.0 if style == "thin" else THICKNESS * (abs(math.tan(tilt)) + 1.0)
    cuts = [s_lo - ext]
    for s, g in gaps:
        cuts += [s - 0.5 * g, s + 0.5 * g]
    cuts.append(s_hi + ext)
    wall_pieces([(p0 + cuts[i] * u, p0 + cuts[i + 1] * u) for i in range(0, len(cuts), 2)], style, out)
    # Start and goal on a line through the narrow gap (crossing its middle half), 2-4.5 m from it.
    cross = p0 + u * (s_narrow + rng.uniform(-0.25, 0.25) * g_narrow)
    v = n + u * rng.uniform(-0.35, 0.35)
    v /= np.hypot(*v)
    lo = np.array([0.6, 0.6])
    hi = np.array([width - 0.6, height - 0.6])
    for _ in range(20):
        start, goal = cross - rng.uniform(2.0, 4.5) * v, cross + rng.uniform(2.0, 4.5) * v
        if np.all((lo <= start) & (start <= hi) & (lo <= goal) & (goal <= hi)):
            break
    else:
        raise RedrawError
    out["start"], out["goal"] = start, goal

    def ends(s, g):
        return [p0 + (s - 0.5 * g) * u, p0 + (s + 0.5 * g) * u]

    out["layout"] = {
        "orientation": orientation,
        "tilt": tilt,
        "style": style,
        "wall": [p0 + s_lo * u, p0 + s_hi * u],
        "narrow_gap": ends(s_narrow, g_narrow),
        "narrow_width": g_narrow,
        "wide_gap": ends(s_wide, g_wide),
        "wide_width": g_wide,
    }
    return out


GAPS = Generator(
    "gaps",
    3,
    _draw_gaps,
    (
        Param("narrow_min", 0.3, "smallest width of the narrow gap on the line [m]", 0.05, 3.0),
        Param("narrow_max", 0.45, "largest width of the narrow gap on the line [m]", 0.05, 3.0),
        Param("wide_min", 1.2, "smallest width of the wide gap [m]", 0.3, 4.0),
        Param("wide_max", 2.0, "largest width of the wide gap [m]", 0.3, 4.0),
        Param("max_tilt", 0.35, "wall tilted by up to this much [rad]", 0.0, 0.8),
        Param(
            "orientation",
            "any",
            "wall across x (vertical) or y (horizontal)",
            choices=("any", "vertical", "horizontal"),
        ),  # fmt: skip
        STYLE_PARAM,
        *room_params(10.0, 8.0),
        *COMMON_PARAMS,
    ),
    "a wall across the room with a narrow gap crossed by the straight start-goal line and a "
    "wide gap at least 1 m of wall away; start and goal 2-4.5 m either side",
    (("narrow_min", "narrow_max"), ("wide_min", "wide_max")),
)
