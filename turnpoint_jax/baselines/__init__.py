"""Baseline planners in the same simulator: VFH (+), the Curvature Velocity Method and the Dynamic Window.

Every baseline runs on the same robot, limits, worlds and scan as the turning-point method, and sees only
its observation. Each module declares its parameter ``NamedTuple`` (``VFHParams``, ``CVMParams``,
``DWAParams``, with paper defaults and a ``Vmax`` field), ``PRESETS``, ``BOUNDS``, its titles and plot
style and

    command(pose, v, w, scan, goal, params, cfg) -> (v_cmd, w_cmd)

for one robot (jit- and vmap-able, fixed shapes), and registers itself as a planner
(``params.baseline_planner``, ``turnpoint_jax.planner``); the command then goes through the same motion,
collision and arrival code as the turning-point method's. docs/baselines.md gives each definition and every
choice made.

The functions below answer for any registered planner, the turning-point method included, by asking the
registry.
"""

from __future__ import annotations

import os
from typing import Any, NamedTuple

from jax import Array

from turnpoint_jax import planner
from turnpoint_jax.baselines import cvm, dwa, vfh
from turnpoint_jax.baselines.cvm import CVMParams
from turnpoint_jax.baselines.dwa import DWAParams
from turnpoint_jax.baselines.params import DEFAULT_PARAMS
from turnpoint_jax.baselines.vfh import VFHParams
from turnpoint_jax.types import Scan, SimConfig

__all__ = [
    "BASELINES",
    "CVMParams",
    "DEFAULT_PARAMS",
    "DWAParams",
    "VFHParams",
    "command",
    "default_params",
    "load_params",
    "params_from_dict",
    "params_type",
    "planner_titles",
    "preset_names",
]

#: Baseline name -> module (each with ``command``, ``DEFAULTS``, ``PRESETS``, ``BOUNDS`` and ``PLANNER``).
BASELINES = {"vfh": vfh, "cvm": cvm, "dwa": dwa}


def planner_titles() -> dict[str, str]:
    """Long names of every registered planner, for tables and figures."""
    return {name: planner.get(name).title for name in planner.names()}


def params_type(name: str) -> type:
    """The parameter ``NamedTuple`` of planner ``name`` (``Gains`` for ``"tps"``)."""
    return planner.get(name).params_type


def default_params(name: str) -> NamedTuple:
    """Planner ``name``'s default parameters: the default gains for ``"tps"``, the paper defaults else."""
    return planner.get(name).default_params()


def command(
    name: str, pose: Array, v: Array, w: Array, scan: Scan, goal: Array, params: NamedTuple, cfg: SimConfig
) -> tuple[Array, Array]:
    """The velocity command of baseline ``name`` (a static string) for one robot; see each module."""
    if name not in BASELINES:
        raise ValueError(f"{name!r} is not a baseline planner (known: {', '.join(BASELINES)})")
    return BASELINES[name].command(pose, v, w, scan, goal, params, cfg)


def params_from_dict(name: str, d: Any, source: str = "<dict>") -> NamedTuple:
    """Validate a parameter object for planner ``name``; fields it leaves out keep their defaults.

    Raises:
        GainsError: not an object, an unknown key, or a value that is not a finite number in range.
    """
    return planner.get(name).params_from_dict(d, source)


def preset_names(name: str) -> tuple[str, ...]:
    """The named parameter sets of planner ``name`` (``"default"`` first for a baseline)."""
    return planner.get(name).presets


def load_params(name: str, spec: str | os.PathLike | None = None) -> NamedTuple:
    """Parameters named on a command line for planner ``name``.

    For ``"tps"``: a gains preset or file (``gains_io.load_gains``; None: the default gains). For a
    baseline: None (its defaults), one of its presets (``preset_names``: ``default``, and ``paper`` for
    the DWA's published weights), or a JSON file of its fields.

    Raises:
        GainsError: an unreadable or invalid file, or a name that is neither.
        ValueError: an unknown planner.
    """
    return planner.get(name).load_params(spec)
