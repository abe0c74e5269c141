"""The turning-point method as a planner: the search, the via pose, the velocity field, the tracking law
and the planner margins, over the robot's observation (``planner.Planner``; registered as ``"tps"``).

Each step (``act``): the remembered side of the weight method flipped after a stall
(``margins.minimum_patience``), the turning-point search with the next via pose (the paper's section 4) and
the velocity field (section 5, ``plan``), the tracking law (Eq. 5, ``control.control_law``), then the two
margins on the command, ``held_turn`` (``margins.turn_hold``) and the clearance brake (``braked_speed``,
``margins.clearance_brake``). docs/margins.md explains every margin.

The planner's memory (``TPSState``) is the remembered side, the stall count of the patience margin and the
start (the velocity field's distance travelled). The stall count is brought up to date at the start of a
step, from the pose observed then (``patience_update``): the pose the last step ended at.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from turnpoint_jax import planner
from turnpoint_jax.control import control_law, lyapunov, tracking_error
from turnpoint_jax.corners import extract_corners
from turnpoint_jax.gains_io import DEFAULT_GAINS, gains_from_dict, load_gains
from turnpoint_jax.geometry import safe_atan2, safe_norm
from turnpoint_jax.presets import preset_names
from turnpoint_jax.robot import braking_speed, free_travel, saturate
from turnpoint_jax.turning_point import drc_tangent, search
from turnpoint_jax.types import MODE_STRAIGHT, Gains, Observation, RobotState, Scan, SimConfig
from turnpoint_jax.velocity import next_angular_velocity, next_linear_velocity

_PROGRESS = 0.05  # [m] getting this much nearer the goal is progress (``minimum_patience``)


class TPSState(NamedTuple):
    """The turning-point planner's memory between steps."""

    memory: Array  # () int32 remembered local-minimum side after the last search (the weight method)
    stall_steps: Array  # () int32 steps with a remembered side and no progress (``minimum_patience``)
    progress_distance: Array  # () [m] distance to the goal to beat for progress (``minimum_patience``)
    flipped: Array  # () bool the last step flipped the remembered side
    started: Array  # () bool a step has been taken (the stall count has a step to bring up to date)
    start: Array  # (2,) [m] where the robot started (the velocity field's distance travelled)


def plan(
    pose: Array, memory: Array, scan: Scan, goal: Array, start: Array, gains: Gains, cfg: SimConfig
) -> planner.Plan:
    """Turning-point search, next via pose (the paper's section 4) and velocity field (section 5) for
    one scan seen from ``pose``, toward ``goal`` (2,), from ``start`` (2,). ``lyapunov`` is left 0 (the
    tracking error is ``act``'s)."""
    corners, groups = extract_corners(scan, cfg)
    tp = search(pose, goal, scan, corners, groups, memory, gains, cfg)
    straight = tp.mode == MODE_STRAIGHT
    to_goal = goal - pose[:2]
    goal_via = jnp.concatenate([goal, safe_atan2(to_goal[1], to_goal[0])[None]])
    drc_via, inside = drc_tangent(pose, tp.point, tp.side, gains.RD)
    via = jnp.where(straight, goal_via, drc_via)
    d_ct = jnp.where(straight, jnp.inf, safe_norm(tp.point - pose[:2]))
    v_nv = next_linear_velocity(safe_norm(pose[:2] - start), safe_norm(to_goal), d_ct, gains)
    w_nv = next_angular_velocity(v_nv, inside & ~straight, tp.side, gains)
    return planner.Plan(via, v_nv, w_nv, tp.point, tp.side, tp.mode, tp.memory, jnp.zeros_like(v_nv))


def clearance_speed(pose: Array, v_cmd: Array, w_cmd: Array, scan: Scan, cfg: SimConfig) -> Array:
    """[m/s] the clearance brake's speed limit (``cfg.margins.clearance_brake`` set): stop before the scan.

    The robot's disc, grown by ``cfg.margins.clearance_brake``, driven along the arc of (v_cmd, w_cmd)
    (``robot.free_travel``; ``braked_speed`` passes the command after the acceleration limits, the motion this
    period will make), meets the first scan return after some free travel; the limit is the speed
    from which braking at ``cfg.robot.a_max`` stops within it (``robot.braking_speed``). It caps the control
    law's v only: w is left as the law gives it, so a robot whose way ahead is blocked turns in place,
    which a disc can always do, until the via pose's heading leads clear. A return already within the
    margin may come nearer, down to half the margin and no nearer (the ``floor`` of
    ``robot.free_travel``).
    """
    reach, floor = (
        cfg.robot.radius + cfg.margins.clearance_brake,
        cfg.robot.radius + cfg.margins.clearance_brake / 2,
    )
    free = free_travel(pose, v_cmd, w_cmd, scan.points, scan.hit, reach, floor)
    return braking_speed(free, cfg.robot.a_max, cfg.robot.dt)


def braked_speed(
    state: RobotState, v_cmd: Array, w_cmd: Array, scan: Scan, v_max: Array, cfg: SimConfig
) -> Array:
    """[m/s] the control law's v capped by the clearance brake, looking along the motion this period
    will make: the command after the acceleration limits (``robot.saturate``), which can hold w, and v's
    sign, far from what the law asks (a law that asks to turn in place while w is still swinging back
    drives the robot on along its current arc)."""
    v_now, w_now = saturate(v_cmd, w_cmd, state.v, state.w, v_max, cfg)
    return jnp.minimum(v_cmd, clearance_speed(state.pose, v_now, w_now, scan, cfg))


def held_turn(state: RobotState, v_cmd: Array, w_cmd: Array, cfg: SimConfig) -> Array:
    """[rad/s] the control law's w, turned round while the robot turns in place (``margins.turn_hold`` set).

    A robot whose via pose lies behind it turns in place (the law asks v <= 0, and the robot does not
    reverse). As it turns, its half-plane of view turns with it, and the plan can change to one whose via
    pose lies behind it on the other side; the law then asks the opposite turn, the view turns back, and
    the robot can swing between the two plans for the rest of the horizon. While the robot is slower than
    ``cfg.margins.turn_hold`` and the law asks v <= 0, an asked turn against the robot's present rotation is
    turned round (same rate, the present direction): the robot keeps turning the way it was until some
    plan's via pose lies ahead of it. Only w changes, and along the error dynamics V' is then Eq. 7 +
    2 w sin(e3) / k2 (w the law's): the heading term may grow while the robot turns the long way round.

    Args:
      state: the state before the step (``v``, ``w``).
      v_cmd, w_cmd: () the control law's command [m/s], [rad/s].
      cfg: static configuration, ``turn_hold`` [m/s] set.
    """
    in_place = (jnp.abs(state.v) < cfg.margins.turn_hold) & (v_cmd <= 0.0)
    against = in_place & (w_cmd * state.w < 0.0)
    return jnp.where(against, -w_cmd, w_cmd)


def patience_memory(state: TPSState, cfg: SimConfig) -> tuple[Array, Array]:
    """The remembered side the search gets this step (``margins.minimum_patience`` set), and () bool: flipped.

    The weight method keeps one side for every later local minimum. In clutter that side can lead
    nowhere: typically the scan's end point is beside the robot, on its DRC, and passing it on the
    remembered side would take a reversal, so the robot turns in place, the end point turning with it,
    for the rest of the horizon. After ``minimum_patience`` seconds with a side remembered and no
    progress (the robot ``_PROGRESS`` nearer the goal than when the count last restarted), the
    remembered side is flipped and the count restarts (``patience_update``).

    Args:
      state: the planner's state (after ``patience_update``) (``memory`` () int32, ``stall_steps`` () int32).
      cfg: static configuration, ``minimum_patience`` [s] set.

    Returns:
      (memory () int32 for the search, flipped () bool).
    """
    patience = max(1, int(round(cfg.margins.minimum_patience / cfg.robot.dt)))
    flip = (state.memory != 0) & (state.stall_steps >= patience)
    return jnp.where(flip, -state.memory, state.memory).astype(jnp.int32), flip


def patience_update(
    state: TPSState, pose: Array, goal: Array, memory: Array, flipped: Array
) -> tuple[Array, Array]:
    """(stall_steps, progress_distance) after a step that ended at ``pose`` with ``memory`` remembered.

    The count restarts, from the robot's distance to the goal now, on progress, on a flip and while no
    side is remembered; otherwise it grows by one step.

    Args:
      state: the planner's state before that step (``stall_steps`` () int32, ``progress_distance`` () [m]).
      pose: (3,) [m, m, rad] pose after the step.
      goal: (2,) [m] goal position.
      memory: () int32 remembered side after the search (0: none).
      flipped: () bool, ``patience_memory`` flipped the side this step.
    """
    d = safe_norm(pose[:2] - goal)
    restart = (d < state.progress_distance - _PROGRESS) | flipped | (memory == 0)
    stall = jnp.where(restart, 0, state.stall_steps + 1).astype(jnp.int32)
    return stall, jnp.where(restart, d, state.progress_distance).astype(state.progress_distance.dtype)


def init(gains: Gains, cfg: SimConfig, dtype=jnp.float32) -> TPSState:
    """Nothing remembered, no stall, no step taken yet."""
    izero = jnp.zeros((), jnp.int32)
    return TPSState(
        memory=izero,
        stall_steps=izero,
        progress_distance=jnp.full((), jnp.inf, dtype),
        flipped=jnp.array(False),
        started=jnp.array(False),
        start=jnp.zeros((2,), dtype),
    )


def act(
    state: TPSState, obs: Observation, gains: Gains, cfg: SimConfig
) -> tuple[TPSState, tuple[Array, Array], planner.Plan]:
    """One step of the method: the command (v, w) for ``obs`` and what the plan was."""
    robot = RobotState(obs.pose, obs.velocity[0], obs.velocity[1])
    start = jnp.where(state.started, state.start, obs.pose[:2])
    memory, flipped = state.memory, jnp.array(False)
    if cfg.margins.minimum_patience is not None:
        # Bring the stall count up to date with the pose the last step ended at, then flip if it ran out.
        stall, progress = patience_update(state, obs.pose, obs.target, state.memory, state.flipped)
        state = state._replace(
            stall_steps=jnp.where(state.started, stall, state.stall_steps),
            progress_distance=jnp.where(state.started, progress, state.progress_distance),
        )
        memory, flipped = patience_memory(state, cfg)
    p = plan(obs.pose, memory, obs.rays, obs.target, start, gains, cfg)
    e = tracking_error(obs.pose, p.via)
    v_law, w_law = control_law(e, p.v_nv, p.w_nv, gains)
    v_cmd, w_cmd = v_law, w_law
    if cfg.margins.turn_hold is not None:
        w_cmd = held_turn(robot, v_cmd, w_cmd, cfg)
    if cfg.margins.clearance_brake is not None:
        v_cmd = braked_speed(robot, v_cmd, w_cmd, obs.rays, gains.Vmax, cfg)
    new = state._replace(memory=p.memory, flipped=flipped, started=jnp.array(True), start=start)
    return new, (v_cmd, w_cmd), p._replace(lyapunov=lyapunov(e, gains), v_law=v_law, w_law=w_law)


def _load_gains(spec):
    return load_gains(DEFAULT_GAINS if spec is None else spec)


PLANNER = planner.register(
    planner.Planner(
        name="tps",
        title="turning point (this method)",
        short_title="TPS (turning point)",
        style=("#0072B2", "-"),  # blue, solid
        params_type=Gains,
        init=init,
        act=act,
        load_params=_load_gains,
        params_from_dict=gains_from_dict,
        presets=tuple(preset_names()),  # the gains presets (turnpoint_jax.presets, ``turnpoint gains``)
        turning_points=True,
        tuned_presets=True,
        params_key="gains",
    )
)
