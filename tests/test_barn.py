"""BARN loader: counts and lengths checked against plain-Python readings of the files, the score, errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from turnpoint_jax.barn import (
    BARN_BOUNDS,
    BARN_GOAL,
    BARN_ROBOT,
    BARN_START,
    JACKAL_CIRCUMSCRIBED_RADIUS,
    barn_path_length,
    barn_score,
    barn_split,
    load_barn,
    load_barn_world,
    read_barn_cylinders,
    read_barn_path,
)
from turnpoint_jax.world import WorldError, world_from_dict

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


@pytest.fixture(scope="module")
def barn_dir() -> Path:
    if not (DATA / "barn" / "cylinders").is_dir():
        pytest.skip(f"BARN data not found at {DATA / 'barn'} (see docs/data.md)")
    return DATA


@pytest.fixture(scope="module")
def barn_all(barn_dir):
    return load_barn(barn_dir, "all")


def csv_line_count(path: Path) -> int:
    """Cylinders in a CSV, counted without the loader: non-blank lines after the header."""
    with open(path, encoding="utf-8") as f:
        lines = f.read().splitlines()
    return sum(1 for line in lines[1:] if line.strip())


def reference_length(path: Path) -> float:
    """The challenge's L, recomputed with plain Python from the .npy."""
    cells = np.load(path)
    pts = (
        [(-2.25, 3.0)] + [(0.15 * int(r) - 4.575, 0.15 * int(c) + 5.075) for r, c in cells] + [(-2.25, 13.0)]
    )
    return sum(math.dist(a, b) for a, b in zip(pts[:-1], pts[1:], strict=False))


# ---------------------------------------------------------------------------------------------
# The real worlds.


@pytest.mark.parametrize("index", [0, 1, 57, 150, 299])
def test_cylinder_count_matches_csv_lines(barn_dir, barn_all, index):
    expected = csv_line_count(barn_dir / "barn" / "cylinders" / f"world_{index}_cylinders.csv")
    assert len(barn_all[index].circles) == expected
    assert expected > 96


def test_hand_counted_worlds(barn_all):
    # wc -l gives 210 and 238 lines, one of them the header.
    assert len(barn_all[0].circles) == 209
    assert len(barn_all[1].circles) == 237


def test_first_96_cylinders_are_the_corridor_walls(barn_all):
    for spec in barn_all:
        walls = spec.circles[:96]
        on_wall = (
            np.isclose(walls[:, 0], -4.425) | np.isclose(walls[:, 0], -0.075) | np.isclose(walls[:, 1], 0.075)
        )
        assert on_wall.all(), spec.name
        assert np.allclose(spec.circles[:, 2], 0.075)


def test_world_fields(barn_all):
    for n, spec in enumerate(barn_all):
        assert spec.name == f"barn_{n:03d}"
        assert spec.start == pytest.approx((-2.25, 3.0, math.pi / 2))
        assert spec.goal == pytest.approx((-2.25, 13.0))
        assert spec.goal_radius == 1.0
        assert spec.bounds == BARN_BOUNDS
        assert set(spec.meta) == {
            "suite",
            "barn_index",
            "barn_path_length_m",
            "time_limit_s",
            "robot_profile",
        }
        assert spec.meta["suite"] == "barn" and spec.meta["barn_index"] == n
        assert spec.meta["time_limit_s"] == 100.0 and spec.meta["robot_profile"] == "jackal"


def test_worlds_round_trip_through_the_world_format(barn_all):
    for spec in barn_all[:10]:
        again = world_from_dict(spec.to_dict())
        assert again.to_dict() == spec.to_dict()


def test_bounds_enclose_everything_with_room(barn_all):
    x0, y0, x1, y1 = BARN_BOUNDS
    for spec in barn_all:
        c = spec.circles
        assert (c[:, 0] - c[:, 2] >= x0 + 1.0).all() and (c[:, 0] + c[:, 2] <= x1 - 1.0).all()
        assert (c[:, 1] - c[:, 2] >= y0 + 1.0).all() and (c[:, 1] + c[:, 2] <= 9.6 + 1e-9).all()
        # Nothing between the field's far edge and the goal: the exit side is open.
        assert (c[:, 1] < 9.6).all()
    assert BARN_GOAL[1] + 1.0 < y1  # the whole success disc is inside


def test_start_and_goal_are_clear_of_every_cylinder(barn_all):
    for spec in barn_all:
        c = spec.circles
        for p in (BARN_START[:2], BARN_GOAL):
            clearance = np.hypot(c[:, 0] - p[0], c[:, 1] - p[1]) - c[:, 2]
            assert clearance.min() > 1.0, spec.name


@pytest.mark.parametrize("split, size", [("all", 300), ("train", 250), ("test", 50)])
def test_split_sizes(barn_dir, split, size):
    specs = load_barn(barn_dir, split)
    assert len(specs) == size
    indices = [s.meta["barn_index"] for s in specs]
    assert indices == sorted(indices)
    if split == "test":
        assert indices == list(range(0, 300, 6))
    if split == "train":
        assert all(n % 6 for n in indices)


def test_splits_partition_the_worlds():
    test, train = set(barn_split("test")), set(barn_split("train"))
    assert not test & train and test | train == set(barn_split("all")) == set(range(300))
    with pytest.raises(ValueError, match="split must be one of"):
        barn_split("val")


@pytest.mark.parametrize("index", [0, 6, 100, 299])
def test_path_length_matches_independent_computation(barn_dir, barn_all, index):
    expected = reference_length(barn_dir / "barn" / "path_files" / f"path_{index}.npy")
    assert barn_all[index].meta["barn_path_length_m"] == pytest.approx(expected, rel=1e-12)
    assert 10.0 <= expected <= 15.0  # at least the straight 10 m


def test_data_dir_may_be_the_barn_folder(barn_dir):
    spec = load_barn_world(barn_dir / "barn", 12)
    assert spec.to_dict() == load_barn_world(barn_dir, 12).to_dict()


def test_robot_profile_fits_every_reference_path(barn_all, barn_dir):
    """The disc passes along every reference path, mapped onto the cylinder lattice.

    The generating 30 x 30 grid sits on the cylinder lattice at x = -4.425 + 0.15 r, y = 5.175 + 0.15 c
    (the scorer's mapping is shifted, which is harmless for a length); on it each path keeps at least
    0.375 m from every cylinder surface.
    """
    assert JACKAL_CIRCUMSCRIBED_RADIUS <= BARN_ROBOT["radius"] < 0.375
    assert BARN_ROBOT["v_max"] == 2.0
    t = np.linspace(0.0, 1.0, 7)[:, None]
    for spec in barn_all:
        cells = np.load(barn_dir / "barn" / "path_files" / f"path_{spec.meta['barn_index']}.npy")
        xy = np.stack([-4.425 + 0.15 * cells[:, 0], 5.175 + 0.15 * cells[:, 1]], axis=1)
        pts = np.concatenate([xy[:-1, None] * (1 - t) + xy[1:, None] * t]).reshape(-1, 2)
        c = spec.circles
        clearance = np.hypot(pts[:, None, 0] - c[:, 0], pts[:, None, 1] - c[:, 1]) - c[:, 2]
        assert clearance.min() >= BARN_ROBOT["radius"], spec.name


# ---------------------------------------------------------------------------------------------
# The score.


@pytest.mark.parametrize(
    "success, time_s, length, expected",
    [
        (True, 5.0, 10.0, 0.5),  # OT = 5, T clipped up to 2 OT = 10
        (True, 10.0, 10.0, 0.5),
        (True, 25.0, 10.0, 0.2),
        (True, 40.0, 10.0, 0.125),
        (True, 50.0, 10.0, 0.125),  # T clipped down to 8 OT = 40
        (False, 25.0, 10.0, 0.0),
        (False, float("nan"), 10.0, 0.0),
        (1, 30.0, 12.0, 6.0 / 30.0),
    ],
    ids=["fast", "at_2OT", "mid", "at_8OT", "slow", "failure", "failure_nan_time", "int_success"],
)
def test_barn_score_known_values(success, time_s, length, expected):
    got = barn_score(success, time_s, length)
    assert isinstance(got, float)
    assert got == pytest.approx(expected, abs=1e-15)


def test_barn_score_vectorised():
    success = np.array([True, True, True, False])
    times = np.array([5.0, 25.0, 50.0, 25.0])
    got = barn_score(success, times, 10.0)
    assert got.shape == (4,)
    np.testing.assert_allclose(got, [0.5, 0.2, 0.125, 0.0])
    grid = barn_score(True, np.array([[20.0], [40.0]]), np.array([10.0, 20.0]))
    np.testing.assert_allclose(grid, [[0.25, 0.5], [0.125, 0.25]])


# ---------------------------------------------------------------------------------------------
# A small fake data folder for the error cases.

FAKE_CSV = (
    "# x,y,radius (gazebo world frame, metres)\n-1.000000,7.000000,0.075000\n-3.000000,8.000000,0.075000\n"
)
FAKE_PATH = np.array([[15, 0], [15, 10], [14, 29]], np.int64)


@pytest.fixture
def fake_dir(tmp_path) -> Path:
    """``tmp/barn`` with 300 two-cylinder worlds and three-cell paths."""
    (tmp_path / "barn" / "cylinders").mkdir(parents=True)
    (tmp_path / "barn" / "path_files").mkdir()
    for n in range(300):
        (tmp_path / "barn" / "cylinders" / f"world_{n}_cylinders.csv").write_text(FAKE_CSV, encoding="utf-8")
        np.save(tmp_path / "barn" / "path_files" / f"path_{n}.npy", FAKE_PATH)
    return tmp_path


def csv_of(fake_dir: Path, n: int) -> Path:
    return fake_dir / "barn" / "cylinders" / f"world_{n}_cylinders.csv"


def npy_of(fake_dir: Path, n: int) -> Path:
    return fake_dir / "barn" / "path_files" / f"path_{n}.npy"


def test_fake_folder_loads(fake_dir):
    specs = load_barn(fake_dir, "test")
    assert len(specs) == 50 and len(specs[0].circles) == 2
    assert specs[0].meta["barn_path_length_m"] == pytest.approx(barn_path_length(FAKE_PATH))


@pytest.mark.parametrize(
    "text, field, problem",
    [
        (FAKE_CSV + "1.0,2.0\n", "line 4", "expected 3 comma-separated values"),
        (FAKE_CSV + "1.0,2.0,0.075,4.0\n", "line 4", "got 4"),
        (FAKE_CSV + "1.0,abc,0.075\n", "line 4", "non-numeric"),
        (FAKE_CSV.replace("# x,y,radius (gazebo world frame, metres)\n", ""), "line 1", "missing header"),
        ("", "line 1", "missing header"),
        (FAKE_CSV + "-2.000000,8.0000", "line 4", "truncated"),
        (FAKE_CSV + "1.0,2.0,0.0\n", "line 4", "radius must be > 0"),
        (FAKE_CSV + "1.0,nan,0.075\n", "line 4", "not finite"),
        ("# x,y,radius\n\n", "(file)", "no cylinders"),
    ],
    ids=[
        "two_columns",
        "four_columns",
        "non_numeric",
        "no_header",
        "empty",
        "truncated",
        "zero_radius",
        "nan",
        "header_only",
    ],
)
def test_bad_csv(fake_dir, text, field, problem):
    path = csv_of(fake_dir, 6)
    path.write_text(text, encoding="utf-8")
    with pytest.raises(WorldError) as err:
        load_barn(fake_dir, "test")
    assert err.value.source == str(path)
    assert err.value.field == field
    assert problem in err.value.problem
    assert "\n" not in str(err.value) and str(path) in str(err.value)


def test_blank_lines_are_skipped(fake_dir):
    path = csv_of(fake_dir, 0)
    path.write_text(FAKE_CSV + "\n\n", encoding="utf-8")
    assert len(read_barn_cylinders(path)) == 2


def test_cylinder_on_the_start_is_rejected(fake_dir):
    path = csv_of(fake_dir, 0)
    path.write_text(FAKE_CSV + "-2.25,3.0,0.075\n", encoding="utf-8")
    with pytest.raises(WorldError, match=r"world_0_cylinders\.csv: start: .*inside or on circles\[2\]"):
        load_barn_world(fake_dir, 0)


def test_missing_files(fake_dir):
    csv_of(fake_dir, 12).unlink()
    with pytest.raises(
        WorldError, match=r"world_12_cylinders\.csv: \(file\): cannot read: FileNotFoundError"
    ):
        load_barn(fake_dir, "test")
    npy_of(fake_dir, 5).unlink()
    with pytest.raises(WorldError, match=r"path_5\.npy: \(file\): cannot read"):
        load_barn_world(fake_dir, 5)
    with pytest.raises(WorldError, match=r"\(path\): no BARN data here"):
        load_barn(fake_dir / "nowhere")


@pytest.mark.parametrize(
    "array, problem",
    [
        (np.array([1, 2, 3], np.int64), "expected shape (n, 2)"),
        (np.zeros((4, 3), np.int64), "expected shape (n, 2)"),
        (np.zeros((0, 2), np.int64), "expected shape (n, 2)"),
        (np.zeros((4, 2), np.float64), "expected integer grid cells"),
        (np.array([[0, 0], [30, 5]], np.int64), "row 1: cell [30, 5] is outside"),
        (np.array([[0, -1]], np.int64), "row 0: cell [0, -1] is outside"),
    ],
    ids=["1d", "three_columns", "empty", "float", "row_too_big", "negative"],
)
def test_bad_path_file(fake_dir, array, problem):
    path = npy_of(fake_dir, 6)
    np.save(path, array)
    with pytest.raises(WorldError) as err:
        load_barn(fake_dir, "test")
    assert err.value.source == str(path) and err.value.field == "(npy)"
    assert problem in err.value.problem


def test_garbage_npy(fake_dir):
    path = npy_of(fake_dir, 0)
    path.write_bytes(b"not an npy file")
    with pytest.raises(WorldError, match=r"path_0\.npy: \(npy\): not a readable \.npy array"):
        read_barn_path(path)


def test_bad_index(fake_dir):
    for index in (-1, 300, 1.0, True):
        with pytest.raises(ValueError, match="BARN world index"):
            load_barn_world(fake_dir, index)
