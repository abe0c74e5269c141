"""Scanners wider than 180 degrees, read whole (``scanner.read_fov_deg``): the beam layout of a full
turn, the profile field, what the turning-point search reads behind the robot, and one rollout that needs
it (docs/method-notes.md, 'Scanners wider than 180 degrees')."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest
from test_robots import MINE

import turnpoint_jax as tp
from turnpoint_jax.raycast import beam_offsets, raycast
from turnpoint_jax.robots import RobotError, load_robot, robot_from_dict
from turnpoint_jax.turning_point import corner_distances, corridor_free, passage_too_narrow
from turnpoint_jax.types import MODE_STRAIGHT, Corners, Scanner
from turnpoint_jax.world import pack_worlds, to_world, world_from_dict

FULL = Scanner(num_beams=4, fov=2.0 * math.pi, max_range=8.0)


def test_a_full_turn_has_equal_steps_and_reads_no_direction_twice():
    # 4 beams round a full turn: right, ahead, left, behind (from just past behind on the right).
    cfg = tp.SimConfig().replace(scanner=FULL)
    np.testing.assert_allclose(np.degrees(beam_offsets(cfg)), [-90.0, 0.0, 90.0, 180.0], atol=1e-12)
    burger = load_robot("turtlebot3-burger")
    cfg = tp.SimConfig().replace(scanner=burger.scanner)
    off = np.degrees(beam_offsets(cfg))
    assert off.shape == (360,) and off[0] == pytest.approx(-179.0) and off[-1] == pytest.approx(180.0)
    np.testing.assert_allclose(np.diff(off), 1.0, atol=1e-9)
    assert off[179] == pytest.approx(0.0, abs=1e-12)  # one beam straight ahead
    # Less than a full turn keeps both ends: 270 degrees in 541 beams, half-degree steps.
    cfg = tp.SimConfig().replace(scanner=load_robot("mp-500").scanner)
    off = np.degrees(beam_offsets(cfg))
    assert off[0] == pytest.approx(-135.0) and off[-1] == pytest.approx(135.0) and off.shape == (541,)
    with pytest.raises(ValueError, match="fov: expected at most 2 pi"):
        Scanner(fov=7.0)


def test_read_fov_deg_reads_more_of_the_scan_and_is_checked():
    burger = load_robot("turtlebot3-burger")
    data = burger.to_dict()
    whole = robot_from_dict({**data, "scanner": {**data["scanner"], "read_fov_deg": 360.0}})
    scanner, note = whole.planner_scanner()
    assert note is None and scanner == burger.scanner and scanner.full_circle and scanner.wide
    assert robot_from_dict(whole.to_dict()) == whole
    # 270 of the 360 degrees: 135 whole 1-degree steps either side.
    part = robot_from_dict({**data, "scanner": {**data["scanner"], "read_fov_deg": 270.0}})
    scanner, note = part.planner_scanner()
    assert scanner.num_beams == 271 and math.degrees(scanner.fov) == pytest.approx(270.0)
    assert "front 270 degrees (271 beams; scanner.read_fov_deg up to 360 reads more)" in note
    # The default is the method's 180 degrees; a 180-degree scanner is read whole either way.
    assert burger.planner_scanner()[0].num_beams == 181 and not burger.planner_scanner()[0].wide
    for value, problem in (
        (400.0, "expected at most 360"),
        (0.0, "expected a number > 0"),
        ("all", "expected a finite"),
    ):
        bad = {**data, "scanner": {**data["scanner"], "read_fov_deg": value}}
        with pytest.raises(RobotError, match=f"scanner.read_fov_deg: {problem}"):
            robot_from_dict(bad, "r.json")
    narrow = {**MINE, "scanner": {**MINE["scanner"], "read_fov_deg": 200.0}}
    with pytest.raises(RobotError, match="scanner.read_fov_deg: expected at most 180"):
        robot_from_dict(narrow, "r.json")


def _scan_in_a_room(scanner: Scanner, heading: float):
    # A 10 m x 6 m room; the robot at (3, 3); with heading 0 the wall behind it is 3 m away.
    spec = world_from_dict({"name": "room", "bounds": [0, 0, 10, 6], "start": [3.0, 3.0, heading],
                            "goal": [1.0, 3.0]})  # fmt: skip
    cfg = tp.SimConfig().replace(scanner=scanner)
    world = to_world(spec, segment_capacity=8, circle_capacity=4)
    pose = jnp.asarray([3.0, 3.0, heading], jnp.float32)
    return raycast(pose, world, cfg), pose, world, cfg


def test_the_rear_beam_sees_the_wall_behind_and_the_goal_behind_is_in_view():
    scan, pose, world, cfg = _scan_in_a_room(FULL, 0.0)
    # Right 3 m, ahead 7 m, left 3 m, behind 3 m (hand-computed from the room's walls).
    np.testing.assert_allclose(np.asarray(scan.ranges), [3.0, 7.0, 3.0, 3.0], atol=1e-5)
    np.testing.assert_allclose(np.asarray(scan.points[3]), [0.0, 3.0], atol=1e-5)
    goal = world.goal
    assert bool(corridor_free(pose, goal, scan, cfg))  # the goal straight behind: seen, and free
    front, *_ = _scan_in_a_room(Scanner(num_beams=3, fov=math.pi, max_range=8.0), 0.0)
    front_cfg = tp.SimConfig().replace(scanner=Scanner(num_beams=3, fov=math.pi, max_range=8.0))
    assert not bool(corridor_free(pose, goal, front, front_cfg))  # 180 degrees: the goal is unseen


def test_b1_counts_only_corners_ahead_along_the_line_for_a_wide_scan():
    # The candidate at (2, 1); two corners 0.3 m apart straddle the line's extension 1 m behind the robot
    # (it crosses x = -1 at y = -0.5). A
    # 180-degree reading compares every corner near enough (those behind along the line too) and finds
    # the passage too narrow for a 0.5 m robot; a wide one sees behind the robot and leaves them out.
    pose = jnp.asarray([0.0, 0.0, 0.0], jnp.float32)
    corners = Corners(
        points=jnp.asarray([[-1.0, -0.35], [-1.0, -0.65], [2.0, 1.0], [2.0, 1.0]], jnp.float32),
        beam=jnp.asarray([0, 1, 2, 3], jnp.int32),
        group=jnp.asarray([0, 1, 2, 2], jnp.int32),
        valid=jnp.asarray([True, True, True, False]),
    )
    dists = corner_distances(corners)
    target, beam, side = jnp.asarray([2.0, 1.0], jnp.float32), jnp.int32(2), jnp.int32(1)
    narrow = {}
    for name, fov in (("front", math.pi), ("wide", 2.0 * math.pi)):
        cfg = tp.SimConfig().replace(scanner=Scanner(num_beams=4, fov=fov, max_range=8.0))
        narrow[name] = bool(passage_too_narrow(pose, target, beam, side, corners, dists, cfg))
    assert narrow == {"front": True, "wide": False}


def test_a_robot_reading_its_whole_scan_turns_back_to_a_goal_behind_it():
    """The goal 3 m behind the start (23 degrees off its tail) in an empty room: with the whole 360-degree scan the first step is
    straight motion to the goal and the robot reaches it; reading the front 180 degrees it cannot see
    the goal, and its first step is not straight motion."""
    burger = load_robot("turtlebot3-burger")
    data = burger.to_dict()
    whole = robot_from_dict({**data, "scanner": {**data["scanner"], "read_fov_deg": 360.0}})
    spec = world_from_dict({"name": "behind", "bounds": [0, 0, 8, 4], "start": [5.0, 2.0, 0.4],
                            "goal": [2.0, 2.0]})  # fmt: skip
    first_mode, reached = {}, {}
    for name, profile in (("whole", whole), ("front", burger)):
        cfg, gains = profile.apply(tp.SimConfig.create(max_time=30.0, record=True), tp.Gains.paper_dm())
        cfg = cfg.replace(scanner=dataclass_replace_noise(cfg.scanner))
        results, records = tp.simulate(pack_worlds([spec, spec]), gains, cfg)
        first_mode[name] = int(np.asarray(records.mode)[0, 0])
        reached[name] = bool(np.asarray(results.reached)[0])
    assert first_mode["whole"] == MODE_STRAIGHT and first_mode["front"] != MODE_STRAIGHT
    assert reached["whole"]


def dataclass_replace_noise(scanner: Scanner) -> Scanner:
    """The scanner without range noise (a rollout with noise needs its own keys; not the point here)."""
    import dataclasses

    return dataclasses.replace(scanner, range_noise_std=0.0)
