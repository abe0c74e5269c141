"""The gains format: a JSON object with exactly the fields of ``Gains`` (the paper's Eqs. 4, 8-9 and
Table 1), validated, and the paper's readings of Table 1 by name::

    {"k1": 1.0, "k2": 3000.0, "k3": 10.0, "k4": 40.0, "Vmax": 0.33, "Ki": 0.538, "Ka": 7.97,
     "Kg": 0.7, "Kd": 7.97, "Ktp": 1.0, "Kdc": 9.21, "RD": 0.4}

Every value is a finite number (``true``/``false`` are not numbers); the controller gains k1..k4, Vmax and
RD must be > 0 and the velocity-field coefficients Ki, Ka, Kg, Kd, Ktp, Kdc >= 0; every value is at most
``GAIN_LIMIT`` (1e6) and every positive one at least ``GAIN_FLOOR`` (1e-6), as they run in float32.
Every problem raises ``GainsError`` with a one-line message ``"<file>: <field>: <problem>"``, like
``WorldError``.

This module reads no file and knows no packaged preset: ``turnpoint_jax.presets`` builds on it, and
``turnpoint_jax.gains_io`` (gains by name or path, and gains files) on both.
"""

from __future__ import annotations

import difflib
import json
import math
import numbers
from collections.abc import Callable
from typing import Any

import numpy as np

from turnpoint_jax.files import InputError
from turnpoint_jax.types import Gains

#: Preset names and the gains they stand for (docs/method-notes.md, table row 5, explains the three
#: readings of Table 1).
PRESETS: dict[str, Callable[[], Gains]] = {
    "paper": Gains.paper,
    "paper-dm": Gains.paper_dm,
    "paper-cm": Gains.paper_cm,
}

PRESET_DESCRIPTIONS: dict[str, str] = {
    "paper": "Table 1 as printed, read in SI units (fails in most worlds: docs/method-notes.md)",
    "paper-dm": "Table 1 with the controller's lengths read in decimetres",
    "paper-cm": "Table 1 with the controller's lengths read in centimetres",
}

#: Gains used when ``--gains`` is not given: the tuner's packaged preset (turnpoint_jax/presets/default.json,
#: with its provenance: ``turnpoint gains show default``).
DEFAULT_GAINS = "default"

#: Unit of each field, for display.
UNITS: dict[str, str] = {
    "k1": "1/s",
    "k2": "1/m^2",
    "k3": "1/m",
    "k4": "1/m",
    "Vmax": "m/s",
    "Ki": "-",
    "Ka": "1/m",
    "Kg": "-",
    "Kd": "1/m",
    "Ktp": "-",
    "Kdc": "1/m",
    "RD": "m",
}

_POSITIVE = ("k1", "k2", "k3", "k4", "Vmax", "RD")  # must be > 0
_NON_NEGATIVE = ("Ki", "Ka", "Kg", "Kd", "Ktp", "Kdc")  # velocity-field coefficients, >= 0
GAIN_LIMIT = 1e6  # no gain above this
GAIN_FLOOR = 1e-6  # no positive gain below this


class GainsError(InputError):
    """Invalid gains; the message is one line ``"<file>: <field>: <problem>"``."""


def _type_name(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list | tuple):
        return "an array"
    if isinstance(value, dict):
        return "an object"
    return type(value).__name__


def scalar_item(raw: Any) -> Any:
    """A 0-d array (numpy or JAX, as ``Gains._asdict()`` holds) as its Python number; anything else as is."""
    if getattr(raw, "shape", None) == () and hasattr(raw, "dtype"):
        return np.asarray(raw).item()
    return raw


#: Optional key of a gains object: the robot profile the gains were tuned for (``turnpoint_jax.robots``).
ROBOT_KEY = "robot"


def gains_robot(d: Any, source: str = "<dict>") -> str | None:
    """The robot a gains object says it was tuned for (its ``"robot"`` key), or None.

    Raises:
        GainsError: the key holds something other than a profile name.
    """
    if not isinstance(d, dict) or ROBOT_KEY not in d:
        return None
    name = d[ROBOT_KEY]
    if not isinstance(name, str) or not 1 <= len(name) <= 64:
        raise GainsError(source, ROBOT_KEY, f"expected a robot profile name, got {_type_name(name)}")
    return name


#: Optional key of a gains object: the planner settings to run the gains with, a ``--settings`` text such
#: as ``"default,passage_margin=0.05"`` (``turning_point.parse_settings``); absent: the default settings.
SETTINGS_KEY = "settings"


def gains_settings(d: Any, source: str = "<dict>") -> str | None:
    """The planner settings a gains object says to run it with (its ``"settings"`` key), or None.

    Raises:
        GainsError: the key holds something ``--settings`` would refuse.
    """
    from turnpoint_jax.turning_point import parse_settings

    if not isinstance(d, dict) or SETTINGS_KEY not in d:
        return None
    text = d[SETTINGS_KEY]
    if not isinstance(text, str):
        example = "'default,passage_margin=0.05'"
        raise GainsError(source, SETTINGS_KEY, f"expected settings such as {example}, got {_type_name(text)}")
    try:
        parse_settings(text)
    except ValueError as e:
        raise GainsError(source, SETTINGS_KEY, str(e)) from None
    return text


def finite_number(source: str, key: str, raw: Any) -> float:
    """A parameter's value as a finite float (numpy scalars taken), or ``GainsError`` naming the problem.

    Shared by the gains and the baselines' parameters (``baselines.params``)."""
    raw = scalar_item(raw)
    if isinstance(raw, bool) or not isinstance(raw, numbers.Real):
        raise GainsError(source, key, f"expected a number, got {_type_name(raw)}")
    try:
        x = float(raw)
    except OverflowError:
        raise GainsError(source, key, "number is too large to be finite") from None
    if not math.isfinite(x):
        raise GainsError(source, key, f"must be finite, got {x}")
    return x


def gains_from_dict(d: Any, source: str = "<dict>") -> Gains:
    """Validate a gains object and build ``Gains`` (float32 scalars).

    Raises:
        GainsError: not an object, unknown or missing keys, or a bad value.
    """
    if not isinstance(d, dict):
        raise GainsError(source, "(top level)", f"expected an object, got {_type_name(d)}")
    fields = Gains._fields
    gains_robot(d, source)  # the optional "robot" and "settings" keys, checked
    gains_settings(d, source)
    for key in d:
        if key in (ROBOT_KEY, SETTINGS_KEY):
            continue
        if key not in fields:
            close = difflib.get_close_matches(str(key), fields, n=1)
            hint = f"did you mean {close[0]!r}?" if close else f"known keys: {', '.join(fields)}"
            raise GainsError(source, str(key), f"unknown key ({hint})")
    missing = [k for k in fields if k not in d]
    if missing:
        raise GainsError(source, missing[0], f"missing key (a gains file needs all of {', '.join(fields)})")
    values: dict[str, float] = {}
    for key in fields:
        x = finite_number(source, key, d[key])
        if key in _POSITIVE and x <= 0.0:
            raise GainsError(source, key, f"must be > 0, got {x}")
        if key in _NON_NEGATIVE and x < 0.0:
            raise GainsError(source, key, f"must be >= 0, got {x}")
        # Gains run in float32: keep products such as k2 v e2 and K exp(50) far from overflow, and a
        # positive gain (1/k2 in Eq. 6) far from underflow.
        if abs(x) > GAIN_LIMIT:
            raise GainsError(source, key, f"must be <= {GAIN_LIMIT:g} (float32 arithmetic), got {x}")
        if key in _POSITIVE and x < GAIN_FLOOR:
            raise GainsError(source, key, f"must be >= {GAIN_FLOOR:g} (float32 arithmetic), got {x}")
        values[key] = x
    return Gains.from_dict(values)


def _shortest_float(value: Any) -> float:
    """A float32 scalar as the shortest decimal that reads back to the same float32 (0.33, not 0.33000001)."""
    a = np.asarray(value)
    if a.shape != ():
        raise ValueError(f"gains must be scalars to be saved, got shape {a.shape}")
    return float(str(np.float32(a))) if a.dtype == np.float32 else float(a)


def gains_to_dict(gains: Gains) -> dict[str, float]:
    """Plain ``{field: float}`` in field order, float32 values written at their shortest.

    Any planner's parameter ``NamedTuple`` of scalars works (``turnpoint_jax.baselines``), not only ``Gains``.
    """
    return {k: _shortest_float(v) for k, v in zip(type(gains)._fields, gains, strict=True)}


def format_gains_json(gains: Gains) -> str:
    """Gains as JSON text, one field per line (``load_gains`` reads it back)."""
    return json.dumps(gains_to_dict(gains), indent=2, allow_nan=False) + "\n"
