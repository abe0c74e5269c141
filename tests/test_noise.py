"""Noise the tuner can be robust to: the pose estimate (in ``observe``) and the wheels' command noise (in
``rollout.move``), as robot-profile fields, with explicit PRNG keys, and the tuner's objective averaged
over noise draws."""

from __future__ import annotations

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import turnpoint_jax as tp
from optimise.objective import SurrogateConfig, _terms, surrogate_terms
from turnpoint_jax import cli
from turnpoint_jax.observe import observe
from turnpoint_jax.raycast import beam_offsets
from turnpoint_jax.robot import integrate
from turnpoint_jax.robots import RobotError, load_robot, robot_from_dict
from turnpoint_jax.rollout import move
from turnpoint_jax.types import RobotState
from turnpoint_jax.world import pack_worlds, to_world, world_from_dict

KEYS = jax.random.split(jax.random.PRNGKey(7), 4000)


def _room():
    spec = world_from_dict(
        {
            "name": "room",
            "bounds": [0, 0, 8, 4],
            "start": [2.0, 1.5, 0.3],
            "goal": [6.0, 2.5],
            "circles": [[4.0, 2.0, 0.4]],
        }  # fmt: skip
    )
    return spec, to_world(spec, segment_capacity=8, circle_capacity=4)


def _robot_state(world):
    zero = jnp.zeros((), jnp.float32)
    return RobotState(world.start, zero, zero)


def test_the_pose_estimate_strays_by_its_standard_deviation_and_the_scan_is_placed_from_it():
    _, world = _room()
    cfg = tp.SimConfig.create(pose_noise_xy=0.05, pose_noise_heading=0.02)
    robot = _robot_state(world)
    obs = jax.jit(jax.vmap(lambda k: observe(robot, world, cfg, k)))(KEYS)
    err = np.asarray(obs.pose) - np.asarray(world.start)
    # 4000 draws: the sample standard deviation is within 5% of the setting's, the mean near 0.
    np.testing.assert_allclose(err.std(axis=0), [0.05, 0.05, 0.02], rtol=0.05)
    assert np.all(np.abs(err.mean(axis=0)) < 3 * np.array([0.05, 0.05, 0.02]) / math.sqrt(len(KEYS)))
    # The ranges are the true pose's (the scanner measures from where the robot is; float32 rounding
    # apart, where a 5 cm error of the estimate would move them by centimetres) ...
    truth = observe(robot, world, tp.SimConfig(), KEYS[0])
    np.testing.assert_allclose(np.asarray(obs.scan[0]), np.asarray(truth.scan), atol=1e-5)
    # ... and the believed pose places them: point = estimate + range * (cos, sin)(heading + offset), and
    # the goal in the robot's frame is seen from the estimate (numpy, float64).
    pose, ranges = np.asarray(obs.pose[0], np.float64), np.asarray(obs.scan[0], np.float64)
    angles = pose[2] + beam_offsets(cfg)
    points = pose[:2] + ranges[:, None] * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    np.testing.assert_allclose(np.asarray(obs.rays.points[0]), points, atol=2e-5)
    d = np.array([6.0, 2.5]) - pose[:2]
    c, s = math.cos(pose[2]), math.sin(pose[2])
    np.testing.assert_allclose(
        np.asarray(obs.goal[0]), [c * d[0] + s * d[1], -s * d[0] + c * d[1]], atol=1e-5
    )


def test_the_wheels_execute_the_limited_command_with_its_noise():
    # From (0.2, 0.5) the command (1, 3) is limited to v 0.225, w 0.65 (a_max dt, alpha_max dt); the
    # wheels add N(0, 0.02) and N(0, 0.1).
    _, world = _room()
    cfg = tp.SimConfig.create(command_noise_v=0.02, command_noise_w=0.1)
    robot = RobotState(world.start, jnp.float32(0.2), jnp.float32(0.5))
    moved = jax.jit(
        jax.vmap(lambda k: move(robot, jnp.float32(1.0), jnp.float32(3.0), jnp.float32(1.0), cfg, k))
    )(KEYS)
    v, w = np.asarray(moved.v), np.asarray(moved.w)
    assert v.mean() == pytest.approx(0.225, abs=3 * 0.02 / math.sqrt(len(KEYS)))
    assert w.mean() == pytest.approx(0.65, abs=3 * 0.1 / math.sqrt(len(KEYS)))
    assert v.std() == pytest.approx(0.02, rel=0.05) and w.std() == pytest.approx(0.1, rel=0.05)
    # The robot moves with what was executed: one exact arc of each executed (v, w).
    i = int(np.argmax(np.abs(w - 0.65)))
    expected = integrate(world.start, jnp.float32(v[i]), jnp.float32(w[i]), 0.05)
    np.testing.assert_allclose(np.asarray(moved.pose[i]), np.asarray(expected), atol=1e-6)
    with pytest.raises(ValueError, match="PRNG key"):
        move(robot, jnp.float32(1.0), jnp.float32(3.0), jnp.float32(1.0), cfg)


def test_noise_is_reproducible_per_key_and_off_by_default():
    spec, _ = _room()
    worlds = pack_worlds([spec, spec])
    gains = tp.Gains.paper_dm()
    cfg = tp.SimConfig.create(max_time=6.0, command_noise_v=0.02, pose_noise_xy=0.03, record=True)
    keys = jnp.stack([jax.random.PRNGKey(1), jax.random.PRNGKey(2)])
    first, rec1 = tp.simulate(worlds, gains, cfg, keys=keys)
    again, rec2 = tp.simulate(worlds, gains, cfg, keys=keys)
    np.testing.assert_array_equal(np.asarray(rec1.pose), np.asarray(rec2.pose))
    # Two keys, one world: two trajectories.
    assert np.abs(np.asarray(rec1.pose[0]) - np.asarray(rec1.pose[1])).max() > 1e-3
    # Without noise the key is never read.
    quiet = cfg.replace(command_noise_v=0.0, pose_noise_xy=0.0)
    assert not quiet.noisy() and cfg.noisy()
    _, a = tp.simulate(worlds, gains, quiet, keys=keys)
    np.testing.assert_array_equal(np.asarray(a.pose[0]), np.asarray(a.pose[1]))


def test_profiles_carry_the_noise_fields_and_check_them(tmp_path):
    d = load_robot("gimor").to_dict()
    noisy = robot_from_dict({**d, "command_noise_v_mps": 0.01, "pose_noise_rad": 0.02}, "noisy.json")
    assert noisy.robot.command_noise_v == 0.01 and noisy.robot.pose_noise_heading == 0.02
    assert robot_from_dict(noisy.to_dict()) == noisy  # written back as read
    assert "pose_noise_m" not in load_robot("gimor").to_dict()  # off is left out
    with pytest.raises(RobotError, match=r"noisy\.json: pose_noise_m: expected a number >= 0"):
        robot_from_dict({**d, "pose_noise_m": -0.1}, "noisy.json")
    with pytest.raises(ValueError, match="command_noise_w"):
        tp.Robot(command_noise_w=math.inf)


def test_the_objective_averages_over_noise_draws():
    """With K draws the surrogate of a world is the mean of the K single-draw surrogates (each run with
    its own key), not one of them."""
    spec, _ = _room()
    worlds = pack_worlds([spec])
    gains = tp.Gains.paper_dm()
    cfg = tp.SimConfig.create(max_time=4.0, command_noise_v=0.05, command_noise_w=0.2)
    averaged = jax.jit(lambda w: surrogate_terms(w, gains, cfg, SurrogateConfig(noise_samples=3)).total)
    single = jax.jit(
        lambda w, k: _terms(w, gains, k, cfg, SurrogateConfig(), gains_batched=False, damping=None).total
    )
    singles = [float(single(worlds, jax.random.fold_in(jax.random.PRNGKey(0), i)[None])[0]) for i in range(3)]
    assert float(averaged(worlds)[0]) == pytest.approx(np.mean(singles), rel=1e-5)
    assert max(singles) - min(singles) > 1e-3  # the draws differ: the mean is not any single one
    with pytest.raises(ValueError, match="noise_samples"):
        SurrogateConfig(noise_samples=0)


def test_tune_refuses_noise_samples_for_a_robot_without_noise(tmp_path, capsys):
    code = cli.main(
        [
            "tune",
            "--train",
            "builtin:rooms",
            "--val",
            "builtin:paper",
            "--steps",
            "1",
            "--noise-samples",
            "4",
            "--out",
            str(tmp_path / "out"),
        ]  # fmt: skip
    )
    err = capsys.readouterr().err
    assert code == 2 and "--noise-samples 4: the robot has no noise to draw" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "out").exists()


def test_noise_fields_in_a_robot_file_reach_the_rollout(tmp_path, capsys):
    path = tmp_path / "wobbly.json"
    path.write_text(
        json.dumps({**load_robot("gimor").to_dict(), "name": "wobbly", "command_noise_w_radps": 0.05})
    )
    code = cli.main(
        [
            "run",
            "builtin:paper/paper_1a",
            "--robot",
            str(path),
            "--max-time",
            "3",
            "--json",
            str(tmp_path / "r.json"),
        ]
    )
    assert code == 0, capsys.readouterr().err
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["config"]["robot"]["name"] == "wobbly"
    assert report["config"]["robot"]["command_noise_w_radps"] == 0.05  # the report says it was noisy


def test_the_environment_draws_fresh_noise_every_step_from_one_key():
    _, world = _room()
    env = tp.Env(tp.SimConfig.create(max_time=5.0, command_noise_w=0.1), v_max=0.5)
    step = jax.jit(env.step)
    _, state = env.reset(KEYS[0], world)
    turns = []
    for _ in range(5):  # the same command and the same key, step after step
        _, state, *_ = step(KEYS[0], state, jnp.array([0.0, 0.0]), world)
        turns.append(float(state.w))
    assert len(set(turns)) == 5  # five different draws of the wheels' error
    _, again = env.reset(KEYS[0], world)
    for _ in range(5):
        _, again, *_ = step(KEYS[0], again, jnp.array([0.0, 0.0]), world)
    assert float(again.w) == turns[-1]  # and the same keys give the same episode
