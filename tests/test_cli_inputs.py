"""Bad world arguments and output paths: one line on stderr, exit status 2, nothing written."""

import json
import os
import stat
from pathlib import Path

import pytest

from turnpoint_jax.cli import main

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def call(argv, capsys):
    code = main(argv)
    err = capsys.readouterr().err
    return code, err


def room(tmp_path, **meta):
    path = tmp_path / "w.json"
    path.write_text(
        json.dumps(
            {"name": "w", "bounds": [0, 0, 4, 3], "start": [0.6, 1.5], "goal": [3.4, 1.5], "meta": meta}
        )
    )
    return str(path)


@pytest.mark.parametrize(
    ("meta", "field"),
    [
        ({"robot_profile": "tank"}, "meta.robot_profile"),
        ({"time_limit_s": "soon"}, "meta.time_limit_s"),
        ({"time_limit_s": -5}, "meta.time_limit_s"),
    ],
    ids=["unknown-profile", "limit-not-a-number", "negative-limit"],
)
def test_bad_meta_is_a_one_line_error(tmp_path, capsys, meta, field):
    out = tmp_path / "out.json"
    code, err = call(["eval", room(tmp_path, **meta), "--json", str(out)], capsys)
    assert code == 2 and err.count("\n") == 1 and field in err and "Traceback" not in err
    assert not out.exists()


def test_two_outputs_on_one_path_are_refused_before_any_work(tmp_path, capsys):
    out = tmp_path / "same.out"
    code, err = call(["eval", room(tmp_path), "--json", str(out), "--csv", str(out)], capsys)
    assert code == 2 and "--json and --csv" in err
    assert not out.exists()


@pytest.mark.parametrize("point", ["1e300,1e300", "0,-1000.5", "nan,1"])
def test_a_turning_point_beyond_the_coordinate_limit_is_refused(tmp_path, capsys, point):
    out = tmp_path / "field.png"
    code, err = call(["field", room(tmp_path), "--plot", str(out), "--turning-point", point], capsys)
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    assert f"expected X,Y in metres within +-1000, got '{point}'" in err
    assert not out.exists()


@pytest.mark.skipif(not (DATA / "movingai").is_dir(), reason=f"no benchmark data at {DATA}")
@pytest.mark.parametrize(
    ("opts", "problem"),
    [
        ("count=-1", "count must be an int >= 0"),
        ("mpc=0", "metres_per_cell must be a finite number > 0"),
        ("count=0", "names no worlds"),
        ("count=1,count=2", "count: given twice"),
    ],
)
def test_bad_movingai_options_are_one_line_errors(capsys, opts, problem):
    arg = f"movingai:dao/arena.map:{opts}"
    code, err = call(["eval", arg, "--data", str(DATA)], capsys)
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"turnpoint: error: {arg}: ") and problem in err, (
        err
    )  # the argument, then the field


def test_outputs_get_the_usual_file_mode(tmp_path, capsys):
    out = tmp_path / "r.json"
    code, _ = call(["eval", room(tmp_path), "--json", str(out), "--max-time", "2", "--no-shortest"], capsys)
    assert code == 0
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o666 & ~umask


def test_eval_plot_draws_a_png_grid(tmp_path, capsys):
    png = tmp_path / "grid.png"
    code, err = call(["eval", room(tmp_path), "--plot", str(png), "--max-time", "2", "--no-shortest"], capsys)
    assert code == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# Options with limits, checked before any work: one line, exit status 2.


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["bench", "--beams", "10001"],
            "argument --beams: expected a positive integer up to 10,000, got '10001'",
        ),
        (["bench", "--boxes", "1000000000000"], "argument --boxes: expected a positive integer up to 1,000"),
        (
            ["bench", "--cpu-devices", "100000"],
            "argument --cpu-devices: expected a positive integer up to 256",
        ),
        (["bench", "--worlds", "1000001"], "argument --worlds: expected a positive integer up to 1,000,000"),
        (
            ["eval", "builtin:paper", "--cpu-devices", "257"],
            "argument --cpu-devices: expected a positive integer up to 256",
        ),
        (
            ["compare", "builtin:paper", "--cpu-devices", "0"],
            "argument --cpu-devices: expected a positive integer, got '0'",
        ),
        (
            ["tune", "--train", "random:2", "--val", "random:1", "--steps", "1", "--cpu-devices", "1e3"],
            "argument --cpu-devices: expected a positive integer, got '1e3'",
        ),
        (["demo", "--worlds", "100000000"], "argument --worlds: expected a positive integer up to 1,000,000"),
        (
            [
                "tune",
                "--train",
                "random:2",
                "--val",
                "random:1",
                "--steps",
                "1",
                "--method",
                "cmaes",
                "--population",
                "10001",
            ],
            "argument --population: expected a positive integer up to 10,000",
        ),
        (
            ["tune", "--train", "random:2", "--val", "random:1", "--steps", "1", "--line-search", "17"],
            "argument --line-search: expected an integer from 0 to 16, got '17'",
        ),
        (
            ["tune", "--train", "random:2", "--val", "random:1", "--steps", "1", "--ls-split", "--out", "o"],
            "--ls-split: needs --line-search N > 0 and --batch of at least 2",
        ),
        (["run", ""], "'': (argument): an empty world argument"),
        (["eval", " "], "' ': (argument): an empty world argument"),
        (
            ["field", "builtin:paper/paper_1a", "--plot", "f.png", "--fields", "arrival,arrival"],
            "given twice",
        ),
        (
            ["field", "builtin:paper/paper_1a", "--plot", "f.png", "--resolution", "1e300"],
            "--resolution: 1e+300 m is larger than the world (paper_1a)",
        ),
        (
            ["eval", "random:2", "--settings", "default,side_guard=0.1,side_guard=0.2"],
            "side_guard given twice",
        ),
    ],
    ids=[
        "bench-beams",
        "bench-boxes",
        "bench-cpu-devices",
        "bench-worlds",
        "eval-cpu-devices",
        "compare-cpu-devices",
        "tune-cpu-devices",
        "demo-worlds",
        "tune-population",
        "tune-line-search",
        "tune-ls-split",
        "run-empty",
        "eval-blank",
        "field-twice",
        "field-resolution",
        "settings-twice",
    ],  # fmt: skip
)
def test_an_option_beyond_its_limit_is_refused_before_any_work(tmp_path, capsys, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    code, err = call(argv, capsys)
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    assert message in err, err
    assert list(tmp_path.iterdir()) == []  # nothing written


@pytest.mark.parametrize("out", [".", "", "..", "sub/.."])
def test_demo_refuses_the_current_folder_and_those_above_it(tmp_path, capsys, monkeypatch, out):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    (tmp_path / "keep.txt").write_text("kept")
    code, err = call(["demo", "--out", out, "--force", "--worlds", "4"], capsys)
    assert code == 2 and err.count("\n") == 1, err
    assert "is the current folder or one above it" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.txt", "sub"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["demo", "--out", "/proc/demo", "--worlds", "4"], "/proc/demo: cannot write in folder '/proc'"),
        (
            ["tune", "--train", "random:2", "--val", "random:1", "--steps", "1", "--out", "/proc/t"],
            "--out /proc/t: cannot make folders in /proc",
        ),
        (["eval", "random:2", "--json", "/proc/r.json"], "/proc/r.json: cannot write in folder '/proc'"),
    ],
    ids=["demo", "tune", "eval"],  # fmt: skip
)
def test_an_output_folder_where_nothing_can_be_made_is_named(capsys, argv, message):
    if not Path("/proc").is_dir():
        pytest.skip("no /proc here")
    code, err = call(argv, capsys)
    assert code == 2 and err.count("\n") == 1 and message in err, err


def test_tune_out_that_is_a_file_is_named(tmp_path, capsys):
    out = tmp_path / "exists.json"
    out.write_text("{}")
    argv = ["tune", "--train", "random:2", "--val", "random:1", "--steps", "1"]
    code, err = call([*argv, "--out", str(out)], capsys)
    assert code == 2 and f"--out {out}: exists and is not a folder" in err, err
    code, err = call([*argv, "--out", str(out / "sub")], capsys)
    assert code == 2 and f"--out {out / 'sub'}: {out} is not a folder" in err, err
    assert out.read_text() == "{}"


def test_a_bad_presets_folder_variable_is_named(tmp_path, capsys, monkeypatch):
    for value in (str(tmp_path / "missing"), __file__):
        monkeypatch.setenv("TURNPOINT_PRESETS", value)
        code, err = call(["gains"], capsys)
        assert (
            code == 2
            and err
            == f"turnpoint: error: $TURNPOINT_PRESETS: (folder): {value}: not a folder of preset files\n"
        )


def test_pgf_is_refused_without_its_latex_engine(monkeypatch):
    import shutil

    from turnpoint_jax import plotting

    monkeypatch.setattr(shutil, "which", lambda name: None)
    assert "pgf" not in plotting.supported_formats() and "png" in plotting.supported_formats()
    with pytest.raises(ValueError, match="unsupported image type 'pgf'"):
        plotting.check_plot_path("figure.pgf")
    monkeypatch.setattr(shutil, "which", lambda name: f"/usr/bin/{name}")
    assert "pgf" in plotting.supported_formats()


@pytest.mark.parametrize(
    ("env", "message"),
    [
        ({"JAX_NUM_PROCESSES": "abc"}, "$JAX_NUM_PROCESSES: expected a whole number >= 1, got 'abc'"),
        ({"JAX_NUM_PROCESSES": "0"}, "$JAX_NUM_PROCESSES: expected a whole number >= 1, got '0'"),
        ({"JAX_PROCESS_ID": "-1"}, "$JAX_PROCESS_ID: expected a whole number >= 0, got '-1'"),
        ({"JAX_NUM_PROCESSES": "2", "JAX_PROCESS_ID": "5"}, "process id 5 must be below the process count 2"),
        ({"JAX_NUM_PROCESSES": "1", "JAX_PROCESS_ID": "5"}, "process id 5 must be below the process count 1"),
        ({"JAX_PROCESS_ID": "3"}, "process id 3 given for a single process"),
    ],
    ids=["count-not-a-number", "count-zero", "id-negative", "id-too-large", "id-of-one", "id-alone"],
)
def test_bad_process_variables_are_named_before_anything_starts(monkeypatch, env, message):
    from turnpoint_jax.sharding import initialize

    for name in ("JAX_COORDINATOR_ADDRESS", "JAX_NUM_PROCESSES", "JAX_PROCESS_ID"):
        monkeypatch.delenv(name, raising=False)
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    with pytest.raises(ValueError) as info:
        initialize()
    assert str(info.value).startswith(message)


def test_a_missing_data_folder_names_where_it_came_from(tmp_path, capsys, monkeypatch):
    missing = tmp_path / "nowhere"
    monkeypatch.setenv("TURNPOINT_DATA", str(missing))
    code, err = call(["eval", "barn:test"], capsys)
    assert code == 2 and f"data folder '{missing}' ($TURNPOINT_DATA) does not exist" in err, err
    code, err = call(["eval", "barn:test", "--data", str(missing)], capsys)
    assert code == 2 and f"data folder '{missing}' (--data) does not exist" in err, err
