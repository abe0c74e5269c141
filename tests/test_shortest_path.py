"""Exact shortest path of the disc robot: closed forms, unreachable cases and the brute-force grid check."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from turnpoint_jax.shortest_path import (
    ShortestPath,
    grid_shortest_path,
    grid_shortest_path_length,
    shortest_path,
    shortest_path_length,
)
from turnpoint_jax.world import WorldError, builtin_suite_dir, load_world, world_from_dict

R = 0.25  # [m] robot radius


def world(**keys) -> object:
    d = {"name": "t", "bounds": [0.0, 0.0, 6.0, 4.0], "start": [0.5, 2.0], "goal": [5.5, 2.0]}
    d.update(keys)
    return world_from_dict(d)


def box(x0, y0, x1, y1) -> list:
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


def clearance(spec, points: np.ndarray) -> np.ndarray:
    """(n,) [m] plain-numpy distance from each point to the nearest obstacle (segments, then discs)."""
    segs = spec.segments()
    a, b = segs[None, :, 0], segs[None, :, 1]
    p = points[:, None, :]
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, -1) / np.sum(ab * ab, -1), 0.0, 1.0)
    d = np.min(np.linalg.norm(p - (a + t[..., None] * ab), axis=-1), axis=1)
    if len(spec.circles):
        c = spec.circles
        d = np.minimum(d, np.min(np.linalg.norm(p - c[None, :, :2], axis=-1) - c[None, :, 2], axis=1))
    return d


def polyline_length(points: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))


def assert_valid_path(spec, sp: ShortestPath, radius: float = R) -> None:
    """Starts and ends where it should, stays r clear of every obstacle, is as long as it says."""
    assert sp.reachable and math.isfinite(sp.length) and sp.reason == ""
    np.testing.assert_allclose(sp.points[0], spec.start[:2], atol=1e-12)
    np.testing.assert_allclose(sp.points[-1], spec.goal, atol=1e-12)
    t = np.linspace(0.0, 1.0, 9)[:-1, None, None]
    dense = np.concatenate([(sp.points[:-1] + t * np.diff(sp.points, axis=0)).reshape(-1, 2), sp.points[-1:]])
    assert clearance(spec, dense).min() >= radius - 1e-6
    assert polyline_length(sp.points) == pytest.approx(sp.length, rel=1e-6)


# ---------------------------------------------------------------------------------------------
# Closed forms.


def test_empty_room_is_the_straight_line():
    spec = world(start=[0.7, 0.9], goal=[5.1, 3.2])
    sp = shortest_path(spec)
    assert sp.length == pytest.approx(math.hypot(4.4, 2.3), rel=1e-15)
    np.testing.assert_allclose(sp.points, [[0.7, 0.9], [5.1, 3.2]])
    assert_valid_path(spec, sp)


def test_box_on_the_line_goes_round_two_corners():
    # Start (0, 0), goal (6, 0), box [2.5, 3.5] x [-0.5, 0.5]: the path leaves the start on the tangent
    # to the circle of radius r round the corner (2.5, 0.5), follows that circle up to its top point
    # (2.5, 0.75), runs along the offset side y = 0.75 to (3.5, 0.75) and mirrors down to the goal.
    # Corner at distance D = sqrt(2.5^2 + 0.5^2) from the start, tangent length sqrt(D^2 - r^2); the
    # tangent's heading is atan2(0.5, 2.5) + asin(r / D) and the arc turns it back to 0.
    spec = world_from_dict(
        {
            "name": "box",
            "bounds": [-1.0, -3.0, 7.0, 3.0],
            "start": [0.0, 0.0],
            "goal": [6.0, 0.0],
            "obstacles": [box(2.5, -0.5, 3.5, 0.5)],
        }
    )
    D = math.hypot(2.5, 0.5)
    heading = math.atan2(0.5, 2.5) + math.asin(R / D)
    expected = 2.0 * (math.sqrt(D * D - R * R) + R * heading) + 1.0
    sp = shortest_path(spec, R)
    assert sp.length == pytest.approx(expected, rel=1e-12)
    assert_valid_path(spec, sp)
    assert np.max(np.abs(sp.points[:, 1])) == pytest.approx(0.5 + R, abs=1e-12)


@pytest.mark.parametrize("R_disc", [0.2, 0.5, 1.0], ids=["small", "medium", "large"])
def test_disc_on_the_line_two_tangents_and_an_arc(R_disc):
    # Grown disc of radius rho = R + r at distance D from both ends: tangent length sqrt(D^2 - rho^2);
    # each tangent point sits acos(rho / D) off the centre-to-end direction, so the arc between them
    # spans pi - 2 acos(rho / D).
    spec = world_from_dict(
        {
            "name": "disc",
            "bounds": [-1.0, -3.0, 7.0, 3.0],
            "start": [0.0, 0.0],
            "goal": [6.0, 0.0],
            "circles": [[3.0, 0.0, R_disc]],
        }
    )
    rho, D = R_disc + R, 3.0
    expected = 2.0 * math.sqrt(D * D - rho * rho) + rho * (math.pi - 2.0 * math.acos(rho / D))
    sp = shortest_path(spec, R)
    assert sp.length == pytest.approx(expected, rel=1e-12)
    assert_valid_path(spec, sp)


def test_wall_end_wraps_round_its_end_circle():
    # A wall from (3, -3) to (3, 1) (touching the bounds): the path goes round its end circle (3, 1), r.
    spec = world_from_dict(
        {
            "name": "wall",
            "bounds": [-1.0, -3.0, 7.0, 3.0],
            "start": [0.0, 0.0],
            "goal": [6.0, 0.0],
            "walls": [[[3.0, -3.0], [3.0, 1.0]]],
        }
    )
    # As for the box: the tangent from the start heads atan2(1, 3) + asin(r / D) up, and the arc over the
    # end circle turns that heading down to its mirror image.
    D = math.hypot(3.0, 1.0)
    heading = math.atan2(1.0, 3.0) + math.asin(R / D)
    expected = 2.0 * (math.sqrt(D * D - R * R) + R * heading)
    sp = shortest_path(spec, R)
    assert sp.length == pytest.approx(expected, rel=1e-12)
    assert_valid_path(spec, sp)


# ---------------------------------------------------------------------------------------------
# Unreachable.


def test_walled_off_goal_is_unreachable():
    sp = shortest_path(world(walls=[[[3.0, 0.0], [3.0, 4.0]]]))
    assert not sp.reachable and sp.length == math.inf and sp.points.shape == (0, 2)
    assert "no collision-free path" in sp.reason


@pytest.mark.parametrize(
    ("gap", "passes"),
    [(0.45, False), (0.49, False), (0.52, True), (0.8, True)],
    ids=["0.45", "0.49", "0.52", "0.8"],
)
def test_gap_must_be_wider_than_the_robot(gap, passes):
    lo, hi = 2.0 - gap / 2, 2.0 + gap / 2
    spec = world(walls=[[[3.0, 0.0], [3.0, lo]], [[3.0, hi], [3.0, 4.0]]])
    sp = shortest_path(spec, R)
    assert sp.reachable == passes
    if passes:
        assert_valid_path(spec, sp)
    else:
        assert shortest_path_length(spec, R) == math.inf


@pytest.mark.parametrize(
    ("keys", "what"),
    [
        ({"start": [0.2, 2.0]}, "start"),  # 0.2 m from the west bounds wall
        ({"walls": [[[0.6, 0.0], [0.6, 1.9]]]}, "start"),  # 0.1 m from a wall end
        ({"circles": [[5.0, 2.0, 0.3]]}, "goal"),  # 0.5 m from the centre, 0.3 + 0.25 needed
        ({"obstacles": [box(5.6, 1.0, 5.9, 3.0)]}, "goal"),
    ],
    ids=["start_bounds", "start_wall", "goal_circle", "goal_polygon"],
)
def test_start_or_goal_too_close_is_unreachable(keys, what):
    spec = world(**keys)
    sp = shortest_path(spec, R)
    assert not sp.reachable and sp.length == math.inf
    assert sp.reason.startswith(what)
    assert grid_shortest_path_length(spec, R, 0.05) == math.inf


def test_start_touching_an_obstacle_is_reachable():
    # Exactly r from the west wall: the disc touches it, which is allowed.
    spec = world(start=[R, 2.0])
    assert shortest_path(spec, R).length == pytest.approx(6.0 - 0.5 - R, rel=1e-12)


@pytest.mark.parametrize("radius", [0.0, -0.1, math.inf, math.nan], ids=["zero", "negative", "inf", "nan"])
def test_radius_must_be_positive(radius):
    with pytest.raises(ValueError, match="radius"):
        shortest_path(world(), radius)


# ---------------------------------------------------------------------------------------------
# Against the brute-force grid.


def random_world(seed: int):
    """A 6 m x 4 m room with 1-4 convex polygons, 0-3 circles and 0-2 walls, or None if invalid."""
    rng = np.random.default_rng(seed)
    polygons = []
    for _ in range(rng.integers(1, 5)):
        centre, n, size = rng.uniform([1.0, 0.5], [5.0, 3.5]), int(rng.integers(3, 7)), rng.uniform(0.2, 0.6)
        angle = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False) + rng.uniform(0.0, 2.0 * np.pi)
        polygons.append((centre + size * np.stack([np.cos(angle), np.sin(angle)], 1)).tolist())
    circles = [
        [*rng.uniform([1.0, 0.5], [5.0, 3.5]), rng.uniform(0.1, 0.5)] for _ in range(rng.integers(0, 4))
    ]
    walls = []
    for _ in range(rng.integers(0, 3)):
        a = rng.uniform([1.0, 0.0], [5.0, 4.0])
        walls.append([a.tolist(), (a + rng.uniform(-1.5, 1.5, 2)).tolist()])
    try:
        return world(
            start=[0.4, float(rng.uniform(0.4, 3.6))],
            goal=[5.6, float(rng.uniform(0.4, 3.6))],
            obstacles=polygons,
            circles=circles,
            walls=walls,
        )
    except WorldError:
        return None


def _reachable_random_worlds(count: int) -> list:
    out, seed = [], 0
    while len(out) < count:
        spec = random_world(seed)
        if spec is not None and shortest_path(spec, R).reachable:
            out.append(pytest.param(spec, id=f"seed{seed}"))
        seed += 1
    return out


@pytest.mark.parametrize("spec", _reachable_random_worlds(8))
def test_random_world_matches_the_grid(spec):
    sp = shortest_path(spec, R)
    assert_valid_path(spec, sp)
    grid = grid_shortest_path(spec, R, 0.04)
    assert grid.reachable
    assert sp.length <= grid.length + 1e-9
    assert grid.length <= 1.02 * sp.length
    assert grid.length == pytest.approx(polyline_length(grid.points), rel=1e-12)
    assert clearance(spec, grid.points).min() >= R - 1e-6


@pytest.mark.parametrize(
    "keys",
    [
        {"obstacles": [box(2, 1, 3, 2.5), box(3, 1.5, 4, 3)]},
        {"obstacles": [box(2, 0, 3, 2.8), box(4, 1.2, 4.6, 4)]},
        {"obstacles": [box(2, 1, 3, 2.5)], "walls": [[[3, 1.2], [3, 3.2]], [[2.5, 2.5], [2.5, 3.5]]]},
        {"walls": [[[2, 0.6], [2, 3.4]], [[1, 2], [3, 2]], [[4, 0], [4, 3]]]},
        {"circles": [[3, 1.5, 0.5], [3, 2.5, 0.5], [3, 3.5, 0.5]]},
        {"obstacles": [box(2, 1.5, 3, 2.5)], "circles": [[3, 2.5, 0.3], [2, 1.5, 0.2]]},
        {"obstacles": [[[2, 0.8], [4, 0.8], [4, 3.2], [2, 3.2], [2, 2.8], [3.6, 2.8], [3.6, 1.2], [2, 1.2]]]},
        {"circles": [[3, 2, 0.8], [3.1, 2.1, 0.3]], "obstacles": [box(2.8, 1.8, 3.2, 2.2)]},
    ],
    ids=[
        "touching_boxes",
        "box_on_bounds",
        "wall_on_edge",
        "t_walls",
        "touching_circles",
        "circle_on_vertex",
        "concave_trap",
        "nested",
    ],
)
def test_degenerate_contacts_match_the_grid(keys):
    spec = world(goal=[5.5, 2.1], **keys)
    sp = shortest_path(spec, R)
    assert_valid_path(spec, sp)
    grid = grid_shortest_path_length(spec, R, 0.03)
    assert sp.length <= grid + 1e-9 <= 1.02 * sp.length


@pytest.mark.parametrize("suite", ["paper", "utrap", "gaps"])
def test_shipped_worlds_match_the_grid(suite):
    for path in sorted(builtin_suite_dir(suite).glob("*.json")):
        spec = load_world(path)
        sp = shortest_path(spec, R)
        assert_valid_path(spec, sp)
        grid = grid_shortest_path_length(spec, R, 0.05)
        assert sp.length <= grid + 1e-9 <= 1.02 * sp.length, path.name


def _in_convex_polygon(point, corners) -> bool:
    """Whether ``point`` lies inside or on the convex polygon ``corners`` (counter-clockwise or not)."""
    x, y = point
    sides = [
        (bx - ax) * (y - ay) - (by - ay) * (x - ax)
        for (ax, ay), (bx, by) in zip(corners, corners[1:] + corners[:1], strict=True)
    ]
    return all(c >= -1e-12 for c in sides) or all(c <= 1e-12 for c in sides)


@settings(max_examples=25, deadline=None)
@given(
    x=st.floats(1.5, 4.5),
    y=st.floats(0.8, 3.2),
    w=st.floats(0.1, 1.5),
    h=st.floats(0.1, 1.5),
    tilt=st.floats(0.0, math.pi),
)
def test_one_tilted_box_path_is_valid(x, y, w, h, tilt):
    c, s = math.cos(tilt), math.sin(tilt)
    corners = [[x + c * u - s * v, y + s * u + c * v] for u, v in ((-w, -h), (w, -h), (w, h), (-w, h))]
    inside = [_in_convex_polygon(p, corners) for p in ((0.5, 2.0), (5.5, 2.0))]
    if any(inside):  # start or goal inside the box: the world is refused, naming the point
        with pytest.raises(WorldError, match="is inside or on obstacles"):
            world(obstacles=[corners])
        return
    spec = world(obstacles=[corners])
    sp = shortest_path(spec, R)
    if sp.reachable:
        assert_valid_path(spec, sp)
        assert sp.length >= 5.0 - 1e-12
    else:
        assert sp.reason
