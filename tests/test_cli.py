"""The ``turnpoint`` command line, the eval/run reports and gains files.

Simulations are few and short (``--max-time 20`` on small rooms) and share their configurations: each new
``SimConfig`` or batch shape compiles again (seconds), so the run and eval outputs are made once per module.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import turnpoint_jax
from turnpoint_jax import cli
from turnpoint_jax.cli.common import DefaultGains, DefaultSettings, tuned_gains
from turnpoint_jax.gains_io import (
    DEFAULT_GAINS,
    PRESETS,
    GainsError,
    gains_from_dict,
    gains_to_dict,
    load_gains,
    save_gains,
)
from turnpoint_jax.results import eval_table, format_table, summary, write_json_atomic
from turnpoint_jax.types import Gains, SimConfig

from child import HANG_GUARD_S

# The module (``turnpoint_jax.rollout`` the attribute is the re-exported function).
rollout = importlib.import_module("turnpoint_jax.rollout")
REPO = Path(__file__).resolve().parents[1]
MAX_TIME = "20"  # [s] horizon of the test rollouts: the room needs about 10 s, the corridor 120 s
WORLD_KEYS = {
    "name",
    "reached",
    "collided",
    "timed_out",
    "time_to_goal_s",
    "path_length_m",
    "mean_speed_mps",
    "min_clearance_m",
    "local_minima",
    "local_minimum_escapes",
    "turning_points",
    "angular_accel_mean_radps2",
    "suite",
    "speed_ratio",
    "shortest_path_m",
    "path_ratio",
    "time_ratio",
}
SUMMARY_KEYS = {
    "n",
    "success_rate",
    "collision_rate",
    "timeout_rate",
    "mean_time_to_goal_s",
    "mean_speed_mps",
}


def room(name: str = "room", **changes) -> dict:
    """An empty 4 m x 3 m room, start and goal 2.8 m apart on a line."""
    d = {"name": name, "bounds": [0.0, 0.0, 4.0, 3.0], "start": [0.6, 1.5, 0.0], "goal": [3.4, 1.5]}
    d.update(changes)
    return d


def corridor() -> dict:
    """An empty 40 m corridor: the goal is 38 m away, out of reach in 20 s at 0.33 m/s."""
    return {
        "name": "corridor",
        "bounds": [0.0, 0.0, 40.0, 3.0],
        "start": [1.0, 1.5, 0.0],
        "goal": [39.0, 1.5],
    }


def write_json(path: Path, obj) -> Path:
    path.write_text(json.dumps(obj), encoding="utf-8")
    return path


def call(argv: list[str]) -> tuple[int, str, str]:
    """``cli.main(argv)`` in this process: (status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(argv)
    return code, out.getvalue(), err.getvalue()


def run_module(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run(
        [sys.executable, "-m", "turnpoint_jax.cli", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=REPO,
        timeout=HANG_GUARD_S,
    )


def assert_one_line_error(code: int, out: str, err: str, *needles: str) -> None:
    assert code == 2
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("turnpoint: error: ")
    assert "Traceback" not in err
    for needle in needles:
        assert needle in lines[0]


@pytest.fixture
def no_simulate(monkeypatch):
    """Fail the test if anything is simulated (inputs and outputs must be checked first)."""

    def fail(*args, **kwargs):
        pytest.fail("simulate was called before the inputs and outputs were checked")

    monkeypatch.setattr(rollout, "simulate", fail)


@pytest.fixture(scope="module")
def worlds(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("worlds")
    return {
        "room": write_json(d / "room.json", room()),
        "corridor": write_json(d / "corridor.json", corridor()),
    }


@pytest.fixture(scope="module")
def run_output(worlds, tmp_path_factory):
    """``turnpoint run room.json --max-time 20 --json --plot``, once."""
    out_dir = tmp_path_factory.mktemp("run")
    json_path, plot_path = out_dir / "run.json", out_dir / "run.png"
    argv = [
        "run",
        str(worlds["room"]),
        "--max-time",
        MAX_TIME,
        "--json",
        str(json_path),
        "--plot",
        str(plot_path),
    ]
    code, out, err = call(argv)
    return {"code": code, "out": out, "err": err, "json": json_path, "plot": plot_path, "dir": out_dir}


@pytest.fixture(scope="module")
def eval_output(worlds, tmp_path_factory):
    """``turnpoint eval room.json corridor.json --max-time 20 --json``, once."""
    out_dir = tmp_path_factory.mktemp("eval")
    json_path = out_dir / "eval.json"
    argv = [
        "eval",
        str(worlds["room"]),
        str(worlds["corridor"]),
        "--max-time",
        MAX_TIME,
        "--json",
        str(json_path),
    ]
    code, out, err = call(argv)
    return {"code": code, "out": out, "err": err, "json": json_path, "argv": argv}


# ---------------------------------------------------------------------------------------------
# run


def test_run_reaches_the_goal_of_an_empty_room_and_says_so(run_output):
    assert run_output["code"] == 0, run_output["err"]
    out = run_output["out"]
    assert "outcome         reached" in out
    assert "reached         yes" in out
    assert "collided        no" in out
    time_line = next(line for line in out.splitlines() if line.startswith("time to goal"))
    assert float(time_line.split()[3]) > 0.0
    for label in ("path length", "mean speed", "modes [steps]", "turning points"):
        assert label in out
    assert f"wrote {run_output['json']}" in out
    assert f"wrote {run_output['plot']}" in out


def test_run_json_holds_the_summary_and_the_trajectory(run_output):
    report = json.loads(run_output["json"].read_text())
    s = report["summary"]
    assert set(s) == WORLD_KEYS
    assert s["reached"] and not s["collided"] and not s["timed_out"]
    assert 2.8 - 0.1 - 1e-3 <= s["path_length_m"] < 3.5  # reached within the 0.1 m goal radius
    assert report["config"]["max_time_s"] == 20.0
    assert report["gains"] == gains_to_dict(load_gains(DEFAULT_GAINS))
    columns = ["t_s", "x_m", "y_m", "theta_rad", "v_mps", "w_radps", "mode", "via_x_m", "via_y_m"]
    columns += ["via_theta_rad", "v_nv_mps", "w_nv_radps", "v_law_mps", "w_law_radps", "v_cmd_mps"]
    columns += ["w_cmd_radps", "lyapunov", "lyapunov_dv_motion", "lyapunov_dv_replan", "lyapunov_rise"]
    assert report["trajectory_columns"] == columns
    rows = report["trajectory"]
    assert all(len(r) == len(columns) for r in rows)
    # Steps before the rollout ended: the last one ends at the time to goal.
    dt = report["config"]["dt_s"]
    assert len(rows) * dt == pytest.approx(s["time_to_goal_s"], abs=1e-3)
    assert [r[0] for r in rows[:3]] == pytest.approx([0.0, dt, 2 * dt])
    assert rows[0][1:4] == pytest.approx([0.6, 1.5, 0.0], abs=1e-5)
    assert math.hypot(report["final_pose"][0] - 3.4, report["final_pose"][1] - 1.5) <= 0.1 + 1e-6
    assert sum(report["mode_steps"].values()) == len(rows)
    assert isinstance(report["turning_points"], list)


def test_run_json_lyapunov_columns_and_counts(run_output):
    # V is Eq. 6 of the pose and the via pose (recomputed here); the law's command is Eq. 4 of them with
    # v_nv and w_nv; the changes of V add up from row to row; the printed counts are the rows' causes.
    report = json.loads(run_output["json"].read_text())
    col = {name: i for i, name in enumerate(report["trajectory_columns"])}
    rows = report["trajectory"]
    a = {
        name: np.array([np.nan if r[i] is None else r[i] for r in rows], float)
        for name, i in col.items()
        if name != "lyapunov_rise"
    }
    g = report["gains"]
    dx, dy = a["via_x_m"] - a["x_m"], a["via_y_m"] - a["y_m"]
    c, s = np.cos(a["theta_rad"]), np.sin(a["theta_rad"])
    e1, e2 = c * dx + s * dy, -s * dx + c * dy
    e3 = np.angle(np.exp(1j * (a["via_theta_rad"] - a["theta_rad"])))
    v_eq6 = 0.5 * (e1**2 + e2**2) + (1 - np.cos(e3)) / g["k2"]
    np.testing.assert_allclose(a["lyapunov"], v_eq6, rtol=1e-3, atol=1e-5)
    v_law = g["k1"] * e1 + a["v_nv_mps"] * np.cos(e3)
    heading = g["k3"] * np.exp(np.abs(e3)) + g["k4"]
    w_law = a["w_nv_radps"] + g["k2"] * a["v_nv_mps"] * e2 + a["v_nv_mps"] * heading * np.sin(e3)
    np.testing.assert_allclose(a["v_law_mps"], v_law, rtol=1e-3, atol=1e-4)
    np.testing.assert_allclose(a["w_law_radps"], w_law, rtol=1e-3, atol=1e-3)
    total = a["lyapunov_dv_motion"][:-1] + a["lyapunov_dv_replan"][:-1]
    np.testing.assert_allclose(total, np.diff(a["lyapunov"]), atol=1e-4)
    causes = [r[col["lyapunov_rise"]] for r in rows]
    counts = report["lyapunov"]
    assert counts["steps"] == sum(r[col["lyapunov_dv_motion"]] is not None for r in rows)
    assert counts["rises"] == {name: causes.count(name) for name in counts["rises"]}
    assert counts["not_rising"] == counts["steps"] - sum(counts["rises"].values())
    assert counts["rises"]["law"] == 0
    line = next(x for x in run_output["out"].splitlines() if x.startswith("Lyapunov V"))
    assert f"falls or holds on {counts['not_rising']} of {counts['steps']} steps" in line


def test_run_and_eval_agree_on_a_world(run_output, eval_output):
    run_summary = json.loads(run_output["json"].read_text())["summary"]
    eval_room = json.loads(eval_output["json"].read_text())["worlds"][0]
    assert eval_room == run_summary


def test_run_plot_is_a_png_and_no_temp_file_is_left(run_output):
    assert run_output["plot"].read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
    assert sorted(p.name for p in run_output["dir"].iterdir()) == ["run.json", "run.png"]


def test_run_through_python_dash_m(worlds, tmp_path):
    out = tmp_path / "sub.json"
    proc = run_module("run", str(worlds["room"]), "--max-time", MAX_TIME, "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "reached         yes" in proc.stdout
    assert json.loads(out.read_text())["summary"]["reached"] is True


def _robot_without_preset(**changes):
    from turnpoint_jax.robots import load_robot, robot_from_dict

    d = {**load_robot("gimor").to_dict(), "name": "my-robot", "v_max_mps": 1.0, **changes}
    d.pop("gains")
    return robot_from_dict(d)


def test_a_robot_without_a_tuned_preset_runs_the_default_gains_and_says_so(capsys):
    """A robot with no preset of its own: with no --gains it runs `default` (tuned for gimor) at its own
    Vmax, and stderr says so in one line (the gains are chosen before anything is simulated)."""
    args = argparse.Namespace(gains=DefaultGains(DEFAULT_GAINS))
    gains = tuned_gains(args, _robot_without_preset())
    assert gains_to_dict(gains) == gains_to_dict(load_gains(DEFAULT_GAINS))  # Vmax is set later (apply)
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "turnpoint: warning: robot my-robot has no tuned gains preset; running the 'default' gains "
        "(tuned for gimor) with its Vmax 1 m/s"
    ]


def test_gains_whose_drc_radius_lies_inside_the_robot_say_so(capsys):
    """R_D (0.4 m in the default gains) must exceed the robot's radius by 0.05 m, or the turning-point
    path keeps the disc's centre closer to a corner than the disc reaches: one line on stderr."""
    args = argparse.Namespace(gains=DEFAULT_GAINS)

    def rd_lines():
        return [line for line in capsys.readouterr().err.splitlines() if "R_D" in line]

    tuned_gains(args, _robot_without_preset(radius_m=0.35))
    assert rd_lines() == []  # 0.4 = 0.35 + 0.05
    tuned_gains(args, _robot_without_preset(radius_m=0.6))
    assert rd_lines() == [
        "turnpoint: warning: gains default: R_D 0.4 m is less than robot my-robot's radius 0.6 m + 0.05 m, "
        "so its turning-point path runs the robot onto corners; set RD in a gains file or tune it "
        "(turnpoint tune --tune-rd)"
    ]


def test_run_with_a_robot_drives_within_its_limits_and_says_what_it_reads(worlds, tmp_path):
    out = tmp_path / "burger.json"
    argv = [
        "run",
        str(worlds["corridor"]),
        "--robot",
        "turtlebot3-burger",
        "--max-time",
        "6",
        "--json",
        str(out),
    ]
    code, _, err = call(argv)
    assert code == 0, err
    assert "its scanner covers 360 degrees; the planners read its front 180 degrees (181 beams" in err
    # With no --gains the robot's own tuned preset runs, without a word about another robot.
    assert "no tuned gains preset" not in err and "were tuned for robot" not in err
    report = json.loads(out.read_text())
    assert report["gains"] == gains_to_dict(load_gains("turtlebot3-burger"))
    robot = report["config"]["robot"]
    assert robot["name"] == "turtlebot3-burger" and robot["radius_m"] == 0.15 and robot["w_max_radps"] == 2.84
    assert robot["scanner"] == {
        "beams": 181,
        "fov_deg": pytest.approx(180.0),
        "max_range_m": 3.5,
        "range_noise_m": 0.01,
    }
    assert report["gains"]["Vmax"] == pytest.approx(0.22)
    v = [row[4] for row in report["trajectory"]]
    w = [row[5] for row in report["trajectory"]]
    # Down an empty corridor the Burger speeds up to its own top speed and no further, at most a_max dt
    # (2.5 m/s^2 x 0.05 s) faster each step, turning no faster than 2.84 rad/s.
    assert 0.2 <= max(v) <= 0.22 + 1e-6
    assert all(abs(b - a) <= 2.5 * 0.05 + 1e-5 for a, b in zip(v, v[1:], strict=False))
    assert max(abs(x) for x in w) <= 2.84 + 1e-6


def test_gains_tuned_for_another_robot_say_so(worlds):
    code, out, err = call(["run", str(worlds["room"]), "--gains", "barn", "--max-time", MAX_TIME])
    assert code == 0, err
    assert "gains barn were tuned for robot jackal; running them on robot gimor" in err


def test_the_robots_and_horizon_a_header_names_are_the_worlds_own():
    """A world that names its robot (BARN's Jackal) runs on it, and its time limit replaces the horizon:
    the gains warning and the header's horizon say what runs (``evaluate.world_setting``)."""
    from turnpoint_jax.cli.common import horizon_text, running_robots
    from turnpoint_jax.robots import load_robot
    from turnpoint_jax.world import world_from_dict

    def spec(name, **meta):
        return world_from_dict(
            {"name": name, "bounds": [0, 0, 4, 3], "start": [0.6, 1.5, 0.0], "goal": [3.4, 1.5], "meta": meta}
        )

    barn = [spec(f"b{i}", robot_profile="jackal", time_limit_s=100.0) for i in range(2)]
    plain = spec("p")
    assert running_robots(barn, None) == ["jackal"]
    assert running_robots(barn, load_robot("turtlebot3-burger")) == ["jackal"]
    assert running_robots([*barn, plain], None) == ["gimor", "jackal"]
    assert running_robots([plain], load_robot("mp-500")) == ["mp-500"] and running_robots(None, None) == [
        "gimor"
    ]
    cfg = SimConfig.create(max_time=30.0)
    assert horizon_text(barn, cfg) == "horizon 100 s (the worlds' own)"
    assert horizon_text([*barn, plain], cfg) == "horizon 30 s (2 of the worlds their own: 100 s)"
    assert horizon_text([plain], cfg) == "horizon 30 s"
    # The barn gains on BARN's own robot: nothing to say; beside a world of the paper's robot: said.
    args = argparse.Namespace(gains="barn", settings=DefaultSettings("default"))
    for specs, said in ((barn, None), ([*barn, plain], "running them on robot gimor")):
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            tuned_gains(args, None, specs)
        assert ("were tuned for robot jackal" in err.getvalue()) == (said is not None)
        assert said is None or said in err.getvalue()


# ---------------------------------------------------------------------------------------------
# eval


def test_eval_json_schema(eval_output):
    assert eval_output["code"] == 0, eval_output["err"]
    report = json.loads(eval_output["json"].read_text())
    # Led by the layout's version and the package's (README, 'Reports').
    head = ["schema_version", "turnpoint_jax_version"]
    assert list(report)[:2] == head
    assert report["schema_version"] == 1 and report["turnpoint_jax_version"] == turnpoint_jax.__version__
    assert set(report) == {*head, "gains", "config", "summary", "suites", "worlds"}
    assert set(report["gains"]) == set(Gains._fields)
    assert set(report["summary"]) == SUMMARY_KEYS
    assert [w["name"] for w in report["worlds"]] == ["room", "corridor"]
    for w in report["worlds"]:
        assert set(w) == WORLD_KEYS
        assert isinstance(w["reached"], bool) and isinstance(w["local_minima"], int)


def test_eval_time_to_goal_is_null_for_a_world_not_reached_in_time(eval_output):
    report = json.loads(eval_output["json"].read_text())
    room_row, corridor_row = report["worlds"]
    assert room_row["reached"] and room_row["time_to_goal_s"] > 0.0
    assert corridor_row["timed_out"] and not corridor_row["reached"]
    assert corridor_row["time_to_goal_s"] is None
    assert corridor_row["path_length_m"] > 4.0  # it drove, it just did not arrive
    s = report["summary"]
    assert s["n"] == 2
    assert (s["success_rate"], s["collision_rate"], s["timeout_rate"]) == (0.5, 0.0, 0.5)
    assert s["mean_time_to_goal_s"] == pytest.approx(room_row["time_to_goal_s"])
    assert s["mean_speed_mps"] == pytest.approx(
        (room_row["mean_speed_mps"] + corridor_row["mean_speed_mps"]) / 2, abs=1e-4
    )


def test_eval_prints_one_row_per_world_and_totals(eval_output):
    out = eval_output["out"]
    lines = out.splitlines()
    assert any(line.startswith("room ") and "reached" in line for line in lines)
    assert any(line.startswith("corridor ") and "timed out" in line for line in lines)
    assert any(
        line.startswith("all (2 worlds)") and "1 reached, 0 collided, 1 timed out" in line for line in lines
    )


def test_existing_output_is_kept_without_force_and_replaced_with_it(eval_output, tmp_path, monkeypatch):
    target = tmp_path / "kept.json"
    target.write_text("precious")
    argv = [*eval_output["argv"][:-1], str(target)]
    real_simulate = rollout.simulate

    def fail(*args, **kwargs):
        pytest.fail("simulated although the output exists")

    monkeypatch.setattr(rollout, "simulate", fail)
    code, out, err = call(argv)
    assert_one_line_error(code, out, err, str(target), "--force")
    assert target.read_text() == "precious"

    monkeypatch.setattr(rollout, "simulate", real_simulate)
    code, out, err = call([*argv, "--force"])  # same configuration and shapes: no new compile
    assert code == 0, err
    assert json.loads(target.read_text()) == json.loads(eval_output["json"].read_text())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kept.json"]


# ---------------------------------------------------------------------------------------------
# Errors: one line on stderr, status 2, nothing simulated or written.


def _bad_inputs(tmp: Path, worlds: dict[str, Path]) -> dict[str, tuple[list[str], tuple[str, ...]]]:
    malformed = tmp / "malformed.json"
    malformed.write_text('{"name": "x", "bounds": [0, 0, 4, 3],\n "start": [1, 1] "goal": [2, 2]}')
    blocked = write_json(tmp / "blocked.json", room(circles=[[0.6, 1.5, 0.3]]))
    bad_gains = write_json(tmp / "bad_gains.json", {**Gains.paper().to_dict(), "k1": -1.0})
    room_path, out = str(worlds["room"]), str(tmp / "out.json")
    return {
        "malformed-world": (["eval", str(malformed), "--json", out], ("malformed.json", "(json)", "line 2")),
        "missing-world": (["run", str(tmp / "nope.json"), "--json", out], ("nope.json", "no such file")),
        "start-in-obstacle": (["eval", str(blocked), "--json", out], ("blocked.json", "start", "circles[0]")),
        "unknown-suite": (["eval", "builtin:nosuch", "--json", out], ("builtin:nosuch", "available")),
        "unknown-builtin-world": (["run", "builtin:paper/nosuch"], ("nosuch", "paper_1a")),
        "run-of-a-suite": (["run", "builtin:paper"], ("builtin:paper", "use 'eval'")),
        "bad-gains-file": (
            ["run", room_path, "--gains", str(bad_gains), "--json", out],
            ("bad_gains.json", "k1"),
        ),
        "unknown-gains": (
            ["eval", room_path, "--gains", "paper-mm", "--json", out],
            ("paper-mm", "paper-cm"),
        ),
        "plot-suffix": (["run", room_path, "--plot", str(tmp / "fig.xyz")], ("fig.xyz", "unsupported")),
        "missing-folder": (["eval", room_path, "--json", str(tmp / "no" / "out.json")], ("does not exist",)),
        "output-is-a-folder": (["eval", room_path, "--json", str(tmp)], ("is a folder",)),
        "same-json-and-plot": (["run", room_path, "--json", out, "--plot", out], ("same file",)),
        "negative-max-time": (["eval", room_path, "--max-time", "-1"], ("--max-time",)),
        "nan-max-time": (["eval", room_path, "--max-time", "nan"], ("--max-time",)),
        "unknown-option": (["eval", room_path, "--fast"], ("--fast",)),
        "no-worlds": (["eval"], ("WORLD",)),
    }


BAD_CASES = [
    "malformed-world",
    "missing-world",
    "start-in-obstacle",
    "unknown-suite",
    "unknown-builtin-world",
    "run-of-a-suite",
    "bad-gains-file",
    "unknown-gains",
    "plot-suffix",
    "missing-folder",
    "output-is-a-folder",
    "same-json-and-plot",
    "negative-max-time",
    "nan-max-time",
    "unknown-option",
    "no-worlds",
]


@pytest.mark.parametrize("case", BAD_CASES)
def test_bad_input_is_one_line_on_stderr_and_writes_nothing(case, worlds, tmp_path, no_simulate):
    argv, needles = _bad_inputs(tmp_path, worlds)[case]
    before = sorted(p.name for p in tmp_path.iterdir())
    code, out, err = call(argv)
    assert_one_line_error(code, out, err, *needles)
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_bad_world_through_python_dash_m(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    out = tmp_path / "out.json"
    proc = run_module("eval", str(bad), "--json", str(out))
    assert_one_line_error(proc.returncode, proc.stdout, proc.stderr, "bad.json", "malformed JSON")
    assert not out.exists()


def test_help_exits_zero():
    code, out, _ = call(["--help"])
    assert code == 0
    assert "run" in out and "eval" in out and "gains" in out


# ---------------------------------------------------------------------------------------------
# demo and gains commands


@pytest.mark.parametrize("argv", [[], ["demo"], ["--gains", "paper"]], ids=["bare", "demo", "options"])
def test_no_command_runs_the_demo(argv, monkeypatch, tmp_path):
    seen = {}

    def fake_run_demo(**kwargs):
        seen.update(kwargs)
        return tmp_path

    import turnpoint_jax.demo as demo

    monkeypatch.setattr(demo, "run_demo", fake_run_demo)
    monkeypatch.chdir(tmp_path)
    code, _, err = call(argv)
    assert code == 0, err
    assert seen["worlds"] == demo.DEMO_WORLDS and seen["planners"] == ("tps", "vfh", "cvm", "dwa")
    assert seen["gains_name"] == ("paper" if argv[:1] == ["--gains"] else DEFAULT_GAINS)
    assert seen["gains"] == load_gains(seen["gains_name"])


def test_gains_lists_presets_and_marks_the_default():
    code, out, _ = call(["gains"])
    assert code == 0
    for name in PRESETS:
        assert any(line.startswith(name) for line in out.splitlines())
    assert f"{DEFAULT_GAINS}" in next(line for line in out.splitlines() if "(default)" in line)
    # Each preset names the robot it is for: the paper's readings and `default` gimor, `barn` the Jackal.
    lines = {line.split()[0]: line.split() for line in out.splitlines()[:-1]}
    assert all(
        lines[name][1:3] == ["robot", "gimor"] for name in ("paper", "paper-dm", "paper-cm", "default")
    )
    assert lines["barn"][1:3] == ["robot", "jackal"]
    assert lines["turtlebot3-burger"][1:3] == ["robot", "turtlebot3-burger"]


def test_gains_show_prints_values_with_units():
    code, out, _ = call(["gains", "show", "paper"])
    assert code == 0
    assert "k2   = 0.3" in out and "[1/m^2]" in out and "Vmax = 0.33" in out


def test_gains_show_json_through_python_dash_m_reads_back(tmp_path):
    proc = run_module("gains", "show", "paper-cm", "--json")
    assert proc.returncode == 0, proc.stderr
    path = tmp_path / "g.json"
    path.write_text(proc.stdout)
    assert gains_to_dict(load_gains(str(path))) == gains_to_dict(Gains.paper_cm())
    assert json.loads(proc.stdout)["k2"] == 3000.0


def test_gains_show_of_a_bad_file_is_one_line(tmp_path):
    path = write_json(tmp_path / "g.json", {"k1": 1.0})
    assert_one_line_error(*call(["gains", "show", str(path)]), "g.json", "missing key")


# ---------------------------------------------------------------------------------------------
# Gains files.


@pytest.mark.parametrize("name", list(PRESETS))
def test_presets_load_by_name(name):
    assert gains_to_dict(load_gains(name)) == gains_to_dict(PRESETS[name]())


def test_default_gains_is_the_tuned_packaged_preset():
    # Omitting --gains means the tuner's packaged preset, which carries where it came from.
    assert DEFAULT_GAINS == "default"
    from turnpoint_jax.presets import find_preset

    preset = find_preset("default")
    assert preset.provenance["command"].startswith("turnpoint tune ")
    assert all(not s.startswith("barn:test") for s in preset.provenance["training_suites"])
    gains = load_gains("default")
    assert all(float(getattr(gains, k)) > 0 for k in ("k1", "k2", "k3", "k4"))


def test_save_and_load_round_trip(tmp_path):
    path = tmp_path / "g.json"
    save_gains(Gains.paper_dm(), path)
    assert json.loads(path.read_text())["Vmax"] == 0.33  # shortest float, not 0.33000001311...
    assert gains_to_dict(load_gains(str(path))) == gains_to_dict(Gains.paper_dm())
    assert [p.name for p in tmp_path.iterdir()] == ["g.json"]


def test_save_refuses_to_overwrite_without_force(tmp_path):
    path = tmp_path / "g.json"
    path.write_text("keep")
    with pytest.raises(FileExistsError):
        save_gains(Gains.paper(), path)
    assert path.read_text() == "keep"
    save_gains(Gains.paper(), path, force=True)
    assert gains_to_dict(load_gains(str(path))) == gains_to_dict(Gains.paper())


def test_save_refuses_invalid_gains_and_writes_nothing(tmp_path):
    bad = Gains.from_dict({**Gains.paper().to_dict(), "RD": 0.0})
    with pytest.raises(GainsError, match="RD"):
        save_gains(bad, tmp_path / "g.json")
    assert list(tmp_path.iterdir()) == []


PAPER = {k: float(v) for k, v in gains_to_dict(Gains.paper()).items()}

GAINS_CASES = {
    "unknown-key": ({**PAPER, "k5": 1.0}, "k5", "unknown key"),
    "typo-key": (
        {**{k: v for k, v in PAPER.items() if k != "Vmax"}, "vmax": 0.3},
        "vmax",
        "did you mean 'Vmax'",
    ),
    "missing-key": ({k: v for k, v in PAPER.items() if k != "RD"}, "RD", "missing key"),
    "string": ({**PAPER, "k1": "1.0"}, "k1", "expected a number, got a string"),
    "bool": ({**PAPER, "k3": True}, "k3", "expected a number, got a boolean"),
    "null": ({**PAPER, "Ka": None}, "Ka", "got null"),
    "array": ({**PAPER, "Kd": [1.0]}, "Kd", "got an array"),
    "overflow": ({**PAPER, "k4": "1e999"}, "k4", "finite"),
    "zero-k1": ({**PAPER, "k1": 0.0}, "k1", "> 0"),
    "negative-k2": ({**PAPER, "k2": -0.3}, "k2", "> 0"),
    "zero-vmax": ({**PAPER, "Vmax": 0}, "Vmax", "> 0"),
    "negative-rd": ({**PAPER, "RD": -0.4}, "RD", "> 0"),
    "negative-ki": ({**PAPER, "Ki": -0.1}, "Ki", ">= 0"),
    "negative-kdc": ({**PAPER, "Kdc": -9.21}, "Kdc", ">= 0"),
    "top-level-array": ([1, 2], "(top level)", "expected an object"),
}


@pytest.mark.parametrize("case", list(GAINS_CASES))
def test_gains_file_validation(case, tmp_path):
    obj, field, problem = GAINS_CASES[case]
    path = tmp_path / f"{case}.json"
    text = json.dumps(obj).replace('"1e999"', "1e999")  # a literal that parses to inf
    path.write_text(text)
    with pytest.raises(GainsError) as info:
        load_gains(str(path))
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: {field}: ")
    assert problem in message


@pytest.mark.parametrize(
    "text, problem",
    [
        ('{"k1": NaN}', "NaN is not a JSON number"),
        ('{"k1": 1, "k1": 2}', "duplicate key 'k1'"),
        ('{"k1": 1,', "malformed JSON at line 1"),
    ],
    ids=["nan", "duplicate", "malformed"],
)
def test_gains_file_json_problems(text, problem, tmp_path):
    path = tmp_path / "g.json"
    path.write_text(text)
    with pytest.raises(GainsError, match="g.json: \\(json\\): ") as info:
        load_gains(str(path))
    assert problem in str(info.value)


def test_zero_velocity_coefficients_are_allowed():
    gains = gains_from_dict({**PAPER, "Ki": 0.0, "Ktp": 0.0})
    assert float(gains.Ki) == 0.0 and float(gains.Ktp) == 0.0


def test_missing_gains_file_or_folder(tmp_path):
    with pytest.raises(GainsError, match="no such preset or file"):
        load_gains(str(tmp_path / "nope.json"))
    with pytest.raises(GainsError, match="not a file"):
        load_gains(str(tmp_path))


# ---------------------------------------------------------------------------------------------
# Reports and tables (no simulation).


def _row(name, reached, collided, time, speed):
    return {
        "name": name,
        "reached": reached,
        "collided": collided,
        "timed_out": not reached and not collided,
        "time_to_goal_s": time,
        "path_length_m": 3.0,
        "mean_speed_mps": speed,
        "min_clearance_m": 0.1,
        "local_minima": 1,
    }


def test_summary_averages_time_over_reached_worlds_only():
    rows = [
        _row("a", True, False, 10.0, 0.3),
        _row("b", False, True, None, 0.2),
        _row("c", True, False, 20.0, 0.1),
    ]
    s = summary(rows)
    assert s == {
        "n": 3,
        "success_rate": round(2 / 3, 4),
        "collision_rate": round(1 / 3, 4),
        "timeout_rate": 0.0,
        "mean_time_to_goal_s": 15.0,
        "mean_speed_mps": 0.2,
    }
    assert summary([_row("b", False, False, None, 0.2)])["mean_time_to_goal_s"] is None


def test_eval_table_has_a_row_per_world_and_a_totals_row():
    rows = [_row("alpha", True, False, 10.0, 0.3), _row("beta", False, False, None, 0.2)]
    table = eval_table({"summary": summary(rows), "worlds": rows})
    lines = table.splitlines()
    assert lines[0].split()[:2] == ["world", "outcome"]
    assert lines[2].startswith("alpha") and "reached" in lines[2] and "10.00" in lines[2]
    assert lines[3].startswith("beta") and "timed out" in lines[3] and " - " in lines[3]
    assert lines[5].startswith("all (2 worlds)")


def test_format_table_aligns_columns():
    text = format_table([{"name": "a", "x": 1.5, "ok": True}, {"name": "bbb", "x": 10.25, "ok": None}])
    assert text.splitlines() == ["name      x  ok", "----  -----  ---", "a      1.50  yes", "bbb   10.25  -"]


def test_write_json_atomic_refuses_overwrite_and_non_finite(tmp_path):
    path = tmp_path / "r.json"
    write_json_atomic({"a": 1}, path)
    with pytest.raises(FileExistsError, match="--force"):
        write_json_atomic({"a": 2}, path)
    write_json_atomic({"a": 2}, path, force=True)
    assert json.loads(path.read_text()) == {"a": 2}
    with pytest.raises(ValueError):
        write_json_atomic({"a": float("nan")}, tmp_path / "nan.json")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]


@pytest.mark.parametrize("command", ["run", "eval", "compare", "field", "demo", "bench", "tune", "gains"])
def test_every_subcommand_has_complete_help(command):
    code, out, _ = call([command, "--help"])
    assert code == 0 and f"usage: turnpoint {command}" in out
    if command != "gains":  # gains has actions rather than examples
        assert "examples:" in out and f"turnpoint {command}" in out.split("examples:")[1]
    # Every option of the subcommand carries a help text.
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices[command]
    assert all(a.help for a in sub._actions), [a.dest for a in sub._actions if not a.help]
