"""Gains on the command line: a preset name or a JSON gains file, loaded and validated; gains files
saved.

The format and its checks are ``turnpoint_jax.gains_format`` (its names are re-exported here, where
callers have always found them); the packaged presets with their provenance are
``turnpoint_jax.presets``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from turnpoint_jax import presets
from turnpoint_jax.files import atomic_write_text, read_json_file
from turnpoint_jax.gains_format import (
    DEFAULT_GAINS,
    GAIN_FLOOR,
    GAIN_LIMIT,
    PRESET_DESCRIPTIONS,
    PRESETS,
    ROBOT_KEY,
    SETTINGS_KEY,
    UNITS,
    GainsError,
    finite_number,
    format_gains_json,
    gains_from_dict,
    gains_robot,
    gains_settings,
    gains_to_dict,
    scalar_item,
)
from turnpoint_jax.types import Gains

__all__ = [
    "DEFAULT_GAINS",
    "GAIN_FLOOR",
    "GAIN_LIMIT",
    "PRESETS",
    "PRESET_DESCRIPTIONS",
    "ROBOT_KEY",
    "UNITS",
    "GainsError",
    "finite_number",
    "format_gains_json",
    "gains_from_dict",
    "gains_robot",
    "gains_to_dict",
    "load_gains",
    "load_gains_file",
    "load_gains_robot",
    "save_gains",
    "scalar_item",
]


def load_gains_file(path: str | os.PathLike) -> Gains:
    """Read and validate a gains JSON file.

    Raises:
        GainsError: unreadable file, malformed JSON or invalid gains.
    """
    data = read_json_file(path, GainsError, allow_constants=False)
    return gains_from_dict(data, source=str(path))


def load_gains(spec: str | os.PathLike) -> Gains:
    """Gains named on a command line: a preset name (``PRESETS``, or a packaged preset file of
    ``turnpoint_jax.presets``) or a path to a gains JSON file (or a preset file).

    Raises:
        GainsError: neither a preset nor a readable file, or an invalid file.
    """
    name = str(spec)
    if name in PRESETS:
        return PRESETS[name]()
    packaged = presets.find_preset(name)
    if packaged is not None:
        return packaged.gains
    path = Path(name)
    if not path.is_file():
        problem = "not a file" if path.exists() else "no such preset or file"
        raise GainsError(name, "(gains)", f"{problem} (presets: {', '.join(presets.preset_names())})")
    if presets.is_preset_file(path):
        return presets.load_preset_file(path).gains
    return load_gains_file(path)


def load_gains_robot(spec: str | os.PathLike) -> str | None:
    """The robot profile the gains ``spec`` names (as ``load_gains`` reads it) were tuned for, if known.

    The paper's readings (``paper``, ``paper-dm``, ``paper-cm``) are for its robot, ``gimor``; a packaged
    preset or a gains file says so in its ``"robot"`` key; None when it does not.
    """
    if str(spec) in PRESETS:
        return "gimor"
    return _optional_key(spec, gains_robot, "robot")


def load_gains_settings(spec: str | os.PathLike) -> str | None:
    """The planner settings the gains ``spec`` names say to run with (a preset's or a gains file's
    ``"settings"`` key, such as the ``barn`` preset's), or None: the default settings."""
    if str(spec) in PRESETS:
        return None
    return _optional_key(spec, gains_settings, "settings")


def _optional_key(spec: str | os.PathLike, read, attribute: str) -> str | None:
    """One optional key of the gains object ``spec`` names: a packaged preset's ``attribute`` (read when
    it was loaded), else the key of a gains file read by ``read`` (``gains_robot`` or ``gains_settings``);
    None for anything else."""
    name = str(spec)
    packaged = presets.find_preset(name)
    if packaged is not None:
        return getattr(packaged, attribute)
    path = Path(name)
    if not path.is_file():
        return None
    data = read_json_file(path, GainsError, allow_constants=False)
    return read(data["gains"] if presets.is_preset_object(data) else data, name)


def save_gains(
    gains: Gains,
    path: str | os.PathLike,
    *,
    force: bool = False,
    robot: str | None = None,
    settings: str | None = None,
) -> None:
    """Write ``gains`` as a gains JSON file, atomically (temp file in the same folder, then rename);
    ``robot`` names the robot profile they were tuned for (the file's ``"robot"`` key), ``settings`` the
    planner settings to run them with (its ``"settings"`` key; None: the default settings).

    Raises:
        FileExistsError: ``path`` exists and ``force`` is False.
        GainsError: the gains would not load back (a non-positive gain, a NaN, ...).
    """
    path = Path(path)
    if path.exists() and not force:
        raise FileExistsError(f"{path}: exists (pass force=True to overwrite)")
    values: dict[str, Any] = dict(gains_to_dict(gains))
    if robot is not None:
        values[ROBOT_KEY] = robot
    if settings is not None:
        values[SETTINGS_KEY] = settings
    gains_from_dict(values, source=str(path))
    atomic_write_text(path, json.dumps(values, indent=2, allow_nan=False) + "\n", force=force)
