"""Planner margins (docs/method-notes.md, table row 7; docs/margins.md): each changes the search on a
scene built to show it, and its paper value reproduces the method's own failure there.

Scenes follow tests/test_turning_point.py: the robot at the origin facing +x, 181 beams at whole degrees
from -90 to +90. A wall at x = 3 between y = a and y = b returns its lowest point on the first
whole-degree beam with 3 tan(beam) >= a. Expected points are worked out by hand (or by a plain ray/segment
intersection), never read back from the code.
"""

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from turnpoint_jax import cli
from turnpoint_jax.cli.common import sim_config
from turnpoint_jax.control import control_law, error_dynamics, lyapunov, lyapunov_derivative
from turnpoint_jax.corners import extract_corners
from turnpoint_jax.raycast import raycast
from turnpoint_jax.robot import ABEAM, AHEAD, braking_speed, free_travel
from turnpoint_jax.rollout import init_state, step
from turnpoint_jax.tps import braked_speed, clearance_speed, held_turn, patience_update
from turnpoint_jax.turning_point import (
    corridor_free,
    heading_side_ok,
    parse_settings,
    passage_width,
    search,
)
from turnpoint_jax.types import (
    MODE_LOCAL_MINIMUM,
    MODE_STRAIGHT,
    MODE_TURNING,
    PAPER_SETTINGS,
    SETTINGS,
    Gains,
    SimConfig,
)
from turnpoint_jax.world import to_world, world_from_dict

GAINS = Gains.paper()  # R_D = 0.4 m, the only gain the search reads
PAPER = SimConfig.paper_settings()
FAR = [-50.0, -50.0, 50.0, 50.0]  # bounds out of range: beams that miss every wall read no return


def tan_deg(a: float) -> float:
    return math.tan(math.radians(a))


# The margins leave the scan and its corners alone: those compile once, the search once per setting.
@functools.partial(jax.jit, static_argnames="cfg")
def _scan(pose, world, *, cfg):
    scan = raycast(pose, world, cfg)
    corners, groups = extract_corners(scan, cfg)
    return scan, corners, groups


_search = jax.jit(search, static_argnames="cfg")


def scene(goal, walls, pose=(0.0, 0.0, 0.0)):
    spec = world_from_dict(
        {
            "name": "t",
            "bounds": FAR,
            "start": list(pose),
            "goal": list(goal),
            "walls": [list(map(list, w)) for w in walls],
        }
    )
    world = to_world(spec, segment_capacity=16, circle_capacity=1)
    pose = jnp.asarray(pose, jnp.float32)
    return pose, world, *_scan(pose, world, cfg=PAPER)


def decide(cfg: SimConfig, goal, walls, pose=(0.0, 0.0, 0.0)):
    pose, world, scan, corners, groups = scene(goal, walls, pose)
    return _search(pose, world.goal, scan, corners, groups, jnp.int32(0), GAINS, cfg=cfg)


# One configuration per margin, the others as printed.
PASSAGE = PAPER.replace(passage_margin=0.05)
CORRIDOR = PAPER.replace(corridor_margin=0.1)
GUARD = PAPER.replace(side_guard=0.1)


# ---------------------------------------------------------------------------------------------
# Settings: names, values, the paper set.


def test_paper_settings_turn_every_margin_off():
    cfg = SimConfig.paper_settings(max_time=7.0)
    assert cfg.settings() == {
        "passage_margin": None,
        "corridor_margin": 0.0,
        "side_guard": None,
        "clearance_brake": None,
        "body_clearance": None,
        "minimum_patience": None,
        "turn_hold": None,
    }
    assert cfg.rollout.max_time == 7.0
    assert SimConfig().with_settings("paper") == SimConfig.paper_settings()
    assert PAPER.with_settings("default") == SimConfig()
    assert set(SETTINGS) == {"paper", "default"} and set(SETTINGS["default"]) == set(PAPER_SETTINGS)
    with pytest.raises(ValueError, match="unknown settings"):
        SimConfig().with_settings("fast")


def test_default_settings_are_simconfig_defaults():
    assert SimConfig().settings() == SETTINGS["default"]
    assert PAPER.replace(**SETTINGS["default"]) == SimConfig()


@pytest.mark.parametrize(
    ("text", "changes"),
    [
        ("paper", {}),
        ("paper,corridor_margin=0.05", {"corridor_margin": 0.05}),
        ("paper, side_guard = 0.1 ,passage_margin=0", {"side_guard": 0.1, "passage_margin": 0.0}),
    ],
    ids=["paper", "one-override", "spaces-and-zero"],
)
def test_parse_settings_overrides_the_paper_set(text, changes):
    assert parse_settings(text) == {**PAPER_SETTINGS, **changes}


def test_parse_settings_off_restores_the_paper_value():
    values = parse_settings(
        "default,side_guard=off,corridor_margin=off,passage_margin=off,clearance_brake=off,body_clearance=off"
        ",minimum_patience=off,turn_hold=off"
    )
    assert values == PAPER_SETTINGS
    assert parse_settings("default,minimum_patience=10")["minimum_patience"] == 10.0
    assert parse_settings("paper,turn_hold=0.1")["turn_hold"] == 0.1


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("fast", "unknown settings"),
        ("default,radius=0.3", "FIELD=VALUE"),
        ("default,side_guard", "FIELD=VALUE"),
        ("default,side_guard=-0.1", "side_guard"),
        ("default,corridor_margin=nan", "corridor_margin"),
        ("default,corridor_margin=wide", "corridor_margin"),
        ("default,minimum_patience=-1", "minimum_patience: expected seconds"),
        ("default,turn_hold=-0.1", "turn_hold: expected m/s"),
    ],
)
def test_parse_settings_rejects(text, message):
    with pytest.raises(ValueError, match=message):
        parse_settings(text)


def test_cli_settings_option(capsys):
    args = cli.build_parser().parse_args(["run", "w.json"])
    assert args.settings == "default"
    assert sim_config(None, record=False, settings="paper") == SimConfig.paper_settings()
    assert sim_config(5.0, record=True, settings="default") == SimConfig.create(record=True, max_time=5.0)
    for command in ("run", "eval", "demo"):
        argv = [command, *(["w.json"] if command != "demo" else []), "--settings", "papr"]
        assert cli.main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "--settings" in err and "papr" in err


# ---------------------------------------------------------------------------------------------
# Passage width against R_D + radius (A3, B1).


def test_passage_width():
    assert passage_width(GAINS, PAPER) == pytest.approx(0.5)  # the diameter, as printed
    cfg = PAPER.replace(passage_margin=0.05)
    assert float(passage_width(GAINS, cfg)) == pytest.approx(0.4 + 0.25 + 0.05)
    # Never below the diameter, whatever R_D.
    assert float(passage_width(GAINS._replace(RD=jnp.float32(0.1)), cfg)) == pytest.approx(0.5)


# Walls x = 3: y in [-2.9, -0.3] and [0.23, 2.5]. Scan flanks of the gap: beam 5 deg at 3 tan 5 = 0.2625
# (4 deg: 0.210 passes through) and beam -6 deg at -0.3153 (-5 deg: -0.262 passes): a free segment
# 0.578 m wide, wider than the 0.5 m robot but narrower than R_D + radius = 0.65 m. Goal (6, 1): the gap's
# upper flank costs 3.0115 + 3.0893 = 6.10 m, the lower one 6.29 m, the top of the upper wall (beam 39
# deg, (3, 2.4293)) 3.8604 + 3.3231 = 7.18 m, the bottom of the lower one (beam -44 deg) 9.09 m.
GAP_WALLS = [[(3.0, -2.9), (3.0, -0.3)], [(3.0, 0.23), (3.0, 2.5)]]
GAP_GOAL = (6.0, 1.0)


def test_paper_passage_test_sends_the_robot_into_a_gap_narrower_than_rd_plus_radius():
    tp = decide(PAPER, GAP_GOAL, GAP_WALLS)
    assert int(tp.mode) == MODE_TURNING
    # The gap's upper flank, a group start: passed on the robot's left, so the robot drives through the
    # gap with its centre R_D = 0.4 m below (3, 0.2625), its body reaching 0.4 + 0.25 = 0.65 m below it:
    # past the lower flank 0.578 m away.
    np.testing.assert_allclose(tp.point, (3.0, 3.0 * tan_deg(5)), atol=1e-4)
    assert int(tp.side) == 1


def test_passage_margin_drops_the_gap_and_goes_round_the_wall():
    tp = decide(PASSAGE, GAP_GOAL, GAP_WALLS)
    assert int(tp.mode) == MODE_TURNING
    # The next cheapest: the upper wall's top, its group's last point, passed on the robot's right.
    np.testing.assert_allclose(tp.point, (3.0, 3.0 * tan_deg(39)), atol=1e-4)
    assert int(tp.side) == -1


def test_passage_margin_keeps_a_gap_wide_enough():
    # Upper wall from 0.45: first return beam 9 deg at 3 tan 9 = 0.4752; the gap is 0.4752 + 0.3153 =
    # 0.79 m, above 0.65 + 0.05: still taken. A2 picks its upper flank (6.08 m against 6.29 m), but the
    # lower flank (3, -0.3153), nearer (3.0165 < 3.0374 m), lies 0.39 m < R_D from the tangent path
    # (heading 9 - asin(0.4 / 3.0374) = 1.43 deg): B2 moves there, passed on the robot's right -- still
    # through the gap.
    walls = [[(3.0, -2.9), (3.0, -0.3)], [(3.0, 0.45), (3.0, 2.5)]]
    tp = decide(PASSAGE, GAP_GOAL, walls)
    assert int(tp.mode) == MODE_TURNING
    np.testing.assert_allclose(tp.point, (3.0, -3.0 * tan_deg(6)), atol=1e-4)
    assert int(tp.side) == -1


# ---------------------------------------------------------------------------------------------
# Clearance margin of the straight corridor.

# A wall x = 3 from y = 0.27 up to 2.5, goal (6, 0) straight ahead. Its lowest return is beam 6 deg at
# (3, 3 tan 6) = (3, 0.3153) (5 deg: 0.2625 passes below), 0.3153 m from the line to the goal: outside a
# robot-wide corridor (0.25 m), inside one with a 0.1 m margin (0.35 m). The robot's disc would pass the
# wall's end 0.065 m off, less than the controller's overshoot.
GRAZE_WALL = [[(3.0, 0.27), (3.0, 2.5)]]


def test_paper_corridor_has_no_margin():
    tp = decide(PAPER, (6.0, 0.0), GRAZE_WALL)
    assert int(tp.mode) == MODE_STRAIGHT
    np.testing.assert_allclose(tp.point, (6.0, 0.0))


def test_corridor_margin_turns_round_a_grazing_wall_end():
    tp = decide(CORRIDOR, (6.0, 0.0), GRAZE_WALL)
    # 0.25 + 0.1 = 0.35 > 0.3153: blocked, and the wall's end (its group's first point, detour
    # 2 x 3.0165 = 6.03 m against 7.72 m over its top) is passed on the robot's left.
    assert int(tp.mode) == MODE_TURNING
    np.testing.assert_allclose(tp.point, (3.0, 3.0 * tan_deg(6)), atol=1e-4)
    assert int(tp.side) == 1


@pytest.mark.parametrize(
    ("margin", "free"), [(0.0, True), (0.06, True), (0.07, False), (0.1, False)], ids=str
)
def test_corridor_margin_threshold(margin, free):
    # The corridor test alone (no compilation per value): the wall's end is 0.3153 m off the line.
    pose, world, scan, _, _ = scene((6.0, 0.0), GRAZE_WALL)
    cfg = PAPER.replace(corridor_margin=margin)
    assert bool(corridor_free(pose, world.goal, scan, cfg)) == free


# ---------------------------------------------------------------------------------------------
# Side guard: an arm end of a U seen end-on.

# Arm W1 from its end T = (0.3, 0.35) to A = (2.3, 2.1), bottom W2 from A to B = (0.3, 4.1): a U whose
# inside lies left of W1, the robot at the origin on W1's outer side, T 0.46 m away at bearing 49.4 deg
# (A at 42.4 deg). Beams 43..49 deg see W1's outer face, beam 50 deg passes left of T and meets W2
# 2.6 m further: T, the last point of W1's group, flanks a free segment that leads into the U. The goal
# (-1.5, 3) lies beyond the U: via T 0.46 + 3.20 = 3.66 m, via W2's last point (beam 85 deg) 6.2 m.
U_WALLS = [[(0.3, 0.35), (2.3, 2.1)], [(2.3, 2.1), (0.3, 4.1)]]
U_GOAL = (-1.5, 3.0)


def beam_hit(angle_deg: float, a, b) -> np.ndarray:
    """Plain ray/segment intersection from the origin (numpy, float64)."""
    d = np.array([math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))])
    a, b = np.asarray(a, float), np.asarray(b, float)
    t, _ = np.linalg.solve(np.column_stack([d, a - b]), a)
    return t * d


ARM_END = beam_hit(49.0, *U_WALLS[0])  # W1's last return, ~1.8 cm from T


def test_paper_search_passes_a_near_arm_end_on_its_far_side():
    tp = decide(PAPER, U_GOAL, U_WALLS)
    assert int(tp.mode) == MODE_TURNING
    np.testing.assert_allclose(tp.point, ARM_END, atol=1e-4)
    # Side -1: keep T on the robot's right, i.e. cross in front of T, which lies on the robot's left, and
    # enter the U: the flip that makes the robot turn back into the arm it was rounding (docs/margins.md,
    # `side_guard`).
    assert int(tp.side) == -1
    assert ARM_END[1] > 0.0  # on the robot's left (heading +x)


def test_side_guard_passes_a_near_arm_end_on_its_heading_side():
    tp = decide(GUARD, U_GOAL, U_WALLS)
    # The candidate T(-1) is dropped (0.46 m < R_D + guard); the next, W2's last point, has T within R_D
    # of its path, and B2 moves to T passed on the side of the heading where T lies: the left (+1), round
    # the arm's outer face.
    assert int(tp.mode) == MODE_TURNING
    np.testing.assert_allclose(tp.point, ARM_END, atol=1e-4)
    assert int(tp.side) == 1


def test_side_guard_leaves_far_candidates_alone():
    # Robot at the origin facing +x; R_D + guard = 0.5 m.
    points = jnp.array([[0.3, 0.3], [0.3, 0.3], [0.3, -0.3], [0.3, -0.3], [2.0, 1.0], [2.0, -1.0]])
    sides = jnp.array([1, -1, 1, -1, -1, 1], jnp.int32)
    keep = heading_side_ok(jnp.zeros(3), points, sides, GAINS, GUARD)
    # Near points keep only the side of the heading they lie on; far points keep both.
    assert np.asarray(keep).tolist() == [True, False, False, True, True, True]
    assert bool(jnp.all(heading_side_ok(jnp.zeros(3), points, sides, GAINS, PAPER)))
    # The same test in a rotated frame: heading +y, a near point on the robot's left is at -x.
    pose = jnp.array([1.0, 1.0, math.pi / 2])
    keep = heading_side_ok(pose, jnp.array([[0.7, 1.2], [0.7, 1.2]]), jnp.array([1, -1]), GAINS, GUARD)
    assert np.asarray(keep).tolist() == [True, False]


# ---------------------------------------------------------------------------------------------
# Body clearance of the path to the turning point (B2 checks corners nearer than the candidate only).

# Wall W1 at x = 3 from y = -2 up to 0.5: its top return is beam 9 deg, P = (3, 3 tan 9) = (3, 0.4752),
# the last point of its group, passed on the robot's right (side -1). The tangent to its DRC leaves at
# 9 + asin(0.4 / |P|) = 16.57 deg and ends at T = (2.8855, 0.8585), 3.0105 m away. W2 starts 3.3 m out
# on the 16.8 deg ray; its first return, beam 17 deg at Q = (3.1650, 0.9676), is 0.519 m from P (a new
# group, a free segment wider than the robot), farther from the robot than P (B2 ignores it), 0.300 m
# from T (within radius + 0.1 of the path's end) and 0.12 m outside the DRC the robot's centre follows.
BODY_WALLS = [[(3.0, -2.0), (3.0, 0.5)], [(3.1592, 0.9538), (3.6, 2.0)]]
BODY_GOAL = (6.0, 1.0)
BODY = PAPER.replace(body_clearance=0.1)


def tangent_end(point, side, rd=0.4):
    """Plain numpy: the DRC tangent point from the origin, leaving ``point`` on ``side``."""
    d = float(np.hypot(*point))
    heading = math.atan2(point[1], point[0]) - side * math.asin(rd / d)
    reach = math.sqrt(d * d - rd * rd)
    return reach * np.array([math.cos(heading), math.sin(heading)])


def segment_distance(p, a, b):
    ab = b - a
    t = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def test_paper_path_test_keeps_a_turning_point_whose_path_grazes_an_obstacle_behind_it():
    tp = decide(PAPER, BODY_GOAL, BODY_WALLS)
    assert int(tp.mode) == MODE_TURNING
    top = np.array([3.0, 3.0 * tan_deg(9)])
    np.testing.assert_allclose(tp.point, top, atol=1e-4)
    assert int(tp.side) == -1
    end = tangent_end(top, -1)
    np.testing.assert_allclose(end, (2.8855, 0.8585), atol=1e-3)
    # W2's first return lies within the robot's radius plus 0.1 m of that path.
    _, _, scan, _, _ = scene(BODY_GOAL, BODY_WALLS)
    pts = np.asarray(scan.points)[np.asarray(scan.hit)]
    w2 = pts[pts[:, 1] > 0.9]  # W1 ends at y = 0.5
    q = beam_hit(17.0, *BODY_WALLS[1])
    np.testing.assert_allclose(w2[0], q, atol=1e-4)
    assert 0.29 < segment_distance(w2, np.zeros(2), end).min() < 0.35


def test_body_clearance_takes_a_turning_point_whose_path_clears_the_scan():
    tp = decide(BODY, BODY_GOAL, BODY_WALLS)
    assert int(tp.mode) == MODE_TURNING
    point = np.asarray(tp.point, np.float64)
    assert np.linalg.norm(point - (3.0, 3.0 * tan_deg(9))) > 0.1  # not W1's top any more
    # Independent check: no return ahead of the robot, farther than R_D from the new turning point, comes
    # within 0.35 m of the straight path to its tangent point.
    end = tangent_end(point, int(tp.side))
    _, _, scan, _, _ = scene(BODY_GOAL, BODY_WALLS)
    pts = np.asarray(scan.points, np.float64)[np.asarray(scan.hit)]
    keep = (pts @ end > 0.0) & (np.linalg.norm(pts - point, axis=1) >= 0.4)
    assert segment_distance(pts[keep], np.zeros(2), end).min() >= 0.35


def test_body_clearance_with_no_clear_path_is_a_local_minimum():
    # A margin so wide (5 m) that no path clears the scan: no passage, so the local-minimum rule takes
    # the scan's end point with the shorter detour (worked out here from the scan in plain numpy). As
    # printed, and with 0.1 m, the same scene is a turning decision.
    wide = PAPER.replace(body_clearance=5.0)
    tp = decide(wide, BODY_GOAL, BODY_WALLS)
    assert int(decide(PAPER, BODY_GOAL, BODY_WALLS).mode) == int(decide(BODY, BODY_GOAL, BODY_WALLS).mode)
    assert int(decide(BODY, BODY_GOAL, BODY_WALLS).mode) == MODE_TURNING
    assert int(tp.mode) == MODE_LOCAL_MINIMUM
    _, _, scan, _, _ = scene(BODY_GOAL, BODY_WALLS)
    pts = np.asarray(scan.points, np.float64)[np.asarray(scan.hit)]
    ends = {1: pts[-1], -1: pts[0]}  # left end (highest beam), right end
    cost = {k: np.linalg.norm(p) + np.linalg.norm(np.array(BODY_GOAL) - p) for k, p in ends.items()}
    escape = min(cost, key=lambda k: (cost[k], -k))
    np.testing.assert_allclose(tp.point, ends[escape], atol=1e-5)
    assert int(tp.side) == -escape and int(tp.memory) == escape


def test_body_clearance_leaves_a_clear_path_alone():
    # Without W2 the path to W1's top is clear: the same decision as printed.
    walls = BODY_WALLS[:1]
    paper, body = decide(PAPER, BODY_GOAL, walls), decide(BODY, BODY_GOAL, walls)
    np.testing.assert_allclose(body.point, paper.point)
    assert int(body.side) == int(paper.side) and int(body.mode) == int(paper.mode) == MODE_TURNING


# ---------------------------------------------------------------------------------------------
# Clearance brake: the control law's v capped so the robot can stop before the scan.


def test_free_travel_straight_and_arc():
    pose = jnp.zeros(3)
    pts = jnp.array([[1.0, 0.1], [1.0, 0.5], [-0.1, 0.2], [0.1, 0.2]])

    def travel(v, w, mask, reach=0.3):
        return float(free_travel(pose, jnp.float32(v), jnp.float32(w), pts, jnp.array(mask), reach))

    # Straight: contact when the centre is sqrt(0.3^2 - 0.1^2) short of the point's foot at x = 1.
    assert travel(0.3, 0.0, [True, False, False, False]) == pytest.approx(1.0 - math.sqrt(0.08), abs=1e-5)
    assert math.isinf(travel(0.3, 0.0, [False, True, False, False]))  # 0.5 m to the side: never met
    # Inside the disc already (no floor: every point keeps the whole reach): blocks only ahead of the
    # robot (here 63 degrees off the heading).
    assert math.isinf(travel(0.3, 0.0, [False, False, True, False]))
    assert travel(0.3, 0.0, [False, False, False, True]) == 0.0
    # Left turn of radius 1 about (0, 1): the point (1, 1) lies on the arc a quarter turn on; the disc meets
    # it a chord of 0.3 earlier, an angle of 2 asin(0.15).
    one = jnp.array([[1.0, 1.0]])
    arc = float(free_travel(pose, jnp.float32(0.3), jnp.float32(0.3), one, jnp.array([True]), 0.3))
    assert arc == pytest.approx(math.pi / 2 - 2 * math.asin(0.15), abs=1e-5)
    # Mirrored: a right turn meets the mirrored point the same way, and misses the original one.
    right = float(
        free_travel(
            pose, jnp.float32(0.3), jnp.float32(-0.3), -one * jnp.array([-1.0, 1.0]), jnp.array([True]), 0.3
        )
    )
    assert right == pytest.approx(arc, abs=1e-5)
    assert math.isinf(
        float(free_travel(pose, jnp.float32(0.3), jnp.float32(-0.3), one, jnp.array([True]), 0.3))
    )


def _marched_travel(v, w, points, reach, floor, step=1e-5, length=1.0):
    """Plain-numpy reference of ``free_travel`` for a robot at the origin heading +x: march along the arc
    in steps of ``step`` metres until the centre comes within a point's disc (``reach``, or ``floor`` for a
    point already within ``reach``). No abeam allowance and no cone ahead: the cases keep off both."""
    points = np.asarray(points, np.float64)
    d0 = np.hypot(points[:, 0], points[:, 1])
    disc = np.where(d0 > reach, reach, floor)
    s = np.arange(0.0, length, step)
    if abs(w / v) < 1.0 / 20.0:
        centres = np.stack([s, np.zeros_like(s)], axis=1)
    else:
        r = v / w
        centres = np.stack([r * np.sin(s / r), r * (1.0 - np.cos(s / r))], axis=1)
    gaps = np.hypot(centres[:, None, 0] - points[None, :, 0], centres[:, None, 1] - points[None, :, 1])
    hit = np.any(gaps < disc[None, :], axis=1)
    return float(s[np.argmax(hit)]) if hit.any() else math.inf


def test_free_travel_inside_the_margin():
    # Reach 0.30 m, floor 0.275 m (the rollout's: radius + half the brake's margin). A return 0.28 m away
    # on the left edge beam (bearing 90 degrees: ahead of the robot only by float rounding) used to stop
    # the robot for good, and so did a convex face beside it that a straight drive passes 5 mm nearer.
    pose = jnp.array([3.0, 2.0, 0.2])
    reach, floor = 0.3, 0.275

    def polar(points):  # (bearing in degrees, distance) -> robot frame
        b = np.radians([p[0] for p in points])
        d = np.array([p[1] for p in points])
        return d[:, None] * np.stack([np.cos(b), np.sin(b)], axis=1)

    def at(*points, w=0.0):
        rel = polar(points)
        c, s = math.cos(0.2), math.sin(0.2)
        xy = np.asarray(pose[:2]) + rel @ np.array([[c, s], [-s, c]])
        mask = jnp.ones(len(points), bool)
        args = (pose, jnp.float32(0.3), jnp.float32(w), jnp.asarray(xy, jnp.float32), mask, reach, floor)
        return float(free_travel(*args))

    def marched(*points, w=0.0):
        return _marched_travel(0.3, w, polar(points), reach, floor)

    assert math.degrees(ABEAM) == pytest.approx(5.0)
    # Within 5 degrees of abeam a point in the margin does not block, straight on or turning away from it.
    for bearing in (90.0, 87.0, 85.5, -90.0, -86.0):
        assert math.isinf(at((bearing, 0.28))), bearing
        assert math.isinf(at((bearing, 0.28), w=-0.5 if bearing > 0 else 0.5)), bearing
    # A point in the margin within AHEAD (60 degrees) of the heading is driven at head-on: it blocks.
    assert math.degrees(AHEAD) == pytest.approx(60.0)
    for bearing in (0.0, -30.0, 55.0):
        assert at((bearing, 0.28)) == 0.0, bearing
    assert math.isinf(at((120.0, 0.28)))  # behind
    # Beside the robot it may come nearer, down to the floor: straight on, it is met once the centre is
    # sqrt(floor^2 - y^2) short of its foot, and never if it lies farther than the floor from the path
    # (84 degrees: y = 0.28 sin 84 = 0.2785 m).
    assert math.isinf(at((84.0, 0.28))) and math.isinf(at((-84.0, 0.28)))
    for bearing in (70.0, -75.0):
        x, y = 0.28 * math.cos(math.radians(bearing)), 0.28 * math.sin(math.radians(bearing))
        assert at((bearing, 0.28)) == pytest.approx(x - math.sqrt(floor**2 - y**2), abs=1e-5), bearing
        assert at((bearing, 0.28)) == pytest.approx(marched((bearing, 0.28)), abs=1e-4), bearing
    # Turning towards it: the arc of radius 0.6 m meets it as the plain-numpy march does.
    assert at((70.0, 0.28), w=0.5) == pytest.approx(marched((70.0, 0.28), w=0.5), abs=1e-4)
    assert at((70.0, 0.28), w=0.5) < at((70.0, 0.28))
    assert math.isinf(at((87.0, 0.28), w=0.5))  # the arc passes it 0.279 m off: never within the floor
    # Each point keeps its own disc: a point at 65 degrees, 0.29 m away (inside the margin) gets the floor
    # whatever the abeam point; one 0.4 m ahead (outside it) the whole reach, whatever lies behind.
    x, y = 0.29 * math.cos(math.radians(65.0)), 0.29 * math.sin(math.radians(65.0))
    assert at((90.0, 0.28), (65.0, 0.29)) == pytest.approx(x - math.sqrt(floor**2 - y**2), abs=1e-5)
    assert at((150.0, 0.26), (0.0, 0.4)) == pytest.approx(0.4 - reach, abs=1e-5)
    assert at((0.0, 0.26)) == 0.0  # within the floor, ahead
    # Outside the margin the contact geometry is the plain one: abeam at 0.31 m is never met, straight on.
    assert math.isinf(at((90.0, 0.31)))
    assert at((0.0, 0.5)) == pytest.approx(0.2, abs=1e-5)


@pytest.mark.parametrize("free", [0.0, 0.01, 0.05, 0.12, 0.3])
def test_braking_speed_stops_within_the_free_travel(free):
    a_max, dt = 0.5, 0.05
    v = float(braking_speed(jnp.float32(free), a_max, dt))
    assert v >= 0.0
    # One period at v, then braking at a_max: exactly the free travel.
    assert v * dt + v * v / (2 * a_max) == pytest.approx(free, abs=1e-5)


def test_capped_law_keeps_eq7_plus_the_cap_term():
    # Lyapunov derivative along the error dynamics with v lowered by delta >= 0: Eq. 7 + delta e1.
    gains = Gains.paper_dm()
    e = jnp.array([[0.3, -0.2, 0.4], [-0.1, 0.3, -1.0], [0.05, 0.0, 2.0]])
    v_nv, w_nv = jnp.float32(0.3), jnp.float32(0.2)
    v, w = control_law(e, v_nv, w_nv, gains)
    delta = jnp.array([0.1, 0.0, 0.25])
    grad = jax.vmap(jax.grad(lambda x: lyapunov(x, gains)))(e)
    dv = jnp.sum(grad * error_dynamics(e, v - delta, w, v_nv, w_nv), axis=-1)
    expected = lyapunov_derivative(e, v_nv, gains) + delta * e[:, 0]
    np.testing.assert_allclose(dv, expected, rtol=1e-5, atol=1e-6)


def test_held_turn_changes_eq7_by_the_reversed_turn_only():
    # With the law's w reversed (turn_hold), V' along the error dynamics is Eq. 7 + 2 w sin(e3) / k2: the
    # heading term of V = ... + (1 - cos e3) / k2 is the only one w enters (its e1 e2 terms cancel).
    gains = Gains.paper_dm()
    e = jnp.array([[-0.3, -0.2, 0.4], [-0.1, 0.3, -1.0], [-0.05, 0.0, 2.0]])
    v_nv, w_nv = jnp.float32(0.3), jnp.float32(0.2)
    v, w = control_law(e, v_nv, w_nv, gains)
    grad = jax.vmap(jax.grad(lambda x: lyapunov(x, gains)))(e)
    dv = jnp.sum(grad * error_dynamics(e, v, -w, v_nv, w_nv), axis=-1)
    expected = lyapunov_derivative(e, v_nv, gains) + 2.0 * w * jnp.sin(e[:, 2]) / gains.k2
    np.testing.assert_allclose(dv, expected, rtol=1e-5, atol=1e-6)


def _facing_wall(bottom: float, top: float, goal: list[float]):
    """(world, state): a wall at x = 0.45 from y = bottom to top, the robot at the origin heading +x at
    Vmax (0.33 m/s, w = 0), 0.2 m from the wall with its body."""
    spec = world_from_dict(
        {
            "name": "t",
            "bounds": FAR,
            "start": [0.0, 0.0, 0.0],
            "goal": goal,
            "walls": [[[0.45, bottom], [0.45, top]]],
        }
    )
    world = to_world(spec, segment_capacity=16, circle_capacity=1)
    state = init_state(world, jax.random.PRNGKey(0))
    return world, state._replace(robot=state.robot._replace(v=jnp.float32(0.33)))


def _drive(cfg, steps=120):
    # The wall from y = -3 to 0.6, the goal (3, 0) behind it: the turning point is the wall's top end, a
    # sharp left turn away.
    world, state = _facing_wall(-3.0, 0.6, [3.0, 0.0])
    advance = jax.jit(lambda s: step(s, world, Gains.paper_dm(), cfg)[0])
    for _ in range(steps):
        state = advance(state)
    return state


def test_paper_robot_at_speed_meets_a_near_wall():
    state = _drive(PAPER)
    # Braking from 0.33 m/s takes 0.11 m; turning away at |w| <= 1.5 rad/s does not clear 0.2 m.
    assert bool(state.collided)


def test_clearance_brake_stops_short_and_turns_away():
    state = _drive(PAPER.replace(clearance_brake=0.05))
    assert not bool(state.collided)
    assert float(state.metrics.min_clearance) > 0.0
    assert float(state.pose[1]) > 0.6  # past the wall's top end


def test_clearance_brake_looks_along_the_motion_the_acceleration_limits_allow():
    # At 0.33 m/s heading +x with w = 0, a wall at x = 0.45. The law asks v = 1, w = 20 rad/s (turn in
    # place), but this period can only reach v = 0.33 + 0.025 = 0.355, w = 0.15 (a_max, alpha_max x
    # 0.05 s): an arc of radius R = 0.355 / 0.15. The disc grown to 0.30 m meets the wall when its centre
    # is at x = 0.15: phi = asin(0.15 / R), free travel R phi = 0.1501 m, and the speed that stops within
    # it one period late is a (sqrt(dt^2 + 2 free / a) - dt) = 0.3632 m/s. Along the asked arc (a circle
    # of 5 cm radius) nothing is ever met, and the law's v would pass unbraked.
    cfg = PAPER.replace(clearance_brake=0.05)
    world, state = _facing_wall(-2.0, 2.0, [4.0, 0.0])
    scan = raycast(state.pose, world, cfg)
    v_cmd, w_cmd = jnp.float32(1.0), jnp.float32(20.0)
    radius = 0.355 / 0.15
    free = radius * math.asin(0.15 / radius)
    expected = 0.5 * (math.sqrt(0.05**2 + 2.0 * free / 0.5) - 0.05)
    assert abs(free - 0.1501) < 1e-4 and abs(expected - 0.3632) < 1e-4
    got = float(braked_speed(state, v_cmd, w_cmd, scan, jnp.float32(0.4), cfg))
    assert got == pytest.approx(expected, abs=3e-3)  # the scan's points are 1 degree apart
    assert float(clearance_speed(state.pose, v_cmd, w_cmd, scan, cfg)) > 1.0


# ---------------------------------------------------------------------------------------------
# The weight method's remembered side flipped after a stall (minimum_patience).

# A pocket open behind the robot: walls at y = -0.38 and y = 0.8 from x = -1 to 0.8, closed at x = 0.8;
# the goal (5, 0) beyond it. Every beam returns a point on one connected group: no free segment, a local
# minimum. The scan's end points are the hits of the edge beams (-90 and +90 degrees): p_re = (0, -0.38)
# on the robot's right, inside its DRC (R_D = 0.4 m), and p_le = (0, 0.8).
_POCKET = [[[-1.0, -0.38], [0.8, -0.38]], [[0.8, -0.38], [0.8, 0.8]], [[0.8, 0.8], [-1.0, 0.8]]]
_PATIENCE = 1.0  # [s]: 20 steps of 0.05 s
_step = jax.jit(step, static_argnames="cfg")


def _pocket_step(cfg, stall, progress_distance=5.0, memory=-1):
    spec = world_from_dict(
        {"name": "t", "bounds": FAR, "start": [0.0, 0.0, 0.0], "goal": [5.0, 0.0], "walls": _POCKET}
    )
    world = to_world(spec, segment_capacity=16, circle_capacity=1)
    state = init_state(world, jax.random.PRNGKey(0), cfg)
    # The rollout's first step (``started`` false): the search reads the count as given.
    planner = state.planner._replace(
        memory=jnp.int32(memory),
        stall_steps=jnp.int32(stall),
        progress_distance=jnp.float32(progress_distance),
    )
    return _step(state._replace(planner=planner), world, Gains.paper_dm(), cfg=cfg)


def _counted(new):
    """(stall steps, distance to beat) after the step ``new`` ended: what the next step's start makes of
    the count (``tps.patience_update``, from the pose the step ended at)."""
    p = new.planner
    stall, progress = patience_update(p, new.pose, jnp.array([5.0, 0.0]), p.memory, p.flipped)
    return int(stall), float(progress)


@pytest.mark.parametrize("stall", [0, 19])
def test_patience_keeps_the_remembered_side_until_it_runs_out(stall):
    cfg = SimConfig.create(minimum_patience=_PATIENCE)
    new, rec = _pocket_step(cfg, stall)
    assert int(rec.mode) == MODE_LOCAL_MINIMUM
    np.testing.assert_allclose(np.asarray(rec.turning_point), [0.0, -0.38], atol=1e-5)  # p_re, RIGHT
    assert int(new.planner.memory) == -1
    # The robot, starting at rest, moves at most a_max dt * dt = 1.25 mm: nowhere near 5 cm nearer the goal.
    assert _counted(new) == (stall + 1, 5.0)


def test_patience_flips_the_remembered_side_after_a_stall():
    cfg = SimConfig.create(minimum_patience=_PATIENCE)
    new, rec = _pocket_step(cfg, stall=20)
    assert int(rec.mode) == MODE_LOCAL_MINIMUM
    np.testing.assert_allclose(np.asarray(rec.turning_point), [0.0, 0.8], atol=1e-5)  # p_le, LEFT
    assert int(new.planner.memory) == 1 and bool(new.planner.flipped)
    # The count restarts from the robot's distance to the goal after the step.
    stall, progress = _counted(new)
    assert stall == 0
    expected = math.hypot(5.0 - float(new.pose[0]), float(new.pose[1]))
    assert progress == pytest.approx(expected, abs=1e-5)


def test_patience_restarts_on_progress_and_is_off_as_printed():
    cfg = SimConfig.create(minimum_patience=_PATIENCE)
    # 5 m from the goal against 5.1 m to beat: progress, the count restarts.
    new, _ = _pocket_step(cfg, stall=10, progress_distance=5.1)
    assert _counted(new)[0] == 0 and int(new.planner.memory) == -1
    # No side remembered yet: nothing to flip; the local minimum picks the cheaper end, p_re
    # (0.38 + |(5, 0.38)| = 5.39 m against 0.8 + |(5, -0.8)| = 5.86 m).
    new, rec = _pocket_step(cfg, stall=30, memory=0)
    np.testing.assert_allclose(np.asarray(rec.turning_point), [0.0, -0.38], atol=1e-5)
    assert int(new.planner.memory) == -1
    # Off (the paper value): the side is kept however long the stall, and the count is not kept.
    new, rec = _pocket_step(SimConfig.create(minimum_patience=None), stall=30)
    np.testing.assert_allclose(np.asarray(rec.turning_point), [0.0, -0.38], atol=1e-5)
    assert int(new.planner.memory) == -1 and int(new.planner.stall_steps) == 30


# ---------------------------------------------------------------------------------------------
# An in-place turn that keeps its direction (turn_hold).


def _held(v_now, w_now, v_cmd, w_cmd, hold=0.05):
    world = to_world(world_from_dict(_ROOM), segment_capacity=8, circle_capacity=1)
    state = init_state(world, jax.random.PRNGKey(0))
    state = state.robot._replace(v=jnp.float32(v_now), w=jnp.float32(w_now))
    cfg = SimConfig.create(turn_hold=hold)
    return float(held_turn(state, jnp.float32(v_cmd), jnp.float32(w_cmd), cfg))


_ROOM = {"name": "t", "bounds": [0, 0, 4, 4], "start": [1.0, 1.0, 0.0], "goal": [3.0, 3.0]}


def test_held_turn_turns_an_opposite_turn_round_only_in_place():
    # At rest, turning left (w = 0.3), the law asks v <= 0 and a right turn of 2 rad/s: turned round.
    assert _held(0.0, 0.3, -0.1, -2.0) == 2.0
    assert _held(0.04, -0.3, 0.0, 1.5) == -1.5  # slower than the hold speed, v = 0 asked
    # Left as the law gives it: a via pose ahead (v > 0), a robot faster than the hold speed, a turn
    # the same way, a robot not turning yet.
    assert _held(0.0, 0.3, 0.1, -2.0) == -2.0
    assert _held(0.06, 0.3, -0.1, -2.0) == -2.0
    assert _held(0.0, 0.3, -0.1, 2.0) == 2.0
    assert _held(0.0, 0.0, -0.1, -2.0) == -2.0


def test_turn_hold_keeps_the_robot_turning_in_the_pocket():
    # The pocket with the left end remembered: the turning point p_le = (0, 0.8), its via pose behind the
    # robot on its left, so the law asks v < 0 and a left turn. The robot, at rest, turns right at
    # 0.3 rad/s. As printed the rotation swings back by alpha_max dt = 0.15 rad/s towards the law's left
    # turn; with the hold it keeps turning right, faster by the same 0.15 rad/s.
    for hold, expected in ((None, -0.15), (0.05, -0.45)):
        cfg = SimConfig.create(minimum_patience=None, turn_hold=hold)
        spec = world_from_dict(
            {"name": "t", "bounds": FAR, "start": [0.0, 0.0, 0.0], "goal": [5.0, 0.0], "walls": _POCKET}
        )
        world = to_world(spec, segment_capacity=16, circle_capacity=1)
        state = init_state(world, jax.random.PRNGKey(0), cfg)
        state = state._replace(
            robot=state.robot._replace(w=jnp.float32(-0.3)),
            planner=state.planner._replace(memory=jnp.int32(1)),
        )
        new, rec = _step(state, world, Gains.paper_dm(), cfg=cfg)
        np.testing.assert_allclose(np.asarray(rec.turning_point), [0.0, 0.8], atol=1e-5)
        assert float(new.v) == 0.0
        assert float(new.w) == pytest.approx(expected, abs=1e-6), hold
