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
overlap each other and may touch the bounds.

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


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _orientation(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> int:
    """Sign of the turn a -> b -> c (0 when collinear)."""
    v = _cross(b - a, c - a)
    return 0 if abs(v) <= _EPS else (1 if v > 0 else -1)


def _on_segment(a: np.ndarray, b: np.ndarray, p: np.ndarray) -> bool:
    """p, known collinear with [a, b], lies within its bounding box."""
    lo, hi = np.minimum(a, b) - _EPS, np.maximum(a, b) + _EPS
    return bool(np.all(p >= lo) and np.all(p <= hi))


def _segments_touch(p1: np.ndarray, p2: np.ndarray, q1: np.ndarray, q2: np.ndarray) -> bool:
    """Closed segments [p1, p2] and [q1, q2] share a point (crossing, touching or overlapping)."""
    d1, d2 = _orientation(q1, q2, p1), _orientation(q1, q2, p2)
    d3, d4 = _orientation(p1, p2, q1), _orientation(p1, p2, q2)
    if d1 * d2 < 0 and d3 * d4 < 0:
        return True
    return (
        (d1 == 0 and _on_segment(q1, q2, p1))
        or (d2 == 0 and _on_segment(q1, q2, p2))
        or (d3 == 0 and _on_segment(p1, p2, q1))
        or (d4 == 0 and _on_segment(p1, p2, q2))
    )


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    len2 = float(ab @ ab)
    t = 0.0 if len2 == 0.0 else min(max(float((p - a) @ ab) / len2, 0.0), 1.0)
    return float(np.hypot(*(p - (a + t * ab))))


def _point_in_polygon(p: np.ndarray, vertices: np.ndarray) -> bool:
    """Even-odd rule; points on the boundary may go either way (callers test edges separately)."""
    x, y = p
    inside = False
    for (x0, y0), (x1, y1) in _polygon_edges(vertices):
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


def _signed_area(vertices: np.ndarray) -> float:
    x, y = vertices[:, 0], vertices[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _polygon_problem(v: np.ndarray) -> str | None:
    """Why (N, 2) vertices are not a simple polygon of non-zero area, or None."""
    n = len(v)
    if n < 3:
        return f"polygon has {n} vertices, needs at least 3"
    for i in range(n):
        j = (i + 1) % n
        if np.allclose(v[i], v[j], rtol=0.0, atol=_EPS):
            return f"vertices {i} and {j} coincide"
    if all(_orientation(v[0], v[1], v[k]) == 0 for k in range(2, n)):
        return "polygon has zero area (all vertices on one line)"
    edges = _polygon_edges(v)
    for i in range(n):
        j = (i + 1) % n
        a, b = edges[i][1] - edges[i][0], edges[j][1] - edges[j][0]
        if abs(_cross(a, b)) <= _EPS and float(a @ b) < 0.0:
            return f"polygon folds back at vertex {j} (edges {i} and {j} overlap)"
    for i in range(n):
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue  # adjacent through the closing edge
            if _segments_touch(edges[i][0], edges[i][1], edges[j][0], edges[j][1]):
                return f"polygon is self-intersecting (edges {i} and {j} meet)"
    if abs(_signed_area(v)) <= _EPS:
        return "polygon has zero area"
    return None


# ---------------------------------------------------------------------------------------------
# Parsing and validation.


def _type_name(value: Any) -> str:
    return {dict: "object", list: "array", str: "string", bool: "bool", type(None): "null"}.get(
        type(value), type(value).__name__
    )


def _number(value: Any, source: str, where: str) -> float:
    """A finite JSON number (bool is not a number)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise WorldError(source, where, f"expected a number, got {_type_name(value)}")
    try:
        x = float(value)
    except OverflowError:
        raise WorldError(source, where, "number is too large to be finite") from None
    if not math.isfinite(x):
        raise WorldError(source, where, f"number is not finite ({x!r})")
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


def _points(value: Any, source: str, where: str) -> np.ndarray:
    """(N, 2) from an array of [x, y] points."""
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
        return json.loads(json.dumps(meta, allow_nan=False))
    except (TypeError, ValueError) as err:
        raise WorldError(source, "meta", f"not plain JSON: {err}") from None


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
    polygons = []
    for i, raw in enumerate(_list(d.get("obstacles", []), source, "obstacles")):
        where = f"obstacles[{i}]"
        v = _points(raw, source, where)
        problem = _polygon_problem(v)
        if problem is not None:
            raise WorldError(source, where, problem)
        polygons.append(_frozen(v))
    return tuple(polygons)


def _parse_circles(d: dict, source: str) -> np.ndarray:
    rows = []
    for i, raw in enumerate(_list(d.get("circles", []), source, "circles")):
        x, y, r = _numbers(raw, source, f"circles[{i}]", (3,))
        if r <= 0.0:
            raise WorldError(source, f"circles[{i}]", f"radius must be > 0, got {r}")
        rows.append((x, y, r))
    return _frozen(np.asarray(rows, np.float64).reshape(-1, 3))


def _parse_walls(d: dict, source: str) -> np.ndarray:
    rows = []
    for i, raw in enumerate(_list(d.get("walls", []), source, "walls")):
        where = f"walls[{i}]"
        pts = _points(raw, source, where)
        if len(pts) != 2:
            raise WorldError(source, where, f"wall has {len(pts)} points, needs 2")
        if float(np.hypot(*(pts[1] - pts[0]))) <= TOUCH_TOLERANCE:
            raise WorldError(source, where, "wall has zero length")
        rows.append(pts)
    return _frozen(np.asarray(rows, np.float64).reshape(-1, 2, 2))


def _blocked_by(p: np.ndarray, bounds, obstacles, circles, walls) -> str | None:
    """What makes point p unusable as a start or goal, or None."""
    x0, y0, x1, y1 = bounds
    tol = TOUCH_TOLERANCE
    if not (x0 + tol < p[0] < x1 - tol and y0 + tol < p[1] < y1 - tol):
        return f"({p[0]}, {p[1]}) is not strictly inside the bounds {list(bounds)}"
    for i, v in enumerate(obstacles):
        on_edge = any(_point_segment_distance(p, a, b) <= tol for a, b in _polygon_edges(v))
        if on_edge or _point_in_polygon(p, v):
            return f"({p[0]}, {p[1]}) is inside or on obstacles[{i}]"
    for i, (cx, cy, r) in enumerate(circles):
        if math.hypot(p[0] - cx, p[1] - cy) <= r + tol:
            return f"({p[0]}, {p[1]}) is inside or on circles[{i}]"
    for i, (a, b) in enumerate(walls):
        if _point_segment_distance(p, a, b) <= tol:
            return f"({p[0]}, {p[1]}) is on walls[{i}]"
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
    for key, point in (("start", (sx, sy)), ("goal", (gx, gy))):
        problem = _blocked_by(np.asarray(point), bounds, obstacles, circles, walls)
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
    if isinstance(requested, bool) or not isinstance(requested, int) or requested < 1:
        raise ValueError(f"{what}_capacity must be a positive int, got {requested!r}")
    return requested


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
    return World(
        **{k: jnp.asarray(v, jnp.bool_ if v.dtype == np.bool_ else jnp.float32) for k, v in fields.items()}
    )


def to_world(
    spec: WorldSpec, *, segment_capacity: int | None = None, circle_capacity: int | None = None
) -> World:
    """One world as float32 ``World`` arrays, padded to the capacities (default: its own sizes, >= 1).

    Raises:
        WorldError: the world has more segments or circles than a given capacity.
    """
    seg_cap = _capacity(segment_capacity, len(spec.segments()), "segment")
    circ_cap = _capacity(circle_capacity, len(spec.circles), "circle")
    return _to_jax(_padded(spec, seg_cap, circ_cap))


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
        WorldError: a world has more segments or circles than a given capacity.
    """
    specs = list(specs)
    if not specs:
        raise ValueError("pack_worlds needs at least one world")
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


def _folder_worlds(folder: Path, label: str) -> list[WorldSpec]:
    files = sorted(folder.glob("*.json"), key=lambda p: p.name)
    if not files:
        raise WorldError(label, "(path)", "folder holds no *.json world files")
    return [load_world(f) for f in files]


def expand_world_args(args: Sequence[str]) -> list[WorldSpec]:
    """Worlds named on a command line, in order.

    Each argument is a JSON world file, a folder (every ``*.json`` in it, sorted by name, not
    recursive) or ``builtin:NAME`` (a shipped suite).

    Raises:
        WorldError: a missing path or suite, an empty folder, or an invalid world.
    """
    specs: list[WorldSpec] = []
    for arg in args:
        if arg.startswith(BUILTIN_PREFIX):
            name = arg[len(BUILTIN_PREFIX) :]
            specs += _folder_worlds(builtin_suite_dir(name), arg)
            continue
        path = Path(arg)
        if path.is_dir():
            specs += _folder_worlds(path, arg)
        elif path.is_file():
            specs.append(load_world(path))
        else:
            raise WorldError(arg, "(path)", "no such file or folder")
    return specs
