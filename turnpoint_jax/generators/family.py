"""A world family: its parameters, and the drawing of a suite's worlds from their own random streams.

``Generator.world`` draws world ``i`` of a suite from ``np.random.default_rng([seed, i, kind_id])``, scales
and rounds it, checks the start and goal clearance and ``feasibility.layout_feasible``, draws again on a
failure and builds the ``WorldSpec``. ``Param`` is one parameter of a kind; ``COMMON_PARAMS``,
``room_params`` and ``STYLE_PARAM`` are those that several kinds share.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from turnpoint_jax.generators.common import (
    COORD_DECIMALS,
    FEASIBILITY_CELL,
    FEASIBILITY_MARGIN,
    MAX_ATTEMPTS,
    MAX_COUNT,
    ROBOT_RADIUS,
    START_GOAL_CLEARANCE,
    STYLES,
    RedrawError,
    point_clearance,
    polygon_edges,
)
from turnpoint_jax.generators.feasibility import layout_feasible
from turnpoint_jax.world import DEFAULT_GOAL_RADIUS, WorldSpec, world_from_dict


class SpecError(ValueError):
    """A bad generator spec or parameter; the message is one line naming the spec and the problem."""


@dataclass(frozen=True)
class Param:
    """One generator parameter: its default, type, allowed values and meaning."""

    name: str
    default: Any
    doc: str
    lo: float | None = None  # inclusive bounds for numbers
    hi: float | None = None
    choices: tuple[str, ...] = ()  # allowed strings

    @property
    def kind(self) -> type:
        return type(self.default)

    def convert(self, text: str) -> Any:
        """A value from spec text; raises ValueError with the problem."""
        text = text.strip()
        if self.kind is int:
            if not re.fullmatch(r"[+-]?\d+", text):
                raise ValueError(f"{self.name}={text!r} is not an int")
            return self.check(int(text))
        if self.kind is float:
            try:
                value = float(text)
            except ValueError:
                raise ValueError(f"{self.name}={text!r} is not a number") from None
            return self.check(value)
        return self.check(text)

    def check(self, value: Any) -> Any:
        """The value, validated (ints accepted for floats); raises ValueError with the problem."""
        if self.kind is str:
            if not isinstance(value, str) or value not in self.choices:
                raise ValueError(f"{self.name}={value!r} is not one of {', '.join(self.choices)}")
            return value
        if isinstance(value, bool | np.bool_) or not isinstance(
            value, int | float | np.integer | np.floating
        ):
            raise ValueError(f"{self.name}={value!r} is not a number")
        if self.kind is int:
            if isinstance(value, float | np.floating) and not float(value).is_integer():
                raise ValueError(f"{self.name}={value!r} is not an int")
            value = int(value)
        else:
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f"{self.name}={value!r} is not finite")
        if (self.lo is not None and value < self.lo) or (self.hi is not None and value > self.hi):
            raise ValueError(f"{self.name}={value!r} is outside [{self.lo:g}, {self.hi:g}]")
        return value

    def describe(self) -> str:
        if self.choices:
            allowed = "|".join(self.choices)
        else:
            allowed = f"{self.kind.__name__} in [{self.lo:g}, {self.hi:g}]"
        return f"{self.name}={self.default} ({allowed}): {self.doc}"


COMMON_PARAMS = (
    Param("robot_radius", ROBOT_RADIUS, "robot disc radius for the feasibility check [m]", 0.05, 1.0),
    Param("margin", FEASIBILITY_MARGIN, "extra clearance of the feasibility check [m]", 0.0, 0.5),
    Param("scale", 1.0, "every length of the drawn world times this (worlds for a larger robot)", 0.5, 5.0),
)


def room_params(width: float, height: float) -> tuple[Param, Param]:
    return (
        Param("room_width", width, "room size along x [m]", 6.0, 50.0),
        Param("room_height", height, "room size along y [m]", 6.0, 50.0),
    )


STYLE_PARAM = Param(
    "style", "mixed", "walls as thin segments, 0.1 m polygons, or either per world", choices=STYLES
)


@dataclass(frozen=True)
class Generator:
    """A world family, called as ``gen(count, *, seed=0, validate=True, **params) -> list[WorldSpec]``."""

    name: str
    kind_id: int  # third entry of every world's seed sequence; never change it (worlds would change)
    draw: Callable[[np.random.Generator, dict], dict]  # one candidate layout
    params: tuple[Param, ...]
    doc: str
    ranges: tuple[tuple[str, str], ...] = ()  # (low, high) parameter pairs that must be ordered

    def resolve(self, params: dict) -> dict:
        """Every parameter, defaults filled in and checked; raises SpecError naming the kind."""
        by_name = {p.name: p for p in self.params}
        unknown = sorted(set(params) - set(by_name))
        if unknown:
            raise SpecError(
                f"{self.name}: unknown parameter {unknown[0]!r} (known: seed, {', '.join(by_name)})"
            )
        out = {}
        for p in self.params:
            try:
                out[p.name] = p.check(params[p.name]) if p.name in params else p.default
            except ValueError as err:
                raise SpecError(f"{self.name}: {err}") from None
        for lo, hi in self.ranges:
            if out[lo] > out[hi]:
                raise SpecError(f"{self.name}: {lo}={out[lo]} is above {hi}={out[hi]}")
        return out

    def world(self, index: int, *, seed: int, params: dict, validate: bool = True) -> WorldSpec:
        """World ``index`` of the suite; ``params`` already resolved (``resolve``)."""
        name = f"{self.name}_{seed}_{index:05d}"
        rng = np.random.default_rng([seed, index, self.kind_id])
        r, m, scale = params["robot_radius"], params["margin"], params["scale"]
        # A scaled world is drawn at scale 1 for a disc of r / scale, then every length is multiplied.
        drawn = params if scale == 1.0 else {**params, "robot_radius": r / scale, "margin": m / scale}
        for _ in range(MAX_ATTEMPTS):
            try:
                layout = self.draw(rng, drawn)
            except RedrawError:
                continue
            parts = _rounded(_scaled(layout, scale))
            ends = np.array([parts["start"], parts["goal"]])
            edges = [polygon_edges(v) for v in parts["obstacles"]]
            clearance = point_clearance(ends, edges, parts["circles"], parts["walls"])
            if np.any(clearance < START_GOAL_CLEARANCE * scale):
                continue
            if not layout_feasible(
                parts["bounds"], parts["start"], parts["goal"], edges, parts["circles"], parts["walls"],
                r, m, FEASIBILITY_CELL,
            ):  # fmt: skip
                continue
            meta = {
                "suite": self.name,
                "seed": seed,
                "index": index,
                "generator": dict(params),
                "layout": _plain(layout.get("layout", {})),
            }
            d = {
                "name": name,
                "description": f"Generated world {index} of suite {self.name!r}, seed {seed}.",
                "bounds": parts["bounds"],
                "start": parts["start"],  # heading filled in by world_from_dict: facing the goal
                "goal": parts["goal"],
                "obstacles": parts["obstacles"],
                "circles": parts["circles"],
                "walls": parts["walls"],
                "meta": meta,
            }
            source = f"{self.name}:{seed}[{index}]"
            return world_from_dict(d, source=source) if validate else _trusted_spec(d, source)
        shown = ", ".join(f"{k}={v}" for k, v in params.items())
        raise RuntimeError(
            f"{name}: no feasible world in {MAX_ATTEMPTS} draws ({shown}); relax the parameters"
        )

    def __call__(self, count: int, *, seed: int = 0, validate: bool = True, **params) -> list[WorldSpec]:
        count, seed = _check_count(count, self.name), _check_seed(seed, self.name)
        resolved = self.resolve(params)
        return [self.world(i, seed=seed, params=resolved, validate=validate) for i in range(count)]


def _frozen(a, shape) -> np.ndarray:
    a = np.array(a, np.float64).reshape(shape)
    a.flags.writeable = False
    return a


def _trusted_spec(d: dict, source: str) -> WorldSpec:
    """The ``WorldSpec`` that ``world_from_dict(d, source)`` builds, without its checks.

    Only for dicts this module drew: their polygons are simple by construction and their start and
    goal keep ``START_GOAL_CLEARANCE`` from every obstacle (checked); tests compare the two paths.
    """
    (sx, sy), (gx, gy) = d["start"], d["goal"]
    return WorldSpec(
        name=d["name"],
        bounds=tuple(float(v) for v in d["bounds"]),
        start=(float(sx), float(sy), math.atan2(gy - sy, gx - sx)),
        goal=(float(gx), float(gy)),
        obstacles=tuple(_frozen(v, (-1, 2)) for v in d["obstacles"]),
        circles=_frozen(d["circles"], (-1, 3)),
        walls=_frozen(d["walls"], (-1, 2, 2)),
        goal_radius=DEFAULT_GOAL_RADIUS,
        source=source,
        description=d["description"],
        meta=json.loads(json.dumps(d["meta"], allow_nan=False)),
    )


def _check_count(count: Any, where: str) -> int:
    if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 1:
        raise SpecError(f"{where}: count {count!r} is not a positive int")
    if count > MAX_COUNT:
        raise SpecError(f"{where}: count {count} is above {MAX_COUNT:,}")
    return int(count)


def _check_seed(seed: Any, where: str) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise SpecError(f"{where}: seed {seed!r} is not a non-negative int")
    return int(seed)


def _round(x) -> Any:
    return np.round(np.asarray(x, np.float64), COORD_DECIMALS).tolist()


def _scaled(layout: dict, scale: float) -> dict:
    """The drawn geometry with every length times ``scale`` (about the origin; headings unchanged).

    ``layout["layout"]`` (the facts recorded in ``meta``) is left as drawn."""
    if scale == 1.0:
        return layout
    out = dict(layout)
    out["bounds"] = np.asarray(layout["bounds"], np.float64) * scale
    out["start"] = np.asarray(layout["start"], np.float64)[:2] * scale
    out["goal"] = np.asarray(layout["goal"], np.float64)[:2] * scale
    out["obstacles"] = [np.asarray(p, np.float64) * scale for p in layout.get("obstacles", [])]
    out["circles"] = np.asarray(layout.get("circles", []), np.float64).reshape(-1, 3) * scale
    out["walls"] = np.asarray(layout.get("walls", []), np.float64).reshape(-1, 2, 2) * scale
    return out


def _rounded(layout: dict) -> dict:
    return {
        "bounds": _round(layout["bounds"]),
        "start": _round(layout["start"][:2]),
        "goal": _round(layout["goal"][:2]),
        "obstacles": [_round(p) for p in layout.get("obstacles", [])],
        "circles": np.asarray(_round(layout.get("circles", [])), np.float64).reshape(-1, 3).tolist(),
        "walls": np.asarray(_round(layout.get("walls", [])), np.float64).reshape(-1, 2, 2).tolist(),
    }


def _plain(x: Any) -> Any:
    """Layout facts as plain JSON values, floats rounded like the geometry."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple | np.ndarray):
        return [_plain(v) for v in (x.tolist() if isinstance(x, np.ndarray) else x)]
    if isinstance(x, bool | np.bool_):
        return bool(x)
    if isinstance(x, int | np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        return round(float(x), COORD_DECIMALS)
    return x
