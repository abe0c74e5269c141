"""Baseline planners in the same simulator: VFH (+), the Curvature Velocity Method and the Dynamic Window.

Every baseline runs on the same robot, limits, worlds and 181-beam scan as the turning-point method, and
sees only that scan. Each module exposes a parameter ``NamedTuple`` (``VFHParams``, ``CVMParams``,
``DWAParams``) with paper defaults and a ``Vmax`` field, and

    command(pose, v, w, scan, goal, params, cfg) -> (v_cmd, w_cmd)

for one robot (jit- and vmap-able, fixed shapes). ``turnpoint_jax.rollout.step`` dispatches on
``SimConfig.planner``; the command then goes through the same saturation, motion, collision and arrival
code as the turning-point method's. docs/baselines.md gives each definition and every choice made.

Parameters on the command line: a preset (``default``; ``paper`` for the DWA's published weights) or a
JSON file holding any subset of the planner's fields (the others keep their defaults); a problem raises
``GainsError`` with one line ``"<file>: <field>: <problem>"``.
"""

from __future__ import annotations

import difflib
import math
import numbers
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import jax.numpy as jnp
from jax import Array

from turnpoint_jax.baselines import cvm, dwa, vfh
from turnpoint_jax.baselines.cvm import CVMParams
from turnpoint_jax.baselines.dwa import DWAParams
from turnpoint_jax.baselines.vfh import VFHParams
from turnpoint_jax.files import read_json_file
from turnpoint_jax.gains_io import DEFAULT_GAINS, GAIN_LIMIT, GainsError, load_gains, scalar_item
from turnpoint_jax.types import PLANNERS, Gains, Scan, SimConfig

__all__ = [
    "BASELINES",
    "CVMParams",
    "DEFAULT_PARAMS",
    "DWAParams",
    "PLANNERS",
    "PLANNER_TITLES",
    "VFHParams",
    "command",
    "default_params",
    "load_params",
    "params_from_dict",
    "params_type",
    "preset_names",
]

#: Baseline name -> module (each with ``command``, ``DEFAULTS`` and a params type).
BASELINES = {"vfh": vfh, "cvm": cvm, "dwa": dwa}

#: Long names, for tables and figures.
PLANNER_TITLES = {
    "tps": "turning point (this method)",
    "vfh": "vector field histogram (VFH+)",
    "cvm": "curvature velocity method",
    "dwa": "dynamic window approach",
}

#: The name ``--gains`` takes for a baseline's defaults.
DEFAULT_PARAMS = "default"

_TYPES: dict[str, type] = {"vfh": VFHParams, "cvm": CVMParams, "dwa": DWAParams}

# Lower bound of each field and whether it is strict (> rather than >=).
_BOUNDS: dict[str, dict[str, tuple[float, bool]]] = {
    "vfh": {
        "Vmax": (0.0, True),
        "window": (0.0, True),
        "safety": (0.0, False),
        "a": (1.0, False),
        "threshold": (0.0, False),
        "wide": (0.0, True),
        "mu1": (0.0, False),
        "mu2": (0.0, False),
        "mu3": (0.0, False),
        "h_m": (0.0, True),
        "k_steer": (0.0, True),
    },
    "cvm": {
        "Vmax": (0.0, True),
        "alpha1": (0.0, False),
        "alpha2": (0.0, False),
        "alpha3": (0.0, False),
        "L": (0.0, True),
        "Tc": (0.0, False),
        "margin": (0.0, False),
        "T_accel": (0.0, True),
    },
    "dwa": {
        "Vmax": (0.0, True),
        "alpha": (0.0, False),
        "beta": (0.0, False),
        "gamma": (0.0, False),
        "dist_cap": (0.0, True),
        "margin": (0.0, False),
        "interval": (0.0, True),
    },
}

_COMMANDS: dict[str, Callable[..., tuple[Array, Array]]] = {name: m.command for name, m in BASELINES.items()}

assert set(_TYPES) | {"tps"} == set(PLANNERS)
assert all(set(_BOUNDS[n]) == set(t._fields) for n, t in _TYPES.items())
assert all(DEFAULT_PARAMS in m.PRESETS for m in BASELINES.values())


def _check_planner(name: str) -> None:
    if name not in PLANNERS:
        raise ValueError(f"unknown planner {name!r} (known: {', '.join(PLANNERS)})")


def params_type(name: str) -> type:
    """The parameter ``NamedTuple`` of planner ``name`` (``Gains`` for ``"tps"``)."""
    _check_planner(name)
    return Gains if name == "tps" else _TYPES[name]


def default_params(name: str) -> NamedTuple:
    """Planner ``name``'s default parameters: the default gains for ``"tps"``, the paper defaults else."""
    _check_planner(name)
    if name == "tps":
        return load_gains(DEFAULT_GAINS)
    return _TYPES[name].default()


def command(
    name: str, pose: Array, v: Array, w: Array, scan: Scan, goal: Array, params: NamedTuple, cfg: SimConfig
) -> tuple[Array, Array]:
    """The velocity command of baseline ``name`` (a static string) for one robot; see each module."""
    if name not in _COMMANDS:
        raise ValueError(f"{name!r} is not a baseline planner (known: {', '.join(_COMMANDS)})")
    return _COMMANDS[name](pose, v, w, scan, goal, params, cfg)


def params_from_dict(name: str, d: Any, source: str = "<dict>") -> NamedTuple:
    """Validate a parameter object for baseline ``name``; fields it leaves out keep their defaults.

    Raises:
        GainsError: not an object, an unknown key, or a value that is not a finite number in range.
    """
    kind = params_type(name)
    if kind is Gains:
        raise ValueError("the turning-point method's gains are read by turnpoint_jax.gains_io")
    if not isinstance(d, dict):
        raise GainsError(source, "(top level)", f"expected an object of {kind.__name__} fields")
    fields = kind._fields
    for key in d:
        if key not in fields:
            close = difflib.get_close_matches(str(key), fields, n=1)
            hint = f"did you mean {close[0]!r}?" if close else f"{name} takes: {', '.join(fields)}"
            raise GainsError(source, str(key), f"unknown key ({hint})")
    values = dict(BASELINES[name].DEFAULTS)
    for key, raw in d.items():
        raw = scalar_item(raw)
        if isinstance(raw, bool) or not isinstance(raw, numbers.Real):
            raise GainsError(source, key, f"expected a number, got {type(raw).__name__}")
        try:
            x = float(raw)
        except OverflowError:
            raise GainsError(source, key, "number is too large to be finite") from None
        if not math.isfinite(x):
            raise GainsError(source, key, f"must be finite, got {x}")
        low, strict = _BOUNDS[name][key]
        if x < low or (strict and x == low):
            raise GainsError(source, key, f"must be {'>' if strict else '>='} {low:g}, got {x:g}")
        if x > GAIN_LIMIT:  # the parameters run in float32, as the gains do
            raise GainsError(source, key, f"must be <= {GAIN_LIMIT:g} (float32 arithmetic), got {x:g}")
        values[key] = x
    return kind(*(jnp.asarray(values[k], jnp.float32) for k in fields))


def preset_names(name: str) -> tuple[str, ...]:
    """The named parameter sets of baseline ``name`` (``"default"`` first)."""
    return tuple(BASELINES[name].PRESETS)


def load_params(name: str, spec: str | os.PathLike | None = None) -> NamedTuple:
    """Parameters named on a command line for planner ``name``.

    For ``"tps"``: a gains preset or file (``gains_io.load_gains``; None: the default gains). For a
    baseline: None (its defaults), one of its presets (``preset_names``: ``default``, and ``paper`` for
    the DWA's published weights), or a JSON file of its fields.

    Raises:
        GainsError: an unreadable or invalid file, or a name that is neither.
    """
    _check_planner(name)
    if name == "tps":
        return load_gains(DEFAULT_GAINS if spec is None else spec)
    presets = BASELINES[name].PRESETS
    if spec is None or str(spec) in presets:
        values = presets[DEFAULT_PARAMS if spec is None else str(spec)]
        return _TYPES[name](*(jnp.asarray(values[k], jnp.float32) for k in _TYPES[name]._fields))
    path = Path(spec)
    if not path.is_file():
        problem = "not a file" if path.exists() else "no such preset or file"
        raise GainsError(
            str(spec),
            "(params)",
            f"{problem}: the {name} planner takes a preset ({', '.join(presets)}) or a JSON file of "
            f"{_TYPES[name].__name__} fields",
        )
    return params_from_dict(name, read_json_file(path, GainsError, allow_constants=False), source=str(path))
