"""MovingAI loader: hand-counted merges on small maps, the shipped maps, scenarios and bad files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from turnpoint_jax.movingai import (
    cell_centre,
    cell_edges,
    grid_to_segments,
    load_movingai,
    load_movingai_map,
    load_scenarios,
)
from turnpoint_jax.world import WorldError, world_from_dict

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
MOVINGAI = DATA / "movingai"
SHIPPED_MAPS = ["dao/arena.map", "room/8room_000.map", "random/random512-10-0.map"]


@pytest.fixture(scope="module")
def movingai_dir() -> Path:
    if not MOVINGAI.is_dir():
        pytest.skip(f"MovingAI data not found at {MOVINGAI} (see docs/data.md)")
    return MOVINGAI


def write_map(tmp_path: Path, rows: list[str], name: str = "test.map", newline: str = "\n") -> Path:
    text = (
        newline.join(["type octile", f"height {len(rows)}", f"width {len(rows[0])}", "map", *rows]) + newline
    )
    path = tmp_path / name
    path.write_text(text, encoding="ascii", newline="")
    return path


def grid(rows: list[str]) -> np.ndarray:
    return np.array([[ch == "@" for ch in row] for row in rows])


def as_set(segs: np.ndarray) -> set:
    return {tuple(np.round(s.ravel(), 9)) for s in segs}


# ---------------------------------------------------------------------------------------------
# Merging, on maps counted by hand (mpc = 1, y = H - row).


def test_single_blocked_cell():
    blocked = grid(["...", ".@.", "..."])
    inner = grid_to_segments(blocked, 1.0, border=False)
    assert as_set(inner) == {
        (1, 2, 2, 2),  # top of the cell, y = 3 - 1
        (1, 1, 2, 1),  # bottom
        (1, 1, 1, 2),  # left
        (2, 1, 2, 2),  # right
    }
    assert len(grid_to_segments(blocked, 1.0)) == 8  # plus one border run per side


@pytest.mark.parametrize(
    "rows, inner, with_border",
    [
        (["...", ".@.", "..."], 4, 8),
        (["....", ".@@.", "...."], 4, 8),  # 2 x 1 block: top and bottom merge to length 2
        (["....", ".@..", ".@@.", "...."], 6, 10),  # L-shape
        (["...", "...", "..."], 0, 4),  # free map: only the border
        (["@@", "@@"], 0, 0),  # nothing free, nothing to bound
        (["@.@", ".@.", "@.@"], 4, 8),  # 3 x 3 checkerboard: each interior line is one run
        (["@.@.", ".@.@", "@.@.", ".@.@"], 6, 14),  # 4 x 4: 6 full lines, 2 border runs per side
        (["@..", "...", "..@"], 4, 8),  # blocked corners: their border edges are not walls
    ],
    ids=["single", "block_2x1", "l_shape", "free", "all_blocked", "checker3", "checker4", "corners"],
)
def test_merge_counts(rows, inner, with_border):
    blocked = grid(rows)
    assert len(grid_to_segments(blocked, 1.0, border=False)) == inner
    assert len(grid_to_segments(blocked, 1.0, border=True)) == with_border


def test_free_map_border_is_the_rectangle():
    segs = grid_to_segments(np.zeros((3, 5), bool), 0.5)
    assert as_set(segs) == {(0, 1.5, 2.5, 1.5), (0, 0, 2.5, 0), (0, 0, 0, 1.5), (2.5, 0, 2.5, 1.5)}


def test_metres_per_cell_scales():
    blocked = grid(["....", ".@..", ".@@.", "...."])
    np.testing.assert_allclose(grid_to_segments(blocked, 0.25), 0.25 * grid_to_segments(blocked, 1.0))
    with pytest.raises(ValueError, match="metres_per_cell"):
        grid_to_segments(blocked, 0.0)


@settings(max_examples=60, deadline=None)
@given(hnp.arrays(bool, hnp.array_shapes(min_dims=2, max_dims=2, min_side=1, max_side=9)), st.booleans())
def test_merged_segments_cover_exactly_the_cell_edges(blocked, border):
    """Cutting the segments back into unit edges gives the boundary edges, each once; runs are maximal."""
    segs = grid_to_segments(blocked, 1.0, border=border)
    horizontal, vertical = cell_edges(blocked, border=border)
    H = blocked.shape[0]
    got_h, got_v = np.zeros_like(horizontal, int), np.zeros_like(vertical, int)
    for (x0, y0), (x1, y1) in segs:
        if y0 == y1:
            assert x1 > x0
            got_h[H - int(y0), int(x0) : int(x1)] += 1
        else:
            assert x0 == x1 and y1 > y0
            got_v[H - int(y1) : H - int(y0), int(x0)] += 1
    np.testing.assert_array_equal(got_h, horizontal.astype(int))
    np.testing.assert_array_equal(got_v, vertical.astype(int))
    ends = [((float(x0), float(y0)), (float(x1), float(y1)), y0 == y1) for (x0, y0), (x1, y1) in segs]
    starts = {(a, flat) for a, _, flat in ends}
    assert not any((b, flat) in starts for _, b, flat in ends)  # no run continues another


# ---------------------------------------------------------------------------------------------
# Map files.


def test_map_file_round_trip(tmp_path):
    rows = ["..@.T", "GSOW.", "....."]
    blocked = load_movingai_map(write_map(tmp_path, rows))
    assert blocked.dtype == bool and blocked.shape == (3, 5)
    np.testing.assert_array_equal(blocked, [[0, 0, 1, 0, 1], [0, 0, 1, 1, 0], [0, 0, 0, 0, 0]])


def test_crlf_map(tmp_path):
    rows = ["..@", "..."]
    assert load_movingai_map(write_map(tmp_path, rows, newline="\r\n")).sum() == 1


HEADER = ["type octile", "height 2", "width 3", "map"]


@pytest.mark.parametrize(
    "lines, field, problem",
    [
        ([], "line 1", "expected 'type octile', got an empty file"),
        (["type tile", *HEADER[1:], "...", "..."], "line 1", "expected 'type octile'"),
        (["height 2", "width 3", "map", "...", "..."], "line 1", "expected 'type octile'"),
        (["type octile", "height two", "width 3", "map", "...", "..."], "line 2", "is not an integer"),
        (["type octile", "height 0", "width 3", "map"], "line 2", "height must be >= 1"),
        (
            ["type octile", "width 3", "height 2", "map", "...", "..."],
            "line 2",
            "expected 'height <positive int>'",
        ),
        (["type octile", "height 2", "map", "...", "..."], "line 3", "expected 'width <positive int>'"),
        (["type octile", "height 2", "width 3", "...", "..."], "line 4", "expected 'map'"),
        ([*HEADER, "...", ".."], "line 6", "map row has 2 characters, expected 3"),
        ([*HEADER, "....", "..."], "line 5", "map row has 4 characters, expected 3"),
        ([*HEADER, "...", ".x."], "line 6", "column 2: character 'x' is not one of"),
        ([*HEADER, "..."], "line 6", "end of file after 1 of 2 map rows"),
        ([*HEADER, "...", "...", "..."], "line 7", "text after the 2 map rows"),
    ],
    ids=[
        "empty",
        "wrong_type",
        "no_type",
        "height_word",
        "height_zero",
        "swapped",
        "no_width",
        "no_map_line",
        "short_row",
        "long_row",
        "bad_char",
        "too_few_rows",
        "extra_row",
    ],
)
def test_bad_map_header_and_rows(tmp_path, lines, field, problem):
    path = tmp_path / "bad.map"
    path.write_text("\n".join(lines) + ("\n" if lines else ""), encoding="ascii")
    with pytest.raises(WorldError) as err:
        load_movingai_map(path)
    assert err.value.source == str(path) and err.value.field == field
    assert problem in err.value.problem


def test_trailing_blank_lines_are_fine(tmp_path):
    path = tmp_path / "ok.map"
    path.write_text("\n".join([*HEADER, "...", "..."]) + "\n\n\n", encoding="ascii")
    assert load_movingai_map(path).shape == (2, 3)


def test_missing_and_non_ascii_map(tmp_path):
    with pytest.raises(WorldError, match=r"nope\.map: \(file\): cannot read"):
        load_movingai_map(tmp_path / "nope.map")
    path = tmp_path / "bin.map"
    path.write_bytes("\n".join([*HEADER, "...", ".é."]).encode())
    with pytest.raises(WorldError, match=r"line 6: non-ASCII"):
        load_movingai_map(path)


# ---------------------------------------------------------------------------------------------
# Scenario files.


def write_scen(tmp_path: Path, lines: list[str], name: str = "test.map.scen") -> Path:
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n", encoding="ascii")
    return path


def test_scenarios_parse(tmp_path):
    path = write_scen(
        tmp_path, ["version 1", "0\tt.map\t4\t3\t0\t0\t3\t2\t3.82842712", "", "2\tt.map\t4\t3\t1\t1\t1\t1\t0"]
    )
    s = load_scenarios(path)
    assert len(s) == 2
    assert s[0] == {
        "index": 0,
        "line": 2,
        "bucket": 0,
        "map": "t.map",
        "width": 4,
        "height": 3,
        "start": (0, 0),
        "goal": (3, 2),
        "optimal_length": 3.82842712,
    }
    assert s[1]["index"] == 1 and s[1]["line"] == 4 and s[1]["bucket"] == 2
    assert load_scenarios(write_scen(tmp_path, ["version 1.0"])) == []


GOOD = "0\tt.map\t4\t3\t0\t0\t3\t2\t3.5"


@pytest.mark.parametrize(
    "lines, field, problem",
    [
        ([GOOD], "line 1", "expected 'version 1'"),
        (["version 2", GOOD], "line 1", "unsupported version '2'"),
        (["version 1", "0 t.map 4 3 0 0 3 2 3.5"], "line 2", "expected 9 tab-separated fields"),
        (["version 1", GOOD, GOOD.rsplit("\t", 1)[0]], "line 3", "got 8"),
        (["version 1", GOOD.replace("\t0\t0\t", "\tx\t0\t")], "line 2", "start x 'x' is not an integer"),
        (["version 1", GOOD.replace("\t0\t0\t", "\t-1\t0\t")], "line 2", "start x must be >= 0"),
        (
            ["version 1", GOOD.replace("\t3\t2\t", "\t4\t2\t")],
            "line 2",
            "goal (4, 2) is outside the 4 x 3 map",
        ),
        (["version 1", GOOD.replace("\t3\t2\t", "\t3\t3\t")], "line 2", "goal (3, 3) is outside"),
        (
            ["version 1", GOOD.replace("3.5", "-1")],
            "line 2",
            "optimal length '-1' is not a finite number >= 0",
        ),
        (["version 1", GOOD.replace("3.5", "nan")], "line 2", "is not a finite number"),
        (["version 1", GOOD.replace("3.5", "long")], "line 2", "is not a finite number"),
        (["version 1", GOOD.replace("0\tt.map", "b\tt.map")], "line 2", "bucket 'b' is not an integer"),
    ],
    ids=[
        "no_version",
        "version_2",
        "spaces",
        "eight_fields",
        "non_int",
        "negative",
        "x_outside",
        "y_outside",
        "negative_length",
        "nan_length",
        "word_length",
        "bad_bucket",
    ],
)
def test_bad_scenarios(tmp_path, lines, field, problem):
    path = write_scen(tmp_path, lines)
    with pytest.raises(WorldError) as err:
        load_scenarios(path)
    assert err.value.source == str(path) and err.value.field == field
    assert problem in err.value.problem


# ---------------------------------------------------------------------------------------------
# Worlds from a small map.


@pytest.fixture
def small(tmp_path) -> Path:
    map_path = write_map(tmp_path, ["....", ".@..", "...."], name="small.map")
    write_scen(
        tmp_path,
        [
            "version 1",
            "0\tsmall.map\t4\t3\t0\t0\t3\t2\t3.82842712",
            "1\tsmall.map\t4\t3\t0\t2\t3\t0\t3.82842712",
            "1\tsmall.map\t4\t3\t2\t1\t2\t1\t0",
        ],
        name="small.map.scen",
    )
    return map_path


def test_small_worlds(small):
    specs = load_movingai(small, metres_per_cell=0.5)
    assert [s.name for s in specs] == ["small_0000", "small_0001", "small_0002"]
    a = specs[0]
    assert a.bounds == (0.0, 0.0, 2.0, 1.5)
    assert a.start[:2] == pytest.approx((0.25, 1.25))  # cell (0, 0) is top-left: y up
    assert a.goal == pytest.approx((1.75, 0.25))
    assert a.start[2] == pytest.approx(math.atan2(-1.0, 1.5))
    assert a.goal_radius == 0.5
    assert len(a.walls) == 4 and len(a.segments()) == 8 and len(a.circles) == 0
    assert a.meta == {
        "suite": "movingai",
        "map": "small",
        "scenario_index": 0,
        "bucket": 0,
        "start_cell": [0, 0],
        "goal_cell": [3, 2],
        "metres_per_cell": 0.5,
        "optimal_length_cells": 3.82842712,
        "optimal_length_m": 0.5 * 3.82842712,
    }
    assert all(s.walls is a.walls for s in specs) and not a.walls.flags.writeable
    for s in specs:
        assert world_from_dict(s.to_dict()).to_dict() == s.to_dict()


def test_first_and_count(small):
    assert [s.name for s in load_movingai(small, first=1)] == ["small_0001", "small_0002"]
    assert [s.name for s in load_movingai(small, first=1, count=1)] == ["small_0001"]
    assert load_movingai(small, count=0) == []
    for bad in (
        {"first": -1},
        {"count": -2},
        {"count": 1.5},
        {"metres_per_cell": -1.0},
        {"goal_radius": 0.0},
    ):
        with pytest.raises(ValueError):
            load_movingai(small, **bad)


def test_scenario_for_another_map_or_a_blocked_cell(small, tmp_path):
    scen = write_scen(tmp_path, ["version 1", "0\tsmall.map\t5\t3\t0\t0\t3\t2\t1"], name="other.scen")
    with pytest.raises(
        WorldError, match=r"other\.scen: line 2: scenario is for a 5 x 3 map, but small\.map is 4 x 3"
    ):
        load_movingai(small, scen)
    scen = write_scen(tmp_path, ["version 1", "0\tsmall.map\t4\t3\t0\t0\t1\t1\t1"], name="blocked.scen")
    with pytest.raises(WorldError, match=r"blocked\.scen: line 2: goal cell \(1, 1\) is blocked"):
        load_movingai(small, scen)


# ---------------------------------------------------------------------------------------------
# The shipped maps.


def test_arena_segments(movingai_dir):
    blocked = load_movingai_map(movingai_dir / "dao" / "arena.map")
    assert blocked.shape == (49, 49)
    segs = grid_to_segments(blocked, 1.0)
    horizontal, vertical = cell_edges(blocked)
    n_edges = int(horizontal.sum() + vertical.sum())
    assert len(segs) < n_edges / 2
    d = segs[:, 1] - segs[:, 0]
    assert ((d[:, 0] == 0) ^ (d[:, 1] == 0)).all()  # axis-aligned
    assert (np.abs(d).sum(axis=1) > 0).all()  # non-zero length
    assert np.abs(d).sum() == n_edges  # merging keeps the total length
    assert segs.min() >= 0 and segs.max() <= 49


def test_arena_scenarios(movingai_dir):
    path = movingai_dir / "dao" / "arena.map.scen"
    lines = path.read_text(encoding="ascii").splitlines()
    scenarios = load_scenarios(path)
    assert len(scenarios) == sum(1 for line in lines[1:] if line.strip())
    first = lines[1].split("\t")
    assert scenarios[0]["start"] == (int(first[4]), int(first[5]))
    assert scenarios[0]["goal"] == (int(first[6]), int(first[7]))
    assert scenarios[0]["optimal_length"] == float(first[8])


def test_arena_worlds(movingai_dir):
    specs = load_movingai(movingai_dir / "dao" / "arena.map")
    scenarios = load_scenarios(movingai_dir / "dao" / "arena.map.scen")
    assert len(specs) == len(scenarios)
    for spec, s in zip(specs, scenarios, strict=True):
        assert spec.name == f"arena_{s['index']:04d}"
        assert spec.start[:2] == pytest.approx(cell_centre(*s["start"], 49, 0.1))
        assert spec.meta["optimal_length_m"] == pytest.approx(0.1 * s["optimal_length"])
        assert spec.bounds == pytest.approx((0.0, 0.0, 4.9, 4.9))
    for spec in specs[::10]:
        assert world_from_dict(spec.to_dict()).to_dict() == spec.to_dict()
    # Start and goal are cell centres of free cells: half a cell from every wall.
    a, b = specs[0].walls[:, 0], specs[0].walls[:, 1]
    for spec in specs:
        for p in (np.asarray(spec.start[:2]), np.asarray(spec.goal)):
            t = np.clip(np.einsum("ij,ij->i", p - a, b - a) / np.einsum("ij,ij->i", b - a, b - a), 0, 1)
            dist = np.linalg.norm(p - (a + t[:, None] * (b - a)), axis=1)
            assert dist.min() >= 0.05 - 1e-9


@pytest.mark.parametrize("name", SHIPPED_MAPS)
def test_shipped_maps_merge_and_load(movingai_dir, name):
    blocked = load_movingai_map(movingai_dir / name)
    segs = grid_to_segments(blocked, 0.1)
    horizontal, vertical = cell_edges(blocked)
    assert len(segs) < int(horizontal.sum() + vertical.sum())
    specs = load_movingai(movingai_dir / name, count=5)
    assert len(specs) == 5 and specs[0].meta["map"] == Path(name).stem
