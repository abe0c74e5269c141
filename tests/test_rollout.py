"""End-to-end rollouts: arrival time in free space, the shipped paper worlds, batch independence,
compile-once, and agreement between the recorded and the early-exit rollouts."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from turnpoint_jax.gains_io import DEFAULT_GAINS, load_gains
from turnpoint_jax.rollout import TRACE_COUNT, program_config, simulate
from turnpoint_jax.types import Gains, SimConfig
from turnpoint_jax.world import expand_world_args, pack_worlds, world_from_dict

CFG = SimConfig.create(max_time=45.0)
GAINS = load_gains(DEFAULT_GAINS)


def room(name, start, goal, obstacles=()):
    return world_from_dict(
        {
            "name": name,
            "bounds": [0.0, 0.0, 10.0, 8.0],
            "start": list(start),
            "goal": list(goal),
            "obstacles": [list(map(list, p)) for p in obstacles],
        }
    )


BOX = [(4.3, 3.2), (4.9, 3.2), (4.9, 4.9), (4.3, 4.9)]
SCENES = [
    room("empty", (1.0, 4.0, 0.0), (9.0, 4.0)),
    room("box", (1.0, 4.0, 0.0), (9.0, 4.2), [BOX]),
    room("diagonal", (1.0, 1.0), (8.5, 6.5), [[(4.0, 3.0), (5.0, 3.5), (4.5, 4.5), (3.5, 4.0)]]),
]


def fields(result, i):
    return {k: np.asarray(v)[i] for k, v in result._asdict().items()}


def test_empty_room_arrives_in_distance_over_vmax_plus_start_and_arrival():
    # The capacities of the one-world batches below: one compiled program for both tests.
    res, _ = simulate(pack_worlds(SCENES[:1], segment_capacity=16, circle_capacity=1), GAINS, CFG)
    assert bool(res.reached[0]) and not bool(res.collided[0])
    vmax = float(GAINS.Vmax)
    distance = 8.0 - 0.1  # to the edge of the goal tolerance
    t = float(res.time_to_goal[0])
    # Lower bound: the whole way at Vmax. Upper: plus the ramp-up at 0.5 m/s^2 (Vmax / (2 a) = 0.33 s) and
    # the slow-down of the velocity field near the goal, together well under 1.5 s.
    assert distance / vmax <= t <= distance / vmax + 1.5
    assert float(res.path_length[0]) == pytest.approx(distance, abs=0.05)  # a straight line
    assert float(res.mean_speed[0]) >= 0.95 * vmax


def test_shipped_paper_worlds_reached_without_collision():
    specs = expand_world_args(["builtin:paper"])
    res, _ = simulate(pack_worlds(specs), GAINS, SimConfig())
    for i, spec in enumerate(specs):
        assert bool(res.reached[i]), spec.name
        assert not bool(res.collided[i]) and float(res.min_clearance[i]) > 0.0, spec.name
        # The method's claim: near top speed on the way (the paper and the README: about 0.95 Vmax).
        assert float(res.mean_speed[i]) > 0.93 * float(GAINS.Vmax), spec.name


def test_a_worlds_result_does_not_depend_on_its_batch():
    alone = [
        simulate(pack_worlds([s], segment_capacity=16, circle_capacity=1), GAINS, CFG)[0] for s in SCENES
    ]
    # Other order, more padding, a duplicate neighbour: the batch shape of the shipped paper worlds
    # (4 worlds, 24 segments, 2 circles), so that the program of the test above serves.
    order = [2, 0, 1, 2]
    batch, _ = simulate(
        pack_worlds([SCENES[i] for i in order], segment_capacity=24, circle_capacity=2), GAINS, CFG
    )
    for j, i in enumerate(order):
        a, b = fields(alone[i], 0), fields(batch, j)
        for key in ("reached", "collided", "local_minima", "turning_steps"):
            assert a[key] == b[key], (SCENES[i].name, key)
        for key in ("time_to_goal", "path_length", "min_clearance"):
            np.testing.assert_allclose(
                a[key], b[key], rtol=1e-5, atol=1e-5, err_msg=f"{SCENES[i].name} {key}"
            )


def test_simulate_compiles_once_per_configuration():
    cfg = SimConfig.create(max_time=3.0)
    program = program_config(cfg)  # the horizon is traced: the program is keyed without it
    before = TRACE_COUNT[program]
    worlds = pack_worlds(SCENES, segment_capacity=16, circle_capacity=1)
    simulate(worlds, GAINS, cfg)
    # New worlds of the same shapes and new gain values: no new trace.
    other = pack_worlds(list(reversed(SCENES)), segment_capacity=16, circle_capacity=1)
    simulate(other, Gains.paper(), cfg)
    simulate(other, Gains.paper_cm(), cfg, keys=jnp.zeros((3, 2), jnp.uint32))
    # Another horizon: the same program, and each rollout stops at its own horizon.
    short, _ = simulate(worlds, GAINS, cfg.replace(max_time=0.5))
    assert TRACE_COUNT[program] - before == 1
    assert np.all(np.asarray(short.steps) == 10) and not np.any(np.asarray(short.reached))
    np.testing.assert_allclose(np.asarray(short.time_to_goal), 0.5, rtol=1e-6)


def test_the_stream_runs_every_horizon_with_one_program():
    """``init_states`` puts the horizon in the states and ``advance`` compiles without it: two horizons
    share one program, and each batch times out at its own horizon (chunks of 5 steps)."""
    from turnpoint_jax.rollout import advance, init_states

    cfg = SimConfig.create(max_time=0.5, chunk_steps=5)
    program = program_config(cfg)
    before = TRACE_COUNT[program]
    worlds = pack_worlds(SCENES, segment_capacity=16, circle_capacity=1)
    keys = jnp.zeros((len(SCENES), 2), jnp.uint32)
    for max_time, steps in ((0.5, 10), (0.75, 15)):
        c = cfg.replace(max_time=max_time)
        states = init_states(worlds, keys, cfg=c)
        for _ in range(4):
            states = advance(states, worlds, GAINS, cfg=c)
        assert np.all(np.asarray(states.metrics.steps) == steps)  # frozen once out of time
        assert np.all(np.asarray(states.done)) and not np.any(np.asarray(states.reached))
    assert TRACE_COUNT[program] - before == 1


def test_gains_vmapped_match_one_gains_set_at_a_time():
    cfg = CFG  # one gains set at a time: the program of the paper worlds above (their batch shape)
    worlds = pack_worlds([SCENES[1]] * 4, segment_capacity=24, circle_capacity=2)
    sets = [Gains.paper(), Gains.paper_dm(), Gains.paper_cm(), GAINS]
    stacked = jax.tree.map(lambda *g: jnp.stack(g), *sets)
    batched, _ = simulate(worlds, stacked, cfg, gains_batched=True)
    for i, g in enumerate(sets):
        single, _ = simulate(worlds, g, cfg)
        np.testing.assert_allclose(batched.final_pose[i], single.final_pose[i], atol=1e-5)
        assert bool(batched.reached[i]) == bool(single.reached[i])


def test_recorded_rollout_agrees_with_early_exit_rollout():
    worlds = pack_worlds(SCENES, segment_capacity=16, circle_capacity=1)
    fast, _ = simulate(worlds, GAINS, CFG)
    rec_cfg = SimConfig.create(max_time=45.0, record=True)
    slow, records = simulate(worlds, GAINS, rec_cfg)
    np.testing.assert_allclose(fast.final_pose, slow.final_pose, atol=1e-5)
    np.testing.assert_array_equal(fast.reached, slow.reached)
    steps = rec_cfg.num_steps
    assert records.pose.shape == (3, steps, 3)
    # Records agree with the summary: path length is the sum of |v| dt over the steps before the end.
    live = ~np.asarray(records.done)
    path = np.sum(np.abs(np.asarray(records.v)) * live, axis=1) * rec_cfg.robot.dt
    np.testing.assert_allclose(path, slow.path_length, rtol=1e-4)
    # Recorded poses move at most Vmax dt per step.
    moves = np.linalg.norm(np.diff(np.asarray(records.pose)[:, :, :2], axis=1), axis=-1)
    assert np.all(moves <= float(GAINS.Vmax) * rec_cfg.robot.dt + 1e-5)


def test_range_noise_is_reproducible_per_key():
    cfg = SimConfig.create(max_time=10.0, range_noise_std=0.015)
    worlds = pack_worlds(SCENES[1:2], segment_capacity=16, circle_capacity=1)
    keys = jax.random.split(jax.random.PRNGKey(3), 1)
    a, _ = simulate(worlds, GAINS, cfg, keys=keys)
    b, _ = simulate(worlds, GAINS, cfg, keys=keys)
    np.testing.assert_array_equal(a.final_pose, b.final_pose)
    assert math.isfinite(float(a.path_length[0]))
