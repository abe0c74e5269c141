"""The Vector Field Histogram (Borenstein & Koren 1991) with the VFH+ refinements (Ulrich & Borenstein
1998), on the robot's laser scan.

Each scan point within the active window is an occupied cell of certainty 1. It adds the magnitude
m = a - b d^2 (VFH+, with a - b d_max^2 = 1 at the window's edge d_max) to every sector of the polar
histogram whose centre lies within the enlargement angle gamma = arcsin(r_rs / d) of its direction, where
r_rs is the robot's radius plus a safety distance (VFH+: obstacles enlarged by the robot's size, so the
robot can be treated as a point). The histogram is thresholded into free and blocked sectors, and the
sectors the robot cannot reach on its turning circles at the current speed are blocked too (VFH+'s masked
polar histogram). A run of free sectors is a valley. In a wide valley (wider than ``wide``) the candidate
directions are the directions ``wide / 2`` inside each border and the goal's direction when it lies
between them; in a narrow one, the valley's centre (VFH+). The direction of least cost

    g(c) = mu1 |c - goal direction| + mu2 |c - heading| + mu3 |c - previous direction|

is steered to with w = k_steer * (c - heading), at the speed of VFH (1991)

    v = Vmax (1 - min(h_c, h_m) / h_m) (1 - |w| / w_max),

h_c the histogram's density in the direction of travel: the robot slows down where the way ahead is dense.

Choices made here (docs/baselines.md): the histogram covers the scanner's field of view in 5 degree sectors
and the unseen directions outside it count as blocked (there is no map behind the robot); the planner keeps
no state, so the binary histogram has a single threshold (no hysteresis) and the previous direction of the
cost is estimated from the current turning rate, w / k_steer; points farther than the goal (by more than
r_rs) are not counted, so a wall behind the goal does not hide it. With every sector blocked the robot
heads for the least dense sector, as slowly as the density there asks (turning on the spot in place of
stopping dead: a pivot alone never changes what the scan shows in a narrow room).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from turnpoint_jax.baselines.common import arrival_speed, goal_in_robot_frame, scan_in_robot_frame
from turnpoint_jax.baselines.params import baseline_planner
from turnpoint_jax.geometry import safe_atan2, safe_norm, wrap_angle
from turnpoint_jax.types import Scan, SimConfig

SECTOR = math.radians(5.0)  # [rad] sector width (VFH and VFH+: 5 degrees)


class VFHParams(NamedTuple):
    """Parameters of the vector field histogram (every field a scalar array)."""

    Vmax: Array  # [m/s] the robot's top speed
    window: Array  # [m] radius d_max of the active window
    safety: Array  # [m] safety distance d_s added to the robot's radius for the enlargement
    a: Array  # [-] magnitude of a point at distance 0 (1 at the window's edge)
    threshold: Array  # [-] density above which a sector is blocked
    wide: Array  # [rad] valleys wider than this are wide (VFH+'s s_max)
    mu1: Array  # [-] cost weight of the goal direction
    mu2: Array  # [-] cost weight of the current heading
    mu3: Array  # [-] cost weight of the previous direction
    h_m: Array  # [-] density ahead at which the speed drops to zero
    k_steer: Array  # [1/s] steering gain: w = k_steer * (direction - heading)

    @classmethod
    def default(cls) -> VFHParams:
        """VFH+'s sector geometry and cost weights; the other values are documented in docs/baselines.md."""
        return cls(*(jnp.asarray(DEFAULTS[k], jnp.float32) for k in cls._fields))


DEFAULTS: dict[str, float] = {
    "Vmax": 0.33,
    "window": 2.0,
    "safety": 0.1,
    "a": 4.0,
    "threshold": 3.0,
    "wide": math.radians(80.0),
    "mu1": 5.0,
    "mu2": 2.0,
    "mu3": 2.0,
    "h_m": 30.0,
    "k_steer": 2.0,
}

#: Named parameter sets (``--gains NAME`` with ``--planner vfh``).
PRESETS: dict[str, dict[str, float]] = {"default": DEFAULTS}

#: Lower bound of each field and whether it is strict (> rather than >=).
BOUNDS: dict[str, tuple[float, bool]] = {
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
}


def sector_centres(cfg: SimConfig) -> jnp.ndarray:
    """(N,) [rad] sector centres relative to the heading, every SECTOR across the field of view."""
    half = int(round(0.5 * cfg.scanner.fov / SECTOR))
    return jnp.asarray((np.arange(2 * half + 1) - half) * SECTOR, jnp.float32)


class Histogram(NamedTuple):
    """The polar histogram of one scan (for tests and figures)."""

    centres: Array  # (N,) [rad] sector centres relative to the heading
    density: Array  # (N,) [-] primary polar density
    free: Array  # (N,) bool, below the threshold and reachable on the turning circles
    ahead: Array  # () [-] density in the direction of travel


def histogram(pose: Array, v: Array, scan: Scan, goal: Array, params: VFHParams, cfg: SimConfig) -> Histogram:
    """The masked binary polar histogram of one robot's scan (see the module docstring).

    Args:
      pose: (3,) [m, m, rad] robot pose; v: () [m/s] its speed (sets the turning circles' radius).
      scan: its laser scan (world frame).
      goal: (2,) [m] goal position.
      params: VFH parameters.
      cfg: robot radius, limits and scanner.
    """
    points, valid = scan_in_robot_frame(pose, scan)
    d = safe_norm(points)
    beta = safe_atan2(points[:, 1], points[:, 0])
    r_rs = cfg.robot.radius + params.safety
    d_goal, _ = goal_in_robot_frame(pose, goal)
    active = valid & (d <= params.window) & (d <= d_goal + r_rs)
    b = (params.a - 1.0) / (params.window * params.window)
    m = jnp.where(active, params.a - b * d * d, 0.0)  # (K,)
    enlarge = jnp.arcsin(jnp.clip(r_rs / jnp.maximum(d, 1e-9), 0.0, 1.0))  # (K,)
    centres = sector_centres(cfg).astype(points.dtype)
    covers = jnp.abs(wrap_angle(centres[:, None] - beta[None, :])) <= enlarge[None, :]  # (N, K)
    density = jnp.sum(jnp.where(covers, m[None, :], 0.0), axis=1)
    ahead = jnp.sum(jnp.where(jnp.abs(beta) <= enlarge, m, 0.0))

    # VFH+ masking: a point within r_r + r_rs of the left (right) turning circle's centre blocks every
    # direction beyond its own on that side.
    r_r = jnp.maximum(v, 0.0) / cfg.robot.w_max
    reach = r_r + r_rs
    left = beta >= 0.0
    d_left = safe_norm(points - jnp.stack([jnp.zeros_like(r_r), r_r]))
    d_right = safe_norm(points + jnp.stack([jnp.zeros_like(r_r), r_r]))
    phi_l = jnp.min(jnp.where(active & left & (d_left < reach), beta, jnp.pi))
    phi_r = jnp.max(jnp.where(active & ~left & (d_right < reach), beta, -jnp.pi))
    free = (density <= params.threshold) & (centres >= phi_r) & (centres <= phi_l)
    return Histogram(centres, density, free, ahead)


class Choice(NamedTuple):
    """The steering direction chosen from a histogram."""

    direction: Array  # () [rad] relative to the heading (inside a valley when found)
    found: Array  # () bool, a free sector exists
    cost: Array  # () cost of the direction (inf when none)


def choose(hist: Histogram, bearing: Array, previous: Array, params: VFHParams) -> Choice:
    """The least-cost candidate direction of the valleys (VFH+).

    Args:
      hist: the masked binary histogram (N sectors).
      bearing: () [rad] goal direction relative to the heading.
      previous: () [rad] previous steering direction relative to the heading.
      params: VFH parameters (``wide``, ``mu1..3``).

    Returns:
      The chosen direction, whether there was one, and its cost.
    """
    free = hist.free
    n = free.shape[0]
    idx = jnp.arange(n)
    # Borders of the valley around each sector: the free run between the nearest blocked sectors.
    last_blocked = jax.lax.cummax(jnp.where(free, -1, idx))
    next_blocked = jax.lax.cummin(jnp.where(free, n, idx), reverse=True)
    right = hist.centres[jnp.clip(last_blocked + 1, 0, n - 1)]  # (N,) [rad] right border's centre
    left = hist.centres[jnp.clip(next_blocked - 1, 0, n - 1)]  # (N,) [rad] left border's centre
    width = (next_blocked - last_blocked - 1) * SECTOR
    wide = width > params.wide
    c1 = jnp.where(wide, right + 0.5 * params.wide, 0.5 * (right + left))
    c2 = jnp.where(wide, left - 0.5 * params.wide, c1)
    c3 = jnp.clip(bearing, c1, c2)  # the goal's direction when it lies between c1 and c2
    cand = jnp.stack([c1, c2, c3], axis=-1)  # (N, 3)

    def gap(a, b):
        return jnp.abs(wrap_angle(a - b))

    cost = params.mu1 * gap(cand, bearing) + params.mu2 * jnp.abs(cand) + params.mu3 * gap(cand, previous)
    cost = jnp.where(free[:, None], cost, jnp.inf).reshape(-1)
    best = jnp.argmin(cost)
    return Choice(cand.reshape(-1)[best], jnp.any(free), cost[best])


def command(
    pose: Array, v: Array, w: Array, scan: Scan, goal: Array, params: VFHParams, cfg: SimConfig
) -> tuple[Array, Array]:
    """The VFH's velocity command for one robot.

    Args:
      pose: (3,) [m, m, rad] robot pose.
      v, w: () [m/s], [rad/s] speeds applied in the last period.
      scan: the robot's laser scan (world frame); the only view of the world the planner has.
      goal: (2,) [m] goal position.
      params: VFH parameters.
      cfg: static configuration (limits, radius, scanner).

    Returns:
      (v_cmd, w_cmd): () [m/s], [rad/s] toward the chosen valley direction (with no free sector, the
      least dense one), slowed by the density ahead and by the turn.
    """
    hist = histogram(pose, v, scan, goal, params, cfg)
    d_goal, bearing = goal_in_robot_frame(pose, goal)
    half = 0.5 * cfg.scanner.fov
    previous = jnp.clip(w / params.k_steer, -half, half)
    choice = choose(hist, bearing, previous, params)
    # Every sector blocked: head for the least dense direction of the smoothed histogram (VFH 1991's
    # smoothing with l = 3, weights 1, 2, 3, 2, 1, as a weighted mean: one clear minimum, no dithering
    # between two), as slowly as its density asks.
    smooth = jnp.convolve(
        jnp.pad(hist.density, 2, mode="edge"), jnp.array([1.0, 2.0, 3.0, 2.0, 1.0]) / 9.0, "valid"
    )
    least = jnp.argmin(smooth)
    direction = jnp.where(choice.found, choice.direction, hist.centres[least])
    ahead = jnp.where(choice.found, hist.ahead, smooth[least])
    w_cmd = jnp.clip(params.k_steer * direction, -cfg.robot.w_max, cfg.robot.w_max)
    slow = 1.0 - jnp.minimum(ahead, params.h_m) / params.h_m
    v_cmd = params.Vmax * slow * jnp.maximum(1.0 - jnp.abs(w_cmd) / cfg.robot.w_max, 0.0)
    v_cmd = jnp.minimum(v_cmd, arrival_speed(d_goal, bearing, cfg.robot.w_max))
    return v_cmd, w_cmd


PLANNER = baseline_planner(
    name="vfh",
    title="vector field histogram (VFH+)",
    short_title="VFH+",
    style=("#E69F00", "--"),  # orange, dashed
    params_type=VFHParams,
    defaults=DEFAULTS,
    presets=PRESETS,
    bounds=BOUNDS,
    command=command,
)
