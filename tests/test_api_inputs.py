"""The Python API refuses misuse with errors that name the problem, and takes what a researcher passes.

Each check runs at most a one-second rollout of one world.
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import turnpoint_jax as tp
from turnpoint_jax.gains_io import gains_from_dict, gains_to_dict, load_gains

PAPER_1A = Path(__file__).resolve().parents[1] / "worlds" / "paper" / "paper_1a.json"
SHORT = tp.SimConfig(max_time=1.0)


@pytest.fixture(scope="module")
def world():
    return tp.load_world(PAPER_1A)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"dt": 0.0}, "dt: expected a finite number > 0, got 0.0"),
        ({"max_time": -1.0}, "max_time: expected a finite number > 0, got -1.0"),
        ({"max_time": float("nan")}, "max_time: expected a finite number > 0"),
        ({"radius": -0.1}, "radius: expected a finite number > 0, got -0.1"),
        ({"max_range": True}, "max_range: expected a finite number > 0, got True"),
        ({"num_beams": 0}, "num_beams: expected a whole number >= 1, got 0"),
        ({"chunk_steps": 0}, "chunk_steps: expected a whole number >= 1, got 0"),
        ({"max_segment_tries": 12.0}, "max_segment_tries: expected 1 to 31, got 12.0"),
        ({"split_iterations": -1}, "split_iterations: expected a whole number >= 0, got -1"),
        ({"max_time": 0.01}, "max_time: 0.01 s at dt 0.05 s is 0 steps"),
        ({"max_time": 1e9}, "max_time: 1000000000.0 s at dt 0.05 s is 20000000000 steps"),
    ],
    ids=[
        "dt-zero",
        "horizon-negative",
        "horizon-nan",
        "radius-negative",
        "bool-range",
        "no-beams",
        "no-chunk",
        "float-tries",
        "negative-rounds",
        "no-step",
        "int32-steps",
    ],  # fmt: skip
)
def test_simconfig_refuses_values_no_rollout_can_run(changes, message):
    with pytest.raises(ValueError) as info:
        tp.SimConfig(**changes)
    assert str(info.value).startswith(message), info.value


def test_simconfig_takes_numpy_integers_and_whole_seconds():
    cfg = tp.SimConfig(num_beams=np.int64(31), max_time=20)
    assert cfg.num_beams == 31 and cfg.num_steps == 400


def test_simulate_names_the_argument_it_cannot_use(world):
    gains = load_gains("default")
    batch = tp.pack_worlds([world])
    with pytest.raises(TypeError, match="planner 'tps' takes Gains, got dict"):
        tp.simulate(batch, gains_to_dict(gains), SHORT)
    with pytest.raises(TypeError, match="planner 'vfh' takes VFHParams, got Gains"):
        tp.simulate(batch, gains, tp.SimConfig(max_time=1.0, planner="vfh"))
    with pytest.raises(ValueError, match=r"a batch of worlds \(pack_worlds\); its start has shape \(3,\)"):
        tp.simulate(tp.to_world(world), gains, SHORT)
    with pytest.raises(ValueError, match="leading axis of the batch's 1 worlds"):
        tp.simulate(batch, gains, SHORT, gains_batched=True)
    # Batched gains with the right axis run, and give the shared gains' result.
    one, _ = tp.simulate(batch, gains, SHORT)
    per_world, _ = tp.simulate(
        batch, jax.tree.map(lambda g: jnp.asarray(g)[None], gains), SHORT, gains_batched=True
    )
    np.testing.assert_array_equal(one.final_pose, per_world.final_pose)


def test_evaluate_and_pack_worlds_name_what_they_take(world):
    gains = load_gains("default")
    with pytest.raises(TypeError, match="evaluate takes Suite items .* got WorldSpec"):
        tp.evaluate([world], gains, SHORT, shortest=False)
    with pytest.raises(ValueError, match="suite 'none' has no worlds"):
        tp.evaluate([tp.Suite("none", ())], gains, SHORT, shortest=False)
    with pytest.raises(TypeError, match="pack_worlds takes WorldSpec items .* got dict"):
        tp.pack_worlds([world.to_dict()])
    by_numpy = tp.pack_worlds([world], segment_capacity=np.int64(40))
    by_int = tp.pack_worlds([world], segment_capacity=40)
    assert by_numpy.segments.shape == by_int.segments.shape == (1, 40, 2, 2)


def test_gains_read_back_from_their_own_arrays():
    gains = load_gains("default")
    again = gains_from_dict(gains._asdict())  # 0-d JAX arrays, as Gains holds them
    for name, a, b in zip(gains._fields, gains, again, strict=True):
        assert float(a) == float(b), name


def test_one_step_from_the_public_namespace(world):
    """``tp.init_state`` and ``tp.step`` drive one period: the robot starts at rest and time moves by dt."""
    gains = load_gains("default")
    state = tp.init_state(tp.to_world(world), jax.random.PRNGKey(0))
    assert isinstance(state, tp.SimState) and float(state.v) == 0.0
    new, _ = jax.jit(lambda s: tp.step(s, tp.to_world(world), gains, SHORT))(state)
    assert float(new.t) == pytest.approx(SHORT.dt) and int(new.steps) == 1
    np.testing.assert_allclose(np.asarray(state.pose), world.start)
