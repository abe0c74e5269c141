"""The Curvature Velocity Method (Simmons 1996) on the robot's laser scan.

Local obstacle avoidance as constrained optimisation in the space of translational and rotational
velocities (tv, rv), where each pair is an arc of curvature c = rv / tv. The constraints are the robot's
speed limits, the velocities reachable within the acceleration interval, and the obstacles: for each
arc, the distance d_c(c) it can be driven before the robot's disc touches a scan point. The planner takes
the maximum of

    f(tv, rv) = alpha1 speed(tv) + alpha2 dist(tv, rv) + alpha3 head(rv)

- speed: tv / Vmax;
- dist: D_limit / L with D_limit = min(d_c, L), the distance along the arc up to the limit L (and
  here up to the goal's distance, when that is shorter: an arc free as far as the goal is as good as
  free);
- head: 1 - |theta_goal - rv Tc| / pi, theta_goal the goal's bearing relative to the robot and Tc a time
  constant: the rotation that would face the goal after Tc seconds scores 1.

Simmons approximates d_c by a piecewise-constant function of the curvature (curvature intervals between
the tangents to each circular obstacle) to keep the search cheap on 1996 hardware; here d_c is computed
exactly, for every candidate arc against every scan point, with the robot's radius included
(``common.arc_distance``). Choices where the paper leaves the details open (docs/baselines.md): the
acceleration interval is a parameter (``T_accel``, default 0.25 s) and the robot re-plans every control
period, sampling the window on a fixed ``NUM_V`` x ``NUM_W`` grid; the obstacle constraint is the robot's
ability to stop on the arc, ``tv dt + tv^2 / (2 a_max) <= d_c`` (the same admissibility as the DWA's),
and no faster than the goal can be turned onto; an arc's free distance ends where it leaves the field of
view; a stopped robot's candidates are judged by the arcs they start. With no admissible velocity the
robot brakes as hard as it can along its current turn rate. The weights, L and Tc are the best of a
small grid on development worlds.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from turnpoint_jax.baselines.common import (
    arc_clearance,
    arrival_speed,
    best_admissible,
    braking_distance,
    dynamic_window,
    goal_in_robot_frame,
    scan_in_robot_frame,
)
from turnpoint_jax.baselines.params import baseline_planner
from turnpoint_jax.types import Scan, SimConfig

NUM_V = 7  # translational-speed samples across the acceleration window
NUM_W = 21  # rotational-speed samples across the acceleration window


class CVMParams(NamedTuple):
    """Parameters of the curvature velocity method (every field a scalar array)."""

    Vmax: Array  # [m/s] the robot's top speed (Simmons' TV_MAX)
    alpha1: Array  # [-] weight of the speed term
    alpha2: Array  # [-] weight of the distance term
    alpha3: Array  # [-] weight of the heading term
    L: Array  # [m] distance limit of the distance term
    Tc: Array  # [s] time constant of the heading term
    margin: Array  # [m] safety distance added to the robot's radius on the arcs
    T_accel: Array  # [s] time interval of the velocity window

    @classmethod
    def default(cls) -> CVMParams:
        """Defaults documented in docs/baselines.md."""
        return cls(*(jnp.asarray(DEFAULTS[k], jnp.float32) for k in cls._fields))


DEFAULTS: dict[str, float] = {
    "Vmax": 0.33,
    "alpha1": 0.2,
    "alpha2": 0.6,
    "alpha3": 0.7,
    "L": 1.5,
    "Tc": 1.0,
    "margin": 0.05,
    "T_accel": 0.25,
}

#: Named parameter sets (``--gains NAME`` with ``--planner cvm``).
PRESETS: dict[str, dict[str, float]] = {"default": DEFAULTS}

#: Lower bound of each field and whether it is strict (> rather than >=).
BOUNDS: dict[str, tuple[float, bool]] = {
    "Vmax": (0.0, True),
    "alpha1": (0.0, False),
    "alpha2": (0.0, False),
    "alpha3": (0.0, False),
    "L": (0.0, True),
    "Tc": (0.0, False),
    "margin": (0.0, False),
    "T_accel": (0.0, True),
}


class Evaluation(NamedTuple):
    """The acceleration window and its objective (for tests and figures); all (NUM_V, NUM_W)."""

    v: Array  # [m/s] candidate translational speeds
    w: Array  # [rad/s] candidate rotational speeds
    dist: Array  # [m] free distance d_c along each arc
    admissible: Array  # bool
    score: Array  # objective f


def evaluate(
    pose: Array, v: Array, w: Array, scan: Scan, goal: Array, params: CVMParams, cfg: SimConfig
) -> Evaluation:
    """The window of one robot and the CVM objective on it (see the module docstring)."""
    points, valid = scan_in_robot_frame(pose, scan)
    V, W = dynamic_window(v, w, params.Vmax, jnp.maximum(params.T_accel, cfg.robot.dt), cfg, NUM_V, NUM_W)
    dist = arc_clearance(V, W, points, valid, cfg.robot.radius + params.margin, cfg)
    d_goal, bearing = goal_in_robot_frame(pose, goal)
    # Not faster than the goal can be turned onto (or the window's slowest speed when that is faster).
    v_arrive = jnp.maximum(arrival_speed(d_goal, bearing, cfg.robot.w_max), V[0, 0])
    admissible = (braking_distance(V, cfg.robot.a_max, cfg.robot.dt) <= dist) & (v_arrive >= V)
    speed = V / jnp.maximum(params.Vmax, 1e-9)
    # Free as far as the goal is as good as free: the wall behind a goal does not push the robot off it.
    cap = jnp.maximum(jnp.minimum(params.L, d_goal), 1e-6)
    distance = jnp.minimum(dist, cap) / cap
    head = 1.0 - jnp.abs(bearing - W * params.Tc) / jnp.pi
    score = params.alpha1 * speed + params.alpha2 * distance + params.alpha3 * head
    return Evaluation(V, W, dist, admissible, score)


def command(
    pose: Array, v: Array, w: Array, scan: Scan, goal: Array, params: CVMParams, cfg: SimConfig
) -> tuple[Array, Array]:
    """The CVM's velocity command for one robot.

    Args:
      pose: (3,) [m, m, rad] robot pose.
      v, w: () [m/s], [rad/s] speeds applied in the last period.
      scan: the robot's laser scan (world frame); the only view of the world the planner has.
      goal: (2,) [m] goal position.
      params: CVM parameters.
      cfg: static configuration (limits, radius, period, scanner).

    Returns:
      (v_cmd, w_cmd): () [m/s], [rad/s], the best admissible velocity of the window; when there is none,
      the window's lowest speed on the current turn rate (the hardest braking).
    """
    ev = evaluate(pose, v, w, scan, goal, params, cfg)
    return best_admissible(ev.v, ev.w, ev.admissible, ev.score, w)


PLANNER = baseline_planner(
    name="cvm",
    title="curvature velocity method",
    short_title="CVM",
    style=("#009E73", "-."),  # green, dash-dot
    params_type=CVMParams,
    defaults=DEFAULTS,
    presets=PRESETS,
    bounds=BOUNDS,
    command=command,
)
