"""``turnpoint demo`` end to end in a reduced size, and its folder handling.

The full demo (1000 worlds, four planners, the animation) takes minutes; here it runs on four generated
worlds with two planners and a short horizon, which exercises every part and every figure.
"""

from __future__ import annotations

import contextlib
import io
import json

import matplotlib.image as mpimg
import pytest

from turnpoint_jax import cli, demo

FIGURES = (
    "paper_tables.png",
    "velocity_field.png",
    "suite.png",
    "suite_samples.png",
    *(f"paper_{n}.png" for n in ("1a", "1b", "2a", "2b")),
    *(f"paper_{n}_planners.png" for n in ("1a", "1b", "2a", "2b")),
)


def call(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(argv)
    return code, out.getvalue(), err.getvalue()


def test_suite_specs_split_the_count_over_the_generators():
    assert demo.suite_specs(1000) == [
        "paperlike:250:seed=2011",
        "utrap:250:seed=2012",
        "gaps:250:seed=2013",
        "random:250:seed=2014",
    ]
    assert demo.suite_specs(6) == [
        "paperlike:2:seed=2011",
        "utrap:2:seed=2012",
        "gaps:1:seed=2013",
        "random:1:seed=2014",
    ]
    assert demo.suite_specs(1) == ["paperlike:1:seed=2011"]
    with pytest.raises(demo.DemoError):
        demo.suite_specs(0)


def test_default_folder_is_never_overwritten(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert demo.choose_folder(None, force=False).name == "turnpoint-demo"
    (tmp_path / "turnpoint-demo").mkdir()
    assert demo.choose_folder(None, force=False).name == "turnpoint-demo-2"
    (tmp_path / "turnpoint-demo-2").mkdir()
    assert demo.choose_folder(None, force=False).name == "turnpoint-demo-3"


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("demo") / "out"
    argv = ["demo", "--worlds", "4", "--planners", "tps,vfh", "--max-time", "30", "--no-animation"]
    code, out, err = call([*argv, "--out", str(folder), "--no-progress"])
    return code, out, err, folder, argv


def test_demo_writes_tables_results_and_figures(demo_run):
    code, out, err, folder, _ = demo_run
    assert code == 0, err
    # The paper's table: the measured planners and the paper's three rows, per experiment.
    for row in ("TPS (turning point)", "VFH+", "paper: proposed method", "paper: curvature velocity"):
        assert row in out
    assert "paper_2b path [m]" in out
    # The generated suite's table has one row per generator.
    for spec in demo.suite_specs(4):
        assert spec in out
    assert f"Figures and results in {folder}/" in out
    # Every figure is a real, non-blank image.
    for name in FIGURES:
        image = mpimg.imread(folder / name)
        assert image.shape[0] > 200 and image.shape[1] > 200, name
        assert image[..., :3].std() > 0.02, f"{name} is blank"
    report = json.loads((folder / "suite.json").read_text())
    assert len(report["worlds"]) == 4 and set(report["suites"]) == set(demo.suite_specs(4))
    paper = json.loads((folder / "paper_comparison.json").read_text())
    assert paper["planners"] == ["tps", "vfh"]
    assert [w["name"] for w in paper["worlds"]["tps"]] == ["paper_1a", "paper_1b", "paper_2a", "paper_2b"]
    # The 30 s horizon is enough for the paper's first two experiments (about 23 s, Tables 3-4).
    assert all(w["reached"] for w in paper["worlds"]["tps"][:2])
    csv_rows = (folder / "suite.csv").read_text().strip().splitlines()
    assert len(csv_rows) == 1 + 4
    # Nothing else is left beside the folder (the staging folder was renamed into place).
    assert sorted(p.name for p in folder.parent.iterdir()) == ["out"]


def test_demo_refuses_an_existing_folder_without_force(demo_run):
    _, _, _, folder, argv = demo_run
    before = sorted(p.name for p in folder.iterdir())
    code, out, err = call([*argv, "--out", str(folder)])
    assert code == 2 and "--force" in err and err.count("\n") == 1
    assert sorted(p.name for p in folder.iterdir()) == before


def test_an_interrupted_demo_leaves_nothing(tmp_path, monkeypatch):
    def fail(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(demo, "paper_comparison", fail)
    monkeypatch.chdir(tmp_path)
    code, _, err = call(["demo", "--worlds", "4", "--no-progress"])
    assert code == 130
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["demo", "--worlds", "0"], "--worlds"),
        (["demo", "--planners", "vfh,cvm"], "tps"),
        (["demo", "--gains", "no-such-gains.json"], "no-such-gains.json"),
    ],
)
def test_demo_bad_options_are_one_line_errors(argv, fragment, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = call([*argv, "--no-progress"])
    assert code == 2 and fragment in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []
