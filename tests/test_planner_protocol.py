"""The planner protocol: a planner written in this file, registered, runs through ``simulate``,
``evaluate``, ``compare`` and the environment with nothing else changed."""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import turnpoint_jax as tp
from turnpoint_jax import planner
from turnpoint_jax.compare import compare
from turnpoint_jax.evaluate import Suite, evaluate
from turnpoint_jax.world import pack_worlds, to_world, world_from_dict


class HeadingParams(NamedTuple):
    Vmax: jax.Array  # [m/s]
    k_turn: jax.Array  # [1/s] turn rate per radian of bearing


class HeadingState(NamedTuple):
    steps: jax.Array  # () int32 steps acted (a planner's own memory)


def _init(params, cfg, dtype=jnp.float32):
    return HeadingState(steps=jnp.zeros((), jnp.int32))


def _act(state, obs, params, cfg):
    """Turn toward the goal; drive at Vmax while it lies within 90 degrees of the heading."""
    bearing = jnp.arctan2(obs.goal[1], obs.goal[0])
    v = params.Vmax * jnp.maximum(jnp.cos(bearing), 0.0)
    w = params.k_turn * bearing
    return HeadingState(state.steps + 1), (v, w), planner.straight_plan(obs, v)


def _load(spec):
    if spec not in (None, "default"):
        raise ValueError(f"no preset {spec!r}")
    return HeadingParams(jnp.float32(0.4), jnp.float32(2.0))


HEADING = planner.Planner(
    name="heading",
    title="heading controller (test)",
    short_title="HEAD",
    style=("#000000", "-"),
    params_type=HeadingParams,
    init=_init,
    act=_act,
    load_params=_load,
    params_from_dict=lambda d, source="<dict>": HeadingParams(**{k: jnp.float32(v) for k, v in d.items()}),
)


@pytest.fixture(autouse=True)
def registered():
    planner.register(HEADING)
    yield
    planner.unregister("heading")


def _spec(name="room", start=(1.0, 2.0, 0.0), goal=(5.0, 2.0)):
    return world_from_dict({"name": name, "bounds": [0, 0, 8, 4], "start": list(start), "goal": list(goal)})


def test_the_registry_knows_it_and_refuses_what_it_must():
    assert planner.names()[:4] == ("tps", "vfh", "cvm", "dwa") and planner.names()[-1] == "heading"
    assert tp.SimConfig.create(planner="heading").planner == "heading"
    with pytest.raises(ValueError, match="already registered"):
        planner.register(HEADING)
    with pytest.raises(ValueError, match="unknown planner 'astar'.*heading"):
        planner.get("astar")
    with pytest.raises(ValueError, match="Vmax"):
        planner.Planner(**{**HEADING.__dict__, "name": "slow", "params_type": HeadingState})


def test_simulate_runs_it_with_the_shared_robot_limits():
    cfg = tp.SimConfig.create(planner="heading", max_time=20.0)
    results, _ = tp.simulate(
        pack_worlds([_spec(), _spec("turned", start=(1.0, 2.0, math.pi))]), _load(None), cfg
    )
    assert np.asarray(results.reached).all()
    # Facing the goal 4 m away: 0.8 s to reach 0.4 m/s at 0.5 m/s^2 (0.16 m), then 3.74 m at 0.4 m/s to
    # within the goal's 0.1 m: 0.8 + 9.35 = 10.15 s. Turned away, it must first turn round: later.
    assert float(results.time_to_goal[0]) == pytest.approx(10.15, abs=0.06)
    assert float(results.time_to_goal[1]) > float(results.time_to_goal[0]) + 1.0
    assert int(results.turning_points.sum()) == 0  # it reports no turning points
    # Its parameters' type is checked as every planner's is.
    with pytest.raises(TypeError, match="heading"):
        tp.simulate(pack_worlds([_spec()]), tp.Gains.paper_dm(), cfg)


def test_its_state_is_carried_from_step_to_step():
    cfg = tp.SimConfig.create(planner="heading", max_time=2.0)
    world = to_world(_spec(), segment_capacity=8, circle_capacity=1)
    state = tp.init_state(world, jax.random.PRNGKey(0), cfg, _load(None))
    for _ in range(3):
        state, _ = tp.step(state, world, _load(None), cfg)
    assert int(state.planner.steps) == 3


def test_evaluate_and_compare_run_it_beside_the_method():
    cfg = tp.SimConfig.create(max_time=20.0)
    suite = Suite("rooms", (_spec(), _spec("far", goal=(7.0, 3.0))))
    report, _ = evaluate([suite], _load(None), cfg.replace(planner="heading"), shortest=False)
    assert report["summary"]["success_rate"] == 1.0 and "params" in report
    params = {"tps": tp.Gains.paper_dm(), "heading": _load(None)}
    table, _ = compare([suite], ("tps", "heading"), params, cfg, shortest=False)
    assert set(table["worlds"]) == {"tps", "heading"}
    assert all(w["reached"] for w in table["worlds"]["heading"])


def test_the_environment_takes_it_as_a_policy():
    env = tp.Env(tp.SimConfig.create(max_time=20.0), v_max=0.4)
    world = to_world(_spec(), segment_capacity=8, circle_capacity=1)
    policy = env.policy("heading")
    obs, state = env.reset(jax.random.PRNGKey(0), world)
    pstate = policy.init()
    act, step = jax.jit(policy.act), jax.jit(env.step)
    for _ in range(env.num_steps):
        pstate, action = act(pstate, obs)
        obs, state, _, done, info = step(jax.random.PRNGKey(0), state, action, world)
        if bool(done):
            break
    assert bool(info["reached"]) and float(info["time"]) == pytest.approx(10.15, abs=0.06)
