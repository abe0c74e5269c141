"""Tuning improves worlds it never saw (issue 24, part 3): every method of ``turnpoint tune``, a few steps
each from a poor start on a small fixed problem, lowers the mean time to goal on held-out test worlds.

The problem, where improvement is known to exist:

- **Robot**: gimor at 0.5 m/s (the paper's 0.33 m/s, so a rollout needs fewer steps) with a 61-beam
  scanner (3 degree steps instead of 1: a cheaper scan), as a robot file given to ``--robot``.
- **Start**: the ``default`` preset made sluggish: k1 = 0.15 1/s (along-track gain; the preset's 1.09)
  and Ka = Kd = 0.87 1/m (slow-start and arrival zones about 1/0.87 = 1.15 m deep; the preset's 0.14 and
  0.10 m). Each of the three sits at a raw value of -1.5 to -2.0 (``optimise.params``), where one raw unit
  still moves the gain by a good fraction of itself, so a few steps of any method can undo it.
- **Worlds**: ``random`` rooms of 6 m x 6 m (the generator's smallest), horizon 16 s. Training
  ``random:16:seed=11``, validation ``random:8:seed=21`` (best on validation is kept), held-out test
  ``random:32:seed=31``: the tuner never sees a test world.

On the test worlds (failures counted as the horizon) the start takes 13.40 s (success 0.781) and the
``default`` preset 10.29 s (0.969): about 3 s to win. Seed 0, 8-world minibatches, six steps of the
gradient tuner and four of the black-box ones (``METHODS``), measured 2026-12-24:

| method | held-out time [s] | improvement [s] | success |
|---|---|---|---|
| start | 13.40 | - | 0.781 |
| grad (pathwise, --lr 0.5) | 11.80 | 1.60 | 0.812 |
| grad --estimator zeroth (--lr 0.5) | 10.22 | 3.18 | 0.938 |
| cmaes (population 8) | 11.31 | 2.09 | 0.938 |
| random (population 7, plus the incumbent) | 10.54 | 2.86 | 0.875 |

Over tuner seeds 0-4 and two test sets (``random:32`` with seeds 31 and 41), 40 runs in all, every
improvement lay between 1.42 s (grad, seed 2) and 3.44 s, and no run's success fell below the start's.
The pathwise gradient is the most seed-dependent (1.42-3.30 s; zeroth order 2.90-3.38 s, CMA-ES
2.06-2.88 s, random search 2.63-3.44 s). The bar, ``MIN_IMPROVEMENT`` = 0.8 s (6% of the start), is half
of the smallest improvement measured at the test's seed (grad's 1.60 s) and below every one of the 40.
Time with failures counted as the horizon already charges a run that arrives less often, so success is
reported, not asserted.

Cost: each method's programs compile once (the validation's rollout of 8 worlds also evaluates the test
worlds, 8 at a time); random search's population of 7 plus its incumbent is CMA-ES's population of 8, so
the two share one program.
"""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

from optimise.batches import place
from optimise.data import load_set, load_sets, take
from optimise.objective import Hard, hard_objective
from optimise.tune import read_history
from turnpoint_jax import cli
from turnpoint_jax.gains_io import gains_to_dict, load_gains
from turnpoint_jax.robots import load_robot
from turnpoint_jax.types import Gains

ROOM = "room_width=6,room_height=6"
TRAIN = f"random:16:seed=11,{ROOM}"
VAL = f"random:8:seed=21,{ROOM}"
TEST = f"random:32:seed=31,{ROOM}"
HORIZON = 16.0  # [s] of tuning and of the held-out evaluation
CHUNK = 8  # test worlds per rollout batch: the validation's batch size, so its program serves both
SEED = 0
START = {"k1": 0.15, "Ka": 0.87, "Kd": 0.87}  # the sluggish fields; the rest is the default preset's
ROBOT = {
    "name": "gimor-fast",
    "description": "gimor at 0.5 m/s with a 61-beam scanner (the tuning test's robot)",
    "radius_m": 0.25,
    "v_max_mps": 0.5,
    "w_max_radps": 1.5,
    "a_max_mps2": 0.5,
    "alpha_max_radps2": 3.0,
    "dt_s": 0.05,
    "scanner": {"beams": 61, "fov_deg": 180.0, "max_range_m": 8.0, "range_noise_m": 0.0},
}
COMMON = ["--batch", "8", "--val-every", "2", "--max-time", str(HORIZON), "--no-progress"]
#: The runs, by name: arguments and steps. The gradient tuner's rate warms up over 5 steps from 0 (its first
#: step does not move), so it gets 6; the black-box tuners get 4 (random search's best validation came by
#: step 4 on each of seeds 0-4; CMA-ES still gains a little after it, which the bar does not need).
METHODS = {
    "grad": (["--method", "grad", "--lr", "0.5"], 6),
    "zeroth": (["--method", "grad", "--estimator", "zeroth", "--lr", "0.5"], 6),
    "cmaes": (["--method", "cmaes", "--population", "8"], 4),
    "random": (["--method", "random", "--population", "7"], 4),
}
MIN_IMPROVEMENT = 0.8  # [s] held-out mean time to goal the tuned gains must win (module docstring)
MIN_ROOM = 1.5  # [s] what the default preset wins over the start (half of the 3.11 s measured)


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    """The robot and start files, and the held-out test worlds with the tuning runs' own setting."""
    root = tmp_path_factory.mktemp("tuning")
    robot_file = root / "robot.json"
    robot_file.write_text(json.dumps(ROBOT))
    start_file = root / "start.json"
    start = setting_gains(load_gains("default"), **START)
    start_file.write_text(json.dumps(gains_to_dict(start)))
    robot = load_robot(str(robot_file))
    test, cfg, _ = load_set([TEST], data_dir=None, max_time=HORIZON, gains=start, robot=robot)
    train, val, tune_cfg, _ = load_sets(
        [TRAIN], [VAL], data_dir=None, max_time=HORIZON, gains=start, robot=robot
    )
    assert cfg == tune_cfg  # the held-out worlds run in the setting the tuner tuned for
    seen = {s.name for s in train.specs} | {s.name for s in val.specs}
    assert not seen & {s.name for s in test.specs} and test.size % CHUNK == 0
    chunks = [place(take(test.worlds, np.arange(i, i + CHUNK))) for i in range(0, test.size, CHUNK)]
    return {"root": root, "robot": robot_file, "start": start_file, "cfg": cfg, "chunks": chunks}


def setting_gains(gains: Gains, **changes: float) -> Gains:
    """``gains`` at the robot's top speed (which ``--robot`` gives every run), with ``changes``."""
    changes = {"Vmax": ROBOT["v_max_mps"], **changes}
    return gains._replace(**{k: jnp.asarray(v, jnp.float32) for k, v in changes.items()})


def held_out(problem, gains_file: Path) -> Hard:
    """Mean time to goal (failures = the horizon), success and collisions over the test worlds (the
    mean of equal chunks' means is the mean over all)."""
    gains = load_gains(str(gains_file))
    assert float(gains.Vmax) == ROBOT["v_max_mps"]  # the tuner writes the setting's top speed
    parts = [hard_objective(w, gains, problem["cfg"], weight=weight) for w, weight in problem["chunks"]]
    return Hard(*(float(np.mean([getattr(p, f) for p in parts])) for f in Hard._fields))


def tune(problem, method: str, out: Path, steps: int | None = None, seed: int = SEED) -> Path:
    """``turnpoint tune`` of ``method`` (a key of METHODS; its steps unless ``steps``) into ``out``;
    returns the method's folder."""
    args, default_steps = METHODS[method]
    argv = ["tune", "--train", TRAIN, "--val", VAL, "--out", str(out), "--steps", str(steps or default_steps)]
    argv += ["--gains", str(problem["start"]), "--robot", str(problem["robot"]), "--seed", str(seed)]
    argv += [*COMMON, *args]
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = cli.main(argv)
    assert code == 0, stderr.getvalue()[-3000:]
    return out / argv[argv.index("--method") + 1]


@pytest.fixture(scope="module")
def start_score(problem):
    return held_out(problem, problem["start"])


@pytest.fixture(scope="module")
def tuned(problem):
    """Each method's run folder, tuned for its steps (run on first use)."""
    runs: dict[str, Path] = {}

    def get(method: str) -> Path:
        if method not in runs:
            runs[method] = tune(problem, method, problem["root"] / f"full_{method}")
        return runs[method]

    return get


def test_the_start_is_poor_and_the_default_preset_shows_how_much_can_be_won(problem, start_score, tmp_path):
    default = tmp_path / "default.json"
    default.write_text(json.dumps(gains_to_dict(setting_gains(load_gains("default")))))
    best = held_out(problem, default)
    assert start_score.time - best.time >= MIN_ROOM, (start_score, best)
    assert start_score.success < best.success


@pytest.mark.parametrize("method", list(METHODS))
def test_tuning_lowers_the_time_to_goal_on_worlds_it_never_saw(problem, start_score, tuned, method):
    folder = tuned(method)
    history = read_history(folder / "history.csv")
    assert list(history["step"]) == list(range(METHODS[method][1] + 1))
    score = held_out(problem, folder / "gains.json")
    assert start_score.time - score.time >= MIN_IMPROVEMENT, (method, start_score, score)


@pytest.mark.parametrize("method", list(METHODS))
def test_the_same_seed_repeats_the_same_steps(problem, tuned, method):
    """A second run with the same seed, stopped after 2 steps, repeats the first 2 steps of the full run
    exactly: the same minibatches, samples and updates (each step's randomness is a function of the seed
    and the step's index alone), so the same training losses and validations."""
    full = read_history(tuned(method) / "history.csv")
    short = read_history(tune(problem, method, problem["root"] / f"short_{method}", 2) / "history.csv")
    for column in ("step", "rollouts", "train_loss", "val_time_s", "val_success", "val_collisions"):
        np.testing.assert_array_equal(short[column], full[column][:3], err_msg=f"{method}: {column}")
    assert np.isfinite(short["val_time_s"][2])  # step 2 is validated: the updates themselves are compared
