"""The planner protocol and its registry: every planner declares everything about itself once.

A planner is a pure function of what the robot observes (``types.Observation``: the scan, the pose the
robot believes, its velocity, the goal) and of its own state, with its parameters (a ``NamedTuple`` of
scalar arrays holding at least ``Vmax``). ``Planner`` holds its two functions,

    init(params, cfg, dtype) -> state                 # the planner's memory before the first step
    act(state, obs, params, cfg) -> (state, (v, w), Plan)

and everything the rest of the project asks about it: its titles and plot style, its parameter type, how
its parameters are read from a preset or a file, and what its reports mean (``turning_points``: whether it
plans through turning points, so that the modes, turning points and Lyapunov function of ``Plan`` are its
own). The rollout (``rollout.step``), ``simulate``, ``evaluate``, ``compare``, the figures, the demo, the
command line and the environment (``env.Env``) look a planner up here by the name in
``SimConfig.planner`` and never branch on that name.

Adding a planner: write its parameter type, ``init`` and ``act``, build a ``Planner`` and ``register`` it
(``tests/test_planner_protocol.py`` does it in a few lines); ``SimConfig.create(planner=NAME)`` then runs
it everywhere. The built-in planners (``turnpoint_jax.tps`` and the three of ``turnpoint_jax.baselines``)
register themselves when ``turnpoint_jax`` is imported. A planner reads no horizon from ``cfg``: the
programs of rollouts without records are compiled for ``rollout.program_config(cfg)``, whose horizon is
one step, and the rollout's own horizon is in the state.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, NamedTuple

import jax.numpy as jnp
from jax import Array

from turnpoint_jax import registry
from turnpoint_jax.geometry import safe_atan2
from turnpoint_jax.registry import PLANNERS as _REGISTRY
from turnpoint_jax.types import MODE_STRAIGHT, Observation

__all__ = ["Plan", "Planner", "get", "names", "register", "straight_plan", "unregister"]


class Plan(NamedTuple):
    """What a planner reports of one step (the records and the metrics read it)."""

    via: Array  # (3,) [m, m, rad] next via pose p_nv (the goal's pose for a planner without one)
    v_nv: Array  # () [m/s] next heading velocity (the commanded speed for a planner without one)
    w_nv: Array  # () [rad/s] angular velocity of the via pose
    turning_point: Array  # (2,) [m] p_t (the goal in straight mode)
    side: Array  # () int32 +1 / -1 (0: none)
    mode: Array  # () int32 MODE_STRAIGHT / MODE_TURNING / MODE_LOCAL_MINIMUM
    memory: Array  # () int32 remembered local-minimum side (0: none)
    lyapunov: Array  # () the tracking controller's Lyapunov function (Eq. 6) at the step's start, or 0
    v_law: Array | None = None  # () [m/s] the tracking law's v (Eq. 4) before margins and limits (None: none)
    w_law: Array | None = None  # () [rad/s] the tracking law's w before margins and limits (None: none)


def straight_plan(obs: Observation, v_cmd: Array) -> Plan:
    """The report of a planner with no turning points: straight mode toward the goal, no memory."""
    to_goal = obs.target - obs.pose[:2]
    via = jnp.concatenate([obs.target, safe_atan2(to_goal[1], to_goal[0])[None]])
    zero = jnp.zeros((), jnp.int32)
    mode = jnp.full((), MODE_STRAIGHT, jnp.int32)
    return Plan(via, v_cmd, jnp.zeros_like(v_cmd), obs.target, zero, mode, zero, jnp.zeros_like(v_cmd))


@dataclasses.dataclass(frozen=True, eq=False)
class Planner:
    """One planner, declared once (see the module's docstring)."""

    name: str  # the name SimConfig.planner, --planner and the reports use
    title: str  # long name, for legends and reports
    short_title: str  # table row name
    style: tuple[str, str]  # (colour, matplotlib line style) in comparison figures
    params_type: type  # NamedTuple of scalar arrays with a Vmax field
    init: Callable[..., Any]  # (params, cfg, dtype) -> state
    act: Callable[..., tuple[Any, tuple[Array, Array], Plan]]  # (state, obs, params, cfg)
    load_params: Callable[[Any], Any]  # preset name, JSON file or None (the defaults) -> params
    params_from_dict: Callable[..., Any]  # (dict, source) -> params, checked; GainsError on a problem
    presets: tuple[str, ...] = ("default",)  # the preset names load_params takes (a baseline: default first)
    turning_points: bool = False  # plans through turning points: Plan's mode, memory and lyapunov are real
    tuned_presets: bool = False  # its parameters are the tuner's gains (``turnpoint gains``, ``--gains``)
    params_key: str = "params"  # the key its parameters have in a JSON report

    def __post_init__(self) -> None:
        if not self.name or not self.name.isidentifier():
            raise ValueError(f"a planner's name must be an identifier, got {self.name!r}")
        if "Vmax" not in getattr(self.params_type, "_fields", ()):
            raise ValueError(f"planner {self.name!r}: its params_type needs a Vmax field")

    def default_params(self):
        """The planner's default parameters."""
        return self.load_params(None)


def register(planner: Planner, *, replace: bool = False) -> Planner:
    """Make ``planner`` available under its name; a name already taken is refused unless ``replace``."""
    if planner.name in _REGISTRY and not replace:
        raise ValueError(f"a planner named {planner.name!r} is already registered")
    _REGISTRY[planner.name] = planner
    return planner


def unregister(name: str) -> None:
    """Remove planner ``name`` (tests that register their own)."""
    _REGISTRY.pop(name, None)


def names() -> tuple[str, ...]:
    """The registered planners' names, the built-ins first (tps, vfh, cvm, dwa)."""
    return registry.names()


def get(name: str) -> Planner:
    """The planner registered as ``name``; ValueError naming the known ones otherwise."""
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown planner {name!r} (known: {', '.join(names())})") from None
