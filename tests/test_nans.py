"""No silent NaN: safe maths, degenerate poses, random rollouts and gradients, and eval's NaN reporting.

The rollouts run with ``jax_debug_nans`` on, so a NaN anywhere in a forward or backward pass raises at
the operation that made it. The degenerate starts run inside the random samples: one compiled forward
rollout and one compiled gradient serve every world.
"""

from __future__ import annotations

import importlib
import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from turnpoint_jax import cli
from turnpoint_jax.control import control_law, heading_gain, lyapunov, lyapunov_derivative
from turnpoint_jax.generators import worlds_from_spec
from turnpoint_jax.geometry import safe_arcsin, safe_atan2, safe_exp, safe_norm, safe_sqrt
from turnpoint_jax.results import non_finite_fields, world_row
from turnpoint_jax.turning_point import drc_tangent
from turnpoint_jax.types import Gains, Result, SimConfig
from turnpoint_jax.world import expand_world_args, pack_worlds, world_from_dict

ro = importlib.import_module("turnpoint_jax.rollout")  # the attribute turnpoint_jax.rollout is a function

CFG = SimConfig.create(num_beams=61)
GAINS = Gains.paper_dm()


def finite(tree) -> bool:
    return all(np.all(np.isfinite(np.asarray(x, np.float64))) for x in jax.tree.leaves(tree))


# ---------------------------------------------------------------------------------------------
# Safe maths: the plain value where it is finite, finite gradients where the plain one is not.


def test_safe_norm_and_atan2_at_the_origin():
    zero = jnp.zeros(2)
    assert float(safe_norm(zero)) == 0.0 and float(safe_atan2(0.0, 0.0)) == 0.0
    assert finite(jax.grad(safe_norm)(zero)) and finite(jax.grad(lambda v: safe_atan2(v[1], v[0]))(zero))
    v = jnp.array([3.0, -4.0])
    assert float(safe_norm(v)) == 5.0
    assert float(safe_atan2(v[1], v[0])) == pytest.approx(math.atan2(-4.0, 3.0))


@pytest.mark.parametrize("x", [-1.0, 0.0, 1e-30, 0.25, 4.0])
def test_safe_sqrt_matches_sqrt_of_the_positive_part(x):
    assert float(safe_sqrt(x)) == pytest.approx(math.sqrt(max(x, 0.0)), rel=1e-6)
    g = float(jax.grad(safe_sqrt)(jnp.float32(x)))
    assert math.isfinite(g)
    if x > 1e-3:
        assert g == pytest.approx(0.5 / math.sqrt(x), rel=1e-5)


@pytest.mark.parametrize("x", [-2.0, -1.0, -0.5, 0.0, 0.999, 1.0, 1.5])
def test_safe_arcsin_matches_arcsin_on_its_domain(x):
    assert float(safe_arcsin(x)) == pytest.approx(math.asin(max(-1.0, min(1.0, x))), abs=1e-6)
    assert math.isfinite(float(jax.grad(safe_arcsin)(jnp.float32(x))))


@pytest.mark.parametrize("x", [-1e30, -3.0, 0.0, 3.0, 9.99, 10.01, 1e3, 1e30])
def test_safe_exp_is_finite_and_exact_below_its_limit(x):
    value, slope = jax.value_and_grad(lambda t: safe_exp(t, 10.0))(jnp.float32(x))
    assert math.isfinite(float(value)) and math.isfinite(float(slope))
    if x <= 10.0:
        assert float(value) == pytest.approx(math.exp(x), rel=1e-6)
        assert float(slope) == pytest.approx(math.exp(x), rel=1e-6)
    else:
        assert float(value) == pytest.approx(math.exp(10.0), rel=1e-6) and float(slope) == 0.0


@pytest.mark.parametrize("e3", [0.0, math.pi, -math.pi, 3.0, -10.0, 50.0, 1e6])
def test_controller_is_finite_with_finite_gradients_for_any_heading_error(e3):
    e = jnp.array([0.3, -0.2, e3], jnp.float32)

    def everything(e, g):
        v, w = control_law(e, jnp.float32(0.33), jnp.float32(0.5), g)
        return v + w + lyapunov(e, g) + lyapunov_derivative(e, jnp.float32(0.33), g)

    value, grads = jax.value_and_grad(everything, argnums=(0, 1))(e, GAINS)
    assert math.isfinite(float(value)) and finite(grads)
    # Eq. 4 as printed, in numpy float64, where exp(|e3|) is in the clip's range.
    if abs(e3) <= 10.0:
        k = {f: float(getattr(GAINS, f)) for f in ("k1", "k2", "k3", "k4")}
        w_ref = 0.5 + k["k2"] * 0.33 * -0.2 + 0.33 * (k["k3"] * math.exp(abs(e3)) + k["k4"]) * math.sin(e3)
        _, w = control_law(e, jnp.float32(0.33), jnp.float32(0.5), GAINS)
        assert float(w) == pytest.approx(w_ref, rel=1e-5, abs=1e-5)
        assert float(heading_gain(jnp.float32(e3), GAINS)) == pytest.approx(
            k["k3"] * math.exp(abs(e3)) + k["k4"], rel=1e-6
        )


@pytest.mark.parametrize(
    ("centre", "why"),
    [
        ((0.4, 0.0), "robot exactly on the DRC"),
        ((0.4 * math.cos(0.7), 0.4 * math.sin(0.7)), "on the DRC, off the axes"),
        ((0.1, 0.05), "inside the DRC"),
        ((0.0, 0.0), "zero distance to the turning point"),
        ((0.400001, 0.0), "just outside the DRC"),
        ((3.0, -2.0), "far outside"),
    ],
)
def test_drc_tangent_has_finite_gradients(centre, why):
    pose = jnp.array([0.0, 0.0, 0.3])

    def f(pose, centre, rd):
        via, _ = drc_tangent(pose, centre, jnp.int32(1), rd)
        return jnp.sum(via * jnp.array([1.0, 2.0, 3.0]))

    with jax.debug_nans(True):
        value, grads = jax.value_and_grad(f, argnums=(0, 1, 2))(pose, jnp.array(centre), jnp.float32(0.4))
    assert math.isfinite(float(value)) and finite(grads), why


# ---------------------------------------------------------------------------------------------
# Degenerate starts: each world starts the robot at rest in a pose where a norm, an angle or a beam
# degenerates. They run in the random samples below, forward and backward.


def _world(d: dict):
    return world_from_dict({"name": f"degenerate_{len(d)}_{d['start']}", **d})


DEGENERATE = [
    # (what degenerates, world: its start pose, heading included, is the degenerate pose)
    ("heading along the walls: side beams parallel to them", _world({"bounds": [0, 0, 4, 3], "start": [1.0, 1.5, 0.0], "goal": [3.4, 1.5]})),
    ("the centre beam runs along a wall", _world({"bounds": [0, 0, 6, 3], "start": [1.0, 1.5, 0.0], "goal": [5.0, 2.5], "walls": [[[2.0, 1.5], [3.0, 1.5]]]})),
    ("a beam hits a polygon vertex exactly", _world({"bounds": [0, 0, 6, 4], "start": [1.0, 1.0, math.pi / 4], "goal": [5.0, 3.0], "obstacles": [[[2, 2], [3, 2], [3, 3], [2, 3]]]})),
    ("the goal straight behind the robot", _world({"bounds": [0, 0, 6, 3], "start": [4.0, 1.5, 0.0], "goal": [1.0, 1.5]})),
    ("every beam at max range", _world({"bounds": [0, 0, 40, 40], "start": [20, 20, 0.0], "goal": [25, 20]})),
    ("every beam hits at minimum range", _world({"bounds": [0, 0, 0.6, 0.6], "start": [0.3, 0.3, 0.0], "goal": [0.45, 0.3]})),
    ("a corner 0.3 m ahead, inside its DRC", _world({"bounds": [0, 0, 6, 4], "start": [1.0, 1.0, 0.0], "goal": [5.0, 3.0], "obstacles": [[[1.3, 0.6], [1.6, 0.6], [1.6, 1.4], [1.3, 1.4]]]})),
    ("the robot exactly on a corner's DRC (0.4 m)", _world({"bounds": [0, 0, 6, 4], "start": [1.0, 1.3, 0.0], "goal": [5.0, 1.0], "circles": [[2.0, 0.8, 0.3]], "obstacles": [[[1.4, 1.3], [1.8, 1.3], [1.8, 1.7], [1.4, 1.7]]]})),
    ("the goal within R_D of the start", _world({"bounds": [0, 0, 4, 3], "start": [1.0, 1.5, 0.0], "goal": [1.2, 1.5]})),
    ("at rest, facing a wall 0.3 m away", _world({"bounds": [0, 0, 4, 3], "start": [3.7, 1.5, 0.0], "goal": [1.0, 1.5]})),
]  # fmt: skip


# ---------------------------------------------------------------------------------------------
# Many random worlds and gains: forward rollouts and gradients.


def _random_gains(n: int, seed: int) -> Gains:
    """Gains spread 0.5x-2x around paper-dm, log-uniform, one set per world."""
    rng = np.random.default_rng(seed)
    base = np.array([float(v) for v in GAINS], np.float32)
    scale = np.exp(rng.uniform(np.log(0.5), np.log(2.0), (n, len(base)))).astype(np.float32)
    return Gains(*(jnp.asarray(base[k] * scale[:, k]) for k in range(len(base))))


@pytest.fixture(scope="module")
def sample():
    specs = (
        worlds_from_spec("random:24:seed=77", validate=False)
        + worlds_from_spec("utrap:8:seed=77", validate=False)
        + worlds_from_spec("gaps:8:seed=77", validate=False)
        + worlds_from_spec("rooms:4:seed=77", validate=False)
        + expand_world_args(["builtin:paper"])
        + [spec for _, spec in DEGENERATE]
    )
    return specs, pack_worlds(specs)


def test_forward_rollouts_over_random_worlds_and_gains_are_finite(sample):
    specs, worlds = sample
    gains = _random_gains(len(specs), seed=1)
    with jax.debug_nans(True):
        results, _ = ro.simulate(
            worlds, gains, SimConfig.create(num_beams=61, max_time=30.0), gains_batched=True
        )
    for i, spec in enumerate(specs):
        one = Result(*(np.asarray(a)[i] for a in results))
        assert non_finite_fields(one) == [], spec.name


def test_gradients_of_short_rollouts_over_random_worlds_and_gains_are_finite(sample):
    """d(final x + y + path length)/d(gains) through ``rollout.rollout`` over a 2 s horizon."""
    specs, _ = sample
    specs = specs[16:]  # 8 of the random worlds and every other one (fewer segments: a cheaper backward pass)
    worlds = pack_worlds(specs)
    gains = _random_gains(len(specs), seed=2)
    # A smaller scanner and search budget: the backward pass of a whole rollout is the costliest compile.
    cfg = SimConfig.create(
        num_beams=31,
        max_corners=16,
        split_iterations=3,
        max_segment_tries=3,
        path_test_iterations=3,
        max_time=2.0,
    )

    def loss(g, w):
        result, _ = ro.rollout(w, g, cfg, jax.random.PRNGKey(0))
        return result.final_pose[0] + result.final_pose[1] + result.path_length

    with jax.debug_nans(True):
        values, grads = jax.jit(jax.vmap(jax.value_and_grad(loss)))(gains, worlds)
    assert finite(values)
    bad = sorted({int(i) for g in grads for i in np.flatnonzero(~np.isfinite(np.asarray(g)))})
    assert bad == [], [specs[i].name for i in bad]
    assert np.any(np.abs(np.asarray(grads.Vmax)) > 0)  # the gradient does flow


# ---------------------------------------------------------------------------------------------
# A NaN that gets through anyway is reported, never passed off as a time-out.


def _nan_result() -> Result:
    return Result(
        reached=np.bool_(False),
        collided=np.bool_(False),
        timed_out=np.bool_(True),
        time_to_goal=np.float32(90.0),
        steps=np.int32(1800),
        path_length=np.float32(np.nan),
        mean_speed=np.float32(np.nan),
        min_clearance=np.float32(np.nan),
        final_pose=np.array([np.nan, np.nan, np.nan], np.float32),
        turning_steps=np.int32(0),
        local_minimum_steps=np.int32(0),
        local_minima=np.int32(0),
        escapes=np.int32(0),
        turning_points=np.int32(0),
        angular_accel=np.float32(np.nan),
    )


def test_a_non_finite_result_is_flagged_in_its_row():
    spec = _world({"bounds": [0, 0, 4, 3], "start": [1.0, 1.5], "goal": [3.0, 1.5]})
    row = world_row(spec, _nan_result(), vmax=0.33)
    assert row["non_finite"] == ["path_length", "mean_speed", "min_clearance", "final_pose", "angular_accel"]
    assert not row["timed_out"] and not row["reached"] and not row["collided"]
    assert row["path_length_m"] is None
    json.dumps(row, allow_nan=False)  # still strict JSON


def test_eval_reports_non_finite_results_on_stderr_in_the_report_and_in_its_status(
    tmp_path, monkeypatch, capsys
):
    evaluate_module = importlib.import_module("turnpoint_jax.evaluate")

    def nan_worlds(specs, gains, cfg, **kwargs):
        yield [(i, _nan_result()) for i in range(len(specs))]

    monkeypatch.setattr(evaluate_module, "run_worlds", nan_worlds)
    world = tmp_path / "w.json"
    world.write_text(json.dumps({"name": "w", "bounds": [0, 0, 4, 3], "start": [1, 1.5], "goal": [3, 1.5]}))
    out = tmp_path / "r.json"
    code = cli.main(["eval", str(world), "--json", str(out), "--no-shortest", "--no-progress"])
    err = capsys.readouterr().err
    assert code == cli.NON_FINITE_STATUS == 3
    assert (
        "turnpoint: warning: w: non-finite result "
        "(path_length, mean_speed, min_clearance, final_pose, angular_accel)" in err
    )
    report = json.loads(out.read_text())
    assert report["non_finite"] == ["w"] and report["worlds"][0]["non_finite"]
    assert report["summary"]["timeout_rate"] == 0.0
