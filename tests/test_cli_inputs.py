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
@pytest.mark.parametrize("opts", ["count=-1", "mpc=0", "count=0", "count=1,count=2"])
def test_bad_movingai_options_are_one_line_errors(capsys, opts):
    code, err = call(["eval", f"movingai:dao/arena.map:{opts}", "--data", str(DATA)], capsys)
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err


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
