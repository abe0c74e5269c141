"""BARN worlds (Perille et al. 2020, as used by the BARN Challenge) as ``WorldSpec`` lists, and the score.

Expected layout (see ``docs/data.md``; the data are never shipped in this repository)::

    <data_dir>/barn/cylinders/world_N_cylinders.csv   # "# header" line, then x,y,radius [m] per line
    <data_dir>/barn/path_files/path_N.npy              # int64 (n, 2) grid cells (r, c) of the reference path

``data_dir`` may also be the ``barn`` folder itself. World N (N = 0..299) becomes one ``WorldSpec``:

- circles: every cylinder of the CSV, in file order (the first 96 are the entry-corridor walls);
- start ``(-2.25, 3.0, pi/2)``, goal ``(-2.25, 13.0)``, ``goal_radius`` 1.0 m: the challenge's own;
- bounds ``BARN_BOUNDS``: a walled rectangle x in [-6.5, 2.0], y in [-1.0, 15.0]. The cylinders occupy
  x in [-4.5, 0.0], y in [0.0, 9.6] (surfaces included) and close a U (back wall, two side walls that run
  the full height of corridor and field), so the only way out is the open side beyond y = 9.6; the
  bounds leave 2 m beside the field, 1 m behind the back wall and 2 m beyond the goal (1 m beyond its
  success disc), so the open region up to the goal stays open and no bounds edge is near a cylinder.
  The real Gazebo worlds have no outer wall: the bounds exist because the world format requires them;
- ``meta``: suite, index, the challenge's reference path length ``barn_path_length_m`` (see
  ``barn_path_length``), the time limit and the robot profile name.

``BARN_ROBOT`` is the Clearpath Jackal as a disc (why this radius: ``docs/data.md``). Everything here is
host-side numpy; every problem with a file raises ``WorldError`` naming the file, the field (``line 17``,
``(file)``, ``(npy)``) and the problem.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from turnpoint_jax.world import WorldError, WorldSpec, world_from_dict

BARN_NUM_WORLDS = 300
BARN_START = (-2.25, 3.0, math.pi / 2)  # [m, m, rad] facing +y, up the corridor
BARN_GOAL = (-2.25, 13.0)  # [m] 10 m beyond the start
BARN_GOAL_RADIUS = 1.0  # [m] the challenge counts a run as a success within 1 m of the goal
BARN_BOUNDS = (-6.5, -1.0, 2.0, 15.0)  # [m] xmin, ymin, xmax, ymax (a modelling choice, see above)
BARN_TIME_LIMIT = 100.0  # [s]
BARN_CELL = 0.15  # [m] lattice pitch of the cylinders and of the generating 30 x 30 grid
BARN_GRID = 30  # cells per side of the generating grid
BARN_REFERENCE_SPEED = 2.0  # [m/s] the score's optimal time is the reference length at this speed
BARN_SPLITS = ("all", "train", "test")

# The scorer's mapping of a path cell (r, c) to metres: x = 0.15 r - 4.575, y = 0.15 c + 5.075.
_PATH_X0 = -BARN_CELL / 2 - BARN_GRID * BARN_CELL  # [m] -4.575
_PATH_Y0 = BARN_CELL / 2 + 5.0  # [m] 5.075

# Clearpath Jackal: external footprint from the manufacturer's datasheet, top speed 2.0 m/s.
JACKAL_LENGTH = 0.508  # [m]
JACKAL_WIDTH = 0.430  # [m]
JACKAL_CIRCUMSCRIBED_RADIUS = 0.5 * math.hypot(JACKAL_LENGTH, JACKAL_WIDTH)  # [m] 0.3328
JACKAL_INSCRIBED_RADIUS = 0.5 * JACKAL_WIDTH  # [m] 0.215

# The disc that contains the whole footprint at any heading. Every BARN world has a route whose
# narrowest gap admits a disc of radius 0.375 m (5 free lattice cells between cylinder surfaces), so
# the circumscribed disc passes everywhere with 4 cm to spare while never hiding a corner collision.
BARN_ROBOT = {
    "radius": 0.333,  # [m] circumscribed disc of the 0.508 x 0.430 m footprint, rounded up
    "v_max": 2.0,  # [m/s] Jackal top speed, also the score's reference speed
}


def _barn_root(data_dir: str | os.PathLike) -> Path:
    """The folder holding ``cylinders/`` and ``path_files/``: ``data_dir/barn`` or ``data_dir`` itself."""
    root = Path(data_dir)
    if (root / "barn" / "cylinders").is_dir():
        return root / "barn"
    if (root / "cylinders").is_dir():
        return root
    raise WorldError(
        str(root), "(path)", "no BARN data here: expected barn/cylinders/ (or cylinders/) in this folder"
    )


def barn_split(split: str = "all") -> list[int]:
    """World indices of a split: ``test`` N % 6 == 0 (the challenge's 50), ``train`` the other 250.

    Raises:
        ValueError: an unknown split name.
    """
    if split not in BARN_SPLITS:
        raise ValueError(f"split must be one of {', '.join(BARN_SPLITS)}; got {split!r}")
    indices = range(BARN_NUM_WORLDS)
    if split == "test":
        return [n for n in indices if n % 6 == 0]
    if split == "train":
        return [n for n in indices if n % 6 != 0]
    return list(indices)


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise WorldError(str(path), "(file)", f"cannot read: {e.__class__.__name__}: {e}") from None


def read_barn_cylinders(path: str | os.PathLike) -> np.ndarray:
    """Cylinders of one BARN CSV: a ``#`` header line, then one ``x,y,radius`` line per cylinder.

    Blank lines are skipped. A file that does not end with a newline is rejected as truncated (its
    last line may be cut short and still parse).

    Returns:
        (C, 3) float64 [m] x, y, radius.

    Raises:
        WorldError: unreadable file, missing header, a line without exactly 3 finite numbers, a radius
            <= 0, no cylinders, or a truncated file; the field is ``line N`` (1-based).
    """
    path = Path(path)
    source = str(path)
    text = _read_text(path)
    lines = text.split("\n")
    if not lines[0].lstrip().startswith("#"):
        raise WorldError(
            source, "line 1", "missing header: expected a '#' comment line such as '# x,y,radius'"
        )
    if not text.endswith("\n"):
        raise WorldError(source, f"line {len(lines)}", "file does not end with a newline (truncated?)")
    rows = []
    for number, line in enumerate(lines[1:], start=2):
        line = line.strip()
        if not line:
            continue
        fields = line.split(",")
        if len(fields) != 3:
            raise WorldError(
                source, f"line {number}", f"expected 3 comma-separated values x,y,radius, got {len(fields)}"
            )
        try:
            x, y, r = (float(f) for f in fields)
        except ValueError:
            raise WorldError(source, f"line {number}", f"non-numeric value in {line!r}") from None
        if not all(math.isfinite(v) for v in (x, y, r)):
            raise WorldError(source, f"line {number}", f"value is not finite in {line!r}")
        if r <= 0.0:
            raise WorldError(source, f"line {number}", f"radius must be > 0, got {r}")
        rows.append((x, y, r))
    if not rows:
        raise WorldError(source, "(file)", "no cylinders after the header")
    return np.asarray(rows, np.float64)


def read_barn_path(path: str | os.PathLike) -> np.ndarray:
    """Reference path of one BARN world: integer grid cells (r, c), entry side first.

    Returns:
        (n, 2) int64 cells, each in [0, 30).

    Raises:
        WorldError: unreadable or malformed ``.npy``, a shape other than (n >= 1, 2), a non-integer
            dtype, or a cell outside the 30 x 30 grid; the field is ``(npy)``.
    """
    path = Path(path)
    source = str(path)
    try:
        # Mapped, not read: a header that claims more data than the file holds fails here, before any
        # allocation of the size it claims.
        cells = np.load(path, allow_pickle=False, mmap_mode="r")
    except FileNotFoundError as e:
        raise WorldError(source, "(file)", f"cannot read: {e.__class__.__name__}: {e}") from None
    except (OSError, ValueError, EOFError, MemoryError) as e:
        raise WorldError(source, "(npy)", f"not a readable .npy array: {e}") from None
    if not isinstance(cells, np.ndarray):
        raise WorldError(source, "(npy)", f"expected one array, got {type(cells).__name__}")
    if cells.ndim != 2 or cells.shape[1] != 2 or cells.shape[0] < 1:
        raise WorldError(source, "(npy)", f"expected shape (n, 2) with n >= 1, got {cells.shape}")
    cells = np.array(cells)  # a copy in memory: the map is released with it
    if not np.issubdtype(cells.dtype, np.integer):
        raise WorldError(source, "(npy)", f"expected integer grid cells, got dtype {cells.dtype}")
    outside = np.flatnonzero(np.any((cells < 0) | (cells >= BARN_GRID), axis=1))
    if len(outside):
        i = int(outside[0])
        raise WorldError(
            source,
            "(npy)",
            f"row {i}: cell {cells[i].tolist()} is outside the {BARN_GRID} x {BARN_GRID} grid",
        )
    return cells.astype(np.int64)


def barn_path_points(cells: np.ndarray) -> np.ndarray:
    """The scorer's reference polyline: start, the path cells in metres, goal.

    Args:
        cells: (n, 2) grid cells (r, c).

    Returns:
        (n + 2, 2) float64 [m].
    """
    cells = np.asarray(cells, np.float64).reshape(-1, 2)
    xy = np.stack([BARN_CELL * cells[:, 0] + _PATH_X0, BARN_CELL * cells[:, 1] + _PATH_Y0], axis=1)
    return np.concatenate([np.asarray([BARN_START[:2]]), xy, np.asarray([BARN_GOAL])], axis=0)


def barn_path_length(cells: np.ndarray) -> float:
    """[m] Length of ``barn_path_points(cells)``, the challenge's reference length L."""
    return float(np.sum(np.linalg.norm(np.diff(barn_path_points(cells), axis=0), axis=1)))


def load_barn_world(data_dir: str | os.PathLike, index: int) -> WorldSpec:
    """BARN world ``index`` (0..299) as a ``WorldSpec`` named ``barn_NNN``.

    Raises:
        ValueError: ``index`` out of range.
        WorldError: a missing or malformed file.
    """
    if isinstance(index, bool) or not isinstance(index, int | np.integer) or not 0 <= index < BARN_NUM_WORLDS:
        raise ValueError(f"BARN world index must be an int in [0, {BARN_NUM_WORLDS}), got {index!r}")
    return _world(_barn_root(data_dir), int(index))


def _world(root: Path, index: int) -> WorldSpec:
    csv_path = root / "cylinders" / f"world_{index}_cylinders.csv"
    circles = read_barn_cylinders(csv_path)
    length = barn_path_length(read_barn_path(root / "path_files" / f"path_{index}.npy"))
    d = {
        "name": f"barn_{index:03d}",
        "description": f"BARN world {index} (Perille et al. 2020; BARN Challenge)",
        "meta": {
            "suite": "barn",
            "barn_index": index,
            "barn_path_length_m": length,
            "time_limit_s": BARN_TIME_LIMIT,
            "robot_profile": "jackal",
        },
        "bounds": list(BARN_BOUNDS),
        "start": list(BARN_START),
        "goal": list(BARN_GOAL),
        "goal_radius": BARN_GOAL_RADIUS,
        "circles": circles.tolist(),
    }
    return world_from_dict(d, source=str(csv_path))


def load_barn(
    data_dir: str | os.PathLike, split: str = "all", *, skipped: list | None = None
) -> list[WorldSpec]:
    """The BARN worlds of ``split`` (see ``barn_split``), in index order.

    Args:
        data_dir: the folder holding ``barn/`` (such as ``shared/data``) or the ``barn`` folder itself.
        split: ``"all"`` (300), ``"train"`` (250) or ``"test"`` (50, N % 6 == 0).
        skipped: if given, a world whose files are missing or malformed is appended to it (its
            ``WorldError``) and left out instead of raising.

    Raises:
        ValueError: an unknown split.
        WorldError: a missing folder or file, or a malformed file (naming it, the line and the problem).
    """
    indices = barn_split(split)
    root = _barn_root(data_dir)
    specs = []
    for n in indices:
        try:
            specs.append(_world(root, n))
        except WorldError as e:
            if skipped is None:
                raise
            skipped.append(e)
    return specs


def barn_score(success, time_s, path_length_m):
    """The BARN Challenge score per run: ``success * OT / clip(T, 2 OT, 8 OT)``, ``OT = L / 2 m/s``.

    Broadcasts over numpy arrays; a failed run scores 0 whatever its time (NaN allowed). The best
    possible score is 0.5 (T <= 2 OT), the worst successful one 0.125 (T >= 8 OT).

    Args:
        success: run reached the goal (bool or 0/1).
        time_s: [s] time taken T.
        path_length_m: [m] the world's reference length L (``meta["barn_path_length_m"]``).

    Returns:
        float64 array of the broadcast shape (a numpy float for scalar inputs).

    >>> float(barn_score(True, 25.0, 10.0))
    0.2
    """
    success = np.asarray(success) != 0
    t = np.asarray(time_s, np.float64)
    ot = np.asarray(path_length_m, np.float64) / BARN_REFERENCE_SPEED
    with np.errstate(invalid="ignore"):
        ratio = ot / np.clip(t, 2.0 * ot, 8.0 * ot)
    return np.where(success, ratio, 0.0)[()]
