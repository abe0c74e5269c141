"""ROS occupancy-grid maps (the map_server format) as worlds.

A map is a YAML file and an image beside it (PGM, PNG or any format Pillow reads). The YAML's fields, all
required as the ROS map_server documents them: ``image`` (a path, relative to the YAML's folder),
``resolution`` (metres per pixel, > 0), ``origin`` (``[x, y, yaw]``: the pose of the lower-left pixel's
lower-left corner in the map frame, yaw counterclockwise in radians), ``occupied_thresh`` and
``free_thresh`` (``0 <= free_thresh <= occupied_thresh <= 1``) and ``negate`` (0 or 1); ``mode`` is
optional: ``trinary`` (the default) or ``scale``; ``raw`` is refused.

A pixel's occupancy is the map_server's: ``p = (255 - v) / 255`` with ``v`` the mean of its colour
channels (alpha left out), ``v`` replaced by ``255 - v`` where ``negate`` is 1. A pixel is free where
``p < free_thresh``, occupied where ``p > occupied_thresh``, and unknown in between (in ``scale`` mode a
partly occupied cell). **Only free cells are free space**: occupied and unknown cells are obstacles (a
robot plans through no space it does not know), and so is everything outside the map.

Coordinates: pixel (row r, column c) of an H-row image covers ``[c, c + 1] * resolution`` by
``[H - r - 1, H - r] * resolution`` in the map's own frame, which is then turned by ``yaw`` about the
origin and moved to it. The world's walls are the boundary between free and other cells and the map's
outline (``movingai.grid_to_segments``, then that placement); its bounds the axis-aligned box around
the placed map.

Tasks (start and goal pairs), one of:

- ``count=N,seed=S``: pair k is drawn from its own stream ``np.random.default_rng([seed, k, 0x205])``:
  a start and a goal at the centres of cells where the robot's disc fits with room (the cell centre is
  at least ``robot_radius + margin + 1.25`` cells from every non-free cell, so that the disc also fits
  on the way to a neighbouring such cell), in the same 4-connected region of such cells (so the goal is
  reachable), at least ``min_dist`` metres apart; the start faces the goal.
- ``tasks=FILE.json``: explicit pairs ``[[sx, sy, stheta, gx, gy], ...]`` in map coordinates; each start
  and goal must lie in a free cell with ``robot_radius`` of clearance.

Everything here is host-side numpy and scipy; every problem raises ``WorldError`` naming the file, the
field and the problem.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from scipy import ndimage

from turnpoint_jax.files import read_json_file
from turnpoint_jax.generators import ROBOT_RADIUS
from turnpoint_jax.movingai import grid_to_segments, spatial_order
from turnpoint_jax.world import COORDINATE_LIMIT, DEFAULT_GOAL_RADIUS, WorldError, WorldSpec

REQUIRED_FIELDS = ("image", "resolution", "origin", "occupied_thresh", "free_thresh", "negate")
MODES = ("trinary", "scale")
DEFAULT_COUNT = 10
DEFAULT_ROBOT_RADIUS = ROBOT_RADIUS  # [m] the default robot's disc, as the generators draw for
DEFAULT_MARGIN = 0.05  # [m] as the generators' feasibility check
DEFAULT_MIN_DIST = 2.0  # [m] between a drawn start and goal
FIT_CELLS = 1.25  # cells of room beyond robot_radius + margin for a drawn start or goal
MAX_DRAWS = 1000  # start and goal draws per task before giving up
_STREAM_ID = 0x205


def _fail(source, field: str, problem: str) -> WorldError:
    return WorldError(str(source), field, problem)


def _number(data: dict, key: str, source: Path, lo: float | None = None, hi: float | None = None) -> float:
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _fail(source, key, f"expected a finite number, got {value!r}")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise _fail(source, key, f"{value!r} is outside [{lo:g}, {hi:g}]")
    return float(value)


def read_map_yaml(path: str | os.PathLike) -> dict[str, Any]:
    """The checked fields of a map YAML file, ``image`` resolved to a path."""
    import yaml

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise _fail(path, "(file)", f"cannot read: {e.__class__.__name__}: {e}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else "(yaml)"
        raise _fail(path, where, f"not valid YAML: {getattr(e, 'problem', None) or e}") from None
    if not isinstance(data, dict):
        raise _fail(path, "(yaml)", f"expected a mapping of fields, got {type(data).__name__}")
    for key in REQUIRED_FIELDS:
        if key not in data:
            raise _fail(path, key, "missing field (a ROS map holds " + ", ".join(REQUIRED_FIELDS) + ")")
    if not isinstance(data["image"], str) or not data["image"]:
        raise _fail(path, "image", f"expected a file name, got {data['image']!r}")
    origin = data["origin"]
    if not isinstance(origin, list | tuple) or len(origin) != 3:
        raise _fail(path, "origin", f"expected [x, y, yaw], got {origin!r}")
    for v in origin:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise _fail(path, "origin", f"expected [x, y, yaw] of finite numbers, got {origin!r}")
    resolution = _number(data, "resolution", path)
    if resolution <= 0.0:
        raise _fail(path, "resolution", f"must be > 0, got {data['resolution']!r}")
    occupied = _number(data, "occupied_thresh", path, 0.0, 1.0)
    free = _number(data, "free_thresh", path, 0.0, 1.0)
    if free > occupied:
        raise _fail(path, "free_thresh", f"{free:g} is above occupied_thresh {occupied:g}")
    if data["negate"] not in (0, 1) or isinstance(data["negate"], float):
        raise _fail(path, "negate", f"expected 0 or 1, got {data['negate']!r}")
    mode = data.get("mode", "trinary")
    if mode not in MODES:
        raise _fail(path, "mode", f"{mode!r} is not supported (use {' or '.join(MODES)})")
    image = Path(data["image"])
    if not image.is_absolute():
        image = path.parent / image
    return {
        "image": image,
        "resolution": resolution,
        "origin": tuple(float(v) for v in origin),
        "occupied_thresh": occupied,
        "free_thresh": free,
        "negate": int(data["negate"]),
        "mode": mode,
    }


def read_free_cells(fields: dict[str, Any], source: str | os.PathLike) -> np.ndarray:
    """(H, W) bool, True where a cell is free (row 0 at the top of the image)."""
    from PIL import Image, UnidentifiedImageError

    image = fields["image"]
    if not image.is_file():
        raise _fail(source, "image", f"no image file {str(image)!r}")
    try:
        with Image.open(image) as img:
            if img.mode in ("P", "1"):
                img = img.convert("RGBA" if img.mode == "P" else "L")
            if img.mode not in ("L", "LA", "RGB", "RGBA"):
                raise _fail(image, "(image)", f"pixel mode {img.mode!r} is not supported (8-bit images only)")
            pixels = np.asarray(img, np.float64)
    except (OSError, UnidentifiedImageError) as e:
        raise _fail(image, "(image)", f"cannot read as an image: {e.__class__.__name__}: {e}") from None
    if pixels.ndim == 3:
        channels = pixels.shape[2] - (1 if pixels.shape[2] in (2, 4) else 0)  # alpha left out
        pixels = pixels[:, :, :channels].mean(axis=2)
    if fields["negate"]:
        pixels = 255.0 - pixels
    occupancy = (255.0 - pixels) / 255.0
    return occupancy < fields["free_thresh"]


def _place(points: np.ndarray, origin: tuple[float, float, float]) -> np.ndarray:
    """Map-frame points (..., 2) turned by the origin's yaw and moved to its x, y."""
    x0, y0, yaw = origin
    c, s = math.cos(yaw), math.sin(yaw)
    x, y = points[..., 0], points[..., 1]
    return np.stack([x0 + c * x - s * y, y0 + s * x + c * y], axis=-1)


def _unplace(points: np.ndarray, origin: tuple[float, float, float]) -> np.ndarray:
    x0, y0, yaw = origin
    c, s = math.cos(yaw), math.sin(yaw)
    x, y = points[..., 0] - x0, points[..., 1] - y0
    return np.stack([c * x + s * y, -s * x + c * y], axis=-1)


def clearance_cells(free: np.ndarray) -> np.ndarray:
    """(H, W) distance in cells from each cell centre to the nearest non-free cell centre (0 where not
    free; the outside of the map counts as non-free)."""
    padded = np.pad(free, 1, constant_values=False)
    return ndimage.distance_transform_edt(padded)[1:-1, 1:-1]


def _cell_centre(rows: np.ndarray, cols: np.ndarray, height: int, res: float) -> np.ndarray:
    return np.stack([(cols + 0.5) * res, (height - rows - 0.5) * res], axis=-1)


def _draw_tasks(free, res, count, seed, robot_radius, margin, min_dist, source) -> list[tuple]:
    """``count`` (start cell, goal cell) pairs as described in the module docstring."""
    fits = clearance_cells(free) * res - FIT_CELLS * res >= robot_radius + margin
    labels, _ = ndimage.label(fits)
    rows, cols = np.nonzero(fits)
    if rows.size == 0:
        raise _fail(
            source, "(tasks)", f"no free cell fits a disc of {robot_radius:g} m (+ {margin:g} m and a margin)"
        )
    height = free.shape[0]
    centres = _cell_centre(rows, cols, height, res)
    tasks = []
    region = labels[rows, cols]
    for k in range(count):
        rng = np.random.default_rng([seed, k, _STREAM_ID])
        for _ in range(MAX_DRAWS):
            i = int(rng.integers(rows.size))
            same = region == region[i]
            far = np.hypot(*(centres - centres[i]).T) >= min_dist
            choices = np.flatnonzero(same & far)
            if choices.size:
                j = int(choices[rng.integers(choices.size)])
                tasks.append((centres[i], centres[j]))
                break
        else:
            raise _fail(
                source,
                "(tasks)",
                f"no start and goal {min_dist:g} m apart in one region of free space after {MAX_DRAWS} draws "
                "(lower min_dist or robot_radius)",
            )
    return tasks


def _read_tasks(path: Path) -> list[list[float]]:
    data = read_json_file(path, WorldError, allow_constants=False)
    if not isinstance(data, list) or not data:
        raise _fail(path, "(tasks)", "expected a non-empty list of [sx, sy, stheta, gx, gy]")
    for k, task in enumerate(data):
        ok = isinstance(task, list) and len(task) == 5
        ok = ok and all(not isinstance(v, bool) and isinstance(v, int | float) for v in task)
        if not ok or not all(math.isfinite(v) for v in task):
            raise _fail(
                path, f"task {k}", f"expected [sx, sy, stheta, gx, gy] of finite numbers, got {task!r}"
            )
    return data


def _check_point(point, what, k, free, clearance, fields, robot_radius, source) -> None:
    res = fields["resolution"]
    height, width = free.shape
    x, y = _unplace(np.asarray(point, np.float64), fields["origin"])
    col, row = math.floor(x / res), height - 1 - math.floor(y / res)
    where = f"task {k}"
    if not (0 <= row < height and 0 <= col < width):
        raise _fail(source, where, f"{what} ({point[0]:g}, {point[1]:g}) is outside the map")
    if not free[row, col]:
        raise _fail(source, where, f"{what} ({point[0]:g}, {point[1]:g}) is in an obstacle (a cell not free)")
    room = (clearance[row, col] - math.sqrt(0.5)) * res
    if room < robot_radius:
        raise _fail(
            source,
            where,
            f"{what} ({point[0]:g}, {point[1]:g}) has {max(room, 0.0):.3f} m of room, less than the robot's "
            f"{robot_radius:g} m",
        )


def load_rosmap(
    yaml_path: str | os.PathLike,
    *,
    count: int = DEFAULT_COUNT,
    seed: int = 0,
    tasks: str | os.PathLike | None = None,
    robot_radius: float = DEFAULT_ROBOT_RADIUS,
    margin: float = DEFAULT_MARGIN,
    min_dist: float = DEFAULT_MIN_DIST,
    goal_radius: float = DEFAULT_GOAL_RADIUS,
) -> list[WorldSpec]:
    """One ``WorldSpec`` per task on a ROS map (see the module docstring), all sharing one wall array.

    World k is named ``f"{yaml stem}_{k:04d}"``; its meta holds ``suite`` ("rosmap"), ``map``,
    ``task_index``, ``resolution``, ``origin`` and ``tasks`` (the tasks file, or ``{"count", "seed"}``).

    Raises:
        ValueError: a bad ``count``, ``seed``, ``robot_radius``, ``margin``, ``min_dist``.
        WorldError: a bad YAML file, image or tasks file, or a task the robot cannot start or end.
    """
    _check_options(count, seed, robot_radius, margin, min_dist)
    yaml_path = Path(yaml_path)
    fields = read_map_yaml(yaml_path)
    free = read_free_cells(fields, yaml_path)
    res, origin = fields["resolution"], fields["origin"]
    lo, hi = _extent(free, res, origin, yaml_path)
    walls = _place(spatial_order(grid_to_segments(~free, res, border=True)), origin)
    walls.flags.writeable = False
    if tasks is None:
        pairs = _draw_tasks(free, res, count, seed, robot_radius, margin, min_dist, yaml_path)
        pairs = [(_place(s, origin), _place(g, origin), None) for s, g in pairs]
        task_meta: Any = {"count": count, "seed": seed}
    else:
        tasks_path = Path(tasks)
        pairs = _checked_tasks(tasks_path, free, fields, robot_radius)
        task_meta = str(tasks_path)
    circles = np.zeros((0, 3))
    circles.flags.writeable = False
    stem = yaml_path.name.removesuffix(".yaml").removesuffix(".yml")
    specs = []
    for k, (start, goal, heading) in enumerate(pairs):
        (sx, sy), (gx, gy) = (float(v) for v in start), (float(v) for v in goal)
        theta = math.atan2(gy - sy, gx - sx) if heading is None else heading
        specs.append(
            WorldSpec(
                name=f"{stem}_{k:04d}",
                bounds=(float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])),
                start=(sx, sy, theta),
                goal=(gx, gy),
                obstacles=(),
                circles=circles,
                walls=walls,
                goal_radius=goal_radius,
                source=str(yaml_path),
                description=f"ROS map {stem}, task {k}",
                meta={
                    "suite": "rosmap",
                    "map": stem,
                    "task_index": k,
                    "resolution": res,
                    "origin": list(origin),
                    "tasks": task_meta,
                },
            )
        )
    return specs


def _check_options(count, seed, robot_radius, margin, min_dist) -> None:
    """``load_rosmap``'s number options; raises ValueError naming the first bad one."""
    for name, value, lo in (("count", count, 1), ("seed", seed, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or value < lo:
            raise ValueError(f"{name} must be an int >= {lo}, got {value!r}")
    for name, value in (("robot_radius", robot_radius), ("margin", margin), ("min_dist", min_dist)):
        if not (math.isfinite(value) and value >= 0.0) or (name == "robot_radius" and value <= 0.0):
            raise ValueError(f"{name} must be a finite number {'> 0' if name == 'robot_radius' else '>= 0'}")


def _extent(free: np.ndarray, res: float, origin, yaml_path: Path) -> tuple[np.ndarray, np.ndarray]:
    """[m] The lower and upper corners of the map's box in the world frame, checked against the world
    limit."""
    height, width = free.shape
    corners = _place(
        np.array([[0.0, 0.0], [width * res, 0.0], [0.0, height * res], [width * res, height * res]]), origin
    )
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    if np.max(np.abs(np.r_[lo, hi])) > COORDINATE_LIMIT:
        raise _fail(
            yaml_path,
            "origin",
            f"the map reaches beyond the world limit of {COORDINATE_LIMIT:g} m (float32 worlds)",
        )
    return lo, hi


def _checked_tasks(tasks_path: Path, free: np.ndarray, fields: dict, robot_radius: float) -> list:
    """The tasks of a tasks file as (start (2,), goal (2,), start heading) [m, m, rad], each start and
    goal checked for the robot's room."""
    clearance = clearance_cells(free)
    pairs = []
    for k, (sx, sy, st, gx, gy) in enumerate(_read_tasks(tasks_path)):
        for what, point in (("start", (sx, sy)), ("goal", (gx, gy))):
            _check_point(point, what, k, free, clearance, fields, robot_radius, tasks_path)
        pairs.append((np.array([sx, sy]), np.array([gx, gy]), float(st)))
    return pairs
