"""The JAX scanner and step against the plain-numpy float64 reading in benchmarks/numpy_reference.py.

Random scenes: generated worlds of every kind (clutter with circles, U-traps, gaps, rooms, paper-like) and
the benchmark's box rooms, robots at random poses along and around the start-goal line, some with a
remembered local-minimum side. Discrete choices (mode, turning point, memory) must agree; where they do,
the continuous outputs agree to float32 rounding.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from turnpoint_jax.bench import box_worlds, numpy_reference
from turnpoint_jax.raycast import raycast
from turnpoint_jax.rollout import init_state, step
from turnpoint_jax.suites import resolve_suites
from turnpoint_jax.types import MODE_LOCAL_MINIMUM, MODE_STRAIGHT, MODE_TURNING, Gains, SimConfig
from turnpoint_jax.world import pack_worlds

npr = numpy_reference()  # benchmarks/numpy_reference.py

# The reference models the first three planner margins; the clutter settings (body_clearance,
# clearance_brake, minimum_patience, turn_hold, docs/margins.md) are left out of it and off here.
CFG = SimConfig.create(body_clearance=None, clearance_brake=None, minimum_patience=None, turn_hold=None)
# Every planner margin switched on, so that the reference's margin branches are exercised too.
MARGINS = CFG.replace(passage_margin=0.05, corridor_margin=0.05, side_guard=0.3)
GAINS = Gains.paper_dm()
_STEPS = {}  # one compiled batched step per configuration, shared by the tests


def jax_step(cfg: SimConfig):
    if cfg not in _STEPS:
        _STEPS[cfg] = jax.jit(jax.vmap(lambda s, w: step(s, w, GAINS, cfg)))
    return _STEPS[cfg]


@pytest.fixture(scope="module")
def scenes():
    args = ["random:24:seed=5", "utrap:12:seed=2", "gaps:12:seed=3", "rooms:8:seed=4", "paperlike:8:seed=6"]
    specs = [s for suite in resolve_suites(args) for s in suite.specs] + box_worlds(32, 15, seed=7)
    worlds = pack_worlds(specs)
    b = len(specs)
    rng = np.random.default_rng(2024)
    start, goal = np.asarray(worlds.start, np.float64), np.asarray(worlds.goal, np.float64)
    along = rng.uniform(0.0, 1.0, (b, 1))
    xy = start[:, :2] + along * (goal - start[:, :2]) + rng.normal(0.0, 0.4, (b, 2))
    pose = np.c_[xy, rng.uniform(-np.pi, np.pi, b)].astype(np.float32)
    memory = rng.choice(np.array([0, 0, 1, -1], np.int32), b)
    states = jax.vmap(init_state)(worlds, jnp.broadcast_to(jax.random.PRNGKey(0), (b, 2)))
    robot = states.robot._replace(
        pose=jnp.asarray(pose),
        v=jnp.asarray(rng.uniform(0.0, 0.3, b), jnp.float32),
        w=jnp.asarray(rng.uniform(-1.0, 1.0, b), jnp.float32),
    )
    # Mid-run states: the planner started at the world's start (the velocity field's distance travelled).
    planner = states.planner._replace(
        memory=jnp.asarray(memory), start=worlds.start[:, :2], started=jnp.ones(b, bool)
    )
    metrics = states.metrics._replace(remembered=jnp.asarray(memory))
    states = states._replace(robot=robot, planner=planner, metrics=metrics)
    return specs, worlds, states


def test_raycast_matches_numpy(scenes):
    _, worlds, states = scenes
    scan = jax.jit(jax.vmap(lambda p, w: raycast(p, w, CFG)))(states.pose, worlds)
    ref = npr.raycast(np.asarray(states.pose, np.float64), npr.world_arrays(worlds), CFG)
    hit = np.asarray(scan.hit)
    # A beam that grazes an end point or ends at max range may flip in float32: allow a handful.
    assert np.mean(hit == ref["hit"]) > 0.999
    both = hit & ref["hit"]
    err = np.abs(np.asarray(scan.ranges, np.float64) - ref["ranges"])[both]
    assert both.sum() > 0.5 * both.size  # the scenes are cluttered: most beams return
    assert np.quantile(err, 0.999) < 1e-4
    np.testing.assert_allclose(np.asarray(scan.angles), ref["angles"], atol=2e-6)
    np.testing.assert_allclose(np.asarray(scan.points)[both], ref["points"][both], atol=2e-4)


@pytest.mark.parametrize("cfg", [CFG, MARGINS], ids=["default", "margins"])
def test_step_matches_numpy(scenes, cfg):
    specs, worlds, states = scenes
    new, record = jax_step(cfg)(states, worlds)
    ref_new, ref_rec = npr.step(
        npr.state_arrays(states), npr.world_arrays(worlds), npr.gains_dict(GAINS), cfg
    )

    mode = np.asarray(record.mode)
    # Every mode is represented, so the comparison covers each branch of the search.
    assert {MODE_STRAIGHT, MODE_TURNING, MODE_LOCAL_MINIMUM} <= set(ref_rec["mode"].tolist())
    same_point = np.linalg.norm(np.asarray(record.turning_point) - ref_rec["turning_point"], axis=1) < 1e-3
    agree = (mode == ref_rec["mode"]) & same_point & (np.asarray(new.planner.memory) == ref_new["memory"])
    # float32 against float64: a near-tie between two candidates may go either way, rarely.
    assert agree.mean() >= 0.97, [specs[i].name for i in np.flatnonzero(~agree)]
    tol = dict(atol=2e-4, rtol=0)
    np.testing.assert_allclose(np.asarray(record.via)[agree, :2], ref_rec["via"][agree, :2], **tol)
    np.testing.assert_allclose(np.asarray(record.v_nv)[agree], ref_rec["v_nv"][agree], **tol)
    np.testing.assert_allclose(np.asarray(new.v)[agree], ref_new["v"][agree], **tol)
    np.testing.assert_allclose(np.asarray(new.w)[agree], ref_new["w"][agree], atol=1e-3)
    np.testing.assert_allclose(np.asarray(new.pose)[agree, :2], ref_new["pose"][agree, :2], atol=1e-5)
    heading = np.asarray(new.pose)[agree, 2] - ref_new["pose"][agree, 2]
    assert np.all(np.abs(np.angle(np.exp(1j * heading))) < 1e-4)
    for name in ("collided", "reached", "done", "local_minima", "escapes", "turning_points"):
        assert np.array_equal(np.asarray(getattr(new.metrics, name))[agree], ref_new[name][agree]), name
    np.testing.assert_allclose(
        np.asarray(new.metrics.min_clearance)[agree], ref_new["min_clearance"][agree], atol=1e-4
    )


def test_short_rollouts_agree(scenes):
    # 40 steps from the start: the discrete decisions of most rollouts stay identical all the way.
    _, worlds, _ = scenes
    b = worlds.start.shape[0]
    states = jax.vmap(init_state)(worlds, jnp.broadcast_to(jax.random.PRNGKey(0), (b, 2)))
    ref = npr.state_arrays(states)
    world = npr.world_arrays(worlds)
    gains = npr.gains_dict(GAINS)
    same = np.ones(b, bool)
    for _ in range(40):
        states, record = jax_step(CFG)(states, worlds)
        ref, ref_rec = npr.step(ref, world, gains, CFG)
        same &= np.asarray(record.mode) == ref_rec["mode"]
    assert same.mean() >= 0.9
    gap = np.linalg.norm(np.asarray(states.pose)[same, :2] - ref["pose"][same, :2], axis=1)
    assert np.quantile(gap, 0.9) < 1e-3
    assert np.array_equal(np.asarray(states.steps), ref["steps"])
