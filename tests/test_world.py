"""World format v1: parsing, validation messages, saving, packing and the shipped suites."""

from __future__ import annotations

import json
import math
import os
import pickle
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from turnpoint_jax.world import (
    PAD_CIRCLE,
    PAD_SEGMENT,
    WorldError,
    WorldSpec,
    batch_capacities,
    builtin_suite_dir,
    expand_world_args,
    list_builtin_suites,
    load_world,
    pack_worlds,
    save_world,
    to_world,
    world_from_dict,
)

REPO = Path(__file__).resolve().parents[1]
SHIPPED = sorted(REPO.glob("worlds/*/*.json"))


def base_world(**changes) -> dict:
    """A valid world (the format example of the module docstring) with ``changes`` applied."""
    d = {
        "name": "paper_1a",
        "bounds": [0.0, 0.0, 10.0, 8.0],
        "start": [3.0, 7.0, 0.0],
        "goal": [9.0, 4.0],
        "obstacles": [[[4.3, 5.5], [4.9, 5.5], [4.9, 7.1], [4.3, 7.1]]],
        "circles": [[6.0, 2.0, 0.3]],
        "walls": [[[1.0, 1.0], [1.0, 3.0]]],
    }
    d.update(changes)
    return {k: v for k, v in d.items() if v is not ...}


def write_json_text(tmp_path: Path, text: str, name: str = "bad_world.json") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


# ---------------------------------------------------------------------------------------------
# Parsing.


def test_round_trip_through_dict_and_file(tmp_path):
    spec = world_from_dict(base_world(description="example", goal_radius=0.2))
    d = spec.to_dict()
    assert d == {
        "name": "paper_1a",
        "description": "example",
        "bounds": [0.0, 0.0, 10.0, 8.0],
        "start": [3.0, 7.0, 0.0],
        "goal": [9.0, 4.0],
        "goal_radius": 0.2,
        "obstacles": [[[4.3, 5.5], [4.9, 5.5], [4.9, 7.1], [4.3, 7.1]]],
        "circles": [[6.0, 2.0, 0.3]],
        "walls": [[[1.0, 1.0], [1.0, 3.0]]],
    }
    assert world_from_dict(d).to_dict() == d
    path = tmp_path / "w.json"
    save_world(spec, path)
    loaded = load_world(path)
    assert loaded.to_dict() == d
    assert loaded.source == str(path)
    assert json.loads(path.read_text()) == d


def test_batch_capacities_round_the_largest_counts_up_to_a_step_of_16():
    room = {"bounds": [0, 0, 10, 10], "start": [1, 1, 0], "goal": [9, 9]}
    bare = world_from_dict({**room, "name": "bare"})  # 4 boundary walls, no circle
    full = world_from_dict({
        **room,
        "name": "full",
        "circles": [[2 + 0.3 * i, 5, 0.1] for i in range(20)],
        "walls": [[[1, 2 + 0.5 * i], [1.2, 2 + 0.5 * i]] for i in range(13)],  # 4 + 13 = 17 segments
    })  # fmt: skip
    assert batch_capacities([bare]) == (16, 16)  # at least one step, even with no circle
    assert batch_capacities([bare, full]) == (32, 32)  # 17 segments and 20 circles: the next step


def test_spec_fields_and_defaults():
    spec = world_from_dict(base_world(obstacles=..., circles=..., walls=...))
    assert isinstance(spec, WorldSpec)
    assert spec.goal_radius == 0.1
    assert spec.description == ""
    assert spec.source == "<dict>"
    assert spec.obstacles == ()
    assert spec.circles.shape == (0, 3) and spec.circles.dtype == np.float64
    assert spec.walls.shape == (0, 2, 2)
    assert spec.segments().shape == (4, 2, 2)


def test_spec_arrays_are_read_only():
    spec = world_from_dict(base_world())
    with pytest.raises(ValueError):
        spec.circles[0, 0] = 1.0
    with pytest.raises(ValueError):
        spec.obstacles[0][0, 0] = 1.0


def test_heading_defaults_to_facing_the_goal():
    spec = world_from_dict(base_world(start=[3.0, 7.0], goal=[9.0, 4.0]))
    # atan2(4 - 7, 9 - 3) = atan2(-3, 6) = -atan(1/2)
    assert spec.start == (3.0, 7.0, pytest.approx(-0.4636476090008061, abs=1e-15))
    spec = world_from_dict(base_world(start=[4.5, 7.6], goal=[9.5, 4.0], obstacles=...))
    assert spec.start[2] == pytest.approx(-math.atan(3.6 / 5.0), abs=1e-12)


def test_explicit_heading_is_kept():
    spec = world_from_dict(base_world(start=[3.0, 7.0, 2.5]))
    assert spec.start == (3.0, 7.0, 2.5)


def test_segments_of_a_known_world():
    d = base_world(
        obstacles=[
            [[4.3, 5.5], [4.9, 5.5], [4.9, 7.1], [4.3, 7.1]],  # 4 edges
            [[6.0, 4.0], [7.0, 4.0], [6.5, 5.0]],  # 3 edges
        ],
        walls=[[[1.0, 1.0], [1.0, 3.0]], [[2.0, 1.0], [3.0, 1.0]]],  # 2 walls
    )
    segs = world_from_dict(d).segments()
    assert segs.shape == (4 + 4 + 3 + 2, 2, 2)
    np.testing.assert_array_equal(
        segs[:4],
        [[[0, 0], [10, 0]], [[10, 0], [10, 8]], [[10, 8], [0, 8]], [[0, 8], [0, 0]]],
    )
    np.testing.assert_array_equal(segs[4], [[4.3, 5.5], [4.9, 5.5]])
    np.testing.assert_array_equal(segs[7], [[4.3, 7.1], [4.3, 5.5]])  # closing edge
    np.testing.assert_array_equal(segs[10], [[6.5, 5.0], [6.0, 4.0]])  # closing edge
    np.testing.assert_array_equal(segs[11:], d["walls"])


@settings(max_examples=100, deadline=None)
@given(
    n=st.integers(3, 12),
    cx=st.floats(3.0, 7.0),
    cy=st.floats(2.0, 6.0),
    r=st.floats(0.05, 1.0),
    phase=st.floats(0.0, 2.0 * math.pi),
)
def test_regular_polygons_round_trip(n, cx, cy, r, phase):
    a = phase + 2.0 * math.pi * np.arange(n) / n
    vertices = np.stack([cx + r * np.cos(a), cy + r * np.sin(a)], -1).tolist()
    d = base_world(start=[1.0, 1.0], goal=[9.0, 7.5], obstacles=[vertices], circles=..., walls=...)
    spec = world_from_dict(d)
    assert len(spec.segments()) == 4 + n
    assert world_from_dict(json.loads(json.dumps(spec.to_dict()))).to_dict() == spec.to_dict()


def test_extension_and_comment_keys_are_ignored():
    spec = world_from_dict(base_world(**{"x-author": "me", "_comment": [1, 2]}))
    assert "x-author" not in spec.to_dict() and "_comment" not in spec.to_dict()


def test_either_polygon_orientation_is_accepted():
    cw = [[4.3, 5.5], [4.3, 7.1], [4.9, 7.1], [4.9, 5.5]]
    assert len(world_from_dict(base_world(obstacles=[cw])).segments()) == 9


def test_world_error_is_a_value_error_and_pickles():
    e = WorldError("a.json", "goal", "is bad")
    assert isinstance(e, ValueError)
    assert str(e) == "a.json: goal: is bad"
    e2 = pickle.loads(pickle.dumps(e))
    assert str(e2) == str(e) and e2.field == "goal"


# ---------------------------------------------------------------------------------------------
# Validation: every case names the file and the field, in one line.

SQUARE = [[4.3, 5.5], [4.9, 5.5], [4.9, 7.1], [4.3, 7.1]]

BAD_WORLDS = [
    # (id, JSON text or dict, field, a piece of the problem)
    ("malformed-json", '{"name": "a",\n  "bounds": [0, 0, 10, 8],,}', "(json)", "line 2"),
    ("duplicate-key", '{"name": "a", "name": "b"}', "(json)", "duplicate key 'name'"),
    ("top-level-array", "[1, 2, 3]", "(top level)", "expected an object"),
    ("missing-name", base_world(name=...), "name", "missing"),
    ("missing-bounds", base_world(bounds=...), "bounds", "missing"),
    ("missing-start", base_world(start=...), "start", "missing"),
    ("missing-goal", base_world(goal=...), "goal", "missing"),
    ("unknown-key", base_world(obstacle=[]), "obstacle", "did you mean 'obstacles'?"),
    ("unknown-key-far", base_world(colour="red"), "colour", "known keys: name,"),
    ("name-not-string", base_world(name=3), "name", "non-empty string"),
    ("name-empty", base_world(name=" "), "name", "must be a non-empty string"),
    ("description-not-string", base_world(description=1), "description", "string"),
    ("string-number", base_world(bounds=[0, 0, "10", 8]), "bounds[2]", "expected a number"),
    ("bool-number", base_world(goal=[True, 4.0]), "goal[0]", "got bool"),
    ("null-number", base_world(goal=[None, 4.0]), "goal[0]", "got null"),
    ("bounds-not-array", base_world(bounds="0 0 10 8"), "bounds", "expected an array"),
    (
        "nan",
        '{"name": "a", "bounds": [0, 0, 10, 8], "start": [NaN, 1], "goal": [5, 5]}',
        "start[0]",
        "not finite",
    ),
    (
        "infinity",
        '{"name": "a", "bounds": [0, 0, 10, Infinity], "start": [1, 1], "goal": [5, 5]}',
        "bounds[3]",
        "not finite",
    ),
    (
        "overflowing-float",
        '{"name": "a", "bounds": [0, 0, 10, 8], "start": [1, 1], "goal": [1e400, 5]}',
        "goal[0]",
        "not finite",
    ),
    ("overflowing-int", base_world(circles=[[6.0, 2.0, 10**400]]), "circles[0][2]", "too large"),
    ("bounds-length", base_world(bounds=[0, 0, 10]), "bounds", "has 3 numbers, needs 4"),
    ("start-length-4", base_world(start=[3, 7, 0, 1]), "start", "needs 2 or 3"),
    ("start-length-1", base_world(start=[3]), "start", "needs 2 or 3"),
    ("goal-length", base_world(goal=[9, 4, 0]), "goal", "needs 2"),
    ("circle-length", base_world(circles=[[6, 2]]), "circles[0]", "needs 3"),
    ("wall-points", base_world(walls=[[[1, 1], [1, 2], [1, 3]]]), "walls[0]", "needs 2"),
    ("wall-point-length", base_world(walls=[[[1, 1, 0], [1, 2]]]), "walls[0][0]", "needs 2"),
    ("obstacles-not-array", base_world(obstacles={"a": 1}), "obstacles", "expected an array"),
    (
        "polygon-2-vertices",
        base_world(obstacles=[SQUARE, [[1, 1], [2, 2]]]),
        "obstacles[1]",
        "polygon has 2 vertices, needs at least 3",
    ),
    (
        "polygon-vertex-length",
        base_world(obstacles=[[[1, 1], [2, 1], [2]]]),
        "obstacles[0][2]",
        "has 1 number, needs 2",
    ),
    (
        "polygon-bowtie",
        base_world(obstacles=[[[6, 1], [7, 2], [7, 1], [6, 2]]]),
        "obstacles[0]",
        "self-intersecting",
    ),
    (
        "polygon-crossing",
        base_world(obstacles=[[[6, 1], [8, 1], [6, 2], [8, 3]]]),
        "obstacles[0]",
        "self-intersecting",
    ),
    (
        "polygon-touching",
        base_world(obstacles=[[[6, 1], [8, 1], [8, 3], [7, 1], [6, 3]]]),
        "obstacles[0]",
        "self-intersecting",
    ),
    ("polygon-collinear", base_world(obstacles=[[[6, 1], [7, 1], [8, 1]]]), "obstacles[0]", "zero area"),
    (
        "polygon-folds-back",
        base_world(obstacles=[[[6, 1], [8, 1], [8, 2], [8, 1.5]]]),
        "obstacles[0]",
        "folds back",
    ),
    (
        "polygon-repeated-vertex",
        base_world(obstacles=[[[6, 1], [7, 1], [7, 1], [7, 2]]]),
        "obstacles[0]",
        "coincide",
    ),
    ("wall-zero-length", base_world(walls=[[[1, 1], [1, 1]]]), "walls[0]", "zero length"),
    ("circle-radius-zero", base_world(circles=[[6, 2, 0]]), "circles[0]", "radius must be > 0"),
    ("circle-radius-negative", base_world(circles=[[6, 2, -0.5]]), "circles[0]", "radius"),
    ("bounds-x-order", base_world(bounds=[10, 0, 10, 8]), "bounds", "xmin"),
    ("bounds-y-order", base_world(bounds=[0, 8, 10, 0]), "bounds", "ymin"),
    ("goal-radius-zero", base_world(goal_radius=0), "goal_radius", "must be > 0"),
    ("goal-radius-string", base_world(goal_radius="0.1"), "goal_radius", "expected a number"),
    ("start-outside-bounds", base_world(start=[11, 7]), "start", "not strictly inside the bounds"),
    ("goal-outside-bounds", base_world(goal=[9, -1]), "goal", "not strictly inside the bounds"),
    ("start-on-bounds", base_world(start=[0, 7]), "start", "not strictly inside the bounds"),
    ("start-in-polygon", base_world(start=[4.6, 6.0]), "start", "inside or on obstacles[0]"),
    ("goal-on-polygon-edge", base_world(goal=[4.6, 5.5]), "goal", "inside or on obstacles[0]"),
    ("goal-in-circle", base_world(goal=[6.1, 2.1]), "goal", "inside or on circles[0]"),
    ("goal-on-wall", base_world(goal=[1.0, 2.0]), "goal", "on walls[0]"),
    ("start-on-wall-end", base_world(start=[1.0, 3.0 + 1e-10]), "start", "on walls[0]"),
]


@pytest.mark.parametrize(
    ("world", "field", "problem"), [c[1:] for c in BAD_WORLDS], ids=[c[0] for c in BAD_WORLDS]
)
def test_invalid_world_names_file_and_field(tmp_path, world, field, problem):
    text = world if isinstance(world, str) else json.dumps(world)
    path = write_json_text(tmp_path, text)
    with pytest.raises(WorldError) as info:
        load_world(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: {field}: "), message
    assert problem in message, message
    assert info.value.field == field


def test_tuples_are_arrays_in_a_dict():
    d = base_world(bounds=(0.0, 0.0, 10.0, 8.0), start=(3.0, 7.0), obstacles=(tuple(SQUARE),))
    assert world_from_dict(d).bounds == (0.0, 0.0, 10.0, 8.0)


def test_non_string_key_in_a_dict():
    d = base_world()
    d[3] = "x"
    with pytest.raises(WorldError, match=r"^<dict>: 3: keys must be strings"):
        world_from_dict(d)


def test_numpy_numbers_are_numbers():
    d = base_world(goal=[np.float64(9.0), np.int64(4)], goal_radius=np.float32(0.25))
    spec = world_from_dict(d)
    assert spec.goal == (9.0, 4.0) and spec.goal_radius == 0.25
    with pytest.raises(WorldError, match="goal\\[0\\]: expected a number, got bool"):
        world_from_dict(base_world(goal=[np.bool_(True), 4.0]))


def test_dict_errors_name_the_source():
    with pytest.raises(WorldError, match=r"^worlds/a\.json: obstacles\[0\]: polygon has 2 vertices"):
        world_from_dict(base_world(obstacles=[[[1, 1], [2, 2]]]), source="worlds/a.json")


def test_unreadable_file(tmp_path):
    missing = tmp_path / "nope.json"
    with pytest.raises(WorldError, match=r"nope\.json: \(file\): cannot read"):
        load_world(missing)
    bad = tmp_path / "latin1.json"
    bad.write_bytes(b'{"name": "\xe9"}')
    with pytest.raises(WorldError, match=r"latin1\.json: \(file\): cannot read"):
        load_world(bad)


# ---------------------------------------------------------------------------------------------
# Packing.


def _specs():
    small = world_from_dict(base_world(obstacles=..., circles=..., walls=...))  # 4 segments, 0 circles
    big = world_from_dict(base_world(circles=[[6.0, 2.0, 0.3], [7.0, 2.0, 0.2]]))  # 9, 2
    return small, big


def test_to_world_shapes_and_dtypes():
    _, big = _specs()
    w = to_world(big)
    assert w.segments.shape == (9, 2, 2) and w.segments.dtype == np.float32
    assert w.segment_valid.shape == (9,) and w.segment_valid.dtype == bool
    assert bool(w.segment_valid.all())
    assert w.circles.shape == (2, 3) and w.circle_valid.shape == (2,)
    assert w.start.shape == (3,) and w.goal.shape == (2,) and w.bounds.shape == (4,)
    assert w.goal_radius.shape == () and w.goal_radius.dtype == np.float32
    np.testing.assert_allclose(w.start, big.start, rtol=1e-6)
    np.testing.assert_allclose(w.segments, big.segments(), rtol=1e-6)


def test_to_world_never_has_empty_axes():
    small, _ = _specs()
    w = to_world(small)
    assert w.circles.shape == (1, 3)
    assert not bool(w.circle_valid.any())
    np.testing.assert_array_equal(w.circles[0], PAD_CIRCLE)


def test_pack_worlds_shapes_masks_and_padding():
    small, big = _specs()
    w = pack_worlds([small, big, small])
    assert w.segments.shape == (3, 9, 2, 2)
    assert w.circles.shape == (3, 2, 3)
    assert w.start.shape == (3, 3) and w.goal.shape == (3, 2)
    assert w.goal_radius.shape == (3,) and w.bounds.shape == (3, 4)
    np.testing.assert_array_equal(w.segment_valid.sum(axis=1), [4, 9, 4])
    np.testing.assert_array_equal(w.circle_valid.sum(axis=1), [0, 2, 0])
    np.testing.assert_array_equal(w.segment_valid[0], [True] * 4 + [False] * 5)
    for leaf in w:
        assert np.all(np.isfinite(np.asarray(leaf, np.float64)))
    padded = np.asarray(w.segments)[~np.asarray(w.segment_valid)]
    np.testing.assert_array_equal(padded, np.broadcast_to(PAD_SEGMENT, padded.shape))
    padded = np.asarray(w.circles)[~np.asarray(w.circle_valid)]
    np.testing.assert_array_equal(padded, np.broadcast_to(PAD_CIRCLE, padded.shape))


def test_padding_lies_outside_every_world():
    (x0, y0), (x1, y1) = PAD_SEGMENT
    assert x1 - x0 == 1.0 and y1 == y0  # a short unit segment, never degenerate
    for path in SHIPPED:
        xmin, ymin, xmax, ymax = load_world(path).bounds
        assert x0 > xmax + 100 and y0 > ymax + 100 and PAD_CIRCLE[0] - PAD_CIRCLE[2] > xmax + 100


def test_pack_worlds_explicit_capacity():
    small, big = _specs()
    w = pack_worlds([small, big], segment_capacity=16, circle_capacity=4)
    assert w.segments.shape == (2, 16, 2, 2) and w.circles.shape == (2, 4, 3)
    np.testing.assert_array_equal(w.segment_valid.sum(axis=1), [4, 9])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"segment_capacity": 8}, "<dict>: segments: world has 9 segments, more than the batch capacity 8"),
        ({"circle_capacity": 1}, "<dict>: circles: world has 2 circles, more than the batch capacity 1"),
    ],
    ids=["segments", "circles"],
)
def test_capacity_error(kwargs, message):
    small, big = _specs()
    with pytest.raises(WorldError) as info:
        pack_worlds([small, big], **kwargs)
    assert str(info.value) == message
    with pytest.raises(WorldError):
        to_world(big, **kwargs)


@pytest.mark.parametrize("capacity", [0, -1, 2.0, True])
def test_bad_capacity_argument(capacity):
    small, _ = _specs()
    with pytest.raises(ValueError, match="segment_capacity"):
        to_world(small, segment_capacity=capacity)


def test_pack_worlds_needs_a_world():
    with pytest.raises(ValueError):
        pack_worlds([])


# ---------------------------------------------------------------------------------------------
# Saving.


def test_save_world_refuses_to_overwrite(tmp_path):
    spec = world_from_dict(base_world())
    path = tmp_path / "w.json"
    path.write_text("keep me")
    with pytest.raises(FileExistsError):
        save_world(spec, path)
    assert path.read_text() == "keep me"
    save_world(spec, path, force=True)
    assert load_world(path).to_dict() == spec.to_dict()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w.json"]


def test_save_world_is_atomic(tmp_path, monkeypatch):
    spec = world_from_dict(base_world())
    path = tmp_path / "w.json"
    path.write_text("old")

    def failing_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(OSError, match="disk full"):
        save_world(spec, path, force=True)
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w.json"]  # no temp file left


# ---------------------------------------------------------------------------------------------
# Suites and command-line arguments.


def test_expand_world_args_folder_file_and_builtin(tmp_path):
    for name in ["b", "a", "c"]:
        save_world(world_from_dict(base_world(name=name)), tmp_path / f"{name}.json")
    (tmp_path / "notes.txt").write_text("not a world")
    assert [s.name for s in expand_world_args([str(tmp_path)])] == ["a", "b", "c"]
    single = expand_world_args([str(tmp_path / "b.json")])
    assert [s.name for s in single] == ["b"]
    paper = expand_world_args(["builtin:paper"])
    assert [s.name for s in paper] == ["paper_1a", "paper_1b", "paper_2a", "paper_2b"]
    both = expand_world_args(["builtin:paper", str(tmp_path / "a.json")])
    assert [s.name for s in both][-1] == "a" and len(both) == 5


def test_expand_world_args_errors(tmp_path):
    with pytest.raises(WorldError, match=r"missing\.json: \(path\): no such file"):
        expand_world_args([str(tmp_path / "missing.json")])
    with pytest.raises(WorldError, match=r"builtin:nosuch: \(suite\): no built-in suite"):
        expand_world_args(["builtin:nosuch"])
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(WorldError, match="no \\*.json"):
        expand_world_args([str(empty)])


def test_builtin_suites():
    suites = list_builtin_suites()
    assert {"paper", "utrap", "gaps", "rooms"} <= set(suites)
    assert builtin_suite_dir("paper").is_dir()
    for name in ["paper", "utrap", "gaps"]:
        assert len(list(builtin_suite_dir(name).glob("*.json"))) == 4


# ---------------------------------------------------------------------------------------------
# Shipped worlds.


def test_shipped_worlds_exist():
    assert len(SHIPPED) >= 12


@pytest.mark.parametrize("path", SHIPPED, ids=[f"{p.parent.name}/{p.stem}" for p in SHIPPED])
def test_shipped_world_loads(path):
    spec = load_world(path)
    assert spec.name == path.stem
    assert spec.description
    w = to_world(spec)
    assert all(np.all(np.isfinite(np.asarray(leaf, np.float64))) for leaf in w)


def _clearance(spec: WorldSpec, p) -> float:
    """Distance [m] from point p to the nearest obstacle (polygons, circles, walls; not the bounds)."""
    p = np.asarray(p, np.float64)
    segs = spec.segments()[4:]
    a, b = segs[:, 0], segs[:, 1]
    t = np.clip(np.sum((p - a) * (b - a), -1) / np.sum((b - a) ** 2, -1), 0.0, 1.0)
    d = np.linalg.norm(p - (a + t[:, None] * (b - a)), axis=-1)
    c = np.linalg.norm(spec.circles[:, :2] - p, axis=-1) - spec.circles[:, 2]
    return float(np.min(np.concatenate([d, c, [np.inf]])))


PAPER = {  # the paper's Figs. 14-15: start -> goal, bounds (m; the paper gives cm)
    "paper_1a": ((3.0, 7.0), (9.0, 4.0), (0.0, 0.0, 10.0, 8.0)),
    "paper_1b": ((3.0, 7.0), (9.0, 4.5), (0.0, 0.0, 10.0, 8.0)),
    "paper_2a": ((4.5, 7.6), (9.5, 9.0), (0.0, 0.0, 10.0, 10.0)),
    "paper_2b": ((4.5, 7.6), (9.5, 4.0), (0.0, 0.0, 10.0, 10.0)),
}


@pytest.mark.parametrize("name", sorted(PAPER))
def test_paper_worlds_match_the_experiments(name):
    spec = load_world(builtin_suite_dir("paper") / f"{name}.json")
    start, goal, bounds = PAPER[name]
    assert spec.start[:2] == start and spec.goal == goal and spec.bounds == bounds
    facing = math.atan2(goal[1] - start[1], goal[0] - start[0])
    assert spec.start[2] == pytest.approx(facing, abs=1e-5)
    assert _clearance(spec, spec.start[:2]) >= 0.6
    assert _clearance(spec, spec.goal) >= 0.6


@pytest.mark.parametrize("path", SHIPPED, ids=[f"{p.parent.name}/{p.stem}" for p in SHIPPED])
def test_shipped_start_and_goal_have_room(path):
    spec = load_world(path)
    assert _clearance(spec, spec.start[:2]) >= 0.6
    assert _clearance(spec, spec.goal) >= 0.6


def test_readme_example_is_a_valid_world():
    text = (REPO / "worlds" / "README.md").read_text(encoding="utf-8")
    example = text.split("```json", 1)[1].split("```", 1)[0]
    spec = world_from_dict(json.loads(example), source="worlds/README.md")
    assert len(spec.segments()) == 4 + 4 + 1


def test_installed_package_data_comes_first(tmp_path, monkeypatch):
    import turnpoint_jax.world as world_module

    installed = tmp_path / "_worlds"
    (installed / "mine").mkdir(parents=True)
    save_world(world_from_dict(base_world(name="only")), installed / "mine" / "only.json")
    monkeypatch.setattr(world_module, "_suite_roots", lambda: [installed, REPO / "worlds"])
    assert list_builtin_suites() == ["mine"]
    assert [s.name for s in expand_world_args(["builtin:mine"])] == ["only"]


def test_meta_round_trips_and_must_be_an_object():
    d = {
        "name": "m",
        "bounds": [0, 0, 4, 4],
        "start": [1, 1],
        "goal": [3, 3],
        "meta": {"suite": "x", "L": 1.5},
    }
    spec = world_from_dict(d)
    assert spec.meta == {"suite": "x", "L": 1.5}
    assert world_from_dict(spec.to_dict()).meta == spec.meta
    with pytest.raises(WorldError, match="meta"):
        world_from_dict({**d, "meta": [1, 2]})
