"""The observation step: the world and the robot's true state turned into what a planner sees.

``observe`` is the one place where sensor models live. Today: the laser scanner's exact raycast with its
Gaussian range noise (``Scanner.range_noise_std``). The planner receives the ranges, the pose the robot
believes it has, its velocity and the goal (``types.Observation``), and the scan placed in the world frame
from that pose; it never reads the world or the true pose itself.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

from turnpoint_jax.geometry import safe_atan2, safe_norm, wrap_angle
from turnpoint_jax.raycast import raycast
from turnpoint_jax.types import Observation, RobotState, SimConfig, World


def goal_in_frame(pose: Array, goal: Array) -> Array:
    """(2,) [m] the world-frame ``goal`` in the frame of ``pose`` (x ahead, y to the left)."""
    d = goal - pose[:2]
    c, s = jnp.cos(pose[2]), jnp.sin(pose[2])
    return jnp.stack([c * d[0] + s * d[1], -s * d[0] + c * d[1]])


def goal_bearing(obs: Observation) -> tuple[Array, Array]:
    """Distance [m] and bearing [rad, (-pi, pi], positive to the left] of the goal in an observation."""
    return safe_norm(obs.goal), wrap_angle(safe_atan2(obs.goal[1], obs.goal[0]))


def observe(robot: RobotState, world: World, cfg: SimConfig, key: Array) -> Observation:
    """What the robot senses in ``world`` from its true state ``robot``.

    Args:
      robot: the robot's true state (pose, v, w).
      world: one world (no batch axis).
      cfg: static configuration (the scanner and its noise).
      key: PRNG key of this step's sensor noise (read only where a noise is set).
    """
    noisy = cfg.scanner.range_noise_std > 0.0
    scan = raycast(robot.pose, world, cfg, key if noisy else None)
    pose = robot.pose  # the robot's belief: its true pose (no pose-estimate noise)
    return Observation(
        scan=scan.ranges,
        goal=goal_in_frame(pose, world.goal),
        velocity=jnp.stack([robot.v, robot.w]),
        pose=pose,
        target=world.goal,
        rays=scan,
    )
