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
SHORT = tp.SimConfig.create(max_time=1.0)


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
        ({"range_noise_std": -0.01}, "range_noise_std: expected a finite number >= 0, got -0.01"),
        ({"side_guard": -0.1}, "side_guard: expected a finite number >= 0 or None (off), got -0.1"),
        ({"corridor_margin": None}, "corridor_margin: expected a finite number >= 0, got None"),
        ({"record": 1}, "record: expected True or False, got 1"),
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
        "negative-noise",
        "negative-margin",
        "corridor-off",
        "int-record",
    ],  # fmt: skip
)
def test_simconfig_refuses_values_no_rollout_can_run(changes, message):
    with pytest.raises(ValueError) as info:
        tp.SimConfig.create(**changes)
    assert str(info.value).startswith(message), info.value


def test_simconfig_takes_numpy_integers_and_whole_seconds():
    cfg = tp.SimConfig.create(num_beams=np.int64(31), max_time=20)
    assert cfg.scanner.num_beams == 31 and cfg.num_steps == 400


def test_simconfig_routes_each_field_to_its_part():
    cfg = tp.SimConfig.create(radius=0.3, max_time=20.0, num_beams=91, side_guard=None)
    assert cfg.robot == tp.Robot(radius=0.3)
    assert cfg.rollout == tp.Rollout(max_time=20.0)
    assert cfg.scanner == tp.Scanner(num_beams=91)
    assert cfg.margins == tp.Margins(side_guard=None)
    assert cfg.search == tp.Search() and cfg.planner == "tps"
    # A whole part and single fields of the same part combine; the original is left as it was.
    both = cfg.replace(robot=tp.Robot(w_max=2.0), dt=0.1, planner="dwa")
    assert both.robot == tp.Robot(w_max=2.0, dt=0.1) and both.planner == "dwa" and both.num_steps == 200
    assert cfg.robot.radius == 0.3 and cfg.num_steps == 400
    # Equal configurations are one static argument (jit's cache key); a changed field is another.
    assert hash(tp.SimConfig.create(radius=0.3)) == hash(tp.SimConfig(robot=tp.Robot(radius=0.3)))
    assert tp.SimConfig.create(radius=0.3) != tp.SimConfig()


def test_simconfig_flat_names_every_field_once():
    # The field names as they were before the configuration had parts (journal fingerprints use them).
    names = [
        "num_beams",
        "fov",
        "max_range",
        "range_noise_std",
        "segment_window",
        "radius",
        "w_max",
        "a_max",
        "alpha_max",
        "v_min",
        "dt",
        "max_time",
        "break_distance",
        "split_threshold",
        "split_iterations",
        "max_corners",
        "max_segment_tries",
        "path_test_iterations",
        "passage_margin",
        "corridor_margin",
        "side_guard",
        "clearance_brake",
        "body_clearance",
        "minimum_patience",
        "turn_hold",
        "record",
        "chunk_steps",
        "planner",
    ]
    # The robot's noise, added since (off by default, and then left out of a journal's fingerprint).
    noise = ["command_noise_v", "command_noise_w", "pose_noise_xy", "pose_noise_heading"]
    flat = tp.SimConfig().flat()
    assert sorted(flat) == sorted(names + noise) and all(flat[k] == 0.0 for k in noise)
    assert flat["radius"] == 0.25 and flat["max_time"] == 90.0 and flat["planner"] == "tps"


def test_margins_paper_turns_every_margin_off():
    off = tp.Margins.paper()
    assert off.corridor_margin == 0.0
    assert all(v is None for k, v in off.as_dict().items() if k != "corridor_margin")
    assert tp.SimConfig.paper_settings(max_time=5.0).margins == off
    assert tp.SimConfig().with_settings("paper") == tp.SimConfig(margins=off)
    assert tp.Margins.named("default") == tp.Margins()


@pytest.mark.parametrize(
    ("call", "error", "message"),
    [
        (lambda: tp.SimConfig.create(radiu=0.3), TypeError, "SimConfig has no field 'radiu'"),
        (lambda: tp.SimConfig(robot=tp.Scanner()), TypeError, "robot: expected a Robot, got Scanner("),
        (lambda: tp.Margins.named("fast"), ValueError, "unknown settings 'fast' (known: paper, default)"),
    ],
    ids=["unknown-field", "wrong-part", "unknown-settings"],
)
def test_simconfig_names_what_it_cannot_take(call, error, message):
    with pytest.raises(error) as info:
        call()
    assert str(info.value).startswith(message), info.value


def test_simulate_names_the_argument_it_cannot_use(world):
    gains = load_gains("default")
    # Four copies at the shipped paper worlds' capacities: the programs of tests/test_rollout.py serve.
    batch = tp.pack_worlds([world] * 4, segment_capacity=24, circle_capacity=2)
    with pytest.raises(TypeError, match="planner 'tps' takes Gains, got dict"):
        tp.simulate(batch, gains_to_dict(gains), SHORT)
    with pytest.raises(TypeError, match="planner 'vfh' takes VFHParams, got Gains"):
        tp.simulate(batch, gains, tp.SimConfig.create(max_time=1.0, planner="vfh"))
    with pytest.raises(ValueError, match=r"a batch of worlds \(pack_worlds\); its start has shape \(3,\)"):
        tp.simulate(tp.to_world(world), gains, SHORT)
    with pytest.raises(ValueError, match="leading axis of the batch's 4 worlds"):
        tp.simulate(batch, gains, SHORT, gains_batched=True)
    # Batched gains with the right axis run, and give the shared gains' result.
    one, _ = tp.simulate(batch, gains, SHORT)
    per_world, _ = tp.simulate(
        batch, jax.tree.map(lambda g: jnp.broadcast_to(g, (4,)), gains), SHORT, gains_batched=True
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
    assert float(new.t) == pytest.approx(SHORT.robot.dt) and int(new.steps) == 1
    np.testing.assert_allclose(np.asarray(state.pose), world.start)
