"""What the world generators share: their constants, plane geometry and the pieces of a layout.

Host side, numpy. A kind's ``draw`` (``family.Generator``) builds a layout dict with the keys of
``empty_layout`` and raises ``RedrawError`` when a draw cannot be completed; the helpers here are the
ones that more than one kind, or the feasibility check, uses.
"""

from __future__ import annotations

import math

import numpy as np

from turnpoint_jax.types import Robot
from turnpoint_jax.world import WorldSpec

ROBOT_RADIUS = Robot().radius  # [m] the default robot's disc
FEASIBILITY_MARGIN = 0.05  # [m] added to the robot radius by the feasibility check
FEASIBILITY_CELL = 0.05  # [m] grid cell of the feasibility check
START_GOAL_CLEARANCE = 0.6  # [m] no obstacle this close to a start or goal (room walls exempt)
MAX_ATTEMPTS = 200  # draws per world before generate gives up
MAX_COUNT = 1_000_000  # worlds in one spec at most (a mistyped count would otherwise run for days)
COORD_DECIMALS = 4  # coordinates rounded to 0.1 mm
SLACK = 1e-3  # [m] added to clearances while drawing, so rounding cannot break them
THICKNESS = 0.1  # [m] wall polygons of the structured kinds
STYLES = ("thin", "thick", "mixed")  # thin segments, 0.1 m polygons, or either per world


class RedrawError(Exception):
    """A draw that cannot be completed (no room for the layout); the driver draws again."""


# ---------------------------------------------------------------------------------------------
# Plane geometry (numpy, vectorised over points and segments).


def segment_dist2(px: np.ndarray, py: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """Squared distance from points to segments.

    Args:
        px, py: point coordinates, broadcastable to each other, shape P. [m]
        seg: (S, 2, 2) segments. [m]

    Returns:
        (S, *P) squared distances. [m^2]
    """
    shape = (-1,) + (1,) * np.ndim(np.broadcast(px, py))
    ax, ay = seg[:, 0, 0].reshape(shape), seg[:, 0, 1].reshape(shape)
    ex, ey = (seg[:, 1, 0] - seg[:, 0, 0]).reshape(shape), (seg[:, 1, 1] - seg[:, 0, 1]).reshape(shape)
    len2 = np.maximum(ex * ex + ey * ey, 1e-300)
    t = np.clip(((px - ax) * ex + (py - ay) * ey) / len2, 0.0, 1.0)
    dx, dy = px - (ax + t * ex), py - (ay + t * ey)
    return dx * dx + dy * dy


def inside_polygon(px: np.ndarray, py: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Even-odd point-in-polygon test; ``edges`` (E, 2, 2) of one closed polygon; returns shape P."""
    shape = (-1,) + (1,) * np.ndim(np.broadcast(px, py))
    x0, y0 = edges[:, 0, 0].reshape(shape), edges[:, 0, 1].reshape(shape)
    x1, y1 = edges[:, 1, 0].reshape(shape), edges[:, 1, 1].reshape(shape)
    straddles = (y0 > py) != (y1 > py)
    dy = np.where(y1 == y0, 1.0, y1 - y0)
    crossing = straddles & (px < x0 + (py - y0) * (x1 - x0) / dy)
    return (np.count_nonzero(crossing, axis=0) % 2).astype(bool)


def polygon_edges(vertices: np.ndarray) -> np.ndarray:
    """(N, 2, 2) edges of the closed polygon through (N, 2) ``vertices``, the closing edge last."""
    v = np.asarray(vertices, np.float64).reshape(-1, 2)
    e = np.empty((len(v), 2, 2))
    e[:, 0] = v
    e[:-1, 1] = v[1:]
    e[-1, 1] = v[0]
    return e


def _bounds_edges(bounds) -> np.ndarray:
    x0, y0, x1, y1 = bounds
    return polygon_edges(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]))


def point_clearance(points, edges, circles, walls, bounds=None) -> np.ndarray:
    """Distance from each point to the nearest obstacle, 0 inside a polygon or disc.

    Args:
        points: (P, 2) [m].
        edges: sequence of (N, 2, 2) polygon edges (``polygon_edges``), one entry per polygon. [m]
        circles: (C, 3) x, y, radius. [m]
        walls: (W, 2, 2) segments. [m]
        bounds: when given, the room's 4 walls count as obstacles too.

    Returns:
        (P,) [m]; inf where there is no obstacle at all.
    """
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    px, py = pts[:, 0], pts[:, 1]
    best = np.full(len(pts), np.inf)
    segs = [np.asarray(walls, np.float64).reshape(-1, 2, 2)]
    if bounds is not None:
        segs.append(_bounds_edges(bounds))
    if len(edges):
        first = np.cumsum([0] + [len(e) for e in edges[:-1]])
        edges = np.concatenate(edges, axis=0)
        segs.append(edges)
        x0, y0 = edges[:, 0, 0:1], edges[:, 0, 1:2]
        x1, y1 = edges[:, 1, 0:1], edges[:, 1, 1:2]
        dy = np.where(y1 == y0, 1.0, y1 - y0)
        crossing = ((y0 > py) != (y1 > py)) & (px < x0 + (py - y0) * (x1 - x0) / dy)  # (E, P)
        inside = np.add.reduceat(crossing.astype(np.int32), first, axis=0) % 2  # (num_polygons, P)
        best = np.where(inside.any(axis=0), 0.0, best)
    seg = np.concatenate(segs, axis=0)
    if len(seg):
        best = np.minimum(best, np.sqrt(segment_dist2(px, py, seg).min(axis=0)))
    c = np.asarray(circles, np.float64).reshape(-1, 3)
    if len(c):
        d = np.hypot(px[None, :] - c[:, 0:1], py[None, :] - c[:, 1:2]) - c[:, 2:3]
        best = np.minimum(best, np.maximum(d.min(axis=0), 0.0))
    return best


def obstacle_clearance(spec: WorldSpec, points) -> np.ndarray:
    """Distance from each of ``points`` (P, 2) [m] to the nearest obstacle of ``spec``, room walls excluded.

    Polygons and discs count as solid (0 inside); a world with no obstacle gives inf.
    """
    return point_clearance(points, [polygon_edges(v) for v in spec.obstacles], spec.circles, spec.walls)


# ---------------------------------------------------------------------------------------------
# Shapes and the pieces of a layout.


def rotation(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def convex_polygons(
    rng: np.random.Generator, across: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random convex polygons of 3-7 vertices centred on the origin, ``across`` (B,) [m] wide at most.

    Vertices lie on a circle of diameter ``across``, no two closer than pi/n in angle (no slivers),
    then the polygon is squashed by up to half along one axis and turned.

    Returns:
        vertices (B, 7, 2) [m] (rows past a polygon's count repeat its first vertex), counts (B,),
        areas (B,) [m^2].
    """
    b = len(across)
    n = rng.integers(3, 8, size=b)
    used = np.arange(7) < n[:, None]
    weights = np.where(used, rng.standard_exponential((b, 7)), 0.0)  # flat Dirichlet over n gaps
    gaps = np.where(used, math.pi / n[:, None] + math.pi * weights / weights.sum(axis=1, keepdims=True), 0.0)
    angles = rng.uniform(0.0, 2.0 * math.pi, size=(b, 1)) + np.cumsum(gaps, axis=1)
    radius = 0.5 * np.asarray(across, np.float64)[:, None]
    x, y = radius * np.cos(angles), radius * np.sin(angles) * rng.uniform(0.5, 1.0, size=(b, 1))
    turn = rng.uniform(0.0, 2.0 * math.pi, size=(b, 1))
    c, s = np.cos(turn), np.sin(turn)
    v = np.stack([c * x - s * y, s * x + c * y], axis=2)
    v = np.where(used[:, :, None], v, v[:, :1])
    vx, vy = v[:, :, 0], v[:, :, 1]
    area = 0.5 * np.abs(np.sum(vx * np.roll(vy, -1, axis=1) - np.roll(vx, -1, axis=1) * vy, axis=1))
    return v, n, area


def _rectangle(a: np.ndarray, b: np.ndarray, thickness: float) -> np.ndarray:
    """(4, 2) rectangle of ``thickness`` centred on segment a-b."""
    u = (b - a) / np.hypot(*(b - a))
    n = np.array([-u[1], u[0]]) * (0.5 * thickness)
    return np.array([a - n, b - n, b + n, a + n])


def draw_style(rng, style: str) -> str:
    return str(rng.choice(["thin", "thick"])) if style == "mixed" else style


def wall_pieces(pieces, style: str, out: dict) -> None:
    """Add wall pieces (pairs of points) to a layout as thin walls or 0.1 m rectangles."""
    for a, b in pieces:
        a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
        if np.hypot(*(b - a)) < 1e-3:
            continue
        if style == "thin":
            out["walls"].append(np.array([a, b]))
        else:
            out["obstacles"].append(_rectangle(a, b, THICKNESS))


def empty_layout(width: float, height: float) -> dict:
    return {"bounds": [0.0, 0.0, width, height], "obstacles": [], "circles": [], "walls": [], "layout": {}}
