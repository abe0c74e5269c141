"""World generators: determinism, validity, feasibility, the kinds' geometry and spec parsing."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from turnpoint_jax.generators import (
    GENERATORS,
    START_GOAL_CLEARANCE,
    SpecError,
    describe_generators,
    generate,
    is_feasible,
    obstacle_clearance,
    parse_spec,
    worlds_from_spec,
)
from turnpoint_jax.world import load_world, world_from_dict

REPO = Path(__file__).resolve().parents[1]
KINDS = sorted(GENERATORS)
COUNT = 12  # worlds per kind in the property tests


@pytest.fixture(scope="module")
def suites() -> dict[str, list]:
    """COUNT worlds of every kind with default parameters, seed 0 (drawn once for the module)."""
    return {kind: generate(kind, COUNT, seed=0) for kind in KINDS}


def open_world(**changes) -> dict:
    d = {"name": "open", "bounds": [0.0, 0.0, 10.0, 8.0], "start": [1.0, 4.0], "goal": [9.0, 4.0]}
    d.update(changes)
    return d


def segments_cross(p1, p2, q1, q2) -> bool:
    """Proper crossing of segments p1-p2 and q1-q2."""

    def turn(a, b, c):
        return np.sign((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    return turn(q1, q2, p1) * turn(q1, q2, p2) < 0 and turn(p1, p2, q1) * turn(p1, p2, q2) < 0


def line_clearance(spec, a, b, n: int = 400) -> np.ndarray:
    """Clearance from obstacles at n points along the segment a-b."""
    t = np.linspace(0.0, 1.0, n)[:, None]
    return obstacle_clearance(spec, (1 - t) * np.asarray(a[:2]) + t * np.asarray(b[:2]))


def covered_fraction(spec, cell: float = 0.025) -> float:
    """Fraction of the room's cell centres inside some polygon or disc (even-odd rule)."""
    x0, y0, x1, y1 = spec.bounds
    X, Y = np.meshgrid(np.arange(x0 + cell / 2, x1, cell), np.arange(y0 + cell / 2, y1, cell))
    inside = np.zeros(X.shape, bool)
    for v in spec.obstacles:
        odd = np.zeros(X.shape, bool)
        for (ax, ay), (bx, by) in zip(v, np.roll(v, -1, axis=0), strict=True):
            if ay != by:
                odd ^= ((ay > Y) != (by > Y)) & (ax + (Y - ay) * (bx - ax) / (by - ay) > X)
        inside |= odd
    for cx, cy, r in spec.circles:
        inside |= (X - cx) ** 2 + (Y - cy) ** 2 < r * r
    return float(inside.mean())


# ---------------------------------------------------------------------------------------------
# Determinism and reproducibility.


@pytest.mark.parametrize("kind", KINDS)
def test_same_spec_gives_identical_worlds(kind):
    a = [w.to_dict() for w in worlds_from_spec(f"{kind}:4:seed=7")]
    b = [w.to_dict() for w in worlds_from_spec(f"{kind}:4:seed=7")]
    assert a == b


@pytest.mark.parametrize("kind", KINDS)
def test_world_does_not_change_with_count(kind):
    short = generate(kind, 3, seed=2)
    long = generate(kind, 7, seed=2)
    assert [w.to_dict() for w in short] == [w.to_dict() for w in long[:3]]


def test_seeds_and_params_change_the_worlds():
    base = generate("random", 2, seed=0)[1].to_dict()
    assert generate("random", 2, seed=1)[1].to_dict()["obstacles"] != base["obstacles"]
    assert generate("random", 2, seed=0, density=0.08)[1].to_dict()["obstacles"] != base["obstacles"]


def test_trusted_path_builds_the_same_worlds():
    for kind in KINDS:
        checked = generate(kind, 4, seed=5)
        trusted = generate(kind, 4, seed=5, validate=False)
        for a, b in zip(checked, trusted, strict=True):
            assert a.to_dict() == b.to_dict()
            assert (a.source, a.start, a.goal, a.bounds) == (b.source, b.start, b.goal, b.bounds)
            assert not b.circles.flags.writeable and not b.walls.flags.writeable
            assert all(not p.flags.writeable for p in b.obstacles)


# ---------------------------------------------------------------------------------------------
# Every kind: valid, feasible, named, start facing the goal.


@pytest.mark.parametrize("kind", KINDS)
def test_worlds_are_valid_feasible_and_labelled(kind, suites):
    for i, w in enumerate(suites[kind]):
        d = w.to_dict()
        assert world_from_dict(d).to_dict() == d
        assert w.name == f"{kind}_0_{i:05d}"
        assert w.meta["suite"] == kind and w.meta["seed"] == 0 and w.meta["index"] == i
        assert w.meta["generator"] == GENERATORS[kind].resolve({})
        assert math.isclose(
            w.start[2], math.atan2(w.goal[1] - w.start[1], w.goal[0] - w.start[0]), abs_tol=1e-12
        )
        assert is_feasible(w), w.name
        ends = np.array([w.start[:2], w.goal])
        assert np.all(obstacle_clearance(w, ends) >= START_GOAL_CLEARANCE - 1e-9), w.name


def test_random_worlds_respect_density_and_start_goal_bands():
    for density in (0.05, 0.12, 0.2):
        for w in generate("random", 3, seed=1, density=density):
            assert covered_fraction(w) == pytest.approx(density, abs=0.01)
            assert w.meta["layout"]["density"] == pytest.approx(density, abs=0.005)
            assert 0.6 <= w.start[0] <= 1.6 and 8.4 <= w.goal[0] <= 9.4
            assert all(3 <= len(p) <= 7 for p in w.obstacles)
            assert np.all((w.circles[:, 2] >= 0.1) & (w.circles[:, 2] <= 0.5))


def test_random_without_corridor_is_feasible_by_rejection():
    for w in generate("random", 4, seed=3, corridor="off"):
        assert is_feasible(w)
        assert "corridor" not in w.meta["layout"]


def test_gaps_have_a_narrow_gap_on_the_line_and_a_wide_one(suites):
    for w in suites["gaps"]:
        lay = w.meta["layout"]
        narrow, wide = np.array(lay["narrow_gap"]), np.array(lay["wide_gap"])
        assert np.hypot(*(narrow[1] - narrow[0])) < 0.5
        assert 1.2 - 1e-3 <= np.hypot(*(wide[1] - wide[0])) <= 2.0 + 1e-3
        assert segments_cross(w.start, w.goal, narrow[0], narrow[1]), w.name
        assert np.all(line_clearance(w, w.start, w.goal) > 0.0), "the straight line passes the narrow gap"
        # Both gaps are open: the gap's middle is about half its width from the wall pieces.
        for gap in (narrow, wide):
            half = 0.5 * np.hypot(*(gap[1] - gap[0]))
            assert obstacle_clearance(w, gap.mean(axis=0)[None])[0] == pytest.approx(half, abs=2e-3)
        wall = np.array(lay["wall"])
        assert segments_cross(w.start, w.goal, wall[0], wall[1]), "start and goal on opposite sides"
        # The robot cannot use the narrow gap but a smaller one could: feasible either way.
        assert is_feasible(w) and is_feasible(w, robot_radius=0.1)


def first_crossing(spec, a, b) -> float | None:
    """Distance from a along the segment a-b to its first crossing of a wall or polygon edge."""
    a, b = np.asarray(a[:2]), np.asarray(b[:2])

    def cross(u, v):
        return u[0] * v[1] - u[1] * v[0]

    hits = [
        cross(q0 - a, q1 - q0) / cross(b - a, q1 - q0)
        for q0, q1 in spec.segments()[4:]  # the room's 4 walls come first
        if segments_cross(a, b, q0, q1)
    ]
    return float(min(hits) * np.hypot(*(b - a))) if hits else None


def test_utrap_blocks_the_straight_line_and_opens_toward_the_start(suites):
    for w in suites["utrap"]:
        lay = w.meta["layout"]
        assert 1.2 <= lay["inner_width"] <= 3.0 and 1.0 <= lay["depth"] <= 3.0
        # The line meets the U's bottom, after passing 0.8 m or more of open ground and its mouth.
        hit = first_crossing(w, w.start, w.goal)
        assert hit is not None and hit >= 0.8 + lay["depth"] - 1e-3, w.name


def test_utrap_clutter_is_added():
    plain = generate("utrap", 3, seed=4, style="thin")
    cluttered = generate("utrap", 3, seed=4, style="thin", clutter=4)
    assert all(len(w.obstacles) == 0 and len(w.circles) == 0 for w in plain)
    assert all(len(w.obstacles) + len(w.circles) == 4 for w in cluttered)


def test_rooms_put_start_and_goal_in_different_rooms(suites):
    for w in suites["rooms"]:
        lay = w.meta["layout"]
        assert lay["start_room"] != lay["goal_room"]
        for key, point in (("start_room", w.start), ("goal_room", w.goal)):
            x0, y0, x1, y1 = lay["rooms"][lay[key]]
            assert x0 < point[0] < x1 and y0 < point[1] < y1


def test_paperlike_keeps_the_paper_layout(suites):
    for w in suites["paperlike"]:
        assert w.bounds == (0.0, 0.0, 10.0, 8.0)
        assert abs(w.start[0] - 3.0) <= 0.3 and abs(w.start[1] - 7.0) <= 0.3
        assert abs(w.goal[0] - 9.0) <= 0.4 and abs(w.goal[1] - 4.0) <= 0.4
        assert len(w.circles) == 2 and len(w.walls) == 1 and 4 <= len(w.obstacles) <= 6
        assert max(v[:, 1].max() for v in w.obstacles) == 8.0, "the box stands on the north wall"


@pytest.mark.parametrize("kind", KINDS)
def test_scale_multiplies_every_length_of_the_same_draw(kind):
    """``scale=2`` with the feasibility check doubled too (radius and margin) draws each world as the
    unscaled one, every coordinate twice as far from the origin (to the 0.1 mm rounding), the heading
    the same."""
    plain = generate(kind, 4, seed=3)
    big = generate(kind, 4, seed=3, scale=2.0, robot_radius=0.5, margin=0.1)
    for a, b in zip(plain, big, strict=True):
        assert a.meta["generator"]["scale"] == 1.0 and b.meta["generator"]["scale"] == 2.0
        np.testing.assert_allclose(b.bounds, 2.0 * np.asarray(a.bounds), atol=2e-4)
        np.testing.assert_allclose(b.start[:2], 2.0 * np.asarray(a.start[:2]), atol=2e-4)
        np.testing.assert_allclose(b.goal, 2.0 * np.asarray(a.goal), atol=2e-4)
        assert abs(b.start[2] - a.start[2]) < 1e-4
        np.testing.assert_allclose(b.circles, 2.0 * np.asarray(a.circles).reshape(-1, 3), atol=2e-4)
        np.testing.assert_allclose(b.walls, 2.0 * np.asarray(a.walls).reshape(-1, 2, 2), atol=2e-4)
        assert len(a.obstacles) == len(b.obstacles)
        for pa, pb in zip(a.obstacles, b.obstacles, strict=True):
            np.testing.assert_allclose(pb, 2.0 * np.asarray(pa), atol=2e-4)
        assert is_feasible(b, robot_radius=0.5, margin=0.1)
    with pytest.raises(SpecError, match="scale"):
        parse_spec(f"{kind}:2:scale=0.1")


def test_styles_choose_walls_or_polygons():
    assert all(len(w.walls) and not len(w.obstacles) for w in generate("gaps", 3, style="thin"))
    assert all(len(w.obstacles) and not len(w.walls) for w in generate("rooms", 3, style="thick"))


def test_impossible_parameters_raise_runtime_error():
    # Doors of 0.6 m cannot pass a 0.7 m robot: every draw is infeasible.
    with pytest.raises(RuntimeError, match=r"rooms_0_00000: no feasible world in \d+ draws"):
        generate("rooms", 1, door_min=0.6, door_max=0.6, robot_radius=0.35)


# ---------------------------------------------------------------------------------------------
# is_feasible.


def test_is_feasible_on_open_and_walled_off_worlds():
    assert is_feasible(world_from_dict(open_world()))
    box = [[7.5, 2.5], [9.9, 2.5], [9.9, 5.5], [7.5, 5.5]]  # thin walls all round the goal
    walled = [[box[i], box[(i + 1) % 4]] for i in range(4)]
    assert not is_feasible(world_from_dict(open_world(walls=walled)))
    # One side left open: reachable again.
    assert is_feasible(world_from_dict(open_world(walls=walled[:3])))


@pytest.mark.parametrize(
    ("gap", "robot_radius", "expected"),
    [(0.45, 0.25, False), (0.55, 0.25, False), (0.75, 0.25, True), (0.45, 0.15, True)],
    ids=["narrower-than-robot", "robot-plus-margin-misses", "wide", "small-robot"],
)
def test_is_feasible_through_one_gap(gap, robot_radius, expected):
    lo, hi = 4.0 - gap / 2, 4.0 + gap / 2
    walls = [[[5.0, 0.0], [5.0, lo]], [[5.0, hi], [5.0, 8.0]]]
    assert is_feasible(world_from_dict(open_world(walls=walls)), robot_radius=robot_radius) is expected


def test_is_feasible_needs_room_at_start_and_goal():
    assert not is_feasible(world_from_dict(open_world(start=[0.2, 4.0])))  # 0.2 m from the west wall
    assert not is_feasible(world_from_dict(open_world(circles=[[9.0, 4.5, 0.3]])))  # disc by the goal
    assert is_feasible(world_from_dict(open_world(circles=[[9.0, 4.5, 0.3]])), robot_radius=0.1)


def test_is_feasible_inside_a_big_polygon_ring():
    # A solid block with the goal beyond it: blocked only where the block is, not around it.
    block = [[4.0, 0.0], [6.0, 0.0], [6.0, 7.0], [4.0, 7.0]]
    assert is_feasible(world_from_dict(open_world(obstacles=[block])))
    full = [[4.0, 0.0], [6.0, 0.0], [6.0, 8.0], [4.0, 8.0]]
    assert not is_feasible(world_from_dict(open_world(obstacles=[full])))


@pytest.mark.parametrize("path", sorted(REPO.glob("worlds/*/*.json")), ids=lambda p: p.stem)
def test_shipped_worlds_are_feasible(path):
    assert is_feasible(load_world(path))


def test_is_feasible_rejects_bad_arguments():
    with pytest.raises(ValueError, match="robot_radius"):
        is_feasible(world_from_dict(open_world()), robot_radius=0.0)


# ---------------------------------------------------------------------------------------------
# Specs and parameters.


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("random:4096:seed=0", ("random", 4096, {"seed": 0})),
        ("random:10", ("random", 10, {"seed": 0})),
        ("random:100:seed=1:density=0.2", ("random", 100, {"seed": 1, "density": 0.2})),
        ("random:100:seed=1,density=0.2", ("random", 100, {"seed": 1, "density": 0.2})),
        (" gaps:5:style=thin, seed=3 ", ("gaps", 5, {"seed": 3, "style": "thin"})),
        ("utrap:1000:seed=3,clutter=2", ("utrap", 1000, {"seed": 3, "clutter": 2})),
        ("rooms:2:rooms_max=3", ("rooms", 2, {"seed": 0, "rooms_max": 3})),
        ("paperlike:8:jitter=0", ("paperlike", 8, {"seed": 0, "jitter": 0.0})),
    ],
    ids=[
        "basic",
        "no-params",
        "colon-pairs",
        "comma-pairs",
        "spaces",
        "int-param",
        "rooms",
        "float-from-int",
    ],
)
def test_parse_spec_accepts(text, expected):
    assert parse_spec(text) == expected


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("maze:10", r"unknown generator 'maze' \(known: random, utrap, gaps, rooms, paperlike\)"),
        ("random", "missing COUNT"),
        ("random:", "missing COUNT"),
        ("random:0", "count '0' is not a positive int"),
        ("random:-3", "count '-3' is not a positive int"),
        ("random:ten", "count 'ten' is not a positive int"),
        ("random:1.5", r"count '1.5' is not a positive int"),
        ("random:10:seed=x", "seed 'x' is not a non-negative int"),
        ("random:10:seed=-1", "seed '-1' is not a non-negative int"),
        ("random:10:seed=1.0", r"seed '1.0' is not a non-negative int"),
        ("random:10:dens=0.2", r"unknown parameter 'dens' for random \(known: seed, density"),
        ("utrap:1000:seed=3,density=0.2", "unknown parameter 'density' for utrap"),
        ("random:10:density=lots", "density='lots' is not a number"),
        ("random:10:density=0.9", r"density=0.9 is outside \[0, 0.25\]"),
        ("random:10:density=nan", "density=nan is not finite"),
        ("utrap:10:clutter=1.5", "clutter='1.5' is not an int"),
        ("gaps:10:style=dotted", "style='dotted' is not one of thin, thick, mixed"),
        ("gaps:10:narrow_min=0.5,narrow_max=0.4", "narrow_min=0.5 is above narrow_max=0.4"),
        ("random:10:density", "'density' is not KEY=VALUE"),
        ("random:10:seed=1,,density=0.1", "empty KEY=VALUE pair"),
        ("random:10:seed=1,seed=2", "parameter 'seed' given twice"),
    ],
    ids=[
        "unknown-kind", "no-count", "empty-count", "zero-count", "negative-count", "word-count",
        "float-count", "word-seed", "negative-seed", "float-seed", "unknown-param", "param-of-other-kind",
        "word-value", "out-of-range", "nan", "float-for-int", "bad-choice", "unordered-range",
        "no-equals", "empty-pair", "duplicate",
    ],
)  # fmt: skip
def test_parse_spec_rejects(text, problem):
    with pytest.raises(SpecError, match=problem) as info:
        parse_spec(text)
    message = str(info.value)
    assert message.startswith(f"bad world spec {text!r}: ") and "\n" not in message


def test_generate_rejects_bad_arguments():
    with pytest.raises(SpecError, match="unknown generator 'maze'"):
        generate("maze", 1)
    with pytest.raises(SpecError, match="random: unknown parameter 'dens'"):
        generate("random", 1, dens=0.1)
    with pytest.raises(SpecError, match="count 0 is not a positive int"):
        generate("random", 0)
    with pytest.raises(SpecError, match="seed -1 is not a non-negative int"):
        generate("random", 1, seed=-1)
    with pytest.raises(SpecError, match="density=True is not a number"):
        generate("random", 1, density=True)
    assert issubclass(SpecError, ValueError)


def test_describe_generators_lists_every_kind_and_parameter():
    text = describe_generators()
    assert "KIND:COUNT" in text
    for kind, gen in GENERATORS.items():
        assert f"{kind}: " in text
        for p in gen.params:
            assert f"{p.name}={p.default}" in text
