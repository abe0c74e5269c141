"""Figures: the world drawing, the rollout figure and its atomic write.

The rollout comes from one short recorded simulation of a small room with a disc in the way, with the
same configuration and array shapes as the ``run`` test of ``test_cli.py`` (4 segments, 1 circle slot,
``SimConfig.create(record=True, max_time=20)``), so the two share one compiled program.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon

from turnpoint_jax import plotting
from turnpoint_jax.gains_io import DEFAULT_GAINS, load_gains
from turnpoint_jax.results import (
    Trajectory,
    distinct_turning_points,
    single_records,
    single_result,
    trajectory,
)
from turnpoint_jax.rollout import simulate
from turnpoint_jax.types import MODE_LOCAL_MINIMUM, MODE_STRAIGHT, MODE_TURNING, SimConfig
from turnpoint_jax.world import pack_worlds, world_from_dict

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
CFG = SimConfig.create(record=True, max_time=20.0)


def disc_room():
    """A 4 m x 3 m room with a disc across the start-goal line: the robot has to turn around it."""
    return world_from_dict(
        {
            "name": "disc_room",
            "bounds": [0.0, 0.0, 4.0, 3.0],
            "start": [0.6, 1.5, 0.0],
            "goal": [3.4, 1.5],
            "circles": [[2.0, 1.45, 0.3]],
        }
    )


def busy_world():
    return world_from_dict(
        {
            "name": "busy",
            "bounds": [0.0, 0.0, 6.0, 4.0],
            "start": [0.5, 0.5],
            "goal": [5.5, 3.5],
            "obstacles": [[[2.0, 1.0], [3.0, 1.0], [2.5, 2.0]]],
            "circles": [[4.0, 1.0, 0.3], [1.0, 3.0, 0.2]],
            "walls": [[[3.5, 2.5], [4.5, 3.0]]],
        }
    )


@pytest.fixture(scope="module")
def rollout_data():
    spec = disc_room()
    gains = load_gains(DEFAULT_GAINS)
    results, records = simulate(pack_worlds([spec]), gains, CFG)
    return spec, results, records, gains


def no_pyplot_figures() -> bool:
    if "matplotlib.pyplot" not in sys.modules:
        return True
    from matplotlib._pylab_helpers import Gcf

    return Gcf.get_num_fig_managers() == 0


def test_plot_rollout_writes_a_png_atomically(rollout_data, tmp_path):
    spec, results, records, gains = rollout_data
    path = tmp_path / "fig.png"
    plotting.plot_rollout(spec, records, results, CFG, gains, path)
    assert path.read_bytes().startswith(PNG_MAGIC)
    assert [p.name for p in tmp_path.iterdir()] == ["fig.png"]
    assert no_pyplot_figures()


def test_plot_rollout_takes_unbatched_inputs_and_other_formats(rollout_data, tmp_path):
    spec, results, records, gains = rollout_data
    path = tmp_path / "fig.svg"
    plotting.plot_rollout(spec, single_records(records), single_result(results), CFG, gains, path)
    assert path.read_text(encoding="utf-8").lstrip().startswith("<?xml")


def test_rollout_figure_content(rollout_data):
    spec, results, records, gains = rollout_data
    fig = plotting.rollout_figure(spec, records, results, CFG, gains)
    world_ax, speed_ax = fig.axes[0], fig.axes[1]
    assert len(fig.axes) == 3  # world, velocity profile, speed colour bar
    assert (world_ax.get_xlabel(), world_ax.get_ylabel()) == ("x [m]", "y [m]")
    assert world_ax.get_aspect() == 1.0
    assert speed_ax.get_xlabel() == "time t [s]" and speed_ax.get_ylabel() == "speed [m/s]"
    assert "[m/s]" in fig.axes[2].get_ylabel()
    world_labels = [t.get_text() for t in world_ax.get_legend().get_texts()]
    assert {"start", "goal", "last scan"} <= set(world_labels)
    speed_labels = [t.get_text() for t in speed_ax.get_legend().get_texts()]
    assert any(label.startswith("Vmax") for label in speed_labels)
    assert any(label.startswith("v_nv") for label in speed_labels)

    # One dashed DRC of radius R_D per distinct turning point.
    traj = trajectory(records, CFG)
    points = distinct_turning_points(traj)
    assert points, "the disc should force at least one turning point"
    rd = float(gains.RD)
    drcs = [p for p in world_ax.patches if isinstance(p, Circle) and p.get_linestyle() == "--"]
    assert len(drcs) == len(points)
    assert all(np.isclose(c.get_radius(), rd) for c in drcs)
    assert any(label.endswith(f"DRC (R_D = {rd:g} m)") for label in world_labels)
    # The speed line has a sample per step.
    assert len(speed_ax.lines[0].get_xdata()) == len(traj.t)


def test_plot_rollout_keeps_the_old_file_when_saving_fails(rollout_data, tmp_path, monkeypatch):
    spec, results, records, gains = rollout_data
    path = tmp_path / "fig.png"
    path.write_bytes(b"old")

    def broken(self, *args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(Figure, "savefig", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        plotting.plot_rollout(spec, records, results, CFG, gains, path)
    assert path.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["fig.png"]


@pytest.mark.parametrize("name", ["fig.xyz", "fig"], ids=["unknown-suffix", "no-suffix"])
def test_unsupported_format_is_refused_before_drawing(name, tmp_path, monkeypatch):
    # plot_rollout calls the rollout_figure of its own module.
    monkeypatch.setattr(
        "turnpoint_jax.plotting.rollout.rollout_figure", lambda *a, **k: pytest.fail("drew the figure")
    )
    with pytest.raises(ValueError, match="unsupported image type"):
        plotting.plot_rollout(disc_room(), None, None, CFG, None, tmp_path / name)
    assert list(tmp_path.iterdir()) == []


def test_check_plot_path_knows_common_formats():
    for name in ("a.png", "a.PNG", "a.pdf", "a.svg"):
        assert plotting.check_plot_path(name) == name.rsplit(".", 1)[1].lower()


def test_plot_world_draws_every_kind_of_obstacle():
    spec = busy_world()
    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    plotting.plot_world(spec, ax)
    polygons = [p for p in ax.patches if isinstance(p, Polygon)]
    discs = [p for p in ax.patches if isinstance(p, Circle) and p.get_fill()]
    assert len(polygons) == 1 and len(discs) == 2
    assert len(ax.collections) == 1  # the walls
    x0, y0, x1, y1 = spec.bounds
    lo, hi = ax.get_xlim()
    assert lo < x0 and hi > x1
    assert ax.get_aspect() == 1.0
    labels = {line.get_label() for line in ax.lines}
    assert {"start", "goal"} <= labels
    fig.canvas.draw()


def _traj(points, modes):
    n = len(modes)
    return Trajectory(
        t=np.arange(n) * 0.05,
        pose=np.zeros((n, 3)),
        v=np.zeros(n),
        w=np.zeros(n),
        v_nv=np.zeros(n),
        mode=np.asarray(modes),
        turning_point=np.asarray(points, float),
    )


def test_distinct_turning_points_skip_straight_steps_and_repeats():
    traj = _traj(
        [[9, 9], [1, 1], [1.01, 1.0], [2, 2], [1, 1], [3, 3]],
        [MODE_STRAIGHT, MODE_TURNING, MODE_TURNING, MODE_TURNING, MODE_TURNING, MODE_LOCAL_MINIMUM],
    )
    points = distinct_turning_points(traj)
    assert [(x, y, m) for _, x, y, m in points] == [
        (1.0, 1.0, MODE_TURNING),
        (2.0, 2.0, MODE_TURNING),
        (3.0, 3.0, MODE_LOCAL_MINIMUM),
    ]
    assert points[0][0] == pytest.approx(0.05)
