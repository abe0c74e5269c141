"""Reproducible world generators (host side, numpy and scipy) and a grid feasibility check.

``generate(kind, count, seed=..., **params)`` draws ``count`` worlds of one family as validated
``WorldSpec`` objects (built through ``world_from_dict``; ``validate=False`` builds the same objects
directly, about three times as fast for ``random``, see ``generate``). World ``i`` depends only on
``(kind, seed, i, params)``: it is drawn from its own stream ``np.random.default_rng([seed, i, kind_id])``,
so ``generate(k, 10)[3]`` and ``generate(k, 100)[3]`` are the same world. Worlds are named
``f"{kind}_{seed}_{i:05d}"`` and carry ``meta = {"suite", "seed", "index", "generator", "layout"}``:
``generator`` holds every parameter (defaults filled in), ``layout`` the facts of the drawing that the
geometry does not state plainly (gap end points, U size, rooms). Coordinates are rounded to 0.1 mm;
the start heading faces the goal.

Every world is checked with ``is_feasible`` for the robot's disc (``robot_radius``, ``margin``) before
it is returned; an infeasible draw is drawn again from the same stream, and after ``MAX_ATTEMPTS``
draws ``generate`` raises ``RuntimeError``. In every kind, no obstacle (room walls excepted) comes
within ``START_GOAL_CLEARANCE`` (0.6 m) of the start or the goal.

``scale`` (every kind, default 1) makes the worlds for a larger robot: a world is drawn at scale 1 for a
disc of ``robot_radius / scale``, every length of it (the start and goal clearance too) is multiplied by
``scale``, and the feasibility check runs on the result for ``robot_radius`` itself.

Kinds (``describe_generators()`` lists every parameter with its default):

- ``random``: convex polygons (3-7 vertices on a circle 0.2-1.0 m across, squashed by up to half) and
  discs (radius 0.1-0.5 m), not overlapping, in a 10 m x 8 m room up to an area ``density``; start
  near the left wall, goal near the right. By default the obstacles keep clear of a hidden random
  route (start, 2 via points, goal), so dense rooms (up to ``density=0.25``) stay passable without
  endless redraws.
- ``utrap``: a U-shaped trap across the start-goal line, open toward the start, of random size,
  orientation and offset, in thin walls or 0.1 m polygons; optional clutter.
- ``gaps``: a wall across the room with a gap narrower than the robot on the start-goal line and a
  wide gap elsewhere.
- ``rooms``: offices along a corridor, each with a door onto it (some with doors to the next room);
  start and goal in different rooms.
- ``paperlike``: the layout of ``worlds/paper/paper_1a.json`` with every obstacle, the start and the
  goal jittered, plus a few boxes.

Spec strings (command lines, benchmark configs)::

    KIND:COUNT[:KEY=VALUE[,KEY=VALUE...]]

``KEY=VALUE`` pairs are separated by ``,`` or ``:`` (``random:100:seed=1,density=0.2`` and
``random:100:seed=1:density=0.2`` are the same); ``seed`` is a non-negative int (default 0); other
keys are the kind's parameters. ``parse_spec`` checks everything and raises ``SpecError`` with a
one-line message naming the spec and the problem.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import ndimage

from turnpoint_jax.types import Robot
from turnpoint_jax.world import DEFAULT_GOAL_RADIUS, WorldSpec, world_from_dict

ROBOT_RADIUS = Robot().radius  # [m] the default robot's disc
FEASIBILITY_MARGIN = 0.05  # [m] added to the robot radius by the feasibility check
FEASIBILITY_CELL = 0.05  # [m] grid cell of the feasibility check
START_GOAL_CLEARANCE = 0.6  # [m] no obstacle this close to a start or goal (room walls exempt)
MAX_ATTEMPTS = 200  # draws per world before generate gives up
MAX_COUNT = 1_000_000  # worlds in one spec at most (a mistyped count would otherwise run for days)
COORD_DECIMALS = 4  # coordinates rounded to 0.1 mm
_SLACK = 1e-3  # [m] added to clearances while drawing, so rounding cannot break them
THICKNESS = 0.1  # [m] wall polygons of the structured kinds
STYLES = ("thin", "thick", "mixed")  # thin segments, 0.1 m polygons, or either per world


class SpecError(ValueError):
    """A bad generator spec or parameter; the message is one line naming the spec and the problem."""


class _RedrawError(Exception):
    """A draw that cannot be completed (no room for the layout); the driver draws again."""


# ---------------------------------------------------------------------------------------------
# Plane geometry (numpy, vectorised over points and segments).


def _segment_dist2(px: np.ndarray, py: np.ndarray, seg: np.ndarray) -> np.ndarray:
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


def _inside_polygon(px: np.ndarray, py: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Even-odd point-in-polygon test; ``edges`` (E, 2, 2) of one closed polygon; returns shape P."""
    shape = (-1,) + (1,) * np.ndim(np.broadcast(px, py))
    x0, y0 = edges[:, 0, 0].reshape(shape), edges[:, 0, 1].reshape(shape)
    x1, y1 = edges[:, 1, 0].reshape(shape), edges[:, 1, 1].reshape(shape)
    straddles = (y0 > py) != (y1 > py)
    dy = np.where(y1 == y0, 1.0, y1 - y0)
    crossing = straddles & (px < x0 + (py - y0) * (x1 - x0) / dy)
    return (np.count_nonzero(crossing, axis=0) % 2).astype(bool)


def _edges(vertices: np.ndarray) -> np.ndarray:
    """(N, 2, 2) edges of the closed polygon through (N, 2) ``vertices``, the closing edge last."""
    v = np.asarray(vertices, np.float64).reshape(-1, 2)
    e = np.empty((len(v), 2, 2))
    e[:, 0] = v
    e[:-1, 1] = v[1:]
    e[-1, 1] = v[0]
    return e


def _bounds_edges(bounds) -> np.ndarray:
    x0, y0, x1, y1 = bounds
    return _edges(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]))


def _clearance(points, edges, circles, walls, bounds=None) -> np.ndarray:
    """Distance from each point to the nearest obstacle, 0 inside a polygon or disc.

    Args:
        points: (P, 2) [m].
        edges: sequence of (N, 2, 2) polygon edges (``_edges``), one entry per polygon. [m]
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
        best = np.minimum(best, np.sqrt(_segment_dist2(px, py, seg).min(axis=0)))
    c = np.asarray(circles, np.float64).reshape(-1, 3)
    if len(c):
        d = np.hypot(px[None, :] - c[:, 0:1], py[None, :] - c[:, 1:2]) - c[:, 2:3]
        best = np.minimum(best, np.maximum(d.min(axis=0), 0.0))
    return best


def obstacle_clearance(spec: WorldSpec, points) -> np.ndarray:
    """Distance from each of ``points`` (P, 2) [m] to the nearest obstacle of ``spec``, room walls excluded.

    Polygons and discs count as solid (0 inside); a world with no obstacle gives inf.
    """
    return _clearance(points, [_edges(v) for v in spec.obstacles], spec.circles, spec.walls)


# ---------------------------------------------------------------------------------------------
# Feasibility: configuration-space grid and its connected components.


def _axis(lo: float, hi: float, cell: float) -> tuple[np.ndarray, float]:
    n = max(2, math.ceil((hi - lo) / cell - 1e-9))
    step = (hi - lo) / n
    return lo + (np.arange(n) + 0.5) * step, step


def _window(lo: float, hi: float, origin: float, step: float, n: int) -> slice:
    """Indices of the cell centres ``origin + (k + 0.5) step`` that lie in [lo, hi]."""
    k0 = max(0, math.ceil((lo - origin) / step - 0.5))
    k1 = min(n, math.floor((hi - origin) / step - 0.5) + 1)
    return slice(k0, max(k0, k1))


_BATCH_WINDOW = 40  # [cells] obstacles whose window fits this are stamped in batches
_BATCH = 8  # obstacles per batch


def _segment_hits(X, Y, seg, solid, c2):
    """Cells within sqrt(c2) of a group's segments, or inside it when it is a solid polygon.

    Args:
        X: (G, 1, 1, kw) and Y: (G, 1, kh, 1) cell centres, float32. [m]
        seg: (G, E, 2, 2) float32 segments of each group (padding: repeated points). [m]
        solid: (G,) bool, groups that are polygons thick enough to need the inside test.
        c2: squared clearance. [m^2]

    Returns:
        (G, kh, kw) bool.
    """
    ax, ay = seg[:, :, 0, 0, None, None], seg[:, :, 0, 1, None, None]
    ex = seg[:, :, 1, 0, None, None] - ax
    ey = seg[:, :, 1, 1, None, None] - ay
    inv = 1.0 / np.maximum(ex * ex + ey * ey, np.float32(1e-30))
    qx, qy = X - ax, Y - ay
    t = qx * (ex * inv) + qy * (ey * inv)
    np.clip(t, 0.0, 1.0, out=t)
    qx = qx - t * ex
    qy = qy - t * ey
    qx *= qx
    qy *= qy
    qx += qy
    hit = qx.min(axis=1) <= c2
    if solid.any():
        x, y = X[solid], Y[solid]
        ax, ay, ex, ey = ax[solid], ay[solid], ex[solid], ey[solid]
        crossing = ((ay > y) != (ay + ey > y)) & (x < ax + (y - ay) * ex / np.where(ey == 0, 1, ey))
        hit[solid] |= (np.count_nonzero(crossing, axis=1) % 2).astype(bool)
    return hit


def _blocked_grid(bounds, edges, circles, walls, clearance: float, cell: float):
    """Configuration-space grid: True where a cell centre is within ``clearance`` of an obstacle.

    Every obstacle is evaluated on the window of cells within ``clearance`` of its bounding box,
    similar small ones in batches, in float32 coordinates relative to the room's corner (about 1e-6 m
    of rounding on a 10 m room, far below the cell).

    Returns:
        blocked (ny, nx) bool, xs (nx,) and ys (ny,) cell centres [m], cell steps dx, dy [m].
    """
    x0, y0, x1, y1 = bounds
    xs, dx = _axis(x0, x1, cell)
    ys, dy = _axis(y0, y1, cell)
    nx, ny = len(xs), len(ys)
    blocked = np.zeros((ny, nx), bool)
    blocked[:, (xs - x0 <= clearance) | (x1 - xs <= clearance)] = True
    blocked[(ys - y0 <= clearance) | (y1 - ys <= clearance), :] = True
    corner = np.array([x0, y0])
    xs_local, ys_local = (xs - x0).astype(np.float32), (ys - y0).astype(np.float32)
    c2 = np.float32(clearance * clearance)

    def windows(lo, hi):
        """First cell and size of each window, along x and y: cells within clearance of [lo, hi]."""
        i0 = np.clip(np.ceil((lo[:, 0] - clearance - x0) / dx - 0.5), 0, nx).astype(int)
        i1 = np.clip(np.floor((hi[:, 0] + clearance - x0) / dx - 0.5) + 1, 0, nx).astype(int)
        j0 = np.clip(np.ceil((lo[:, 1] - clearance - y0) / dy - 0.5), 0, ny).astype(int)
        j1 = np.clip(np.floor((hi[:, 1] + clearance - y0) / dy - 0.5) + 1, 0, ny).astype(int)
        return i0, np.maximum(i1 - i0, 0), j0, np.maximum(j1 - j0, 0)

    def stamp(i0, w, j0, h, fn) -> None:
        """Block the cells where fn(X (G, 1, 1, kw), Y (G, 1, kh, 1)) -> (G, kh, kw) holds."""
        kw, kh = int(w.max()), int(h.max())
        if kw == 0 or kh == 0:
            return
        ii = i0[:, None] + np.arange(kw)
        jj = j0[:, None] + np.arange(kh)
        X = xs_local[np.minimum(ii, nx - 1)][:, None, None, :]
        Y = ys_local[np.minimum(jj, ny - 1)][:, None, :, None]
        hit = fn(X, Y)
        hit &= (np.arange(kw) < w[:, None])[:, None, :] & (np.arange(kh) < h[:, None])[:, :, None]
        g, r, q = np.nonzero(hit)
        blocked[jj[g, r], ii[g, q]] = True

    # Polygons and walls as groups of segments; padding repeats a group's first point, which
    # changes neither distances nor crossings.
    groups, solid = [], []
    for e in edges:
        groups.append(e)
        # A point inside a polygon is no farther from its edges than from its bounding box's sides,
        # so a polygon at most 2 clearance thick needs no inside test.
        solid.append(bool((e[:, 0].max(axis=0) - e[:, 0].min(axis=0)).min() > 2.0 * clearance))
    for w in np.asarray(walls, np.float64).reshape(-1, 2, 2):
        groups.append(w[None])
        solid.append(False)
    if groups:
        lo = np.array([g.min(axis=(0, 1)) for g in groups])
        hi = np.array([g.max(axis=(0, 1)) for g in groups])
        i0, w, j0, h = windows(lo, hi)
        # Batches of similar groups (edge count, window size) keep the padding small.
        order = np.lexsort((np.maximum(w, h), [len(g) for g in groups]))
        small = [k for k in order if w[k] <= _BATCH_WINDOW and h[k] <= _BATCH_WINDOW]
        batches = [small[n : n + _BATCH] for n in range(0, len(small), _BATCH)]
        batches += [[k] for k in order if w[k] > _BATCH_WINDOW or h[k] > _BATCH_WINDOW]
        for idx in batches:
            seg = np.empty((len(idx), max(len(groups[k]) for k in idx), 2, 2))
            for n, k in enumerate(idx):
                seg[n, : len(groups[k])] = groups[k]
                seg[n, len(groups[k]) :] = groups[k][0, 0]
            seg = (seg - corner).astype(np.float32)
            is_solid = np.array([solid[k] for k in idx])
            stamp(
                i0[idx], w[idx], j0[idx], h[idx],
                lambda X, Y, seg=seg, is_solid=is_solid: _segment_hits(X, Y, seg, is_solid, c2),
            )  # fmt: skip
    circ = np.asarray(circles, np.float64).reshape(-1, 3)
    if len(circ):
        i0, w, j0, h = windows(circ[:, :2] - circ[:, 2:3], circ[:, :2] + circ[:, 2:3])
        small = np.flatnonzero((w <= _BATCH_WINDOW) & (h <= _BATCH_WINDOW))
        batches = [small] + [[k] for k in np.flatnonzero((w > _BATCH_WINDOW) | (h > _BATCH_WINDOW))]
        for idx in batches:
            if len(idx) == 0:
                continue
            cx, cy = ((circ[idx, :2] - corner).astype(np.float32)[:, :, None, None]).transpose(1, 0, 2, 3)
            reach2 = ((circ[idx, 2] + clearance) ** 2).astype(np.float32)[:, None, None]

            def disc_hits(X, Y, cx=cx, cy=cy, reach2=reach2):
                return (X[:, 0] - cx) ** 2 + (Y[:, 0] - cy) ** 2 <= reach2  # (G, kh, kw)

            stamp(i0[idx], w[idx], j0[idx], h[idx], disc_hits)
    return blocked, xs, ys, dx, dy


def _surrounding_cells(p, xs, ys, dx, dy) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the (up to) 4 cell centres around point ``p``."""
    fi = math.floor((p[0] - xs[0]) / dx)
    fj = math.floor((p[1] - ys[0]) / dy)
    i = np.clip([fi, fi + 1], 0, len(xs) - 1)
    j = np.clip([fj, fj + 1], 0, len(ys) - 1)
    return np.repeat(j, 2), np.tile(i, 2)


def _feasible(bounds, start, goal, edges, circles, walls, robot_radius, margin, cell) -> bool:
    """``is_feasible`` on the parts of a world; ``edges`` as in ``_clearance``."""
    clearance = robot_radius + margin
    ends = np.array([start[:2], goal[:2]], np.float64)
    if np.any(_clearance(ends, edges, circles, walls, bounds=bounds) < clearance):
        return False
    blocked, xs, ys, dx, dy = _blocked_grid(bounds, edges, circles, walls, clearance, cell)
    free = ~blocked
    sj, si = _surrounding_cells(ends[0], xs, ys, dx, dy)
    gj, gi = _surrounding_cells(ends[1], xs, ys, dx, dy)
    start_free, goal_free = free[sj, si], free[gj, gi]
    if not start_free.any() or not goal_free.any():
        return False
    # 4-connected components of the free cells (scipy's default structure for 2-D is the cross).
    labels, _ = ndimage.label(free)
    return bool(np.isin(labels[gj, gi][goal_free], labels[sj, si][start_free]).any())


def is_feasible(
    spec: WorldSpec,
    robot_radius: float = ROBOT_RADIUS,
    margin: float = FEASIBILITY_MARGIN,
    cell: float = FEASIBILITY_CELL,
) -> bool:
    """Whether a disc of ``robot_radius`` can drive from the start to the goal of ``spec``.

    The start and the goal must have ``robot_radius + margin`` of clearance (room walls included),
    and the goal must be reachable on a grid of ``cell``-sized cells over the room whose free cells
    are those whose centre keeps ``robot_radius + margin`` from every wall, polygon edge and disc
    (and is outside every polygon), moving between 4-neighbours, starting from the free cells among
    the 4 centres around the start and ending at one around the goal.

    With ``margin >= cell / sqrt(2)`` (the defaults: 0.05 >= 0.035) a True answer is a proof: the
    polyline through the cell centres keeps more than ``robot_radius`` from every obstacle. A passage
    narrower than about ``2 (robot_radius + margin) + cell`` may be reported closed.

    Args:
        spec: the world.
        robot_radius: the robot's disc. [m]
        margin: extra clearance. [m]
        cell: grid cell size (the room is split into whole cells of at most this size). [m]
    """
    if not robot_radius > 0.0 or not margin >= 0.0 or not cell > 0.0:
        raise ValueError(
            f"need robot_radius > 0, margin >= 0, cell > 0; got {robot_radius}, {margin}, {cell}"
        )
    return _feasible(
        spec.bounds,
        spec.start,
        spec.goal,
        [_edges(v) for v in spec.obstacles],
        spec.circles,
        spec.walls,
        robot_radius,
        margin,
        cell,
    )


# ---------------------------------------------------------------------------------------------
# Parameters.


@dataclass(frozen=True)
class Param:
    """One generator parameter: its default, type, allowed values and meaning."""

    name: str
    default: Any
    doc: str
    lo: float | None = None  # inclusive bounds for numbers
    hi: float | None = None
    choices: tuple[str, ...] = ()  # allowed strings

    @property
    def kind(self) -> type:
        return type(self.default)

    def convert(self, text: str) -> Any:
        """A value from spec text; raises ValueError with the problem."""
        text = text.strip()
        if self.kind is int:
            if not re.fullmatch(r"[+-]?\d+", text):
                raise ValueError(f"{self.name}={text!r} is not an int")
            return self.check(int(text))
        if self.kind is float:
            try:
                value = float(text)
            except ValueError:
                raise ValueError(f"{self.name}={text!r} is not a number") from None
            return self.check(value)
        return self.check(text)

    def check(self, value: Any) -> Any:
        """The value, validated (ints accepted for floats); raises ValueError with the problem."""
        if self.kind is str:
            if not isinstance(value, str) or value not in self.choices:
                raise ValueError(f"{self.name}={value!r} is not one of {', '.join(self.choices)}")
            return value
        if isinstance(value, bool | np.bool_) or not isinstance(
            value, int | float | np.integer | np.floating
        ):
            raise ValueError(f"{self.name}={value!r} is not a number")
        if self.kind is int:
            if isinstance(value, float | np.floating) and not float(value).is_integer():
                raise ValueError(f"{self.name}={value!r} is not an int")
            value = int(value)
        else:
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f"{self.name}={value!r} is not finite")
        if (self.lo is not None and value < self.lo) or (self.hi is not None and value > self.hi):
            raise ValueError(f"{self.name}={value!r} is outside [{self.lo:g}, {self.hi:g}]")
        return value

    def describe(self) -> str:
        if self.choices:
            allowed = "|".join(self.choices)
        else:
            allowed = f"{self.kind.__name__} in [{self.lo:g}, {self.hi:g}]"
        return f"{self.name}={self.default} ({allowed}): {self.doc}"


_COMMON = (
    Param("robot_radius", ROBOT_RADIUS, "robot disc radius for the feasibility check [m]", 0.05, 1.0),
    Param("margin", FEASIBILITY_MARGIN, "extra clearance of the feasibility check [m]", 0.0, 0.5),
    Param("scale", 1.0, "every length of the drawn world times this (worlds for a larger robot)", 0.5, 5.0),
)


def _room(width: float, height: float) -> tuple[Param, Param]:
    return (
        Param("room_width", width, "room size along x [m]", 6.0, 50.0),
        Param("room_height", height, "room size along y [m]", 6.0, 50.0),
    )


_STYLE = Param(
    "style", "mixed", "walls as thin segments, 0.1 m polygons, or either per world", choices=STYLES
)


@dataclass(frozen=True)
class Generator:
    """A world family, called as ``gen(count, *, seed=0, validate=True, **params) -> list[WorldSpec]``."""

    name: str
    kind_id: int  # third entry of every world's seed sequence; never change it (worlds would change)
    draw: Callable[[np.random.Generator, dict], dict]  # one candidate layout
    params: tuple[Param, ...]
    doc: str
    ranges: tuple[tuple[str, str], ...] = ()  # (low, high) parameter pairs that must be ordered

    def resolve(self, params: dict) -> dict:
        """Every parameter, defaults filled in and checked; raises SpecError naming the kind."""
        by_name = {p.name: p for p in self.params}
        unknown = sorted(set(params) - set(by_name))
        if unknown:
            raise SpecError(
                f"{self.name}: unknown parameter {unknown[0]!r} (known: seed, {', '.join(by_name)})"
            )
        out = {}
        for p in self.params:
            try:
                out[p.name] = p.check(params[p.name]) if p.name in params else p.default
            except ValueError as err:
                raise SpecError(f"{self.name}: {err}") from None
        for lo, hi in self.ranges:
            if out[lo] > out[hi]:
                raise SpecError(f"{self.name}: {lo}={out[lo]} is above {hi}={out[hi]}")
        return out

    def world(self, index: int, *, seed: int, params: dict, validate: bool = True) -> WorldSpec:
        """World ``index`` of the suite; ``params`` already resolved (``resolve``)."""
        name = f"{self.name}_{seed}_{index:05d}"
        rng = np.random.default_rng([seed, index, self.kind_id])
        r, m, scale = params["robot_radius"], params["margin"], params["scale"]
        # A scaled world is drawn at scale 1 for a disc of r / scale, then every length is multiplied.
        drawn = params if scale == 1.0 else {**params, "robot_radius": r / scale, "margin": m / scale}
        for _ in range(MAX_ATTEMPTS):
            try:
                layout = self.draw(rng, drawn)
            except _RedrawError:
                continue
            parts = _rounded(_scaled(layout, scale))
            ends = np.array([parts["start"], parts["goal"]])
            edges = [_edges(v) for v in parts["obstacles"]]
            clearance = _clearance(ends, edges, parts["circles"], parts["walls"])
            if np.any(clearance < START_GOAL_CLEARANCE * scale):
                continue
            if not _feasible(
                parts["bounds"], parts["start"], parts["goal"], edges, parts["circles"], parts["walls"],
                r, m, FEASIBILITY_CELL,
            ):  # fmt: skip
                continue
            meta = {
                "suite": self.name,
                "seed": seed,
                "index": index,
                "generator": dict(params),
                "layout": _plain(layout.get("layout", {})),
            }
            d = {
                "name": name,
                "description": f"Generated world {index} of suite {self.name!r}, seed {seed}.",
                "bounds": parts["bounds"],
                "start": parts["start"],  # heading filled in by world_from_dict: facing the goal
                "goal": parts["goal"],
                "obstacles": parts["obstacles"],
                "circles": parts["circles"],
                "walls": parts["walls"],
                "meta": meta,
            }
            source = f"{self.name}:{seed}[{index}]"
            return world_from_dict(d, source=source) if validate else _trusted_spec(d, source)
        shown = ", ".join(f"{k}={v}" for k, v in params.items())
        raise RuntimeError(
            f"{name}: no feasible world in {MAX_ATTEMPTS} draws ({shown}); relax the parameters"
        )

    def __call__(self, count: int, *, seed: int = 0, validate: bool = True, **params) -> list[WorldSpec]:
        count, seed = _check_count(count, self.name), _check_seed(seed, self.name)
        resolved = self.resolve(params)
        return [self.world(i, seed=seed, params=resolved, validate=validate) for i in range(count)]


def _frozen(a, shape) -> np.ndarray:
    a = np.array(a, np.float64).reshape(shape)
    a.flags.writeable = False
    return a


def _trusted_spec(d: dict, source: str) -> WorldSpec:
    """The ``WorldSpec`` that ``world_from_dict(d, source)`` builds, without its checks.

    Only for dicts this module drew: their polygons are simple by construction and their start and
    goal keep ``START_GOAL_CLEARANCE`` from every obstacle (checked); tests compare the two paths.
    """
    (sx, sy), (gx, gy) = d["start"], d["goal"]
    return WorldSpec(
        name=d["name"],
        bounds=tuple(float(v) for v in d["bounds"]),
        start=(float(sx), float(sy), math.atan2(gy - sy, gx - sx)),
        goal=(float(gx), float(gy)),
        obstacles=tuple(_frozen(v, (-1, 2)) for v in d["obstacles"]),
        circles=_frozen(d["circles"], (-1, 3)),
        walls=_frozen(d["walls"], (-1, 2, 2)),
        goal_radius=DEFAULT_GOAL_RADIUS,
        source=source,
        description=d["description"],
        meta=json.loads(json.dumps(d["meta"], allow_nan=False)),
    )


def _check_count(count: Any, where: str) -> int:
    if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 1:
        raise SpecError(f"{where}: count {count!r} is not a positive int")
    if count > MAX_COUNT:
        raise SpecError(f"{where}: count {count} is above {MAX_COUNT:,}")
    return int(count)


def _check_seed(seed: Any, where: str) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise SpecError(f"{where}: seed {seed!r} is not a non-negative int")
    return int(seed)


def _round(x) -> Any:
    return np.round(np.asarray(x, np.float64), COORD_DECIMALS).tolist()


def _scaled(layout: dict, scale: float) -> dict:
    """The drawn geometry with every length times ``scale`` (about the origin; headings unchanged).

    ``layout["layout"]`` (the facts recorded in ``meta``) is left as drawn."""
    if scale == 1.0:
        return layout
    out = dict(layout)
    out["bounds"] = np.asarray(layout["bounds"], np.float64) * scale
    out["start"] = np.asarray(layout["start"], np.float64)[:2] * scale
    out["goal"] = np.asarray(layout["goal"], np.float64)[:2] * scale
    out["obstacles"] = [np.asarray(p, np.float64) * scale for p in layout.get("obstacles", [])]
    out["circles"] = np.asarray(layout.get("circles", []), np.float64).reshape(-1, 3) * scale
    out["walls"] = np.asarray(layout.get("walls", []), np.float64).reshape(-1, 2, 2) * scale
    return out


def _rounded(layout: dict) -> dict:
    return {
        "bounds": _round(layout["bounds"]),
        "start": _round(layout["start"][:2]),
        "goal": _round(layout["goal"][:2]),
        "obstacles": [_round(p) for p in layout.get("obstacles", [])],
        "circles": np.asarray(_round(layout.get("circles", [])), np.float64).reshape(-1, 3).tolist(),
        "walls": np.asarray(_round(layout.get("walls", [])), np.float64).reshape(-1, 2, 2).tolist(),
    }


def _plain(x: Any) -> Any:
    """Layout facts as plain JSON values, floats rounded like the geometry."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple | np.ndarray):
        return [_plain(v) for v in (x.tolist() if isinstance(x, np.ndarray) else x)]
    if isinstance(x, bool | np.bool_):
        return bool(x)
    if isinstance(x, int | np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        return round(float(x), COORD_DECIMALS)
    return x


# ---------------------------------------------------------------------------------------------
# Shapes.


def _rotation(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def _convex_polygons(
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


def _convex_polygon(rng: np.random.Generator, across: float) -> np.ndarray:
    """(n, 2) convex polygon of 3-7 vertices centred on the origin, at most ``across`` wide."""
    v, n, _ = _convex_polygons(rng, np.array([across]))
    return v[0, : n[0]]


def _random_shape(rng, circle_fraction: float, size_lo: float, size_hi: float):
    """A disc or a convex polygon centred on the origin, ``size_lo``-``size_hi`` across.

    Returns:
        ("circle", diameter) or ("polygon", (n, 2) vertices). [m]
    """
    if rng.random() < circle_fraction:
        return "circle", rng.uniform(size_lo, size_hi)
    return "polygon", _convex_polygon(rng, rng.uniform(size_lo, size_hi))


def _rectangle(a: np.ndarray, b: np.ndarray, thickness: float) -> np.ndarray:
    """(4, 2) rectangle of ``thickness`` centred on segment a-b."""
    u = (b - a) / np.hypot(*(b - a))
    n = np.array([-u[1], u[0]]) * (0.5 * thickness)
    return np.array([a - n, b - n, b + n, a + n])


def _style(rng, style: str) -> str:
    return str(rng.choice(["thin", "thick"])) if style == "mixed" else style


def _wall_pieces(pieces, style: str, out: dict) -> None:
    """Add wall pieces (pairs of points) to a layout as thin walls or 0.1 m rectangles."""
    for a, b in pieces:
        a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
        if np.hypot(*(b - a)) < 1e-3:
            continue
        if style == "thin":
            out["walls"].append(np.array([a, b]))
        else:
            out["obstacles"].append(_rectangle(a, b, THICKNESS))


def _empty_layout(width: float, height: float) -> dict:
    return {"bounds": [0.0, 0.0, width, height], "obstacles": [], "circles": [], "walls": [], "layout": {}}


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
            if any(np.hypot(*(c - p)) < radius + START_GOAL_CLEARANCE + _SLACK for p in avoid):
                continue
            if any(np.hypot(*(c - q)) < radius + rq + 0.1 for q, rq in taken):
                continue
            if len(segs) and np.sqrt(_segment_dist2(c[0], c[1], segs).min()) < radius + 0.1:
                continue
            taken.append((c, radius))
            if kind == "circle":
                out["circles"].append([c[0], c[1], radius])
            else:
                out["obstacles"].append(shape + c)
            break
        else:
            raise _RedrawError


# ---------------------------------------------------------------------------------------------
# The kinds.


def _draw_random(rng: np.random.Generator, p: dict) -> dict:
    width, height = p["room_width"], p["room_height"]
    out = _empty_layout(width, height)
    start = np.array([rng.uniform(0.6, 1.6), rng.uniform(1.0, height - 1.0)])
    goal = np.array([width - rng.uniform(0.6, 1.6), rng.uniform(1.0, height - 1.0)])
    out["start"], out["goal"] = start, goal
    keep = START_GOAL_CLEARANCE + _SLACK
    target = p["density"] * width * height
    if p["corridor"] == "on":
        # A hidden route start -> 2 random via points -> goal that obstacles keep clear of by the
        # robot's radius, the margin and a cell, so the flood fill finds it: every draw is feasible.
        via = rng.uniform([0.6, 0.6], [width - 0.6, height - 0.6], size=(2, 2))
        route = np.array([start, via[0], via[1], goal])
        route_segments = np.stack([route[:-1], route[1:]], axis=1)
        route_keep = p["robot_radius"] + p["margin"] + FEASIBILITY_CELL + _SLACK
    area = 0.0
    placed = np.empty((0, 3))  # x, y, bounding radius [m]
    budget, tries, batch = 1000 + int(100 * target), 0, 64
    while area < target:
        if tries > budget:
            raise _RedrawError  # cannot pack this density without overlaps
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
            ok &= _segment_dist2(cx, cy, route_segments).min(axis=0) >= (radius + route_keep) ** 2
        if len(placed):  # bounding discs must not overlap the placed ones...
            d2 = (cx[:, None] - placed[:, 0]) ** 2 + (cy[:, None] - placed[:, 1]) ** 2
            ok &= np.all(d2 >= (radius[:, None] + placed[:, 2]) ** 2, axis=1)
        # Shapes only for the candidates left; then greedily in order, each must not overlap an
        # earlier candidate of this batch that was taken.
        areas = math.pi * disc_radius**2
        row = np.zeros(batch, int)
        polys = np.flatnonzero(ok & ~is_disc)
        shapes, counts, poly_area = _convex_polygons(rng, across[polys])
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


def _draw_utrap(rng: np.random.Generator, p: dict) -> dict:
    width, height = p["room_width"], p["room_height"]
    out = _empty_layout(width, height)
    style = _style(rng, p["style"])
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
    rot = _rotation(angle)
    u_pts = (u_local - mid) @ rot.T
    ends = (np.array([start_local, goal_local]) - mid) @ rot.T
    # Centre the drawing anywhere that keeps the U 0.7 m and the ends 0.6 m off the room walls.
    lo = np.maximum(0.7 - u_pts.min(axis=0), 0.6 - ends.min(axis=0))
    hi = np.minimum(
        [width - 0.7, height - 0.7] - u_pts.max(axis=0), [width - 0.6, height - 0.6] - ends.max(axis=0)
    )
    if np.any(lo > hi):
        raise _RedrawError
    centre = rng.uniform(lo, hi)
    u_pts = u_pts + centre
    out["start"], out["goal"] = ends[0] + centre, ends[1] + centre
    if style == "thick":
        out["obstacles"].append(u_pts)
        u_segments = _edges(u_pts)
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
    out = _empty_layout(width, height)
    style = _style(rng, p["style"])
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
        raise _RedrawError
    k = int(rng.choice(2, p=lengths / lengths.sum()))
    s_wide = rng.uniform(*intervals[k])
    gaps = sorted([(s_narrow, g_narrow), (s_wide, g_wide)])
    # Pieces reach past the room's sides so a tilted 0.1 m rectangle leaves no sliver at the wall.
    ext = 0.0 if style == "thin" else THICKNESS * (abs(math.tan(tilt)) + 1.0)
    cuts = [s_lo - ext]
    for s, g in gaps:
        cuts += [s - 0.5 * g, s + 0.5 * g]
    cuts.append(s_hi + ext)
    _wall_pieces([(p0 + cuts[i] * u, p0 + cuts[i + 1] * u) for i in range(0, len(cuts), 2)], style, out)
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
        raise _RedrawError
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
    out = _empty_layout(width, height)
    style = _style(rng, p["style"])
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
                raise _RedrawError
            doors.append(door)
            rooms.append([xs[i], r0, xs[i + 1], r1])
        pieces += [((a, wall_y), (b, wall_y)) for a, b in _cut(0.0, width, doors)]
        for x in xs[1:-1]:  # partitions between neighbouring offices
            inner = []
            if rng.random() < p["inner_doors"]:
                door = _door(rng, r0, r1, p)
                inner = [door] if door is not None else []
            pieces += [((x, a), (x, b)) for a, b in _cut(r0, r1, inner)]
    _wall_pieces(pieces, style, out)
    i_start, i_goal = rng.choice(len(rooms), size=2, replace=False)
    keep = START_GOAL_CLEARANCE + 0.5 * THICKNESS
    for key, i in (("start", i_start), ("goal", i_goal)):
        x0, y0, x1, y1 = rooms[i]
        if x1 - x0 <= 2 * keep or y1 - y0 <= 2 * keep:
            raise _RedrawError
        out[key] = rng.uniform([x0 + keep, y0 + keep], [x1 - keep, y1 - keep])
    out["layout"] = {
        "style": style,
        "corridor": [y_lo, y_hi],
        "rooms": rooms,
        "start_room": int(i_start),
        "goal_room": int(i_goal),
    }
    return out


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
    out = _empty_layout(width, height)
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
        v = (v - c) @ _rotation(rng.uniform(-turn, turn)).T * rng.uniform(0.8, 1.2) + c + shift()
        out["obstacles"].append(v)
    for cx, cy, r in _PAPER_CIRCLES:
        c = np.array([cx, cy]) + shift()
        out["circles"].append([c[0], c[1], r * rng.uniform(0.8, 1.2)])
    for a, b in _PAPER_WALLS:
        w = np.asarray([a, b], np.float64)
        c = w.mean(axis=0)
        out["walls"].append((w - c) @ _rotation(rng.uniform(-turn, turn)).T + c + shift())
    start = np.asarray(_PAPER_START) + rng.uniform(-p["start_jitter"], p["start_jitter"], size=2)
    goal = np.asarray(_PAPER_GOAL) + rng.uniform(-p["goal_jitter"], p["goal_jitter"], size=2)
    out["start"], out["goal"] = start, goal
    existing = [seg for poly in out["obstacles"] for seg in _edges(poly)] + list(out["walls"])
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
            if any(np.hypot(*(c - q)) < radius + START_GOAL_CLEARANCE + _SLACK for q in avoid):
                continue
            if np.sqrt(_segment_dist2(c[0], c[1], segs).min()) < radius + 0.3:
                continue
            if len(circles) and np.any(np.hypot(*(circles[:, :2] - c).T) < circles[:, 2] + radius + 0.3):
                continue
            if any(_inside_polygon(c[0], c[1], _edges(v)) for v in out["obstacles"]):
                continue
            box = np.array(
                [c - half, [c[0] + half[0], c[1] - half[1]], c + half, [c[0] - half[0], c[1] + half[1]]]
            )
            out["obstacles"].append(box)
            segs = np.concatenate([segs, _edges(box)])
            break
        else:
            raise _RedrawError


GENERATORS: dict[str, Generator] = {
    g.name: g
    for g in (
        Generator(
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
                *_room(10.0, 8.0),
                *_COMMON,
            ),
            "convex polygons (3-7 vertices on a circle 0.2-1.0 m across, squashed by up to half) and discs "
            "(radius 0.1-0.5 m), not "
            "overlapping, at least 0.6 m from the start (x 0.6-1.6 m from the west wall) and the goal "
            "(0.6-1.6 m from the east wall), until their area reaches density",
        ),
        Generator(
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
                _STYLE,
                *_room(10.0, 8.0),
                *_COMMON,
            ),
            "a U-shaped trap across the start-goal line, open toward the start, which stands 0.8-2 m "
            "before its mouth; the goal is 0.8-2 m behind its bottom",
            (("u_width_min", "u_width_max"), ("u_depth_min", "u_depth_max")),
        ),
        Generator(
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
                _STYLE,
                *_room(10.0, 8.0),
                *_COMMON,
            ),
            "a wall across the room with a narrow gap crossed by the straight start-goal line and a "
            "wide gap at least 1 m of wall away; start and goal 2-4.5 m either side",
            (("narrow_min", "narrow_max"), ("wide_min", "wide_max")),
        ),
        Generator(
            "rooms",
            4,
            _draw_rooms,
            (
                Param("door_min", 0.9, "narrowest door [m]", 0.6, 2.0),
                Param("door_max", 1.4, "widest door [m]", 0.6, 2.0),
                Param("rooms_min", 2, "fewest offices on each side of the corridor", 1, 10),
                Param("rooms_max", 4, "most offices on each side (at most one per 2 m of width)", 1, 10),
                Param("inner_doors", 0.3, "probability of a door between neighbouring offices", 0.0, 1.0),
                _STYLE,
                *_room(10.0, 8.0),
                *_COMMON,
            ),
            "offices (at least 2 m wide) on both sides of a 1.4-2.0 m corridor along x, each with a door "
            "onto it; start and goal in different offices, 0.6 m clear of their walls",
            (("door_min", "door_max"), ("rooms_min", "rooms_max")),
        ),
        Generator(
            "paperlike",
            5,
            _draw_paperlike,
            (
                Param("jitter", 0.3, "obstacles moved by up to this much along x and y [m]", 0.0, 1.0),
                Param("rotation", 0.3, "obstacles turned by up to this much [rad]", 0.0, math.pi),
                Param("start_jitter", 0.3, "start moved off (3, 7) by up to this much [m]", 0.0, 0.6),
                Param("goal_jitter", 0.4, "goal moved off (9, 4) by up to this much [m]", 0.0, 0.6),
                Param("extra_boxes", 2, "up to this many extra boxes (0.3-0.8 m)", 0, 10),
                *_COMMON,
            ),
            "worlds/paper/paper_1a.json's 10 m x 8 m layout (north box, triangle, pentagon, L-shape, "
            "two discs, plank) jittered, scaled 0.8-1.2 and turned, plus a few boxes",
        ),
    )
}


def generate(kind: str, count: int, *, seed: int = 0, validate: bool = True, **params) -> list[WorldSpec]:
    """``count`` feasible worlds of generator ``kind``; world i depends only on (kind, seed, i, params).

    Args:
        kind: a key of ``GENERATORS``.
        count: number of worlds, >= 1.
        seed: non-negative int.
        validate: build each world through ``world_from_dict`` (its full format checks). False builds
            the identical ``WorldSpec`` directly, about three times as fast for ``random``
            (``world_from_dict`` spends ~9-12 ms checking a world of ~30 polygons); the tests check
            that both paths give the same worlds.
        **params: the kind's parameters (``describe_generators()``); unknown names are an error.

    Raises:
        SpecError: unknown kind or parameter, bad value, count or seed.
        RuntimeError: no feasible world in ``MAX_ATTEMPTS`` draws for some index.
    """
    if kind not in GENERATORS:
        raise SpecError(f"unknown generator {kind!r} (known: {', '.join(GENERATORS)})")
    return GENERATORS[kind](count, seed=seed, validate=validate, **params)


def describe_generators() -> str:
    """Text listing the spec syntax, every kind and its parameters with their defaults."""
    lines = [
        "World generator specs: KIND:COUNT[:KEY=VALUE[,KEY=VALUE...]] (pairs separated by ',' or ':'),",
        "e.g. random:4096:seed=0 or gaps:100:seed=2,style=thin. seed: non-negative int (default 0).",
    ]
    for g in GENERATORS.values():
        lines.append(f"{g.name}: {g.doc}.")
        lines += [f"    {p.describe()}" for p in g.params]
    return "\n".join(lines)


_SEPARATORS = re.compile(r"[,:]")


def parse_spec(text: str) -> tuple[str, int, dict]:
    """Read ``KIND:COUNT[:KEY=VALUE[,KEY=VALUE...]]`` (pairs separated by ``,`` or ``:``).

    Returns:
        (kind, count, params), params holding ``seed`` (default 0) and the converted, checked
        parameters given, so that ``generate(kind, count, **params)`` draws the suite.

    Raises:
        SpecError: one line, ``bad world spec '<text>': <problem>``.
    """
    if not isinstance(text, str):
        raise SpecError(f"bad world spec {text!r}: expected a string, got {type(text).__name__}")

    def fail(problem: str) -> SpecError:
        return SpecError(f"bad world spec {text!r}: {problem}")

    parts = text.strip().split(":", 2)
    kind = parts[0].strip()
    if kind not in GENERATORS:
        return_hint = f"known: {', '.join(GENERATORS)}"
        raise fail(f"unknown generator {kind!r} ({return_hint}); syntax KIND:COUNT[:KEY=VALUE,...]")
    gen = GENERATORS[kind]
    if len(parts) < 2 or not parts[1].strip():
        raise fail("missing COUNT (syntax KIND:COUNT[:KEY=VALUE,...])")
    count_text = parts[1].strip()
    if not re.fullmatch(r"\+?\d+", count_text) or int(count_text) < 1:
        raise fail(f"count {count_text!r} is not a positive int")
    if int(count_text) > MAX_COUNT:
        raise fail(f"count {count_text} is above {MAX_COUNT:,} (split the suite into several specs)")
    params: dict[str, Any] = {"seed": 0}
    given: set[str] = set()
    by_name = {p.name: p for p in gen.params}
    for item in _SEPARATORS.split(parts[2]) if len(parts) > 2 else []:
        item = item.strip()
        if not item:
            raise fail("empty KEY=VALUE pair")
        key, eq, value = item.partition("=")
        key, value = key.strip(), value.strip()
        if not eq or not key or not value:
            raise fail(f"{item!r} is not KEY=VALUE")
        if key in given:
            raise fail(f"parameter {key!r} given twice")
        given.add(key)
        if key == "seed":
            if not re.fullmatch(r"\+?\d+", value):
                raise fail(f"seed {value!r} is not a non-negative int")
            params["seed"] = int(value)
        elif key not in by_name:
            raise fail(f"unknown parameter {key!r} for {kind} (known: seed, {', '.join(by_name)})")
        else:
            try:
                params[key] = by_name[key].convert(value)
            except ValueError as err:
                raise fail(str(err)) from None
    try:
        gen.resolve({k: v for k, v in params.items() if k != "seed"})
    except SpecError as err:
        raise fail(str(err).split(": ", 1)[1]) from None
    return kind, int(count_text), params


def worlds_from_spec(text: str, *, validate: bool = True) -> list[WorldSpec]:
    """The worlds a spec string names: ``generate(kind, count, **params)`` from ``parse_spec(text)``.

    Raises:
        SpecError: a bad spec.
        RuntimeError: the generator found no feasible world for some index.
    """
    kind, count, params = parse_spec(text)
    return generate(kind, count, validate=validate, **params)
