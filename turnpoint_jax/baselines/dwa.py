"""The Dynamic Window Approach (Fox, Burgard & Thrun 1997) on the robot's laser scan.

The search space is the robot's velocity space (v, w) of circular arcs. The *dynamic window* holds the
velocities reachable within the next control period from the current ones under the acceleration limits;
of those, the *admissible* ones let the robot stop before the first obstacle on their arc. Among the
admissible velocities the planner takes the maximum of

    G(v, w) = sigma(alpha heading(v, w) + beta dist(v, w) + gamma velocity(v, w))

- heading: 1 - |theta| / pi, theta the angle between the robot's heading and the direction to the goal at
  the pose the robot would reach after one period at (v, w) followed by braking to a stop on the same arc
  (the paper's "180 - theta", scaled to [0, 1]);
- dist: the free distance along the arc to the first scan point the robot's disc touches, capped at
  ``dist_cap`` (the paper's "large constant" when no obstacle is on the arc) and at the goal's distance
  (an arc free as far as the goal is as good as free), and scaled to [0, 1];
- velocity: v / Vmax;
- sigma: the paper's smoothing of the weighted sum over the velocity grid, here a [1, 2, 1] / 4 kernel
  along both axes, applied before the inadmissible velocities are removed so that their low clearance
  lowers their neighbours' scores (more side clearance).

Choices made here (docs/baselines.md lists them all, with their reasons): the window's interval is a
parameter (``interval``, default the paper's 0.25 s) and the robot re-plans every control period; the
window is sampled on a fixed ``NUM_V`` x ``NUM_W`` grid, edges included; admissibility is the translational
condition with one period of reaction, ``v dt + v^2 / (2 a_max) <= dist`` (a disc that brakes along its
arc while turning never touches anything that is not on the arc), and no faster than the goal can be
turned onto (``common.arrival_speed``); an arc's free distance is looked up to the scanner's range and
ends where the arc leaves the field of view (unseen space is not counted as free); a stopped robot's
candidates are judged by the arcs they start (``common.curvature``). If no velocity of the window is
admissible the robot brakes as hard as it can along its current turn rate.

The default weights are not the paper's: with alpha = 2, beta = 0.2, gamma = 0.2 (preset ``paper``) the
heading term outweighs the clearance term so far that the robot drives up to the first obstacle between it
and the goal and stops there (2 of 36 development worlds reached); RHINO's heading target came from a
planner, not from the goal itself. The defaults alpha = 1, beta = 0.6, gamma = 0.2 with a 1.5 m
clearance cap are the best of a small grid on development worlds (docs/baselines.md).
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
from turnpoint_jax.geometry import safe_atan2, wrap_angle
from turnpoint_jax.types import Scan, SimConfig

NUM_V = 7  # linear-speed samples across the dynamic window
NUM_W = 21  # angular-speed samples across the dynamic window


class DWAParams(NamedTuple):
    """Parameters of the dynamic window approach (every field a scalar array)."""

    Vmax: Array  # [m/s] the robot's top speed
    alpha: Array  # [-] weight of the heading term
    beta: Array  # [-] weight of the clearance term
    gamma: Array  # [-] weight of the velocity term
    dist_cap: Array  # [m] clearance of an arc with nothing on it (the paper's "large constant")
    margin: Array  # [m] safety distance added to the robot's radius on the arcs
    interval: Array  # [s] time interval of the velocity window

    @classmethod
    def default(cls) -> DWAParams:
        """The default parameters (see the module docstring and docs/baselines.md)."""
        return cls(*(jnp.asarray(DEFAULTS[k], jnp.float32) for k in cls._fields))


DEFAULTS: dict[str, float] = {
    "Vmax": 0.33,
    "alpha": 1.0,
    "beta": 0.6,
    "gamma": 0.2,
    "dist_cap": 1.5,
    "margin": 0.05,
    "interval": 0.25,
}

#: Named parameter sets (``--gains NAME`` with ``--planner dwa``).
PRESETS: dict[str, dict[str, float]] = {
    "default": DEFAULTS,
    "paper": {**DEFAULTS, "alpha": 2.0, "beta": 0.2, "gamma": 0.2},
}

#: Lower bound of each field and whether it is strict (> rather than >=).
BOUNDS: dict[str, tuple[float, bool]] = {
    "Vmax": (0.0, True),
    "alpha": (0.0, False),
    "beta": (0.0, False),
    "gamma": (0.0, False),
    "dist_cap": (0.0, True),
    "margin": (0.0, False),
    "interval": (0.0, True),
}


def _smooth(x: Array) -> Array:
    """[1, 2, 1] / 4 along both axes of a 2-D grid, edges repeated."""
    p = jnp.pad(x, ((1, 1), (0, 0)), mode="edge")
    x = 0.25 * p[:-2] + 0.5 * p[1:-1] + 0.25 * p[2:]
    p = jnp.pad(x, ((0, 0), (1, 1)), mode="edge")
    return 0.25 * p[:, :-2] + 0.5 * p[:, 1:-1] + 0.25 * p[:, 2:]


class Evaluation(NamedTuple):
    """The window and its scores (for tests and figures); all (NUM_V, NUM_W)."""

    v: Array  # [m/s] candidate linear speeds
    w: Array  # [rad/s] candidate angular speeds
    dist: Array  # [m] free distance along each arc
    admissible: Array  # bool
    score: Array  # smoothed objective G (before admissibility)


def evaluate(
    pose: Array, v: Array, w: Array, scan: Scan, goal: Array, params: DWAParams, cfg: SimConfig
) -> Evaluation:
    """The dynamic window of one robot and the objective on it (see the module docstring).

    Args:
      pose: (3,) [m, m, rad] robot pose; v, w: () [m/s], [rad/s] its current speeds.
      scan: its laser scan (world frame).
      goal: (2,) [m] goal position.
      params: DWA parameters.
      cfg: the robot's limits, radius and scanner.
    """
    points, valid = scan_in_robot_frame(pose, scan)
    interval = jnp.maximum(params.interval, cfg.robot.dt)
    V, W = dynamic_window(v, w, params.Vmax, interval, cfg, NUM_V, NUM_W)
    dist = arc_clearance(V, W, points, valid, cfg.robot.radius + params.margin, cfg)
    d_goal, bearing = goal_in_robot_frame(pose, goal)
    # Not faster than the goal can be turned onto (or the window's slowest speed when that is faster).
    v_arrive = jnp.maximum(arrival_speed(d_goal, bearing, cfg.robot.w_max), V[0, 0])
    admissible = (braking_distance(V, cfg.robot.a_max, cfg.robot.dt) <= dist) & (v_arrive >= V)

    # Pose after one period and a stop on the same arc (both speeds ramped down together).
    t_brake = jnp.maximum(V / cfg.robot.a_max, jnp.abs(W) / cfg.robot.alpha_max)
    t = interval + 0.5 * t_brake
    s, phi = V * t, W * t
    chord = s * jnp.sinc(phi / (2.0 * jnp.pi))  # s sin(phi/2) / (phi/2)
    x, y = chord * jnp.cos(0.5 * phi), chord * jnp.sin(0.5 * phi)
    gx, gy = d_goal * jnp.cos(bearing), d_goal * jnp.sin(bearing)
    theta = wrap_angle(safe_atan2(gy - y, gx - x) - phi)
    heading = 1.0 - jnp.abs(theta) / jnp.pi
    # Free as far as the goal is as good as free: the wall behind a goal does not push the robot off it.
    cap = jnp.maximum(jnp.minimum(params.dist_cap, d_goal), 1e-6)
    clearance = jnp.minimum(dist, cap) / cap
    velocity = V / jnp.maximum(params.Vmax, 1e-9)
    score = _smooth(params.alpha * heading + params.beta * clearance + params.gamma * velocity)
    return Evaluation(V, W, dist, admissible, score)


def command(
    pose: Array, v: Array, w: Array, scan: Scan, goal: Array, params: DWAParams, cfg: SimConfig
) -> tuple[Array, Array]:
    """The DWA's velocity command for one robot.

    Args:
      pose: (3,) [m, m, rad] robot pose.
      v, w: () [m/s], [rad/s] speeds applied in the last period.
      scan: the robot's laser scan (world frame); the only view of the world the planner has.
      goal: (2,) [m] goal position.
      params: DWA parameters.
      cfg: static configuration (limits, radius, period, scanner).

    Returns:
      (v_cmd, w_cmd): () [m/s], [rad/s], an admissible velocity of the dynamic window; when there is none,
      the window's lowest speed on the current turn rate (the hardest braking).
    """
    ev = evaluate(pose, v, w, scan, goal, params, cfg)
    return best_admissible(ev.v, ev.w, ev.admissible, ev.score, w)


PLANNER = baseline_planner(
    name="dwa",
    title="dynamic window approach",
    short_title="DWA",
    style=("#CC79A7", ":"),  # purple, dotted
    params_type=DWAParams,
    defaults=DEFAULTS,
    presets=PRESETS,
    bounds=BOUNDS,
    command=command,
)
