"""Gain tuning (optimise/): parameterisation, surrogate gradient, tuning runs, resume, CLI errors.

Tuning runs use two hand-made empty rooms and a 5 s horizon. The runs of ``turnpoint tune`` go through
``cli.main`` in this process, so the gradient program is compiled once for all of them, except the run
that is killed with SIGKILL: a real ``python -m turnpoint_jax.cli`` process, which compiles at the same
time as the first run here. The gradient checks compile their own programs.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import shutil
import signal
import types
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from optimise.batches import aggregate
from optimise.methods import Hyper
from optimise.objective import SurrogateConfig, surrogate_terms
from optimise.params import BOUNDS, BoundsError, from_gains, make_space, rd_bounds, to_gains
from optimise.tune import HISTORY_COLUMNS, RunError, history_csv, plot_curves, read_history
from turnpoint_jax import cli
from turnpoint_jax.control import lyapunov_derivative
from turnpoint_jax.gains_io import load_gains_file
from turnpoint_jax.turning_point import drc_tangent as core_drc_tangent
from turnpoint_jax.types import Gains, SimConfig
from turnpoint_jax.world import pack_worlds, world_from_dict

from child import kill_when_paused
from scenes import room

REPO = Path(__file__).resolve().parents[1]
MAX_TIME = "5"  # [s] horizon of the test runs
STEPS = 6  # steps of the uninterrupted run
VAL_EVERY = "2"


# Empty-ish rooms: the robot drives straight to the goal (no turning point), reaching it within 5 s.
TRAIN_WORLDS = [
    room("near", [1.0, 2.0, 0.5], [2.3, 2.2]),
    room("offset", [1.0, 1.0, -0.4], [2.0, 1.8], circles=[(4.5, 3.0, 0.3)]),
]
VAL_WORLDS = [room("val", [1.2, 2.5, 0.3], [2.5, 2.0])]


def _write_worlds(folder: Path, worlds: list[dict]) -> str:
    folder.mkdir(parents=True, exist_ok=True)
    for w in worlds:
        (folder / f"{w['name']}.json").write_text(json.dumps(w), encoding="utf-8")
    return str(folder)


# ---------------------------------------------------------------------------------------------
# Parameterisation.


@pytest.mark.parametrize("tune_rd", [False, True], ids=["base", "with_rd"])
def test_gains_stay_inside_bounds_for_any_raw_value(tune_rd):
    space = make_space(tune_rd=tune_rd, radius=0.25)
    rng = np.random.default_rng(0)
    extremes = np.array([-1e30, -1e6, -50.0, -1.0, 0.0, 1.0, 50.0, 1e6, 1e30], np.float32)
    rows = [np.full(space.size, x, np.float32) for x in extremes]
    rows += [rng.normal(0.0, 30.0, space.size).astype(np.float32) for _ in range(50)]
    for raw in rows:
        g = to_gains(jnp.asarray(raw), Gains.paper_dm(), space)
        for f, lo, hi in zip(space.fields, space.lo, space.hi, strict=True):
            v = float(getattr(g, f))
            assert math.isfinite(v) and lo <= v <= hi, (f, raw[0], v)
        assert all(float(getattr(g, k)) > 0.0 for k in ("k1", "k2", "k3", "k4"))
        assert float(g.Vmax) == pytest.approx(0.33)  # never tuned
    # Raw -> +-inf saturates exactly at the bounds.
    low = to_gains(jnp.full(space.size, -1e30, jnp.float32), Gains.paper_dm(), space)
    assert float(low.k2) == pytest.approx(BOUNDS["k2"][0], rel=1e-6)
    if tune_rd:
        assert float(low.RD) == pytest.approx(rd_bounds(0.25)[0], rel=1e-6)


def test_start_gains_round_trip_and_out_of_bounds_start_is_refused():
    space = make_space()
    start = Gains.paper_dm()
    with jax.enable_x64(True):
        back = to_gains(jnp.asarray(from_gains(start, space), jnp.float64), start, space)
    for f in space.fields:
        assert float(getattr(back, f)) == pytest.approx(float(getattr(start, f)), rel=1e-9)
    with pytest.raises(BoundsError, match="k2"):
        from_gains(start._replace(k2=jnp.float32(2e4)), space)


def test_drc_tangent_matches_the_tangent_geometry_and_has_finite_gradients():
    rng = np.random.default_rng(1)
    for _ in range(200):
        pose = np.asarray([*rng.uniform(-2, 2, 2), rng.uniform(-np.pi, np.pi)])
        centre = pose[:2] + rng.normal(0, 0.6, 2)
        side = int(rng.choice([-1, 1]))
        radius = float(rng.uniform(0.2, 0.8))
        via, inside = core_drc_tangent(
            jnp.asarray(pose, jnp.float32),
            jnp.asarray(centre, jnp.float32),
            jnp.int32(side),
            jnp.float32(radius),
        )
        via = np.asarray(via, np.float64)
        d = np.linalg.norm(centre - pose[:2])
        assert bool(inside) == (d <= radius)
        if d > radius * 1.01:  # outside: a tangent point, at sqrt(d^2 - R^2) from the robot, on the circle
            assert np.linalg.norm(via[:2] - pose[:2]) == pytest.approx(
                np.sqrt(d * d - radius * radius), abs=1e-4
            )
            assert np.linalg.norm(via[:2] - centre) == pytest.approx(radius, abs=1e-4)
            to_centre = centre - via[:2]
            heading = np.array([np.cos(via[2]), np.sin(via[2])])
            assert abs(heading @ to_centre) < 1e-3  # the heading is tangent to the circle
            assert np.sign(heading[0] * to_centre[1] - heading[1] * to_centre[0]) == side  # centre on `side`
    # Gradients are finite inside, on and outside the circle (the square root and arcsin at its edge).
    for centre in ([0.2, 0.1], [0.4, 0.0], [1.5, 0.3]):
        c = jnp.asarray(centre, jnp.float32)

        def via_sum(p, c=c):
            return jnp.sum(core_drc_tangent(p, c, jnp.int32(1), jnp.float32(0.4))[0])

        grad = jax.grad(via_sum)(jnp.zeros(3, jnp.float32))
        assert np.all(np.isfinite(np.asarray(grad)))


def test_aggregate_clips_outlier_worlds_and_drops_non_finite_ones():
    grads = np.array([[1.0, 0.0], [0.0, 2.0], [300.0, 400.0], [np.nan, 1.0]])
    mean, dropped = aggregate(grads, world_clip=3.0)
    assert dropped == 1
    # Median norm of the finite rows (1, 2, 500) is 2: the outlier is cut to norm 6 -> (3.6, 4.8).
    np.testing.assert_allclose(mean, (np.array([1.0, 0.0]) + np.array([0.0, 2.0]) + np.array([3.6, 4.8])) / 3)


def test_history_csv_round_trip():
    rows = [[0, 0, math.nan, 5.0, 0.5, 0.25, 1.5], [1, 8, 12.25, math.nan, math.nan, math.nan, 3.0]]
    text = history_csv(rows)
    assert text.splitlines()[0].split(",") == list(HISTORY_COLUMNS)
    assert text.splitlines()[2] == "1,8,12.25,,,,3.0"


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("step,rollouts\n1,2,3\n", "line 1: the header lacks the column 'val_time_s'"),
        (history_csv([[0, 0, 1.0, 5.0, 0.5, 0.0, 1.0]]) + "1,2,3\n", "line 3: 3 cells, the header has 7"),
        (
            history_csv([[0, 0, 1.0, 5.0, 0.5, 0.0, 1.0]]).replace(",5,", ",fast,"),
            "line 2: val_time_s: not a number: 'fast'",
        ),
        ("", "line 1: the header lacks the column 'rollouts'"),
    ],
    ids=["short-header", "short-row", "word", "empty"],
)
def test_a_malformed_history_is_one_error_and_the_curve_leaves_it_out(tmp_path, capsys, text, problem):
    good, bad = tmp_path / "grad" / "history.csv", tmp_path / "zz" / "history.csv"
    for path, content in ((good, history_csv([[0, 0, 1.0, 5.0, 0.5, 0.0, 1.0]])), (bad, text)):
        path.parent.mkdir()
        path.write_text(content)
    with pytest.raises(RunError) as info:
        read_history(bad)
    assert str(info.value) == f"{bad}: {problem}"
    assert plot_curves(tmp_path) == tmp_path / "learning_curve.png"  # drawn from the sound run
    assert (tmp_path / "learning_curve.png").read_bytes().startswith(b"\x89PNG")
    assert capsys.readouterr().err == f"warning: the learning curve leaves out {bad}: {problem}\n"


# ---------------------------------------------------------------------------------------------
# The surrogate's gradient against central finite differences (float64 and float32, a smooth regime).


# A 2 s horizon; a small scanner and search budget keep the compilations of the gradients short (the
# robot drives straight here: no turning point is searched for).
SMOOTH_CFG = SimConfig.create(
    max_time=2.0, num_beams=31, max_corners=8, split_iterations=1, max_segment_tries=1, path_test_iterations=1
)


def _smooth_regime_check(dtype, h: float, rtol: float, atol: float) -> None:
    """Autodiff against central differences of the surrogate where no discrete switch happens.

    Two rooms where the robot drives straight (no turning point), steering off an initial heading error,
    never arriving or colliding within 2 s; a wide sigmoid and margin make every term contribute.
    """
    worlds_json = [
        room("a", [1.0, 2.0, 0.5], [3.0, 2.4], circles=[(2.0, 1.2, 0.2)]),
        room("b", [1.0, 1.5, -0.3], [3.5, 1.2], circles=[(2.5, 0.5, 0.25)]),
    ]
    specs = [world_from_dict(w) for w in worlds_json]
    cfg = SMOOTH_CFG
    scfg = SurrogateConfig(temperature=0.5, offset=0.0, margin=1.2, softness=0.3, chunk=10)
    space = make_space(tune_rd=True)
    worlds = jax.tree.map(
        lambda x: jnp.asarray(x, dtype) if x.dtype == jnp.float32 else x, pack_worlds(specs)
    )
    base = jax.tree.map(lambda x: jnp.asarray(x, dtype), Gains.paper_dm())
    raw0 = jnp.asarray(from_gains(base, space), dtype)

    def f(raw):
        terms = surrogate_terms(worlds, to_gains(raw, base, space), cfg, scfg)
        return jnp.mean(terms.total), terms

    vg = jax.jit(jax.value_and_grad(f, has_aux=True))
    (_, terms), grad = vg(raw0)
    assert not bool(np.any(np.asarray(terms.remaining) == 0.0))  # nobody arrived
    assert float(jnp.min(terms.barrier)) > 0.0  # the barrier acts
    fd = np.zeros(space.size)
    for i in range(space.size):
        e = jnp.zeros(space.size, dtype).at[i].set(h)
        fd[i] = (float(vg(raw0 + e)[0][0]) - float(vg(raw0 - e)[0][0])) / (2 * h)
    grad = np.asarray(grad, np.float64)
    scale = np.max(np.abs(fd))
    assert scale > 1e-3
    assert np.count_nonzero(np.abs(fd) > 1e-2 * scale) >= 4  # several gains matter here
    np.testing.assert_allclose(grad, fd, rtol=rtol, atol=atol * scale)


def test_surrogate_gradient_matches_central_differences_in_float64():
    with jax.enable_x64(True):
        _smooth_regime_check(jnp.float64, h=1e-6, rtol=1e-4, atol=1e-6)


#: float32: the largest error |g - fd| / |fd| a gradient may have against the differences: a quarter of
#: the 20% error that must fail, six times the error measured of the true gradient (0.008).
FLOAT32_TOL = 0.05


def test_surrogate_gradient_matches_differences_in_float32():
    """float32, the tuner's dtype: autodiff against central differences along every coordinate, compared
    as one vector, |g - fd| <= FLOAT32_TOL |fd|; a gradient 20% off, scaled by 0.8 or with a fifth of
    its norm added orthogonally, is refused.

    The rooms of the float64 check with the start headings -0.3 and 0.0 rad instead of 0.5 and -0.3
    (still no turning point, arrival or collision): at the float64 check's headings the gradient is
    0.0044 s per raw unit, of which float32 differences of the 8 s surrogate (one rounding step is 1e-6
    s) resolve only 10-20% (error 0.12 as one vector); here it is 0.04. h = 3e-3 stays off the speed
    limits' kinks: when this test was written the error was 0.006-0.013 for every h from 1e-3 to 1e-2.
    """
    worlds_json = [
        room("a", [1.0, 2.0, -0.3], [3.0, 2.4], circles=[(2.0, 1.2, 0.2)]),
        room("b", [1.0, 1.5, 0.0], [3.5, 1.2], circles=[(2.5, 0.5, 0.25)]),
    ]
    worlds = pack_worlds([world_from_dict(w) for w in worlds_json])
    cfg = SMOOTH_CFG
    scfg = SurrogateConfig(temperature=0.5, offset=0.0, margin=1.2, softness=0.3, chunk=10)
    space = make_space(tune_rd=True)
    base = Gains.paper_dm()
    raw0 = jnp.asarray(from_gains(base, space), jnp.float32)

    def f(r):
        terms = surrogate_terms(worlds, to_gains(r, base, space), cfg, scfg)
        return jnp.mean(terms.total), terms

    vg = jax.jit(jax.value_and_grad(f, has_aux=True))
    (_, terms), grad = vg(raw0)
    assert not bool(np.any(np.asarray(terms.remaining) == 0.0))  # nobody arrived
    grad = np.asarray(grad, np.float64)
    h = 3e-3
    fd = np.zeros(space.size)
    for i in range(space.size):
        e = jnp.zeros(space.size, jnp.float32).at[i].set(h)
        fd[i] = (float(vg(raw0 + e)[0][0]) - float(vg(raw0 - e)[0][0])) / (2 * h)
    assert np.linalg.norm(fd) > 0.03

    def error(g):
        return np.linalg.norm(g - fd) / np.linalg.norm(fd)

    # The check refuses a gradient 20% off, in size or in direction.
    rng = np.random.default_rng(5)
    q = rng.normal(size=space.size)
    q -= (q @ grad) / (grad @ grad) * grad
    q *= 0.2 * np.linalg.norm(grad) / np.linalg.norm(q)
    print(f"error: {error(grad):.3f}, 0.8 g: {error(0.8 * grad):.3f}, g + q: {error(grad + q):.3f}")  # -rP
    assert error(grad) <= FLOAT32_TOL, error(grad)
    assert error(0.8 * grad) > FLOAT32_TOL
    assert error(grad + q) > FLOAT32_TOL


# ---------------------------------------------------------------------------------------------
# Lyapunov conditions of tuned gains.


def assert_lyapunov(gains: Gains) -> None:
    """k1..k4 > 0 and dV/dt <= 0 over random error states, in plain numpy (the paper's Eqs. 4-7)."""
    k1, k2, k3, k4 = (float(getattr(gains, k)) for k in ("k1", "k2", "k3", "k4"))
    assert min(k1, k2, k3, k4) > 0.0
    rng = np.random.default_rng(3)
    n = 2000
    e1, e2, e3 = rng.uniform(-3, 3, n), rng.uniform(-3, 3, n), rng.uniform(-np.pi, np.pi, n)
    v_nv, w_nv = rng.uniform(0.0, 0.5, n), rng.uniform(-1.5, 1.5, n)
    # Closed loop: the control law (Eq. 4) in the error dynamics, then dV/dt = grad V . de/dt with
    # V = (e1^2 + e2^2) / 2 + (1 - cos e3) / k2.
    v = k1 * e1 + v_nv * np.cos(e3)
    w = w_nv + k2 * v_nv * e2 + v_nv * (k3 * np.exp(np.abs(e3)) + k4) * np.sin(e3)
    de1 = w * e2 - v + v_nv * np.cos(e3)
    de2 = -w * e1 + v_nv * np.sin(e3)
    de3 = w_nv - w
    vdot = e1 * de1 + e2 * de2 + np.sin(e3) / k2 * de3
    assert np.all(vdot <= 1e-9)
    # The core's Eq. 7 (float32) agrees.
    core = np.asarray(lyapunov_derivative(np.stack([e1, e2, e3], -1), v_nv, gains), np.float64)
    np.testing.assert_allclose(core, vdot, rtol=1e-4, atol=1e-4)


# ---------------------------------------------------------------------------------------------
# ``turnpoint tune`` runs. The uninterrupted run and the resumed ones run in this process (the gradient
# program compiles once for all of them); the run that is killed with SIGKILL is a real process, run
# first so that the uninterrupted run finds its programs in the session's compilation cache.


@pytest.fixture(scope="module")
def tune_env(tmp_path_factory):
    root = tmp_path_factory.mktemp("tune")
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    train = _write_worlds(root / "train", TRAIN_WORLDS)
    val = _write_worlds(root / "val", VAL_WORLDS)
    return {"root": root, "env": env, "train": train, "val": val}


def _tune_argv(env: dict, out: Path, steps: int, *extra: str) -> list[str]:
    return [
        "tune", "--train", env["train"], "--val", env["val"],
        "--steps", str(steps), "--out", str(out), "--batch", "2", "--max-time", MAX_TIME,
        "--val-every", VAL_EVERY, "--lr", "0.1", "--seed", "3", "--no-progress", *extra,
    ]  # fmt: skip


def _tune(env: dict, out: Path, steps: int, *extra: str) -> str:
    """``turnpoint tune`` in this process; its standard output."""
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = cli.main(_tune_argv(env, out, steps, *extra))
    assert code == 0, stderr.getvalue()[-3000:]
    return stdout.getvalue()


def _without_wall(path: Path) -> list[list[str]]:
    rows = [line.split(",") for line in path.read_text().splitlines()]
    col = rows[0].index("wall_time_s")
    return [r[:col] + r[col + 1 :] for r in rows]


KILL_AT = 2  # the checkpointed step at which the subprocess run is killed (of STEPS)

# ``turnpoint tune ARGS`` that, once it has checkpointed step KILL_AT, prints one line and waits on its
# standard input (the test kills it there).
_PAUSED_TUNE = f"""
import sys
from optimise import tune
from turnpoint_jax import cli

save = tune._save_checkpoint

def save_then_pause(path, method_state, progress):
    save(path, method_state, progress)
    if progress.step == {KILL_AT}:
        print(f"paused: step {{progress.step}}", flush=True)
        sys.stdin.readline()

tune._save_checkpoint = save_then_pause
sys.exit(cli.main(sys.argv[1:]))
"""


@pytest.fixture(scope="module")
def runs(tune_env):
    """A ``turnpoint tune`` process killed with SIGKILL at a checkpoint part way (it says when it is there
    and waits), then the uninterrupted run in this process."""
    killed_out = tune_env["root"] / "killed"
    said, returncode, child = kill_when_paused(
        _PAUSED_TUNE, _tune_argv(tune_env, killed_out, STEPS), env=tune_env["env"]
    )
    out = tune_env["root"] / "full"
    stdout = _tune(tune_env, out, STEPS)
    return {"full": (out, stdout), "killed": (killed_out, returncode, said, child)}


@pytest.fixture(scope="module")
def full_run(runs):
    return runs["full"]


def test_run_writes_outputs_and_the_objective_decreases(full_run):
    out, stdout = full_run
    folder = out / "grad"
    for name in ("gains.json", "history.csv", "run.json", "checkpoint.npz"):
        assert (folder / name).is_file(), name
    assert (out / "learning_curve.png").stat().st_size > 1000
    h = read_history(folder / "history.csv")
    assert list(h["step"]) == list(range(STEPS + 1))
    assert list(h["rollouts"]) == [2 * i for i in range(STEPS + 1)]  # full batch of 2 worlds per step
    loss = h["train_loss"][1:]
    assert np.all(np.isfinite(loss))
    assert loss[-1] < loss[0]  # the surrogate on the (full) training batch went down
    validated = np.isfinite(h["val_time_s"])
    assert list(np.flatnonzero(validated)) == [0, 2, 4, 6]
    assert "best (step" in stdout


def test_tuned_gains_keep_the_lyapunov_conditions(full_run):
    out, _ = full_run
    gains = load_gains_file(out / "grad" / "gains.json")
    space = make_space()
    for f, lo, hi in zip(space.fields, space.lo, space.hi, strict=True):
        assert lo <= float(getattr(gains, f)) <= hi
    assert_lyapunov(gains)


def test_resume_equals_an_uninterrupted_run(tune_env, full_run):
    full, _ = full_run
    out = tune_env["root"] / "resumed"
    _tune(tune_env, out, 3)  # stops between two validations
    _tune(tune_env, out, STEPS, "--resume")
    a, b = full / "grad", out / "grad"
    assert (a / "gains.json").read_text() == (b / "gains.json").read_text()
    assert _without_wall(a / "history.csv") == _without_wall(b / "history.csv")


def test_kill_9_then_resume_ends_where_an_uninterrupted_run_does(tune_env, runs):
    full, _ = runs["full"]
    out, returncode, said, child = runs["killed"]
    assert said == f"paused: step {KILL_AT}\n", child[-3000:]
    assert returncode == -signal.SIGKILL, child[-3000:]
    assert not (out / "grad" / "gains.json").exists()  # outputs come only at the end
    _tune(tune_env, out, STEPS, "--resume")
    assert (full / "grad" / "gains.json").read_text() == (out / "grad" / "gains.json").read_text()
    assert _without_wall(full / "grad" / "history.csv") == _without_wall(out / "grad" / "history.csv")


def test_a_time_budget_stops_the_first_step_past_it_and_resume_extends_it(tune_env, full_run, monkeypatch):
    """--time-budget on a clock that moves 1 s at every reading (the run's timing is all it sees): no
    step starts once the run's wall time has reached the budget, and a resume with a larger budget goes
    on from there."""
    import optimise.tune as tune_mod

    readings = iter(range(10**6))
    clock = types.SimpleNamespace(perf_counter=lambda: float(next(readings)))
    monkeypatch.setattr(tune_mod, "time", clock)  # the tuner's clock only
    out = tune_env["root"] / "budget"

    def run(budget: str, *extra: str) -> dict:
        argv = [a for a in _tune_argv(tune_env, out, 1) if a not in ("--steps", "1")]
        stdout, stderr = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            assert cli.main([*argv, "--time-budget", budget, *extra]) == 0, stderr.getvalue()[-3000:]
        assert "best (step" in stdout.getvalue()
        return read_history(out / "grad" / "history.csv")

    h = run("5")
    wall = h["wall_time_s"]
    assert wall[-1] >= 5.0 and np.all(wall[:-1] < 5.0) and len(wall) >= 2  # the step-0 row, then steps
    assert (out / "grad" / "gains.json").is_file()
    h = run("12", "--resume")
    wall2 = h["wall_time_s"]
    assert list(wall2[: len(wall)]) == list(wall)  # the first run's rows are kept
    assert wall2[-1] >= 12.0 and np.all(wall2[:-1] < 12.0) and len(wall2) > len(wall)


# ---------------------------------------------------------------------------------------------
# Bad arguments: one line, exit 2.


def _error(capsys, argv) -> str:
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("turnpoint: error: "), err
    return err


def test_bad_arguments_give_one_line_errors(tmp_path, capsys, tune_env, full_run):
    train, val = tune_env["train"], tune_env["val"]
    base = ["tune", "--train", train, "--val", val, "--out", str(tmp_path / "o")]
    assert "--steps" in _error(capsys, base)
    assert "positive integer" in _error(capsys, [*base, "--steps", "0"])
    assert "positive integer" in _error(capsys, [*base, "--steps", "3", "--batch", "-1"])
    assert "invalid choice" in _error(capsys, [*base, "--steps", "3", "--method", "sgd"])
    assert "exclude" in _error(capsys, [*base, "--steps", "3", "--resume", "--force"])
    assert "random:abc" in _error(
        capsys, ["tune", "--train", "random:abc", "--val", val, "--steps", "1", "--out", str(tmp_path / "o")]
    )
    # A start outside the tuning bounds.
    bad = tmp_path / "bad_gains.json"
    bad.write_text(json.dumps({**Gains.paper_dm().to_dict(), "k2": 5.0e4}))
    assert "k2" in _error(capsys, [*base, "--steps", "3", "--gains", str(bad)])
    # Worlds of two robot settings (a Jackal-profile world beside default-robot worlds).
    jackal = tmp_path / "jackal"
    _write_worlds(jackal, [{**VAL_WORLDS[0], "name": "jackal_room", "meta": {"robot_profile": "jackal"}}])
    err = _error(
        capsys, ["tune", "--train", train, "--val", str(jackal), "--steps", "1", "--out", str(tmp_path / "o")]
    )
    assert "different robot settings" in err
    # Existing outputs: refused without --resume / --force; --resume with other settings refused.
    full, _ = full_run
    args = ["tune", "--train", train, "--val", val, "--out", str(full), "--max-time", MAX_TIME]
    assert "--resume" in _error(capsys, [*args, "--steps", str(STEPS), "--batch", "2"])
    assert "batch" in _error(
        capsys,
        [
            *args,
            "--steps",
            str(STEPS),
            "--batch",
            "1",
            "--resume",
            "--val-every",
            VAL_EVERY,
            "--lr",
            "0.1",
            "--seed",
            "3",
        ],
    )


def _break(folder: Path, name: str, damage) -> Path:
    """A copy of the method folder ``folder``/grad with ``damage(path)`` done to its file ``name``."""
    copy = folder.parent / f"{folder.name}_{name}_{damage.__name__}"
    shutil.copytree(folder, copy)
    damage(copy / "grad" / name)
    return copy


def _empty_list(path: Path) -> None:
    path.write_text("[]")


def _cut_in_half(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _no_counters(path: Path) -> None:
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files if k != "counters"}
    with open(path, "wb") as f:
        np.savez(f, **arrays)


@pytest.mark.parametrize(
    ("name", "damage", "problem"),
    [
        ("run.json", _empty_list, "run.json: (top level): expected an object of the run's settings"),
        ("checkpoint.npz", _cut_in_half, "checkpoint.npz: cannot read the checkpoint (BadZipFile"),
        ("checkpoint.npz", _no_counters, "checkpoint.npz: counters: missing or malformed in the checkpoint"),
    ],
    ids=["settings-not-an-object", "checkpoint-cut", "checkpoint-without-counters"],
)
def test_a_damaged_run_folder_is_a_one_line_error_on_resume(
    capsys, tune_env, full_run, name, damage, problem
):
    full, _ = full_run
    broken = _break(full, name, damage)
    before = {p.name: p.read_bytes() for p in (broken / "grad").iterdir()}
    err = _error(capsys, _tune_argv(tune_env, broken, STEPS + 1, "--resume"))
    assert problem in err, err
    assert {p.name: p.read_bytes() for p in (broken / "grad").iterdir()} == before  # nothing rewritten


def test_saved_decisions_give_the_gradient_of_recomputed_ones(monkeypatch):
    """The rematerialised step keeps the search's decisions (``STEP_POLICY``) instead of recomputing them
    in the backward pass: the gradient is the one with nothing kept, to float32 rounding, on rooms where
    the robot turns around boxes."""
    import optimise.objective as objective
    from turnpoint_jax.bench import box_worlds

    worlds = pack_worlds(box_worlds(4, 15, 3))
    cfg = SimConfig.create(max_time=12.0)
    scfg = SurrogateConfig(chunk=40)
    space = make_space()
    base = Gains.paper_dm()
    raw0 = jnp.asarray(from_gains(base, space), jnp.float32)
    hyper = Hyper()
    damping = jnp.asarray([hyper.decay, hyper.state_clip], jnp.float32)  # the backward pass as tuned

    def total(r):
        return jnp.mean(surrogate_terms(worlds, to_gains(r, base, space), cfg, scfg, damping=damping).total)

    def gradient():  # traced afresh, so that it reads the policy of the moment
        return jax.jit(jax.grad(total))(raw0)

    saved = np.asarray(gradient())
    monkeypatch.setattr(objective, "STEP_POLICY", None)
    recomputed = np.asarray(gradient())
    scale = np.max(np.abs(recomputed))
    assert scale > 1e-3 and np.all(np.isfinite(saved))
    np.testing.assert_allclose(saved, recomputed, rtol=0, atol=2e-3 * scale)


# ---------------------------------------------------------------------------------------------
# The world sets of a run and of a study.


def test_a_study_takes_every_world_and_a_run_holds_validation_worlds_out(tmp_path):
    """``load_set`` (``python -m optimise.bias``) keeps every world of its one suite; ``load_sets`` keeps a
    world named in both suites out of training. The study once asked for a validation split of its own
    first suite and refused a single suite ("every world is also a validation world")."""
    from optimise.data import SettingError, load_set, load_sets

    both = _write_worlds(tmp_path / "both", TRAIN_WORLDS + VAL_WORLDS)
    val = _write_worlds(tmp_path / "val", VAL_WORLDS)
    start = Gains.paper_dm()
    study, cfg, _ = load_set([both], data_dir=None, max_time=4.0, gains=start)
    assert sorted(s.name for s in study.specs) == ["near", "offset", "val"]
    assert study.worlds.start.shape[0] == 3 and cfg.rollout.max_time == 4.0
    train, held, _, _ = load_sets([both], [val], data_dir=None, max_time=None, gains=start)
    assert sorted(s.name for s in train.specs) == ["near", "offset"] and [s.name for s in held.specs] == [
        "val"
    ]
    with pytest.raises(SettingError, match="every world is also a validation world"):
        load_sets([val], [val], data_dir=None, max_time=None, gains=start)
