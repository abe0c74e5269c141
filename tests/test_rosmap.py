"""ROS map_server occupancy grids as worlds (``turnpoint_jax.rosmap``), on small maps made here."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from PIL import Image

from turnpoint_jax import cli
from turnpoint_jax.rosmap import load_rosmap
from turnpoint_jax.shortest_path import shortest_path_length
from turnpoint_jax.suites import resolve_suite
from turnpoint_jax.world import WorldError, world_from_dict

H, W, RES = 60, 100, 0.1  # a 10 m x 6 m map
YAML = "image: {image}\nresolution: 0.1\norigin: [{x}, {y}, {yaw}]\nnegate: {negate}\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"


def _pixels() -> np.ndarray:
    """254 free, 0 occupied, 205 unknown (map_saver's values): a 1 m x 2 m block at columns 45-54, rows
    20-39, and an unknown strip over the top five rows."""
    img = np.full((H, W), 254, np.uint8)
    img[20:40, 45:55] = 0
    img[0:5, :] = 205
    return img


def _write(folder, pixels=None, *, name="room", suffix=".pgm", x=-2.0, y=1.0, yaw=0.0, negate=0, text=None):
    pixels = _pixels() if pixels is None else pixels
    Image.fromarray(pixels).save(folder / f"{name}{suffix}")
    path = folder / f"{name}.yaml"
    path.write_text(text or YAML.format(image=f"{name}{suffix}", x=x, y=y, yaw=yaw, negate=negate))
    return path


def _walls(spec) -> set:
    return {tuple(np.round(np.asarray(w).ravel(), 6)) for w in spec.walls}


def test_walls_bounds_and_unknown_cells_follow_the_image_and_the_origin(tmp_path):
    (spec,) = load_rosmap(_write(tmp_path), count=1)
    assert spec.bounds == pytest.approx((-2.0, 1.0, 8.0, 7.0))  # origin + 10 m x 6 m
    walls = _walls(spec)
    # The block: columns 45-55 -> x = -2 + 4.5 .. -2 + 5.5; rows 20-40 -> y = 1 + (60 - 40) / 10 .. 1 + 4.
    for edge in [(2.5, 3.0, 2.5, 5.0), (3.5, 3.0, 3.5, 5.0), (2.5, 3.0, 3.5, 3.0), (2.5, 5.0, 3.5, 5.0)]:
        assert edge in walls, edge
    # The unknown strip is an obstacle: its lower edge (row 5 from the top, y = 1 + 5.5) is a wall.
    assert (-2.0, 6.5, 8.0, 6.5) in walls
    # The valid world format (the world checks of world_from_dict pass).
    assert world_from_dict(spec.to_dict()).to_dict() == spec.to_dict()


def test_negate_thresholds_png_and_yaw_are_honoured(tmp_path):
    (plain,) = load_rosmap(_write(tmp_path), count=1)
    # negate: 1 with the image inverted reads the same free cells.
    (negated,) = load_rosmap(_write(tmp_path, 255 - _pixels(), name="neg", negate=1), count=1)
    assert _walls(negated) == _walls(plain)
    # An RGB PNG of the same grey levels.
    rgb = np.repeat(_pixels()[:, :, None], 3, axis=2)
    (png,) = load_rosmap(_write(tmp_path, rgb, name="rgb", suffix=".png"), count=1)
    assert _walls(png) == _walls(plain)
    # A grey of 150 (occupancy 0.41, between free_thresh 0.196 and occupied_thresh 0.65) is unknown: an
    # obstacle; with free_thresh 0.5 it is free.
    grey = _pixels()
    grey[20:40, 45:55] = 150
    text = YAML.format(image="grey.pgm", x=-2.0, y=1.0, yaw=0.0, negate=0)
    (unknown,) = load_rosmap(_write(tmp_path, grey, name="grey", text=text), count=1)
    assert _walls(unknown) == _walls(plain)
    (free,) = load_rosmap(_write(tmp_path, grey, name="grey", text=text.replace("0.196", "0.5")), count=1)
    assert (2.5, 3.0, 2.5, 5.0) not in _walls(free)
    # yaw = pi/2 turns the map a quarter turn counterclockwise about the origin (-2, 1).
    (turned,) = load_rosmap(_write(tmp_path, name="turned", yaw=math.pi / 2), count=1)
    assert turned.bounds == pytest.approx((-8.0, 1.0, -2.0, 11.0))
    local = np.array([4.5, 2.0])  # the block's lower-left corner in the map's own frame
    corner = np.array([-2.0 - local[1], 1.0 + local[0]])
    assert np.min(np.abs(np.asarray(turned.walls).reshape(-1, 2) - corner).sum(axis=1)) < 1e-9


def test_drawn_tasks_are_reproducible_fit_the_disc_and_are_reachable(tmp_path):
    path = _write(tmp_path)
    specs = load_rosmap(path, count=6, seed=4, robot_radius=0.3, min_dist=3.0)
    again = load_rosmap(path, count=8, seed=4, robot_radius=0.3, min_dist=3.0)
    assert [s.start for s in specs] == [s.start for s in again[:6]]  # task k does not depend on count
    assert [s.start for s in load_rosmap(path, count=6, seed=5, robot_radius=0.3)] != [s.start for s in specs]
    for s in specs:
        (sx, sy, theta), (gx, gy) = s.start, s.goal
        assert math.hypot(gx - sx, gy - sy) >= 3.0
        assert theta == pytest.approx(math.atan2(gy - sy, gx - sx))
        for x, y in ((sx, sy), (gx, gy)):
            # Every wall and the bounds keep at least the disc and the margin away (hand check: point to
            # segment distances).
            a, b = np.asarray(s.walls)[:, 0], np.asarray(s.walls)[:, 1]
            t = np.clip(np.einsum("ij,ij->i", np.array([x, y]) - a, b - a) / np.sum((b - a) ** 2, 1), 0, 1)
            gap = np.min(np.hypot(*(a + t[:, None] * (b - a) - np.array([x, y])).T))
            assert gap >= 0.3 + 0.05
            assert not (2.5 < x < 3.5 and 3.0 < y < 5.0) and y < 6.5
        assert math.isfinite(shortest_path_length(s, 0.3))  # reachable, by the exact search


def test_explicit_tasks_and_the_suite_argument(tmp_path):
    path = _write(tmp_path)
    tasks = tmp_path / "tasks.json"
    tasks.write_text(json.dumps([[-1.0, 3.0, 0.5, 7.0, 3.0], [0.0, 2.0, 0.0, 6.0, 5.5]]))
    suite = resolve_suite(f"rosmap:{path}:tasks={tasks}")
    assert [s.start for s in suite.specs] == [(-1.0, 3.0, 0.5), (0.0, 2.0, 0.0)]
    assert [s.goal for s in suite.specs] == [(7.0, 3.0), (6.0, 5.5)]
    assert len(resolve_suite(f"rosmap:{path}:count=3,seed=1").specs) == 3


@pytest.mark.parametrize(
    ("damage", "field", "problem"),
    [
        ("missing_image", "image", "no image file"),
        ("bad_yaml", "line", "not valid YAML"),
        ("no_resolution", "resolution", "missing field"),
        ("raw_mode", "mode", "'raw' is not supported"),
        ("start_in_block", "task 0", "start (3, 4) is in an obstacle"),
        ("goal_off_map", "task 0", "goal (20, 3) is outside the map"),
        ("tight_start", "task 0", "less than the robot's 0.25 m"),
        ("tasks_not_json", "(json)", "malformed JSON at line 1"),
    ],
)
def test_a_bad_map_or_task_is_one_line_naming_the_file_and_field_and_exit_2(
    tmp_path, capsys, damage, field, problem
):
    path = _write(tmp_path)
    tasks = tmp_path / "tasks.json"
    task = [-1.0, 3.0, 0.0, 7.0, 3.0]
    text = path.read_text()
    if damage == "missing_image":
        (tmp_path / "room.pgm").unlink()
    elif damage == "bad_yaml":
        path.write_text(text + "origin: [1, 2\n")
    elif damage == "no_resolution":
        path.write_text(text.replace("resolution: 0.1\n", ""))
    elif damage == "raw_mode":
        path.write_text(text + "mode: raw\n")
    elif damage == "start_in_block":
        task = [3.0, 4.0, 0.0, 7.0, 3.0]
    elif damage == "goal_off_map":
        task = [-1.0, 3.0, 0.0, 20.0, 3.0]
    elif damage == "tight_start":
        task = [2.35, 4.0, 0.0, 7.0, 3.0]  # 0.15 m from the block
    tasks.write_text(json.dumps([task]) if damage != "tasks_not_json" else "[[-1.0, 3.0,")
    arg = f"rosmap:{path}:tasks={tasks}"
    with pytest.raises(WorldError, match=field):
        resolve_suite(arg)
    code = cli.main(["eval", arg, "--no-progress", "--max-time", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and problem in err[0] and field in err[0], err
