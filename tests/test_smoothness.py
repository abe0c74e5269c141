"""Smooth motion counts too: the mean angular acceleration of a rollout, in the results and reports, and
the tuner's objective weighing it."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import turnpoint_jax as tp
from optimise.objective import SurrogateConfig, surrogate_terms
from turnpoint_jax import cli
from turnpoint_jax.results import EVAL_HEADERS, eval_table
from turnpoint_jax.rollout import result
from turnpoint_jax.world import expand_world_args, pack_worlds, to_world, world_from_dict

KEY = jax.random.PRNGKey(0)


def test_the_mean_angular_acceleration_of_a_hand_driven_turn():
    # Asked for w = 1 then -1 rad/s twice each: limited to 0.15 rad/s of change per step (alpha_max dt),
    # w goes 0.15, 0.30, 0.15, 0.00. Summed |change| 0.6 rad/s over 0.2 s: 3.0 rad/s^2.
    env = tp.Env(tp.SimConfig.create(max_time=5.0))
    world = to_world(
        world_from_dict({"name": "r", "bounds": [0, 0, 8, 4], "start": [2, 2, 0], "goal": [7, 2]}),
        segment_capacity=8,
        circle_capacity=1,
    )
    _, state = env.reset(KEY, world)
    for w in (1.0, 1.0, -1.0, -1.0):
        _, state, *_ = env.step(KEY, state, jnp.array([0.0, w]), world)
    np.testing.assert_allclose(float(state.w), 0.0, atol=1e-6)
    assert float(state.metrics.turn_change) == pytest.approx(0.6, abs=1e-5)
    assert float(result(state).angular_accel) == pytest.approx(3.0, abs=1e-4)


@pytest.fixture(scope="module")
def paper_run():
    specs = expand_world_args(["builtin:paper"])[:2]
    cfg = tp.SimConfig.create(max_time=30.0, record=True)
    gains = tp.Gains.paper_dm()
    results, records = tp.simulate(pack_worlds(specs), gains, cfg)
    return specs, cfg, gains, results, records


def test_it_is_the_mean_of_the_recorded_changes_of_w(paper_run):
    _, cfg, _, results, records = paper_run
    for i in range(2):
        live = ~np.asarray(records.done[i])
        w = np.r_[0.0, np.asarray(records.w[i], np.float64)[live]]
        expected = np.abs(np.diff(w)).sum() / (live.sum() * cfg.robot.dt)
        assert float(results.angular_accel[i]) == pytest.approx(expected, rel=1e-4)
        assert expected > 0.1  # the robot turns on the paper's worlds


def test_eval_reports_and_tabulates_it(tmp_path, capsys):
    out = tmp_path / "e.json"
    code = cli.main(
        ["eval", "builtin:paper", "--max-time", "30", "--no-progress", "--no-shortest", "--json", str(out)]
    )
    assert code == 0
    printed = capsys.readouterr().out
    import json

    report = json.loads(out.read_text())
    values = [w["angular_accel_mean_radps2"] for w in report["worlds"]]
    assert all(v is not None and v > 0.0 for v in values)
    assert report["suites"]["builtin:paper"]["angular_accel_mean_radps2"]["median"] == pytest.approx(
        float(np.median(values)), abs=1e-4
    )
    assert "|dw/dt| [rad/s^2]" in EVAL_HEADERS and "|dw/dt| [rad/s^2]" in printed
    assert "|dw/dt| [rad/s^2]" in eval_table(report)


def test_the_objective_weighs_it_when_asked(paper_run):
    specs, cfg, gains, results, records = paper_run
    worlds = pack_worlds(specs)
    scfg = cfg.replace(record=False)
    plain = surrogate_terms(worlds, gains, scfg, SurrogateConfig())
    # Chunks of at most 7 steps (86 of 7, two steps past the 600-step horizon) instead of 12 of 50: the
    # other terms are those of the plain run.
    weighted = surrogate_terms(worlds, gains, scfg, SurrogateConfig(smoothness_weight=0.5, chunk=7))
    assert np.all(np.asarray(plain.smoothness) == 0.0)
    for name in ("arrival", "remaining", "barrier"):
        np.testing.assert_allclose(getattr(weighted, name), getattr(plain, name), rtol=1e-6, err_msg=name)
    # The term is w_s times the summed |change of w| of the same rollout (from its records), and only it
    # moves the total.
    t = np.asarray(results.angular_accel, np.float64) * np.asarray(results.steps) * cfg.robot.dt
    np.testing.assert_allclose(np.asarray(weighted.smoothness), 0.5 * t, rtol=1e-4)
    np.testing.assert_allclose(np.asarray(weighted.total - plain.total), 0.5 * t, rtol=1e-4)
    with pytest.raises(ValueError, match="smoothness_weight"):
        SurrogateConfig(smoothness_weight=-1.0)


def test_tune_refuses_a_negative_smoothness(tmp_path, capsys):
    code = cli.main(["tune", "--train", "builtin:rooms", "--val", "builtin:paper", "--steps", "1",
                     "--smoothness", "-0.1", "--out", str(tmp_path / "o")])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "--smoothness" in err and len(err.strip().splitlines()) == 1
