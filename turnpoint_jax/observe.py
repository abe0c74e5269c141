"""The observation step: the world and the robot's true state turned into what a planner sees.

``observe`` is the one place where sensor models live: the laser scanner's exact raycast with its
Gaussian range noise (``Scanner.range_noise_std``) and the robot's pose estimate (``Robot.pose_noise_xy``,
``Robot.pose_noise_heading``). The planner receives the ranges, the pose the robot
believes it has, its velocity and the goal (``types.Observation``), and the scan placed in the world frame
from that pose; it never reads the world or the true pose itself.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import Array

from turnpoint_jax.geometry import wrap_angle
from turnpoint_jax.raycast import place_scan, raycast
from turnpoint_jax.types import Observation, RobotState, SimConfig, World


def goal_in_frame(pose: Array, goal: Array) -> Array:
    """(2,) [m] the world-frame ``goal`` in the frame of ``pose`` (x ahead, y to the left)."""
    d = goal - pose[:2]
    c, s = jnp.cos(pose[2]), jnp.sin(pose[2])
    return jnp.stack([c * d[0] + s * d[1], -s * d[0] + c * d[1]])


def pose_estimate(pose: Array, cfg: SimConfig, key: Array) -> Array:
    """(3,) the pose the robot believes it has: its true pose with Gaussian errors of standard deviation
    ``cfg.robot.pose_noise_xy`` on each coordinate and ``pose_noise_heading`` on the heading (wrapped)."""
    r = cfg.robot
    scale = jnp.asarray([r.pose_noise_xy, r.pose_noise_xy, r.pose_noise_heading], pose.dtype)
    noisy = pose + scale * jax.random.normal(key, (3,), pose.dtype)
    return noisy.at[2].set(wrap_angle(noisy[2]))


def observe(robot: RobotState, world: World, cfg: SimConfig, key: Array) -> Observation:
    """What the robot senses in ``world`` from its true state ``robot``.

    The ranges are taken from the true pose (with ``Scanner.range_noise_std``, drawn from ``key``). With
    pose noise (``Robot.pose_noise_xy``, ``pose_noise_heading``, drawn from ``fold_in(key, 1)``) the robot
    believes another pose: the goal in its frame, and the scan's points in the world frame, are placed
    from that estimate (``raycast.place_scan``), as a robot with an imperfect localisation would place
    them.

    Args:
      robot: the robot's true state (pose, v, w).
      world: one world (no batch axis).
      cfg: static configuration (the scanner, the robot's pose noise).
      key: PRNG key of this step's sensor noise (read only where a noise is set).
    """
    noisy = cfg.scanner.range_noise_std > 0.0
    scan = raycast(robot.pose, world, cfg, key if noisy else None)
    pose = robot.pose
    if cfg.robot.pose_noise_xy > 0.0 or cfg.robot.pose_noise_heading > 0.0:
        pose = pose_estimate(robot.pose, cfg, jax.random.fold_in(key, 1))
        scan = place_scan(pose, scan.ranges, scan.hit, cfg)
    return Observation(
        scan=scan.ranges,
        goal=goal_in_frame(pose, world.goal),
        velocity=jnp.stack([robot.v, robot.w]),
        pose=pose,
        target=world.goal,
        rays=scan,
    )
