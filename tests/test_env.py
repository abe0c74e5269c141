"""The functional environment (``turnpoint_jax.Env``): limits, reward, done, batching, and the
turning-point planner driven through it giving ``simulate``'s trajectory bit for bit."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import turnpoint_jax as tp
from turnpoint_jax.gains_io import load_gains
from turnpoint_jax.world import expand_world_args, pack_worlds, to_world, world_from_dict

KEY = jax.random.PRNGKey(0)


def _room(start=(1.0, 2.0, 0.0), goal=(5.0, 2.0), walls=()):
    spec = world_from_dict(
        {
            "name": "room",
            "bounds": [0, 0, 8, 4],
            "start": list(start),
            "goal": list(goal),
            "walls": list(walls),
        }
    )
    return to_world(spec, segment_capacity=8, circle_capacity=1)


def test_reset_observes_the_goal_in_the_robots_frame():
    # Facing +y (heading pi/2) at (1, 2), the goal (5, 2) lies 4 m to the robot's right: (0, -4).
    env = tp.Env(tp.SimConfig.create(max_time=5.0))
    obs, state = env.reset(KEY, _room(start=(1.0, 2.0, math.pi / 2)))
    np.testing.assert_allclose(np.asarray(obs.goal), [0.0, -4.0], atol=1e-5)
    assert obs.scan.shape == (181,) and obs.velocity.tolist() == [0.0, 0.0]
    assert float(state.v) == 0.0 and not bool(state.done)
    # The beam straight ahead (+y) meets the wall y = 4 two metres away.
    assert float(obs.scan[90]) == pytest.approx(2.0, abs=1e-5)


def test_an_action_is_limited_as_a_planners_command_is():
    # From rest, one 0.05 s period: v at most a_max dt = 0.025 m/s, w at most alpha_max dt = 0.15 rad/s.
    env = tp.Env(tp.SimConfig.create(max_time=5.0), v_max=1.0)
    world = _room()
    step = jax.jit(env.step)
    obs, state = env.reset(KEY, world)
    obs, state, reward, done, info = step(KEY, state, jnp.array([10.0, 10.0]), world)
    assert float(state.v) == pytest.approx(0.025) and float(state.w) == pytest.approx(0.15)
    np.testing.assert_allclose(np.asarray(obs.velocity), [0.025, 0.15], rtol=1e-6)
    # Reversing is refused (v_min 0) and the speed limit holds at v_max.
    for _ in range(200):
        obs, state, *_ = step(KEY, state, jnp.array([5.0, 0.0]), world)
    assert float(state.v) == pytest.approx(1.0) or bool(state.done)
    obs, state, *_ = step(KEY, state, jnp.array([-5.0, 0.0]), world)
    assert float(state.v) >= 0.0


def test_the_reward_is_progress_less_time_and_the_episode_ends_on_arrival():
    env = tp.Env(tp.SimConfig.create(max_time=30.0), v_max=0.5)
    world = _room()
    step = jax.jit(env.step)
    obs, state = env.reset(KEY, world)
    total, steps = 0.0, 0
    while True:
        before = math.dist(np.asarray(state.pose[:2]), (5.0, 2.0))
        obs, new, reward, done, info = step(KEY, state, jnp.array([0.5, 0.0]), world)
        after = math.dist(np.asarray(new.pose[:2]), (5.0, 2.0))
        expected = (before - after) - 0.1 * 0.05 + (10.0 if bool(info["reached"]) else 0.0)
        assert float(reward) == pytest.approx(expected, abs=1e-5)
        total += float(reward)
        state, steps = new, steps + 1
        if bool(done):
            break
    assert bool(info["reached"]) and not bool(info["collided"])
    # Straight at the goal 4 m away, accelerating at 0.5 m/s^2 to 0.5 m/s (1 s, 0.25 m): within the goal's
    # 0.1 m after 1 s + (3.9 - 0.25) / 0.5 s = 8.3 s.
    assert float(info["time"]) == pytest.approx(8.3, abs=0.06)
    # A finished episode stays as it ended, with no more reward.
    obs, again, reward, done, _ = step(KEY, state, jnp.array([0.5, 1.0]), world)
    assert float(reward) == 0.0 and bool(done)
    np.testing.assert_array_equal(np.asarray(again.pose), np.asarray(state.pose))
    # The progress terms add up to the distance covered toward the goal.
    covered = 4.0 - math.dist(np.asarray(state.pose[:2]), (5.0, 2.0))
    assert total == pytest.approx(covered - 0.1 * 0.05 * steps + 10.0, abs=1e-3)


def test_a_collision_is_penalised_and_ends_the_episode():
    # A wall across the way at x = 2: driving straight on hits it.
    env = tp.Env(tp.SimConfig.create(max_time=20.0), v_max=0.5)
    world = _room(walls=[[[2.0, 0.0], [2.0, 4.0]]])
    step = jax.jit(env.step)
    obs, state = env.reset(KEY, world)
    done = False
    while not done:
        obs, state, reward, done, info = step(KEY, state, jnp.array([0.5, 0.0]), world)
        done = bool(done)
    assert bool(info["collided"]) and not bool(info["reached"])
    assert float(reward) < -9.0  # the penalty of 10 and a little progress
    # The disc of 0.25 m touches the wall with its centre 0.25 m short of it, within one step's travel.
    assert 2.0 - 0.25 - 0.03 <= float(state.pose[0]) <= 2.0 - 0.25 + 0.03


def _go_to_goal(obs):
    """Turn toward the goal, drive when it lies ahead (a hand-written policy of a few lines)."""
    bearing = jnp.arctan2(obs.goal[1], obs.goal[0])
    return jnp.stack([0.5 * jnp.maximum(jnp.cos(bearing), 0.0), 1.5 * bearing])


def test_a_hand_written_policy_over_a_vmapped_batch():
    env = tp.Env(tp.SimConfig.create(max_time=30.0), v_max=0.5)
    starts = [(1.0, 1.0, 0.0), (1.0, 3.0, math.pi), (6.0, 1.0, math.pi / 2), (7.0, 3.5, -2.0)]
    specs = [
        world_from_dict({"name": f"r{i}", "bounds": [0, 0, 8, 4], "start": list(s), "goal": [4.0, 2.0]})
        for i, s in enumerate(starts)
    ]
    worlds = pack_worlds(specs)
    reset, step = jax.jit(jax.vmap(env.reset)), jax.jit(jax.vmap(env.step))

    def episode(worlds):
        keys = jax.random.split(KEY, worlds.start.shape[0])
        obs, state = reset(keys, worlds)
        for _ in range(env.num_steps):
            obs, state, reward, done, info = step(keys, state, jax.vmap(_go_to_goal)(obs), worlds)
            if bool(jnp.all(done)):
                break
        return state, info

    state, info = episode(worlds)
    assert np.asarray(info["reached"]).all() and not np.asarray(info["collided"]).any()
    # Each world's episode is its own: the first world alone ends at the same time.
    alone, alone_info = episode(pack_worlds([specs[0], specs[0]]))
    assert float(alone_info["time"][0]) == float(info["time"][0])


@pytest.mark.parametrize("name", ["vfh", "dwa"])
def test_every_registered_planner_is_a_policy(name):
    env = tp.Env(tp.SimConfig.create(max_time=20.0))
    world = _room()
    policy = env.policy(name)
    obs, state = env.reset(KEY, world)
    pstate = policy.init()
    act, step = jax.jit(policy.act), jax.jit(env.step)
    for _ in range(env.num_steps):
        pstate, action = act(pstate, obs)
        obs, state, _, done, info = step(KEY, state, action, world)
        if bool(done):
            break
    assert bool(info["reached"])


def test_the_turning_point_planner_through_env_step_is_simulate_bit_for_bit():
    """The four paper worlds: every pose of the trajectory and the outcome agree to the bit."""
    cfg = tp.SimConfig.create(max_time=40.0, record=True)
    gains = load_gains("default")
    specs = expand_world_args(["builtin:paper"])
    worlds = pack_worlds(specs)
    results, records = tp.simulate(worlds, gains, cfg)

    env = tp.Env(cfg, v_max=float(gains.Vmax))
    policy = env.policy("tps", gains)

    def episode(world):
        obs, state = env.reset(KEY, world)

        def body(carry, _):
            obs, state, pstate = carry
            pose = state.pose
            pstate, action = policy.act(pstate, obs)
            obs, state, _, _, _ = env.step(KEY, state, action, world)
            return (obs, state, pstate), pose

        (_, final, _), poses = jax.lax.scan(body, (obs, state, policy.init()), None, length=env.num_steps)
        return final, poses

    final, poses = jax.jit(jax.vmap(episode))(worlds)
    np.testing.assert_array_equal(np.asarray(poses), np.asarray(records.pose))
    np.testing.assert_array_equal(np.asarray(final.reached), np.asarray(results.reached))
    np.testing.assert_array_equal(np.asarray(final.t), np.asarray(results.time_to_goal))
    np.testing.assert_array_equal(np.asarray(final.metrics.path_length), np.asarray(results.path_length))
    assert np.asarray(results.reached).sum() >= 3  # not vacuous: the robot drives to the goals


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="v_max"):
        tp.Env(v_max=0.0)
    with pytest.raises(ValueError, match="Reward.collision"):
        tp.Reward(collision=-1.0)
