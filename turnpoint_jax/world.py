"""Worlds: the JSON world format v1 (load, validate, save) and its packing into ``World`` arrays.

A world file is one JSON object; lengths are in metres, angles in radians::

    {"name": "paper_1a", "bounds": [0.0, 0.0, 10.0, 8.0], "start": [3.0, 7.0, 0.0], "goal": [9.0, 4.0],
     "obstacles": [[[4.3, 5.5], [4.9, 5.5], [4.9, 7.1], [4.3, 7.1]]], "circles": [[6.0, 2.0, 0.3]],
     "walls": [[[1.0, 1.0], [1.0, 3.0]]]}

Keys:

- ``name`` (required): non-empty string.
- ``bounds`` (required): ``[xmin, ymin, xmax, ymax]`` of a walled rectangle; its 4 edges are walls.
- ``start`` (required): ``[x, y]`` or ``[x, y, heading]``; the heading defaults to facing the goal.
- ``goal`` (required): ``[x, y]``.
- ``obstacles``: simple polygons, each a list of at least 3 ``[x, y]`` vertices (implicitly closed,
  either orientation, non-zero area, no two non-adjacent edges touching).
- ``circles``: ``[x, y, radius]`` discs, radius > 0.
- ``walls``: thin line segments ``[[x0, y0], [x1, y1]]`` of non-zero length.
- ``goal_radius``: success tolerance around the goal, > 0 (default 0.1).
- ``description``: free text.
- ``meta``: an object of plain JSON facts about the world that are not geometry (its suite, the
  benchmark's reference path length, a robot profile); kept by ``to_dict``.

Any other key is rejected with an error naming it, so a typo does not silently drop data; keys that
start with ``x-`` or ``_`` are extensions and comments: they are accepted and ignored (and not kept by
``to_dict``). Duplicate keys in one object are rejected too.

The start and the goal must lie strictly inside the bounds and outside every obstacle: a point inside
a polygon or a disc, or within 1e-9 m of any wall, polygon edge or disc edge is rejected. Obstacles may
overlap each other and may touch the bounds. Every number (coordinates, radii, the heading) lies within
+-``COORDINATE_LIMIT`` (1000 m): the simulator runs in float32.

Every problem raises ``WorldError`` with a one-line message ``"<file>: <field>: <problem>"``. Host-side
code here is plain numpy; only ``to_world`` and ``pack_worlds`` build JAX arrays.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import numbers
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from turnpoint_jax.files import InputError, atomic_write_text, read_json_file
from turnpoint_jax.types import World

FORMAT_KEYS = (
    "name",
    "description",
    "bounds",
    "start",
    "goal",
    "goal_radius",
    "obstacles",
    "circles",
    "walls",
    "meta",
)
REQUIRED_KEYS = ("name", "bounds", "start", "goal")
DEFAULT_GOAL_RADIUS = 0.1  # [m]
TOUCH_TOLERANCE = 1e-9  # [m] a start or goal this close to a wall is on it
# [m, rad] bound on every number of a world: the simulator runs in float32 (about 0.1 mm resolution at
# 1 km) and stands in 1e4 m for an infinite distance (velocity.py), far beyond any distance within it.
COORDINATE_LIMIT = 1000.0
MAX_HORIZON = 86400.0  # [s] longest rollout horizon accepted (a simulated day; the step counter is int32)
_EPS = 1e-12  # zero test for areas and cross products of metre-sized vectors

# Padding far outside every world, finite so that a forgotten mask cannot produce NaN.
PAD_SEGMENT = ((1.0e4, 1.0e4), (1.0e4 + 1.0, 1.0e4))  # [m] a short unit segment
PAD_CIRCLE = (1.0e4, 1.0e4, 1.0)  # [m] x, y, radius

BUILTIN_PREFIX = "builtin:"


class WorldError(InputError):
    """An invalid world; the message is one line ``"<file>: <field>: <problem>"``."""


@dataclass(frozen=True, eq=False)
class WorldSpec:
    """Host-side description of one world (numpy float64, read-only arrays).

    Compared by identity (``eq=False``): numpy fields make ``==`` ambiguous; compare ``to_dict()``.
    """

    name: str
    bounds: tuple[float, float, float, float]  # [m] xmin, ymin, xmax, ymax
    start: tuple[float, float, float]  # [m, m, rad] start pose, heading filled in
    goal: tuple[float, float]  # [m]
    obstacles: tuple[np.ndarray, ...]  # each (N, 2) [m] polygon vertices, implicitly closed
    circles: np.ndarray  # (C, 3) [m] x, y, radius
    walls: np.ndarray  # (W, 2, 2) [m] thin segments
    goal_radius: float = DEFAULT_GOAL_RADIUS  # [m]
    source: str = "<dict>"  # file it was read from
    description: str = ""  # free text
    meta: dict = dataclasses.field(default_factory=dict)  # JSON-able facts about the world (suite, scoring)

    def segments(self) -> np.ndarray:
        """(S, 2, 2) [m]: the 4 bounds edges, then every polygon edge (closing edge included), walls."""
        parts = [_bounds_edges(self.bounds)]
        parts += [_polygon_edges(p) for p in self.obstacles]
        parts.append(np.asarray(self.walls, np.float64).reshape(-1, 2, 2))
        return np.concatenate(parts, axis=0)

    def to_dict(self) -> dict[str, Any]:
        """World format v1 as plain Python values; ``world_from_dict`` reads it back unchanged."""
        d: dict[str, Any] = {"name": self.name}
        if self.description:
            d["description"] = self.description
        if self.meta:
            d["meta"] = json.loads(json.dumps(self.meta))
        d["bounds"] = [float(v) for v in self.bounds]
        d["start"] = [float(v) for v in self.start]
        d["goal"] = [float(v) for v in self.goal]
        d["goal_radius"] = float(self.goal_radius)
        d["obstacles"] = [np.asarray(p, np.float64).tolist() for p in self.obstacles]
        d["circles"] = np.asarray(self.circles, np.float64).tolist()
        d["walls"] = np.asarray(self.walls, np.float64).tolist()
        return d


# ---------------------------------------------------------------------------------------------
# Plane geometry in numpy (validation only).


def _bounds_edges(bounds: Sequence[float]) -> np.ndarray:
    x0, y0, x1, y1 = bounds
    corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], np.float64)
    return _polygon_edges(corners)


def _polygon_edges(vertices: np.ndarray) -> np.ndarray:
    """(N, 2, 2) edges of a closed polygon, the closing edge last."""
    v = np.asarray(vertices, np.float64).reshape(-1, 2)
    return np.stack([v, np.roll(v, -1, axis=0)], axis=1)


def _turn(ax, ay, bx, by, cx, cy) -> np.ndarray:
    """Sign of the turn a -> b -> c, elementwise (0 when the cross product is within ``_EPS`` of 0)."""
    v = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    return np.where(np.abs(v) <= _EPS, 0, np.sign(v)).astype(np.int8)


def _within_box(ax, ay, bx, by, px, py) -> np.ndarray:
    """p lies in the bounding box of [a, b] (grown by ``_EPS``), elementwise."""
    return (
        (px >= np.minimum(ax, bx) - _EPS)
        & (px <= np.maximum(ax, bx) + _EPS)
        & (py >= np.minimum(ay, by) - _EPS)
        & (py <= np.maximum(ay, by) + _EPS)
    )


def _segments_touch(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(P,) closed segments p[k] = [p1, p2] and q[k] = [q1, q2] ((P, 2, 2) each) share a point.

    Crossing, touching or overlapping, with collinearity judged to ``_EPS``.
    """
    (p1x, p1y), (p2x, p2y) = p[:, 0].T, p[:, 1].T
    (q1x, q1y), (q2x, q2y) = q[:, 0].T, q[:, 1].T
    d1 = _turn(q1x, q1y, q2x, q2y, p1x, p1y)
    d2 = _turn(q1x, q1y, q2x, q2y, p2x, p2y)
    d3 = _turn(p1x, p1y, p2x, p2y, q1x, q1y)
    d4 = _turn(p1x, p1y, p2x, p2y, q2x, q2y)
    proper = (d1 * d2 < 0) & (d3 * d4 < 0)
    return (
        proper
        | ((d1 == 0) & _within_box(q1x, q1y, q2x, q2y, p1x, p1y))
        | ((d2 == 0) & _within_box(q1x, q1y, q2x, q2y, p2x, p2y))
        | ((d3 == 0) & _within_box(p1x, p1y, p2x, p2y, q1x, q1y))
        | ((d4 == 0) & _within_box(p1x, p1y, p2x, p2y, q2x, q2y))
    )


def _point_segments_distance(p: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """(S,) distance from the point p (2,) to each segment of seg (S, 2, 2)."""
    a = seg[:, 0]
    ab = seg[:, 1] - a
    ap = p - a
    len2 = ab[:, 0] * ab[:, 0] + ab[:, 1] * ab[:, 1]
    along = ap[:, 0] * ab[:, 0] + ap[:, 1] * ab[:, 1]
    t = np.where(len2 == 0.0, 0.0, np.clip(along / np.where(len2 == 0.0, 1.0, len2), 0.0, 1.0))
    return np.hypot(ap[:, 0] - t * ab[:, 0], ap[:, 1] - t * ab[:, 1])


def _crossings(p: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """(E,) bool: a ray from p towards +x crosses each edge (the even-odd rule's test)."""
    x, y = p
    x0, y0 = edges[:, 0, 0], edges[:, 0, 1]
    x1, y1 = edges[:, 1, 0], edges[:, 1, 1]
    spans = (y0 > y) != (y1 > y)
    dy = np.where(spans, y1 - y0, 1.0)
    return spans & (x < x0 + (y - y0) * (x1 - x0) / dy)


_PAIR_BLOCK = 1 << 20  # edge pairs tested at once by the self-intersection check (bounds memory)
_PAIRS: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _edge_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Non-adjacent edge pairs (i, j), i < j, of an n-gon, in the order of a loop over i then j."""
    if n not in _PAIRS:
        i, j = np.triu_indices(n, k=2)
        keep = ~((i == 0) & (j == n - 1))  # adjacent through the closing edge
        pairs = (i[keep], j[keep])
        if n > 64:
            return pairs  # large polygons are rare: not worth keeping
        _PAIRS[n] = pairs
    return _PAIRS[n]


def _first_crossing(edges: np.ndarray, offsets: np.ndarray, sizes: np.ndarray) -> dict[int, tuple[int, int]]:
    """First pair of non-adjacent edges that meet, per polygon (polygon index -> (i, j)).

    ``edges`` holds every polygon's edges back to back, polygon k's from ``offsets[k]``.
    """
    found: dict[int, tuple[int, int]] = {}
    small = [k for k, n in enumerate(sizes) if n <= 64]
    if small:
        pairs = [_edge_pairs(int(sizes[k])) for k in small]
        i = np.concatenate([p[0] for p in pairs])
        j = np.concatenate([p[1] for p in pairs])
        owner = np.repeat(small, [len(p[0]) for p in pairs])
        base = offsets[owner]
        for at in np.flatnonzero(_segments_touch(edges[base + i], edges[base + j])):
            found.setdefault(int(owner[at]), (int(i[at]), int(j[at])))
    for k, n in enumerate(sizes):
        if n <= 64:
            continue
        i, j = _edge_pairs(int(n))
        for lo in range(0, len(i), _PAIR_BLOCK):
            bi, bj = i[lo : lo + _PAIR_BLOCK], j[lo : lo + _PAIR_BLOCK]
            hits = np.flatnonzero(_segments_touch(edges[offsets[k] + bi], edges[offsets[k] + bj]))
            if len(hits):
                found[k] = (int(bi[hits[0]]), int(bj[hits[0]]))
                break
    return found


def _polygons_edges(polygons: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Every polygon's edges back to back, (E, 2, 2) (each closing edge last), and each edge's polygon."""
    sizes = np.array([len(v) for v in polygons], np.int64)
    v = np.concatenate(polygons).reshape(-1, 2) if len(polygons) else np.zeros((0, 2))
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    owner = np.repeat(np.arange(len(polygons)), sizes)
    local = np.arange(len(v)) - offsets[owner]
    nxt = offsets[owner] + (local + 1) % np.maximum(sizes[owner], 1)
    return np.stack([v, v[nxt]], axis=1), owner


def _first(mask: np.ndarray, owner: np.ndarray, local: np.ndarray) -> dict[int, int]:
    """Per owner, the local index of its first True entry of ``mask``."""
    out: dict[int, int] = {}
    for at in np.flatnonzero(mask):
        out.setdefault(int(owner[at]), int(local[at]))
    return out


def _polygon_problems(polygons: Sequence[np.ndarray]) -> tuple[int, str] | None:
    """The first polygon that is not simple with non-zero area, and why; None if all are fine.

    Vectorised over every vertex and edge pair of every polygon. Each polygon's problems are tested in
    the order: too few vertices, coinciding neighbours, all vertices collinear, an edge folding back onto
    the previous one, two non-adjacent edges meeting, zero area; the first one found is reported.
    """
    sizes = np.array([len(v) for v in polygons], np.int64)
    short = {k: f"polygon has {n} vertices, needs at least 3" for k, n in enumerate(sizes) if n < 3}
    good = [k for k in range(len(polygons)) if k not in short]
    problems: dict[int, str] = dict(short)
    if good:
        v = np.concatenate([polygons[k] for k in good]).reshape(-1, 2)
        n_good = sizes[good]
        offsets = np.concatenate([[0], np.cumsum(n_good)[:-1]])
        owner = np.repeat(np.arange(len(good)), n_good)
        local = np.arange(len(v)) - offsets[owner]
        nxt = offsets[owner] + (local + 1) % n_good[owner]
        w = v[nxt]
        edges = np.stack([v, w], axis=1)
        ex, ey = w[:, 0] - v[:, 0], w[:, 1] - v[:, 1]
        coincide = _first(np.all(np.abs(v - w) <= _EPS, axis=1), owner, local)
        v0 = v[offsets[owner]]
        v1 = v[offsets[owner] + 1]
        off_line = (local >= 2) & (_turn(v0[:, 0], v0[:, 1], v1[:, 0], v1[:, 1], v[:, 0], v[:, 1]) != 0)
        collinear = np.bincount(owner, weights=off_line, minlength=len(good)) == 0
        fx, fy = ex[nxt], ey[nxt]  # the edge after each edge
        folds = _first((np.abs(ex * fy - ey * fx) <= _EPS) & (ex * fx + ey * fy < 0.0), owner, local)
        crossing = _first_crossing(edges, offsets, n_good)
        area = 0.5 * np.bincount(owner, weights=v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1], minlength=len(good))
        for g, k in enumerate(good):
            n = int(n_good[g])
            if g in coincide:
                i = coincide[g]
                problems[k] = f"vertices {i} and {(i + 1) % n} coincide"
            elif collinear[g]:
                problems[k] = "polygon has zero area (all vertices on one line)"
            elif g in folds:
                i = folds[g]
                j = (i + 1) % n
                problems[k] = f"polygon folds back at vertex {j} (edges {i} and {j} overlap)"
            elif g in crossing:
                i, j = crossing[g]
                problems[k] = f"polygon is self-intersecting (edges {i} and {j} meet)"
            elif abs(area[g]) <= _EPS:
                problems[k] = "polygon has zero area"
    if not problems:
        return None
    k = min(problems)
    return k, problems[k]


# ---------------------------------------------------------------------------------------------
# Parsing and validation.


def _type_name(value: Any) -> str:
    return {dict: "object", list: "array", str: "string", bool: "bool", type(None): "null"}.get(
        type(value), type(value).__name__
    )


def _number(value: Any, source: str, where: str) -> float:
    """A finite JSON number within ``COORDINATE_LIMIT`` (bool is not a number)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise WorldError(source, where, f"expected a number, got {_type_name(value)}")
    try:
        x = float(value)
    except OverflowError:
        raise WorldError(source, where, "number is too large to be finite") from None
    if not math.isfinite(x):
        raise WorldError(source, where, f"number is not finite ({x!r})")
    if abs(x) > COORDINATE_LIMIT:
        raise WorldError(
            source, where, f"{x!r} is beyond the limit of +-{COORDINATE_LIMIT:g} (worlds run in float32)"
        )
    return x


def _numbers(value: Any, source: str, where: str, lengths: tuple[int, ...]) -> list[float]:
    """An array of finite numbers whose length is one of ``lengths``."""
    if not isinstance(value, list | tuple):
        raise WorldError(source, where, f"expected an array of numbers, got {_type_name(value)}")
    if len(value) not in lengths:
        want = " or ".join(str(n) for n in lengths)
        got = f"{len(value)} number" + ("" if len(value) == 1 else "s")
        raise WorldError(source, where, f"has {got}, needs {want}")
    return [_number(x, source, f"{where}[{i}]") for i, x in enumerate(value)]


def _list(value: Any, source: str, where: str) -> list | tuple:
    if not isinstance(value, list | tuple):
        raise WorldError(source, where, f"expected an array, got {_type_name(value)}")
    return value


def _plain_rows(rows: Any, width: int) -> bool:
    """``rows`` is a list of lists of ``width`` plain Python numbers (no bool, no string)."""
    if not isinstance(rows, list | tuple):
        return False
    for row in rows:
        if type(row) not in (list, tuple) or len(row) != width:
            return False
        for x in row:
            if type(x) not in (int, float):
                return False
    return True


def _in_range(a: np.ndarray) -> bool:
    return bool(np.all(np.abs(a) <= COORDINATE_LIMIT))  # False for NaN too


def _plain_numbers(rows: Any, width: int) -> np.ndarray | None:
    """(N, width) float64 from a list of lists of plain, finite, in-range numbers; None otherwise.

    The fast path of the parsers: a world of many obstacles is checked with a few numpy calls. Anything
    else (a bool, a string, a wrong length, NaN, a huge number) returns None, and the caller's slow path
    names the exact entry.
    """
    if not _plain_rows(rows, width):
        return None
    try:
        a = np.array(rows, np.float64).reshape(-1, width)
    except (OverflowError, ValueError):
        return None
    return a if _in_range(a) else None


def _points(value: Any, source: str, where: str) -> np.ndarray:
    """(N, 2) from an array of [x, y] points."""
    fast = _plain_numbers(value, 2)
    if fast is not None:
        return fast
    pts = [_numbers(p, source, f"{where}[{i}]", (2,)) for i, p in enumerate(_list(value, source, where))]
    return np.asarray(pts, np.float64).reshape(-1, 2)


def _check_keys(d: dict, source: str) -> None:
    for key in d:
        if not isinstance(key, str):
            raise WorldError(source, repr(key), "keys must be strings")
        if key.startswith(("x-", "_")) or key in FORMAT_KEYS:
            continue
        close = difflib.get_close_matches(key, FORMAT_KEYS, n=1)
        hint = f"did you mean {close[0]!r}?" if close else f"known keys: {', '.join(FORMAT_KEYS)}."
        raise WorldError(source, key, f"unknown key ({hint} Prefix extensions with 'x-' or '_'.)")
    for key in REQUIRED_KEYS:
        if key not in d:
            raise WorldError(source, key, "missing required key")


def _parse_name(d: dict, source: str) -> str:
    name = d["name"]
    if not isinstance(name, str):
        raise WorldError(source, "name", f"expected a non-empty string, got {_type_name(name)}")
    if not name.strip():
        raise WorldError(source, "name", "must be a non-empty string")
    return name


def _parse_meta(d: dict, source: str) -> dict:
    meta = d.get("meta", {})
    if not isinstance(meta, dict):
        raise WorldError(source, "meta", f"expected an object, got {_type_name(meta)}")
    try:
        meta = json.loads(json.dumps(meta, allow_nan=False))
    except (TypeError, ValueError) as err:
        raise WorldError(source, "meta", f"not plain JSON: {err}") from None
    if "barn_path_length_m" in meta:  # the BARN score divides by it (turnpoint_jax.barn.barn_score)
        length = meta["barn_path_length_m"]
        if isinstance(length, bool) or not isinstance(length, int | float) or not 0 < length <= 1e6:
            problem = f"must be a length in metres > 0, got {repr(length)[:40]}"
            raise WorldError(source, "meta.barn_path_length_m", problem)
    return meta


def _parse_description(d: dict, source: str) -> str:
    text = d.get("description", "")
    if not isinstance(text, str):
        raise WorldError(source, "description", f"expected a string, got {_type_name(text)}")
    return text


def _parse_bounds(d: dict, source: str) -> tuple[float, float, float, float]:
    x0, y0, x1, y1 = _numbers(d["bounds"], source, "bounds", (4,))
    if x0 >= x1:
        raise WorldError(source, "bounds", f"xmin {x0} is not below xmax {x1}")
    if y0 >= y1:
        raise WorldError(source, "bounds", f"ymin {y0} is not below ymax {y1}")
    return x0, y0, x1, y1


def _parse_goal_radius(d: dict, source: str) -> float:
    r = _number(d.get("goal_radius", DEFAULT_GOAL_RADIUS), source, "goal_radius")
    if r <= 0.0:
        raise WorldError(source, "goal_radius", f"must be > 0, got {r}")
    return r


def _parse_obstacles(d: dict, source: str) -> tuple[np.ndarray, ...]:
    raw = _list(d.get("obstacles", []), source, "obstacles")
    polygons = None
    if all(_plain_rows(v, 2) for v in raw):
        try:
            polygons = [np.array(v, np.float64).reshape(-1, 2) for v in raw]
        except (OverflowError, ValueError):
            polygons = None
        if polygons and not _in_range(np.concatenate(polygons)):
            polygons = None
    if polygons is None:
        polygons = [_points(v, source, f"obstacles[{i}]") for i, v in enumerate(raw)]
    problem = _polygon_problems(polygons)
    if problem is not None:
        raise WorldError(source, f"obstacles[{problem[0]}]", problem[1])
    return tuple(_frozen(v) for v in polygons)


def _parse_circles(d: dict, source: str) -> np.ndarray:
    raw = _list(d.get("circles", []), source, "circles")
    rows = _plain_numbers(raw, 3)
    if rows is None:
        rows = np.asarray(
            [_numbers(c, source, f"circles[{i}]", (3,)) for i, c in enumerate(raw)], np.float64
        ).reshape(-1, 3)
    bad = np.flatnonzero(~(rows[:, 2] > 0.0))
    if len(bad):
        i = int(bad[0])
        raise WorldError(source, f"circles[{i}]", f"radius must be > 0, got {rows[i, 2]}")
    return _frozen(rows)


def _parse_walls(d: dict, source: str) -> np.ndarray:
    raw = _list(d.get("walls", []), source, "walls")
    if all(type(w) in (list, tuple) and len(w) == 2 for w in raw):
        flat = _plain_numbers([p for w in raw for p in w], 2)
        rows = None if flat is None else flat.reshape(-1, 2, 2)
    else:
        rows = None
    if rows is None:
        parsed = []
        for i, w in enumerate(raw):
            pts = _points(w, source, f"walls[{i}]")
            if len(pts) != 2:
                raise WorldError(source, f"walls[{i}]", f"wall has {len(pts)} points, needs 2")
            parsed.append(pts)
        rows = np.asarray(parsed, np.float64).reshape(-1, 2, 2)
    lengths = np.hypot(rows[:, 1, 0] - rows[:, 0, 0], rows[:, 1, 1] - rows[:, 0, 1])
    bad = np.flatnonzero(lengths <= TOUCH_TOLERANCE)
    if len(bad):
        raise WorldError(source, f"walls[{int(bad[0])}]", "wall has zero length")
    return _frozen(rows)


def _blocked_by(p: np.ndarray, bounds, obstacles, circles, walls, edges=None) -> str | None:
    """What makes point p unusable as a start or goal, or None (vectorised over every obstacle).

    ``edges``: ``_polygons_edges(obstacles)`` if already at hand.
    """
    x0, y0, x1, y1 = bounds
    tol = TOUCH_TOLERANCE
    if not (x0 + tol < p[0] < x1 - tol and y0 + tol < p[1] < y1 - tol):
        return f"({p[0]}, {p[1]}) is not strictly inside the bounds {list(bounds)}"
    if obstacles:
        edges, owner = _polygons_edges(obstacles) if edges is None else edges
        near = np.bincount(owner, weights=_point_segments_distance(p, edges) <= tol, minlength=len(obstacles))
        crossed = np.bincount(owner, weights=_crossings(p, edges), minlength=len(obstacles))
        hit = np.flatnonzero((near > 0) | (crossed % 2 == 1))
        if len(hit):
            return f"({p[0]}, {p[1]}) is inside or on obstacles[{int(hit[0])}]"
    if len(circles):
        c = np.asarray(circles)
        hit = np.flatnonzero(np.hypot(p[0] - c[:, 0], p[1] - c[:, 1]) <= c[:, 2] + tol)
        if len(hit):
            return f"({p[0]}, {p[1]}) is inside or on circles[{int(hit[0])}]"
    if len(walls):
        hit = np.flatnonzero(_point_segments_distance(p, np.asarray(walls)) <= tol)
        if len(hit):
            return f"({p[0]}, {p[1]}) is on walls[{int(hit[0])}]"
    return None


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, np.float64)
    a.flags.writeable = False
    return a


def world_from_dict(d: Any, source: str = "<dict>") -> WorldSpec:
    """Validate a world-format-v1 object and build its ``WorldSpec``.

    Args:
        d: the parsed JSON value (must be a dict).
        source: file name used in error messages and kept in ``WorldSpec.source``.

    Raises:
        WorldError: on any problem, naming ``source``, the field and the problem.
    """
    if not isinstance(d, dict):
        raise WorldError(source, "(top level)", f"expected an object, got {_type_name(d)}")
    _check_keys(d, source)
    name = _parse_name(d, source)
    description = _parse_description(d, source)
    meta = _parse_meta(d, source)
    bounds = _parse_bounds(d, source)
    start_raw = _numbers(d["start"], source, "start", (2, 3))
    gx, gy = _numbers(d["goal"], source, "goal", (2,))
    goal_radius = _parse_goal_radius(d, source)
    obstacles = _parse_obstacles(d, source)
    circles = _parse_circles(d, source)
    walls = _parse_walls(d, source)
    sx, sy = start_raw[0], start_raw[1]
    heading = start_raw[2] if len(start_raw) == 3 else math.atan2(gy - sy, gx - sx)
    edges = _polygons_edges(obstacles) if obstacles else None
    for key, point in (("start", (sx, sy)), ("goal", (gx, gy))):
        problem = _blocked_by(np.asarray(point), bounds, obstacles, circles, walls, edges)
        if problem is not None:
            raise WorldError(source, key, problem)
    return WorldSpec(
        name=name,
        bounds=bounds,
        start=(sx, sy, heading),
        goal=(gx, gy),
        obstacles=obstacles,
        circles=circles,
        walls=walls,
        goal_radius=goal_radius,
        source=source,
        description=description,
        meta=meta,
    )


# ---------------------------------------------------------------------------------------------
# Files.


def load_world(path: str | os.PathLike) -> WorldSpec:
    """Read and validate a world-format-v1 JSON file.

    Raises:
        WorldError: unreadable file, malformed JSON (with line and column) or an invalid world.
    """
    # NaN and Infinity parse here and are refused by the field checks, which name the field.
    return world_from_dict(read_json_file(path, WorldError), source=str(path))


def format_world_json(d: dict[str, Any]) -> str:
    """World dict as JSON text: one key per line, one obstacle, circle or wall per line."""
    lines = []
    for key, value in d.items():
        if isinstance(value, list) and value and isinstance(value[0], list):
            items = ",\n".join(f"    {json.dumps(item)}" for item in value)
            lines.append(f"  {json.dumps(key)}: [\n{items}\n  ]")
        else:
            lines.append(f"  {json.dumps(key)}: {json.dumps(value)}")
    return "{\n" + ",\n".join(lines) + "\n}\n"


def save_world(spec: WorldSpec, path: str | os.PathLike, *, force: bool = False) -> None:
    """Write ``spec`` as world-format-v1 JSON, atomically (temp file in the same folder, then rename).

    Args:
        spec: the world.
        path: destination file.
        force: overwrite an existing file.

    Raises:
        FileExistsError: ``path`` exists and ``force`` is False.
    """
    atomic_write_text(path, format_world_json(spec.to_dict()), force=force)


# ---------------------------------------------------------------------------------------------
# Packing into fixed-capacity arrays.


def _capacity(requested: int | None, needed: int, what: str) -> int:
    if requested is None:
        return max(1, needed)
    if isinstance(requested, bool) or not isinstance(requested, numbers.Integral) or requested < 1:
        raise ValueError(f"{what}_capacity must be a positive int, got {requested!r}")
    return int(requested)


def _padded(spec: WorldSpec, segment_capacity: int, circle_capacity: int) -> dict[str, np.ndarray]:
    """One world's ``World`` fields as numpy arrays at the given capacities."""
    segs = spec.segments()
    circles = np.asarray(spec.circles, np.float64).reshape(-1, 3)
    for what, n, cap in (
        ("segments", len(segs), segment_capacity),
        ("circles", len(circles), circle_capacity),
    ):
        if n > cap:
            raise WorldError(spec.source, what, f"world has {n} {what}, more than the batch capacity {cap}")
    seg_out = np.broadcast_to(np.asarray(PAD_SEGMENT), (segment_capacity, 2, 2)).copy()
    seg_out[: len(segs)] = segs
    circ_out = np.broadcast_to(np.asarray(PAD_CIRCLE), (circle_capacity, 3)).copy()
    circ_out[: len(circles)] = circles
    return {
        "segments": seg_out,
        "segment_valid": np.arange(segment_capacity) < len(segs),
        "circles": circ_out,
        "circle_valid": np.arange(circle_capacity) < len(circles),
        "start": np.asarray(spec.start, np.float64),
        "goal": np.asarray(spec.goal, np.float64),
        "goal_radius": np.asarray(spec.goal_radius, np.float64),
        "bounds": np.asarray(spec.bounds, np.float64),
    }


def _to_jax(fields: dict[str, np.ndarray]) -> World:
    # float32, or float64 when JAX runs with x64 enabled (JAX_ENABLE_X64=1): worlds in the wide mode.
    real = jax.dtypes.canonicalize_dtype(jnp.float64)
    return World(**{k: jnp.asarray(v, jnp.bool_ if v.dtype == np.bool_ else real) for k, v in fields.items()})


def to_world(
    spec: WorldSpec, *, segment_capacity: int | None = None, circle_capacity: int | None = None
) -> World:
    """One world as float32 ``World`` arrays (float64 with x64 enabled), padded to the capacities
    (default: its own sizes, >= 1).

    Raises:
        WorldError: the world has more segments or circles than a given capacity.
    """
    seg_cap = _capacity(segment_capacity, len(spec.segments()), "segment")
    circ_cap = _capacity(circle_capacity, len(spec.circles), "circle")
    return _to_jax(_padded(spec, seg_cap, circ_cap))


MIN_SEGMENT_CAPACITY = 64  # capacity_class never goes below these (few small classes: few compilations)
MIN_CIRCLE_CAPACITY = 16


#: A batch of several worlds is packed to capacities rounded up to a multiple of this, so that batches of
#: similar worlds share one compiled program (padding is masked out). A world evaluated by itself uses
#: its own ``capacity_class``.
CAPACITY_STEP = 16


def batch_capacities(specs: Sequence[WorldSpec]) -> tuple[int, int]:
    """(segment, circle) capacities of a batch of ``specs``: the largest counts rounded up to a multiple
    of ``CAPACITY_STEP``, and at least one step."""

    def up(n: int) -> int:
        return max(CAPACITY_STEP, -(-n // CAPACITY_STEP) * CAPACITY_STEP)

    return up(max(len(s.segments()) for s in specs)), up(max(len(s.circles) for s in specs))


def capacity_class(spec: WorldSpec) -> tuple[int, int]:
    """(segment, circle) capacities a world is evaluated at: its own counts rounded up to a power of two.

    They depend on the world alone, never on the worlds evaluated beside it. That matters beyond memory:
    XLA may compile the raycast's loops differently for another capacity (unrolling, fusion), which can
    change a range by one float32 ulp, and the closed loop can grow that into a visibly different
    rollout; one capacity per world keeps every world's result the same in any company (bit for bit).
    """
    seg = max(MIN_SEGMENT_CAPACITY, 1 << (len(spec.segments()) - 1).bit_length())
    circ = max(MIN_CIRCLE_CAPACITY, 1 << max(len(spec.circles) - 1, 0).bit_length())
    return seg, circ


def pack_worlds(
    specs: Sequence[WorldSpec],
    *,
    segment_capacity: int | None = None,
    circle_capacity: int | None = None,
) -> World:
    """A batch of worlds as one ``World`` with a leading axis of ``len(specs)``.

    Capacities default to the largest world's sizes (at least 1, so no axis is empty).

    Raises:
        ValueError: ``specs`` is empty.
        TypeError: an item is not a ``WorldSpec`` (a dict is read by ``world_from_dict`` first).
        WorldError: a world has more segments or circles than a given capacity.
    """
    specs = list(specs)
    if not specs:
        raise ValueError("pack_worlds needs at least one world")
    for spec in specs:
        if not isinstance(spec, WorldSpec):
            kind = type(spec).__name__
            raise TypeError(f"pack_worlds takes WorldSpec items (world_from_dict reads a dict), got {kind}")
    seg_cap = _capacity(segment_capacity, max(len(s.segments()) for s in specs), "segment")
    circ_cap = _capacity(circle_capacity, max(len(s.circles) for s in specs), "circle")
    padded = [_padded(s, seg_cap, circ_cap) for s in specs]
    return _to_jax({k: np.stack([p[k] for p in padded]) for k in padded[0]})


# ---------------------------------------------------------------------------------------------
# Shipped suites and command-line world arguments.


def _suite_roots() -> list[Path]:
    """Folders that may hold the built-in suites, installed package data first."""
    here = Path(__file__).resolve().parent
    return [here / "_worlds", here.parent / "worlds"]


def _suites_root() -> Path | None:
    return next((root for root in _suite_roots() if root.is_dir()), None)


def list_builtin_suites() -> list[str]:
    """Names of the shipped suites (sub-folders holding ``*.json`` worlds), sorted."""
    root = _suites_root()
    if root is None:
        return []
    return sorted(p.name for p in root.iterdir() if p.is_dir() and any(p.glob("*.json")))


def builtin_suite_dir(name: str) -> Path:
    """Folder of the shipped suite ``name`` (``"paper"``, ``"utrap"``, ``"gaps"``, ...).

    Raises:
        WorldError: no such suite.
    """
    suites = list_builtin_suites()
    root = _suites_root()
    if name not in suites or root is None:
        known = ", ".join(suites) or "none found"
        raise WorldError(
            f"{BUILTIN_PREFIX}{name}",
            "(suite)",
            f"no built-in suite named {name!r} (available: {known})",
        )
    return root / name


def _load_or_skip(path: Path, skipped: list | None) -> list[WorldSpec]:
    """``[load_world(path)]``; with a ``skipped`` list, an invalid world is appended to it instead."""
    try:
        return [load_world(path)]
    except WorldError as e:
        if skipped is None:
            raise
        skipped.append(e)
        return []


def _folder_worlds(folder: Path, label: str, skipped: list | None = None) -> list[WorldSpec]:
    files = sorted(folder.glob("*.json"), key=lambda p: p.name)
    if not files:
        raise WorldError(label, "(path)", "folder holds no *.json world files")
    return [spec for f in files for spec in _load_or_skip(f, skipped)]


def expand_world_args(args: Sequence[str], *, skipped: list | None = None) -> list[WorldSpec]:
    """Worlds named on a command line, in order.

    Each argument is a JSON world file, a folder (every ``*.json`` in it, sorted by name, not
    recursive) or ``builtin:NAME`` (a shipped suite).

    Args:
        args: the arguments.
        skipped: if given, an invalid world file is appended to it (its ``WorldError``) and left out
            instead of raising; a missing path or suite, or an empty folder, still raises.

    Raises:
        WorldError: a missing path or suite, an empty folder, or an invalid world.
    """
    specs: list[WorldSpec] = []
    for arg in args:
        if arg.startswith(BUILTIN_PREFIX):
            name = arg[len(BUILTIN_PREFIX) :]
            specs += _folder_worlds(builtin_suite_dir(name), arg, skipped)
            continue
        path = Path(arg)
        if path.is_dir():
            specs += _folder_worlds(path, arg, skipped)
        elif path.is_file():
            specs += _load_or_skip(path, skipped)
        else:
            raise WorldError(arg, "(path)", "no such file or folder")
    return specs
