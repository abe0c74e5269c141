"""A functional environment over the simulator, for external and learned policies (in the style of gymnax).

    env = Env(config, v_max=0.33)                                 # static: the robot, scanner, horizon
    obs, state = env.reset(key, world)                            # one packed world; vmap for a batch
    obs, state, reward, done, info = env.step(key, state, action, world)   # action: [v, w] (m/s, rad/s)

``reset`` and ``step`` are pure functions of their arguments (the ``Env`` holds only static settings), so
``jax.jit(env.step)`` and ``jax.vmap(env.step)`` over keys, states, actions and worlds work as they are.
The simulation is the one ``simulate`` runs: the action goes through the robot's acceleration and speed
limits exactly as a planner's command does (``rollout.move``), then collision, arrival and the metrics
(``rollout.measure``), and the observation is the planners' own (``observe.observe``): ``obs.scan`` the
ranges (num_beams,), ``obs.goal`` the goal in the robot's frame (2,), ``obs.velocity`` the robot's (v, w),
with ``obs.pose``, ``obs.target`` and ``obs.rays`` for policies that work in the world frame.

The reward of one step (``Reward``, every weight a setting):

    progress * (d_before - d_after) - time * dt - collision * [collided] + arrival * [reached]

d the distance from the robot's centre to the goal [m]. ``done`` is true on arrival, on collision and at
the horizon (``SimConfig.rollout.max_time``); a finished episode stays as it ended (its state is frozen,
its reward 0), so a batch can run on until every episode is done. ``info`` holds ``reached``,
``collided`` and ``time`` [s].

Every registered planner is a policy over these observations (``Env.policy``): run through ``Env.step``
without noise and with ``v_max`` the gains' ``Vmax``, the turning-point planner drives the trajectory
``simulate`` drives, bit for bit (tests/test_env.py). With noise the two draw their noise differently.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from turnpoint_jax import planner
from turnpoint_jax.geometry import safe_norm
from turnpoint_jax.observe import observe
from turnpoint_jax.rollout import init_metrics, keep_finished, measure, move
from turnpoint_jax.types import MODE_STRAIGHT, Observation, RobotState, SimConfig, SimState, World

__all__ = ["Env", "Policy", "Reward"]


def _check_weight(name: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0.0 <= value < float("inf"):
        raise ValueError(f"Reward.{name}: expected a finite number >= 0, got {value!r}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Reward:
    """Weights of the reward (see the module docstring); all >= 0."""

    progress: float = 1.0  # per metre nearer the goal
    time: float = 0.1  # per second
    collision: float = 10.0  # once, on the step that collides
    arrival: float = 10.0  # once, on the step that arrives

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            _check_weight(f.name, getattr(self, f.name))


class Policy(NamedTuple):
    """A planner as a policy: ``init()`` its state, ``act(state, obs)`` -> (state, action [v, w])."""

    init: Callable[[], Any]
    act: Callable[[Any, Observation], tuple[Any, Array]]


class Env:
    """The simulator as reset / step functions (see the module docstring).

    Args:
      config: static configuration: robot, scanner, horizon (default ``SimConfig()``); its ``planner`` is
        not used (the policy is the caller's).
      v_max: [m/s] the robot's top speed (a planner's ``Vmax``; the paper's robot: 0.33).
      reward: the reward's weights.
    """

    def __init__(self, config: SimConfig | None = None, *, v_max: float = 0.33, reward: Reward | None = None):
        if isinstance(v_max, bool) or not isinstance(v_max, int | float) or not 0.0 < v_max < float("inf"):
            raise ValueError(f"v_max: expected a top speed > 0 m/s, got {v_max!r}")
        self.config = SimConfig() if config is None else config
        self.v_max = float(v_max)
        self.reward = Reward() if reward is None else reward

    def __repr__(self) -> str:
        return f"Env(v_max={self.v_max:g}, horizon {self.config.rollout.max_time:g} s, {self.reward})"

    @property
    def num_steps(self) -> int:
        """Steps of an episode at most (the horizon over the control period)."""
        return self.config.num_steps

    def reset(self, key: Array, world: World) -> tuple[Observation, SimState]:
        """The robot at rest at the world's start, and what it observes there (``key``: sensor noise)."""
        dtype = world.start.dtype
        zero = jnp.zeros((), dtype)
        robot = RobotState(pose=world.start, v=zero, w=zero)
        state = SimState(robot=robot, planner=(), metrics=init_metrics(self.config.num_steps, dtype), key=key)
        return observe(robot, world, self.config, key), state

    def step(
        self, key: Array, state: SimState, action: Array, world: World
    ) -> tuple[Observation, SimState, Array, Array, dict[str, Array]]:
        """One control period of ``action`` = [v, w] (m/s, rad/s).

        ``key`` draws this step's noise (the wheels' command noise and the new observation's sensor noise,
        where the configuration sets them), folded with the step's index: the same key passed at every
        step still gives fresh noise each step, and the same keys give the same episode.

        Returns:
          (obs, state, reward, done, info) as described in the module docstring.
        """
        cfg = self.config
        dtype = state.robot.pose.dtype
        action = jnp.asarray(action, dtype)
        v_max = jnp.asarray(self.v_max, dtype)
        key = jax.random.fold_in(key, state.metrics.steps)  # fresh noise every step, even from one key
        robot = move(state.robot, action[0], action[1], v_max, cfg, jax.random.fold_in(key, 2))
        metrics = measure(state.metrics, _no_plan(world, robot), state.robot, robot, world, cfg)
        new = keep_finished(state, SimState(robot=robot, planner=(), metrics=metrics, key=key))
        w = self.reward
        before = safe_norm(state.pose[:2] - world.goal)
        after = safe_norm(new.pose[:2] - world.goal)
        reward = (
            w.progress * (before - after)
            - w.time * cfg.robot.dt
            - w.collision * new.collided.astype(dtype)
            + w.arrival * new.reached.astype(dtype)
        )
        reward = jnp.where(state.done, jnp.zeros((), dtype), reward)
        info = {"reached": new.reached, "collided": new.collided, "time": new.t}
        return observe(new.robot, world, cfg, key), new, reward, new.done, info

    def policy(self, name: str, params: Any = None) -> Policy:
        """Registered planner ``name`` as a policy over this environment's observations.

        Args:
          name: a registered planner (``planner.names()``).
          params: its parameters (default: its defaults, ``Planner.default_params``). Their ``Vmax`` caps
            the planner's own plan; the environment's ``v_max`` caps the motion.
        """
        spec = planner.get(name)
        params = spec.default_params() if params is None else params
        params = jax.tree.map(lambda g: jnp.asarray(g, jnp.float32), params)
        cfg = self.config.replace(planner=name)

        def init():
            return spec.init(params, cfg, jnp.float32)

        def act(state, obs: Observation):
            state, (v, w), _ = spec.act(state, obs, params, cfg)
            return state, jnp.stack([v, w])

        return Policy(init, act)


def _no_plan(world: World, robot: RobotState) -> planner.Plan:
    """The report of an external policy: no mode, no turning point, no memory (the metrics count none)."""
    zero = jnp.zeros((), robot.pose.dtype)
    izero = jnp.zeros((), jnp.int32)
    via = jnp.concatenate([world.goal, zero[None]])
    mode = jnp.full((), MODE_STRAIGHT, jnp.int32)
    return planner.Plan(via, zero, zero, world.goal, izero, mode, izero, zero)
