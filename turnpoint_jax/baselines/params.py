"""A baseline planner's parameters read and checked, and its ``planner.Planner`` built from its module.

Each baseline module (``vfh``, ``cvm``, ``dwa``) declares its parameter type, ``DEFAULTS``, ``PRESETS``,
``BOUNDS`` (the lower bound of each field and whether it is strict), its titles and plot style and its
``command(pose, v, w, scan, goal, params, cfg) -> (v_cmd, w_cmd)``; ``baseline_planner`` turns that into a
registered planner without memory, whose report is straight motion toward the goal.

Parameters on the command line: a preset (``default``; ``paper`` for the DWA's published weights) or a
JSON file holding any subset of the planner's fields (the others keep their defaults); a problem raises
``GainsError`` with one line ``"<file>: <field>: <problem>"``.
"""

from __future__ import annotations

import difflib
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, NamedTuple

import jax.numpy as jnp

from turnpoint_jax import planner
from turnpoint_jax.files import read_json_file
from turnpoint_jax.gains_io import GAIN_LIMIT, GainsError, finite_number
from turnpoint_jax.types import Observation, SimConfig

#: The name ``--gains`` takes for a baseline's defaults.
DEFAULT_PARAMS = "default"

Bounds = Mapping[str, tuple[float, bool]]


def params_of(kind: type, values: Mapping[str, float]) -> NamedTuple:
    """``kind`` with every field a float32 scalar from ``values``."""
    return kind(*(jnp.asarray(values[k], jnp.float32) for k in kind._fields))


def check_value(source: str, key: str, raw: Any, bound: tuple[float, bool]) -> float:
    """One parameter value as a float, or ``GainsError`` naming the source, the field and the problem."""
    x = finite_number(source, key, raw)
    low, strict = bound
    if x < low or (strict and x == low):
        raise GainsError(source, key, f"must be {'>' if strict else '>='} {low:g}, got {x:g}")
    if x > GAIN_LIMIT:  # the parameters run in float32, as the gains do
        raise GainsError(source, key, f"must be <= {GAIN_LIMIT:g} (float32 arithmetic), got {x:g}")
    return x


def from_dict(
    name: str, kind: type, defaults: Mapping[str, float], bounds: Bounds, d: Any, source: str
) -> NamedTuple:
    """Validate a parameter object; fields it leaves out keep their ``defaults``."""
    if not isinstance(d, dict):
        raise GainsError(source, "(top level)", f"expected an object of {kind.__name__} fields")
    fields = kind._fields
    for key in d:
        if key not in fields:
            close = difflib.get_close_matches(str(key), fields, n=1)
            hint = f"did you mean {close[0]!r}?" if close else f"{name} takes: {', '.join(fields)}"
            raise GainsError(source, str(key), f"unknown key ({hint})")
    values = dict(defaults)
    values.update({key: check_value(source, key, raw, bounds[key]) for key, raw in d.items()})
    return params_of(kind, values)


def load(
    name: str,
    kind: type,
    defaults: Mapping[str, float],
    presets: Mapping[str, Mapping[str, float]],
    bounds: Bounds,
    spec: str | os.PathLike | None,
) -> NamedTuple:
    """None (the defaults), a preset name or a JSON file of ``kind``'s fields."""
    if spec is None or str(spec) in presets:
        return params_of(kind, presets[DEFAULT_PARAMS if spec is None else str(spec)])
    path = Path(spec)
    if not path.is_file():
        problem = "not a file" if path.exists() else "no such preset or file"
        raise GainsError(
            str(spec),
            "(params)",
            f"{problem}: the {name} planner takes a preset ({', '.join(presets)}) or a JSON file of "
            f"{kind.__name__} fields",
        )
    d = read_json_file(path, GainsError, allow_constants=False)
    return from_dict(name, kind, defaults, bounds, d, str(path))


def baseline_planner(
    *,
    name: str,
    title: str,
    short_title: str,
    style: tuple[str, str],
    params_type: type,
    defaults: Mapping[str, float],
    presets: Mapping[str, Mapping[str, float]],
    bounds: Bounds,
    command: Callable,
) -> planner.Planner:
    """Register a baseline planner: no memory, the command of ``command``, a straight-mode report."""
    if set(bounds) != set(params_type._fields) or DEFAULT_PARAMS not in presets:
        raise ValueError(f"baseline {name!r}: BOUNDS must cover every field and PRESETS hold 'default'")

    def init(params, cfg: SimConfig, dtype=jnp.float32):
        return ()

    def act(state, obs: Observation, params, cfg: SimConfig):
        v_cmd, w_cmd = command(obs.pose, obs.velocity[0], obs.velocity[1], obs.rays, obs.target, params, cfg)
        return state, (v_cmd, w_cmd), planner.straight_plan(obs, v_cmd)

    p = planner.Planner(
        name=name,
        title=title,
        short_title=short_title,
        style=style,
        params_type=params_type,
        init=init,
        act=act,
        load_params=lambda spec: load(name, params_type, defaults, presets, bounds, spec),
        params_from_dict=lambda d, source="<dict>": from_dict(name, params_type, defaults, bounds, d, source),
        presets=tuple(presets),
    )
    return planner.register(p)
