"""MovingAI grid benchmarks (Sturtevant 2012): ``.map`` grids and ``.map.scen`` scenarios as worlds.

A ``.map`` file is four header lines ``type octile``, ``height H``, ``width W``, ``map``, then H rows of
exactly W characters: ``.``, ``G``, ``S`` passable; ``@``, ``O``, ``T``, ``W`` blocked. Row 0 is the top.

Coordinates: cell (x = column, y = row) of an H-row map covers ``[x, x + 1] * mpc`` by
``[H - y - 1, H - y] * mpc`` metres, so the world's y axis points up (a right-handed frame with the
usual headings) and the map's top-left corner is the point ``(0, H * mpc)``; the bounds are
``[0, 0, W * mpc, H * mpc]``. A scenario's start and goal are the centres of their cells,
``((x + 0.5) * mpc, (H - y - 0.5) * mpc)``.

Walls are the boundary edges between blocked and free cells, merged into maximal straight horizontal
and vertical runs (``grid_to_segments``): a 512 x 512 map gives tens of thousands of segments instead
of hundreds of thousands of cell edges. Blocked regions are hollow outlines; that is exact for a
robot that starts in free space and never crosses a wall. Everything here is host-side numpy; every
file problem raises ``WorldError`` naming the file, the field (``line N``, ``(file)``) and the problem.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import os
from pathlib import Path

import numpy as np

from turnpoint_jax.world import COORDINATE_LIMIT, WorldError, WorldSpec

PASSABLE = ".GS"  # ground, ground, swamp
BLOCKED = "@OTW"  # out of bounds, out of bounds, trees, water
DEFAULT_METRES_PER_CELL = 0.1  # [m]
MIN_METRES_PER_CELL = 0.001  # [m] a smaller cell is finer than float32 holds a 1000 m world (about 0.1 mm)

_ALLOWED = np.zeros(256, bool)
_ALLOWED[np.frombuffer((PASSABLE + BLOCKED).encode(), np.uint8)] = True
_IS_BLOCKED = np.zeros(256, bool)
_IS_BLOCKED[np.frombuffer(BLOCKED.encode(), np.uint8)] = True

SCENARIO_FIELDS = ("bucket", "map", "width", "height", "start x", "start y", "goal x", "goal y", "optimal")


def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as e:
        raise WorldError(str(path), "(file)", f"cannot read: {e.__class__.__name__}: {e}") from None


def _lines(data: bytes, source: str) -> list[str]:
    """Text lines without their ``\\n`` or ``\\r\\n`` ends (a final newline adds no line)."""
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError as e:
        line = data[: e.start].count(b"\n") + 1
        raise WorldError(source, f"line {line}", "non-ASCII byte") from None
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    return [line[:-1] if line.endswith("\r") else line for line in lines]


def _header_int(lines: list[str], index: int, key: str, source: str) -> int:
    words = lines[index].split() if index < len(lines) else []
    if len(words) != 2 or words[0] != key:
        got = repr(lines[index]) if index < len(lines) else "end of file"
        raise WorldError(source, f"line {index + 1}", f"expected '{key} <positive int>', got {got}")
    try:
        value = int(words[1])
    except ValueError:
        raise WorldError(source, f"line {index + 1}", f"{key} {words[1]!r} is not an integer") from None
    if value < 1:
        raise WorldError(source, f"line {index + 1}", f"{key} must be >= 1, got {value}")
    return value


def load_movingai_map(path: str | os.PathLike) -> np.ndarray:
    """Read a MovingAI ``.map`` file.

    Returns:
        (H, W) bool, True where blocked; row 0 is the map's top row (y = 0 in the file's terms).

    Raises:
        WorldError: unreadable file, a bad header line, a row of the wrong length, a character outside
            ``.GS@OTW``, too few rows, or non-blank text after the last row; the field is ``line N``.
    """
    path = Path(path)
    source = str(path)
    lines = _lines(_read_bytes(path), source)
    if not lines or lines[0].split() != ["type", "octile"]:
        got = repr(lines[0]) if lines else "an empty file"
        raise WorldError(source, "line 1", f"expected 'type octile', got {got}")
    height = _header_int(lines, 1, "height", source)
    width = _header_int(lines, 2, "width", source)
    if len(lines) < 4 or lines[3].strip() != "map":
        got = repr(lines[3]) if len(lines) >= 4 else "end of file"
        raise WorldError(source, "line 4", f"expected 'map', got {got}")
    rows = lines[4 : 4 + height]
    if len(rows) < height:
        raise WorldError(
            source, f"line {4 + len(rows) + 1}", f"end of file after {len(rows)} of {height} map rows"
        )
    for i, row in enumerate(rows):
        if len(row) != width:
            raise WorldError(source, f"line {5 + i}", f"map row has {len(row)} characters, expected {width}")
    for i, extra in enumerate(lines[4 + height :]):
        if extra.strip():
            raise WorldError(source, f"line {5 + height + i}", f"text after the {height} map rows")
    codes = np.frombuffer("".join(rows).encode("ascii"), np.uint8).reshape(height, width)
    bad = np.flatnonzero(~_ALLOWED[codes])
    if len(bad):
        r, c = divmod(int(bad[0]), width)
        raise WorldError(
            source,
            f"line {5 + r}",
            f"column {c + 1}: character {chr(codes[r, c])!r} is not one of {PASSABLE + BLOCKED!r}",
        )
    return _IS_BLOCKED[codes]


def _runs(edges: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Maximal runs of True along axis 1 of a (L, M) bool array.

    Returns:
        line, start, stop: each (R,) int, ``stop`` exclusive.
    """
    pad = np.zeros((edges.shape[0], 1), np.int8)
    step = np.diff(np.concatenate([pad, edges.astype(np.int8), pad], axis=1), axis=1)
    line, start = np.nonzero(step == 1)
    _, stop = np.nonzero(step == -1)  # row-major order pairs each stop with its start
    return line, start, stop


def cell_edges(blocked: np.ndarray, *, border: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Unit cell edges that separate blocked from free cells.

    Args:
        blocked: (H, W) bool, True where blocked, row 0 at the top.
        border: also count the map's outer edge next to free cells (the map's outside is blocked).

    Returns:
        horizontal: (H + 1, W) bool, ``[i, c]`` is the edge above row i (below row i - 1) in column c.
        vertical: (H, W + 1) bool, ``[r, j]`` is the edge left of column j (right of column j - 1) in row r.
    """
    b = np.asarray(blocked, bool)
    if b.ndim != 2:
        raise ValueError(f"blocked must be a 2-D grid, got shape {b.shape}")
    p = np.pad(b, 1, constant_values=True) if border else np.pad(b, 1, mode="edge")
    horizontal = p[:-1, 1:-1] != p[1:, 1:-1]
    vertical = p[1:-1, :-1] != p[1:-1, 1:]
    return horizontal, vertical


def grid_to_segments(
    blocked: np.ndarray, metres_per_cell: float = DEFAULT_METRES_PER_CELL, *, border: bool = True
) -> np.ndarray:
    """Boundary of the blocked cells as maximal axis-aligned segments.

    Collinear, touching cell edges are merged whichever side of them is blocked (a checkerboard row
    boundary is one segment), so every segment is a maximal straight run of boundary.

    Args:
        blocked: (H, W) bool, True where blocked, row 0 at the top.
        metres_per_cell: [m] cell size, > 0.
        border: include the map's outer edge where it bounds free cells (as if the outside were
            blocked); ``load_movingai`` passes False because the world's bounds are walls already.

    Returns:
        (S, 2, 2) float64 [m]: horizontal runs (sorted top to bottom, then left to right; x ascending
        within a segment), then vertical runs (left to right, then top to bottom; y ascending within a
        segment), in the frame x = column * mpc, y = (H - row) * mpc.
    """
    mpc = _check_metres_per_cell(metres_per_cell)
    horizontal, vertical = cell_edges(blocked, border=border)
    height = horizontal.shape[0] - 1
    i, c0, c1 = _runs(horizontal)
    y = (height - i) * mpc
    h_segs = np.stack([np.stack([c0 * mpc, y], -1), np.stack([c1 * mpc, y], -1)], axis=1)
    j, r0, r1 = _runs(vertical.T)
    x = j * mpc
    v_segs = np.stack(
        [np.stack([x, (height - r1) * mpc], -1), np.stack([x, (height - r0) * mpc], -1)], axis=1
    )
    return np.concatenate([h_segs, v_segs], axis=0).astype(np.float64).reshape(-1, 2, 2)


def spatial_order(segments: np.ndarray, tile: float = 1.0) -> np.ndarray:
    """``segments`` (S, 2, 2) reordered so that consecutive segments lie near each other: sorted by the
    Z-order (Morton) code of their midpoints on a grid of ``tile`` [m] (stable within a tile).

    The raycast's segment window keeps or leaves blocks of consecutive segments by their bounding boxes
    (``raycast.window``); in this order a block covers a few tiles instead of a strip across the map.
    The set of segments is unchanged, and so is every scan and collision test (a minimum over them).
    """
    segments = np.asarray(segments)
    if len(segments) == 0:
        return segments
    mid = segments.mean(axis=1)
    cells = np.floor((mid - mid.min(axis=0)) / tile).astype(np.uint64)
    code = np.zeros(len(segments), np.uint64)
    for bit in range(32):
        for axis in (0, 1):
            code |= ((cells[:, axis] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(2 * bit + axis)
    return segments[np.argsort(code, kind="stable")]


def _int_field(value: str, name: str, source: str, line: int, minimum: int) -> int:
    try:
        n = int(value)
    except ValueError:
        raise WorldError(source, f"line {line}", f"{name} {value!r} is not an integer") from None
    if n < minimum:
        raise WorldError(source, f"line {line}", f"{name} must be >= {minimum}, got {n}")
    return n


def load_scenarios(scen_path: str | os.PathLike) -> list[dict]:
    """Read a MovingAI ``.map.scen`` file: ``version 1``, then one tab-separated scenario per line.

    Returns:
        One dict per scenario, in file order: ``index`` (0-based), ``line`` (1-based file line),
        ``bucket`` (int), ``map`` (str), ``width``, ``height`` (ints), ``start`` and ``goal`` ((x, y)
        int cells, x = column, y = row from the top), ``optimal_length`` (float, cells: 8-connected,
        diagonal sqrt 2, no corner cutting).

    Raises:
        WorldError: unreadable file, a missing or unknown version line, a line without 9 tab-separated
            fields, a non-integer or negative cell, a cell outside the stated width x height, or an
            optimal length that is not a finite number >= 0; the field is ``line N``.
    """
    path = Path(scen_path)
    source = str(path)
    lines = _lines(_read_bytes(path), source)
    words = lines[0].split() if lines else []
    if len(words) != 2 or words[0] != "version":
        got = repr(lines[0]) if lines else "an empty file"
        raise WorldError(source, "line 1", f"expected 'version 1', got {got}")
    try:
        version = float(words[1])
    except ValueError:
        version = math.nan
    if version != 1.0:
        raise WorldError(source, "line 1", f"unsupported version {words[1]!r} (this reader knows version 1)")
    scenarios = []
    for number, text in enumerate(lines[1:], start=2):
        if not text.strip():
            continue
        fields = text.split("\t")
        if len(fields) != len(SCENARIO_FIELDS):
            raise WorldError(
                source,
                f"line {number}",
                f"expected {len(SCENARIO_FIELDS)} tab-separated fields ({', '.join(SCENARIO_FIELDS)}), "
                f"got {len(fields)}",
            )
        bucket = _int_field(fields[0], "bucket", source, number, 0)
        width = _int_field(fields[2], "width", source, number, 1)
        height = _int_field(fields[3], "height", source, number, 1)
        cells = [
            _int_field(f, n, source, number, 0)
            for f, n in zip(fields[4:8], SCENARIO_FIELDS[4:8], strict=True)
        ]
        for (x, y), what in ((cells[0:2], "start"), (cells[2:4], "goal")):
            if x >= width or y >= height:
                raise WorldError(
                    source, f"line {number}", f"{what} ({x}, {y}) is outside the {width} x {height} map"
                )
        try:
            optimal = float(fields[8])
        except ValueError:
            optimal = math.nan
        if not (math.isfinite(optimal) and optimal >= 0.0):
            raise WorldError(
                source, f"line {number}", f"optimal length {fields[8]!r} is not a finite number >= 0"
            )
        scenarios.append(
            {
                "index": len(scenarios),
                "line": number,
                "bucket": bucket,
                "map": fields[1],
                "width": width,
                "height": height,
                "start": (cells[0], cells[1]),
                "goal": (cells[2], cells[3]),
                "optimal_length": optimal,
            }
        )
    return scenarios


def cell_centre(x: int, y: int, height: int, metres_per_cell: float) -> tuple[float, float]:
    """[m] Centre of map cell (x = column, y = row from the top) of an ``height``-row map, y up."""
    return ((x + 0.5) * metres_per_cell, (height - y - 0.5) * metres_per_cell)


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, np.float64)
    a.flags.writeable = False
    return a


def load_movingai(
    map_path: str | os.PathLike,
    scen_path: str | os.PathLike | None = None,
    *,
    metres_per_cell: float = DEFAULT_METRES_PER_CELL,
    count: int | None = None,
    first: int = 0,
    goal_radius: float | None = None,
) -> list[WorldSpec]:
    """One ``WorldSpec`` per scenario of a MovingAI map, all sharing one read-only wall array.

    World k (k = the scenario's 0-based index in the file) is named ``f"{map stem}_{k:04d}"``; its walls
    are ``grid_to_segments(blocked, metres_per_cell, border=False)`` (the bounds add the map's outline),
    its bounds the map rectangle, start and goal the cell centres (the start faces the goal), and its
    meta holds ``suite``, ``map``, ``scenario_index``, ``bucket``, ``start_cell``, ``goal_cell``,
    ``metres_per_cell``, ``optimal_length_cells`` and ``optimal_length_m``. A start or goal next to
    blocked cells is kept: it is fine for a point, maybe not for a robot disc; callers judge.

    Every world is valid world format v1 (``world_from_dict(spec.to_dict())`` accepts it): walls lie on
    cell edges, so a free cell's centre is half a cell from every wall.

    Args:
        map_path: the ``.map`` file.
        scen_path: its scenarios; default ``map_path`` + ``".scen"``.
        metres_per_cell: [m] cell size, > 0.
        count: how many scenarios to take (None: all from ``first`` on).
        first: index of the first scenario to take.
        goal_radius: [m] success tolerance; default one cell (``metres_per_cell``).

    Raises:
        ValueError: a bad ``metres_per_cell``, ``count``, ``first`` or ``goal_radius``.
        WorldError: a malformed map or scenario file; a scenario whose width x height differs from the
            map's, or whose start or goal is a blocked cell (naming the scenario file and line).
    """
    mpc, radius = _check_options(metres_per_cell, count, first, goal_radius)
    map_path = Path(map_path)
    scen_path = Path(f"{map_path}.scen") if scen_path is None else Path(scen_path)
    blocked = load_movingai_map(map_path)
    height, width = blocked.shape
    _check_scale(map_path, width, height, mpc)
    scenarios = load_scenarios(scen_path)
    chosen = scenarios[first:] if count is None else scenarios[first : first + count]

    walls = _frozen(spatial_order(grid_to_segments(blocked, mpc, border=False)))
    circles = _frozen(np.zeros((0, 3)))
    bounds = (0.0, 0.0, width * mpc, height * mpc)
    stem = map_path.name.removesuffix(".map")
    template = WorldSpec(
        name=stem,
        bounds=bounds,
        start=(0.0, 0.0, 0.0),
        goal=(0.0, 0.0),
        obstacles=(),
        circles=circles,
        walls=walls,
        goal_radius=radius,
        source=str(scen_path),
    )
    return [_scenario_world(template, s, blocked, map_path, scen_path, mpc) for s in chosen]


def _check_metres_per_cell(metres_per_cell) -> float:
    """[m] The cell size as a float; raises ValueError unless it is a finite number > 0."""
    mpc = float(metres_per_cell)
    if not (math.isfinite(mpc) and mpc > 0.0):
        raise ValueError(f"metres_per_cell must be a finite number > 0, got {metres_per_cell!r}")
    return mpc


def _check_options(metres_per_cell, count, first, goal_radius) -> tuple[float, float]:
    """``load_movingai``'s number options checked: (metres per cell, goal radius) [m]."""
    mpc = _check_metres_per_cell(metres_per_cell)
    for name, value, allow_none in (("first", first, False), ("count", count, True)):
        if value is None and allow_none:
            continue
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
            raise ValueError(f"{name} must be an int >= 0{' or None' if allow_none else ''}, got {value!r}")
    radius = mpc if goal_radius is None else float(goal_radius)
    if not (math.isfinite(radius) and radius > 0.0):
        raise ValueError(f"goal_radius must be a finite number > 0, got {goal_radius!r}")
    return mpc, radius


def _check_scale(map_path: Path, width: int, height: int, mpc: float) -> None:
    """Refuse a cell size that puts a ``width`` x ``height`` map beyond what float32 worlds hold (too
    large or too fine)."""
    if max(width, height) * mpc > COORDINATE_LIMIT:
        raise WorldError(
            str(map_path),
            "(metres per cell)",
            f"a {width} x {height} map at {mpc:g} m per cell spans {max(width, height) * mpc:g} m, "
            f"beyond the world limit of {COORDINATE_LIMIT:g} m (worlds run in float32): use a smaller mpc",
        )
    if mpc < MIN_METRES_PER_CELL:
        raise WorldError(
            str(map_path),
            "(metres per cell)",
            f"{mpc:g} m per cell is below {MIN_METRES_PER_CELL:g} m (float32 worlds): use a larger mpc",
        )


def _scenario_world(
    template: WorldSpec, s: dict, blocked: np.ndarray, map_path: Path, scen_path: Path, mpc: float
) -> WorldSpec:
    """The world of scenario ``s`` (a ``load_scenarios`` dict) on the map ``blocked`` (H, W), made from
    ``template`` (the map's bounds and walls).

    Raises:
        WorldError: the scenario is for another map size, or its start or goal cell is blocked.
    """
    height, width = blocked.shape
    where = f"line {s['line']}"
    if (s["width"], s["height"]) != (width, height):
        raise WorldError(
            str(scen_path),
            where,
            f"scenario is for a {s['width']} x {s['height']} map, but {map_path.name} is {width} x {height}",
        )
    for what in ("start", "goal"):
        x, y = s[what]
        if blocked[y, x]:
            raise WorldError(str(scen_path), where, f"{what} cell ({x}, {y}) is blocked in {map_path.name}")
    sx, sy = cell_centre(*s["start"], height, mpc)
    gx, gy = cell_centre(*s["goal"], height, mpc)
    k = s["index"]
    stem = template.name
    return dataclasses.replace(
        template,
        name=f"{stem}_{k:04d}",
        start=(sx, sy, math.atan2(gy - sy, gx - sx)),
        goal=(gx, gy),
        description=f"MovingAI {stem} scenario {k} (bucket {s['bucket']})",
        meta={
            "suite": "movingai",
            "map": stem,
            "scenario_index": k,
            "bucket": s["bucket"],
            "start_cell": list(s["start"]),
            "goal_cell": list(s["goal"]),
            "metres_per_cell": mpc,
            "optimal_length_cells": s["optimal_length"],
            "optimal_length_m": s["optimal_length"] * mpc,
        },
    )
