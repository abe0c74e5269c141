"""Baseline planners (VFH+, CVM, DWA): the definitions pinned on hand-built scenes, and end to end.

Arc distances are checked against a plain-numpy march along the arc; the valley choice of VFH against
hand-worked histograms; the velocity choice of CVM and DWA against an independent numpy check of the
window, the limits and the stopping distance on the chosen arc; and every planner drives an empty room
and a room with one box to the goal without collision.
"""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from turnpoint_jax import planner
from turnpoint_jax.baselines import (
    BASELINES,
    CVMParams,
    DWAParams,
    VFHParams,
    common,
    cvm,
    default_params,
    dwa,
    load_params,
    params_from_dict,
    vfh,
)
from turnpoint_jax.gains_io import GainsError, gains_to_dict
from turnpoint_jax.raycast import raycast
from turnpoint_jax.rollout import simulate
from turnpoint_jax.types import Gains, SimConfig
from turnpoint_jax.world import pack_worlds, to_world, world_from_dict

CFG = SimConfig()
R = 0.3  # [m] disc radius of the arc tests

# Jitted once per module (the configuration is static): eager calls would dispatch op by op.
COMMAND = {name: jax.jit(m.command, static_argnums=6) for name, m in BASELINES.items()}
EVALUATE = {"cvm": jax.jit(cvm.evaluate, static_argnums=6), "dwa": jax.jit(dwa.evaluate, static_argnums=6)}
HISTOGRAM = jax.jit(vfh.histogram, static_argnums=5)
CHOOSE = jax.jit(vfh.choose)
ARC = jax.jit(common.arc_distance)
RAYCAST = jax.jit(raycast, static_argnums=2)


# ---------------------------------------------------------------------------------------------
# Arc distance


def march(k: float, p, r: float, limit: float, n: int = 40_001) -> np.ndarray:
    """Distance along the arc of curvature k until the centre comes within r of each point p (numpy).

    ``p`` is (2,) or (P, 2); the arc is sampled every limit / (n - 1) metres.
    """
    s = np.linspace(0.0, limit, n)
    if k == 0.0:
        x, y = s, np.zeros_like(s)
    else:
        x, y = np.sin(k * s) / k, (1.0 - np.cos(k * s)) / k
    p = np.asarray(p, np.float64).reshape(-1, 2)
    near = np.hypot(x[None, :] - p[:, :1], y[None, :] - p[:, 1:]) <= r  # (P, n)
    return np.where(near.any(axis=1), s[np.argmax(near, axis=1)], limit)


def arc(k, points, r=R, limit=8.0, valid=None):
    points = jnp.asarray(points, jnp.float32).reshape(-1, 2)
    valid = jnp.ones(points.shape[0], bool) if valid is None else jnp.asarray(valid)
    k = jnp.asarray(k, jnp.float32).reshape(-1)
    return np.asarray(ARC(k, points, valid, jnp.float32(r), jnp.float32(limit)))


@pytest.mark.parametrize(
    ("k", "p", "expected"),
    [
        (0.0, (2.0, 0.1), 2.0 - math.sqrt(R * R - 0.01)),  # straight: p_x - sqrt(r^2 - p_y^2)
        (0.0, (2.0, 0.5), 8.0),  # beside the straight path
        (0.0, (-1.0, 0.0), 8.0),  # behind
        # k = 1: the point (1, 1) is on the centre's circle a quarter turn ahead; the contact comes delta
        # earlier, cos(delta) = (1 + 1 - r^2) / 2.
        (1.0, (1.0, 1.0), math.pi / 2 - math.acos((2.0 - R * R) / 2.0)),
        (-1.0, (1.0, -1.0), math.pi / 2 - math.acos((2.0 - R * R) / 2.0)),  # mirrored
        (1.0, (1.0, -1.0), 8.0),  # the left arc never comes near (1, -1)
        (2.0, (0.0, 0.1), 0.0),  # inside the disc already
    ],
    ids=["straight", "beside", "behind", "quarter-turn", "mirrored", "other-side", "inside"],
)
def test_arc_distance_hand_worked(k, p, expected):
    assert arc(k, p)[0] == pytest.approx(expected, abs=1e-4)


def test_arc_distance_matches_a_march_along_the_arc():
    rng = np.random.default_rng(3)
    ks = np.concatenate([[0.0, 1e-4, -1e-4, 1e-7], rng.uniform(-6.0, 6.0, 24), rng.uniform(-40, 40, 4)])
    pts = rng.uniform(-3.0, 3.0, (60, 2))
    pts = pts[np.hypot(pts[:, 0], pts[:, 1]) > R + 0.01]
    one_at_a_time = jax.vmap(lambda p: ARC(jnp.asarray(ks, jnp.float32), p[None], jnp.ones(1, bool), R, 8.0))
    got = np.asarray(one_at_a_time(jnp.asarray(pts, jnp.float32))).T  # (arcs, points)
    want = np.stack([march(float(k), pts, R, 8.0) for k in ks])
    np.testing.assert_allclose(got, want, atol=4e-4)  # the march's step is 2e-4 m
    # All points at once: the nearest contact of each arc.
    np.testing.assert_allclose(arc(ks, pts), want.min(axis=1), atol=4e-4)


def test_arc_distance_ignores_invalid_points_and_caps_at_the_limit():
    d = arc([0.0, 0.5], [(1.0, 0.0), (2.0, 0.0)], valid=[False, True], limit=1.5)
    assert d[0] == pytest.approx(1.5)  # the first point is masked, the second lies beyond the limit
    assert 0.0 < d[1] <= 1.5


def test_seen_arc_length_is_half_a_turn_for_a_180_degree_scanner():
    got = np.asarray(common.seen_arc_length(jnp.array([0.0, 2.0, -0.5]), math.pi))
    assert (
        got[0] == np.inf and got[1] == pytest.approx(math.pi / 2.0) and got[2] == pytest.approx(2.0 * math.pi)
    )


# ---------------------------------------------------------------------------------------------
# Scenes


def scene(obstacles=(), walls=(), circles=(), start=(1.0, 3.0, 0.0), goal=(7.0, 3.0), bounds=(0, 0, 8, 6)):
    return world_from_dict(
        {
            "name": "scene",
            "bounds": list(bounds),
            "start": list(start),
            "goal": list(goal),
            "obstacles": [list(map(list, p)) for p in obstacles],
            "walls": [list(map(list, w)) for w in walls],
            "circles": [list(c) for c in circles],
        }
    )


def scan_of(spec, pose):
    return RAYCAST(jnp.asarray(pose, jnp.float32), to_world(spec), CFG)


# ---------------------------------------------------------------------------------------------
# VFH


def hist_from_free(free, density=None):
    centres = vfh.sector_centres(CFG)
    free = jnp.asarray(free)
    density = jnp.zeros(centres.shape) if density is None else jnp.asarray(density)
    return vfh.Histogram(centres, density, free, jnp.zeros(()))


def free_mask(*runs):
    """37 sectors (5 degrees, -90..90); ``runs`` of free sector indices (inclusive bounds)."""
    m = np.zeros(37, bool)
    for a, b in runs:
        m[a : b + 1] = True
    return m


DEG = math.pi / 180.0
PARAMS_VFH = VFHParams.default()._replace(mu3=jnp.float32(0.0))  # no previous direction in these cases


@pytest.mark.parametrize(
    ("runs", "goal_deg", "expected_deg"),
    [
        # Two narrow valleys (25 and 30 degrees wide, narrower than 80): the one nearer the goal, at its
        # centre. Sector j is centred at (j - 18) * 5 degrees.
        (((2, 6), (24, 29)), -40.0, (-80.0 + -60.0) / 2),  # sectors 2..6: -80..-60 degrees
        (((2, 6), (24, 29)), 50.0, (30.0 + 55.0) / 2),  # sectors 24..29: 30..55 degrees
        # A wide valley (sectors 10..36, -40..90 degrees, 130 wide) that holds the goal: straight at it.
        (((10, 36),), 20.0, 20.0),
        # The goal outside the wide valley, to its right: the direction wide/2 inside the right border.
        (((10, 36),), -70.0, -40.0 + 40.0),
        # ... and far to the left (beyond the field of view): wide/2 inside the left border.
        (((10, 36),), 170.0, 90.0 - 40.0),
    ],
    ids=["narrow-right", "narrow-left", "wide-holds-goal", "wide-right-border", "wide-left-border"],
)
def test_vfh_picks_the_valley_nearest_the_goal(runs, goal_deg, expected_deg):
    hist = hist_from_free(free_mask(*runs))
    choice = CHOOSE(hist, jnp.float32(goal_deg * DEG), jnp.float32(0.0), PARAMS_VFH)
    assert bool(choice.found)
    assert float(choice.direction) / DEG == pytest.approx(expected_deg, abs=1e-3)


def test_vfh_all_blocked_heads_for_the_least_dense_sector_slowly():
    # Boxed in (a wall 0.5 m ahead, walls 0.4 m either side): no free sector. The robot turns toward the
    # least dense direction of the smoothed histogram, and the density there holds it almost still.
    spec = scene(walls=[[(1.5, 2.0), (1.5, 4.0)], [(1.0, 3.4), (1.6, 3.4)], [(1.0, 2.6), (1.6, 2.6)]])
    pose = jnp.array([1.0, 3.0, 0.0])
    p = VFHParams.default()
    scan = scan_of(spec, pose)
    hist = HISTOGRAM(pose, jnp.float32(0.0), scan, jnp.array([7.0, 3.0]), p, CFG)
    assert not np.any(np.asarray(hist.free))
    v, w = COMMAND["vfh"](pose, jnp.float32(0.0), jnp.float32(0.0), scan, jnp.array([7.0, 3.0]), p, CFG)
    smooth = np.convolve(
        np.pad(np.asarray(hist.density), 2, mode="edge"), np.array([1, 2, 3, 2, 1]) / 9, "valid"
    )
    least = float(hist.centres[int(np.argmin(smooth))])
    assert float(w) == pytest.approx(
        np.clip(float(p.k_steer) * least, -CFG.robot.w_max, CFG.robot.w_max), abs=1e-5
    )
    assert 0.0 <= float(v) < 0.1 * float(p.Vmax)


@pytest.mark.parametrize("goal_y", [1.0, 3.0, 5.0], ids=["goal-right", "goal-ahead", "goal-left"])
def test_vfh_never_steers_into_an_enlarged_obstacle(goal_y):
    # A wall across the way with two gaps; the chosen direction must clear every enlarged scan point.
    spec = scene(
        walls=[[(2.5, 0.0), (2.5, 1.6)], [(2.5, 2.4), (2.5, 3.6)], [(2.5, 4.4), (2.5, 6.0)]],
        goal=(7.0, goal_y),
    )
    pose = jnp.array([1.0, 3.0, 0.0])
    p = VFHParams.default()
    scan = scan_of(spec, pose)
    hist = HISTOGRAM(pose, jnp.float32(0.0), scan, jnp.array([7.0, goal_y]), p, CFG)
    _, bearing = common.goal_in_robot_frame(pose, jnp.array([7.0, goal_y]))
    choice = CHOOSE(hist, bearing, jnp.float32(0.0), p)
    assert bool(choice.found)
    direction = float(choice.direction)
    # Independent check: no scan point within the window has its enlargement cone over the direction.
    pts = np.asarray(scan.points)[np.asarray(scan.hit)] - np.array([1.0, 3.0])
    d = np.hypot(pts[:, 0], pts[:, 1])
    beta = np.arctan2(pts[:, 1], pts[:, 0])
    near = d <= float(p.window)
    cone = np.arcsin(np.minimum((CFG.robot.radius + float(p.safety)) / d[near], 1.0))
    gap = np.abs((direction - beta[near] + np.pi) % (2 * np.pi) - np.pi)
    assert np.all(gap > cone - 1e-6)
    # The gap nearer the goal: the upper one (y 3.6..4.4) for a goal above, the lower (1.6..2.4) below.
    if goal_y > 3.0:
        assert direction > 0.0
    elif goal_y < 3.0:
        assert direction < 0.0


def test_vfh_slows_down_as_the_way_ahead_fills():
    # VFH's speed law: v <= Vmax (1 - min(h_c, h_m) / h_m), h_c the density in the direction of travel,
    # here summed in numpy from the scan (magnitude a - b d^2 of each point whose enlarged cone covers 0).
    p = VFHParams.default()
    a, window, r_rs = float(p.a), float(p.window), CFG.robot.radius + float(p.safety)
    bound = []
    for x in (3.4, 2.6, 2.0, 1.6):  # a disc ahead, ever closer
        spec = scene(circles=[(x, 3.0, 0.15)])
        pose = jnp.array([1.0, 3.0, 0.0])
        scan = scan_of(spec, pose)
        v, _ = COMMAND["vfh"](pose, jnp.float32(0.3), jnp.float32(0.0), scan, jnp.array([7.0, 3.0]), p, CFG)
        pts = np.asarray(scan.points)[np.asarray(scan.hit)] - np.array([1.0, 3.0])
        d = np.hypot(pts[:, 0], pts[:, 1])
        covers = (d <= window) & (
            np.abs(np.arctan2(pts[:, 1], pts[:, 0])) <= np.arcsin(np.minimum(r_rs / d, 1))
        )
        h_c = np.sum(np.where(covers, a - (a - 1.0) / window**2 * d**2, 0.0))
        limit = float(p.Vmax) * (1.0 - min(h_c, float(p.h_m)) / float(p.h_m))
        assert 0.0 <= float(v) <= limit + 1e-6
        bound.append(limit)
    assert bound[0] == pytest.approx(float(p.Vmax))  # the disc beyond the window: no slowing
    assert bound == sorted(bound, reverse=True) and bound[-1] < 0.5 * bound[0]


# ---------------------------------------------------------------------------------------------
# CVM and DWA


def check_choice(module, params, spec, pose, v, w, goal):
    """The command lies in the window and the limits, and can stop on its arc before any scan point."""
    pose = jnp.asarray(pose, jnp.float32)
    scan = scan_of(spec, pose)
    v_cmd, w_cmd = (
        float(x)
        for x in COMMAND["cvm" if module is cvm else "dwa"](
            pose, jnp.float32(v), jnp.float32(w), scan, jnp.asarray(goal, jnp.float32), params, CFG
        )
    )
    interval = max(float(params.interval if module is dwa else params.T_accel), CFG.robot.dt)
    tol = 1e-5
    assert (
        max(0.0, v - CFG.robot.a_max * interval) - tol
        <= v_cmd
        <= min(float(params.Vmax), v + CFG.robot.a_max * interval) + tol
    )
    assert (
        max(-CFG.robot.w_max, w - CFG.robot.alpha_max * interval) - tol
        <= w_cmd
        <= min(CFG.robot.w_max, w + CFG.robot.alpha_max * interval) + tol
    )
    # Stopping distance on the chosen arc (one period at v_cmd, then braking), marched in numpy.
    stop = v_cmd * CFG.robot.dt + v_cmd**2 / (2.0 * CFG.robot.a_max)
    k = w_cmd / max(v_cmd, CFG.robot.a_max * CFG.robot.dt)
    pts = np.asarray(scan.points)[np.asarray(scan.hit)] - np.asarray(pose[:2])
    c, s = math.cos(float(pose[2])), math.sin(float(pose[2]))
    local = np.stack([c * pts[:, 0] + s * pts[:, 1], -s * pts[:, 0] + c * pts[:, 1]], axis=1)
    arc_s = np.linspace(0.0, stop, 2001)
    if abs(k) < 1e-9:
        xy = np.stack([arc_s, np.zeros_like(arc_s)], axis=1)
    else:
        xy = np.stack([np.sin(k * arc_s) / k, (1.0 - np.cos(k * arc_s)) / k], axis=1)
    gap = np.min(np.hypot(xy[:, None, 0] - local[None, :, 0], xy[:, None, 1] - local[None, :, 1]))
    assert gap >= CFG.robot.radius + float(params.margin) - 1e-4
    return v_cmd, w_cmd


CLUTTER = scene(
    obstacles=[[(3.0, 2.4), (3.6, 2.4), (3.6, 3.4), (3.0, 3.4)]],
    circles=[(2.2, 1.6, 0.3), (2.4, 4.3, 0.25), (5.0, 3.0, 0.4)],
    walls=[[(4.2, 0.5), (4.2, 2.0)]],
)
POSES = [
    ((1.0, 3.0, 0.0), 0.0, 0.0),
    ((2.2, 2.9, 0.0), 0.33, 0.0),  # at top speed, 0.5 m from the box
    ((2.45, 3.1, 0.2), 0.2, 0.5),  # turning toward it, closer
    ((1.5, 2.2, -0.6), 0.3, -0.8),  # heading for a disc
    ((3.6, 1.4, 0.1), 0.25, 0.0),  # facing the wall end
    ((4.3, 3.5, -0.3), 0.33, 1.2),  # near the big disc, turning hard
]


@pytest.mark.parametrize("module", [cvm, dwa], ids=["cvm", "dwa"])
@pytest.mark.parametrize(("pose", "v", "w"), POSES, ids=[f"pose{i}" for i in range(len(POSES))])
def test_cvm_and_dwa_choose_admissible_velocities_in_the_window(module, pose, v, w):
    params = CVMParams.default() if module is cvm else DWAParams.default()
    check_choice(module, params, CLUTTER, pose, v, w, (7.0, 3.0))


@pytest.mark.parametrize("module", [cvm, dwa], ids=["cvm", "dwa"])
def test_cvm_and_dwa_brake_for_a_wall_within_stopping_distance(module):
    # At 0.3 m/s with 0.06 m of free way before a wall across the room (stopping takes 0.105 m): no arc
    # at the current speed is admissible, so the robot slows down.
    spec = scene(walls=[[(1.7, 0.0), (1.7, 6.0)]])
    params = CVMParams.default() if module is cvm else DWAParams.default()
    v_cmd, _ = check_choice(module, params, spec, (1.34, 3.0, 0.0), 0.3, 0.0, (7.0, 3.0))
    assert v_cmd < 0.3 - 1e-3


def test_dwa_window_and_admissibility_by_hand():
    # Standing still in an empty room facing the goal: the window is [0, a T] x [-alpha T, alpha T]
    # (T = 0.25 s), every velocity in it is admissible, and the best one drives straight at top of the
    # window.
    spec = scene()
    pose = jnp.array([1.0, 3.0, 0.0])
    p = DWAParams.default()
    ev = EVALUATE["dwa"](
        pose, jnp.float32(0.0), jnp.float32(0.0), scan_of(spec, pose), jnp.array([7.0, 3.0]), p, CFG
    )
    T = float(p.interval)
    assert float(ev.v.min()) == 0.0 and float(ev.v.max()) == pytest.approx(CFG.robot.a_max * T)
    assert float(ev.w.min()) == pytest.approx(-CFG.robot.alpha_max * T) and float(
        ev.w.max()
    ) == pytest.approx(CFG.robot.alpha_max * T)
    assert bool(np.all(np.asarray(ev.admissible)))
    v_cmd, w_cmd = COMMAND["dwa"](
        pose, jnp.float32(0.0), jnp.float32(0.0), scan_of(spec, pose), jnp.array([7.0, 3.0]), p, CFG
    )
    assert float(v_cmd) == pytest.approx(CFG.robot.a_max * T) and float(w_cmd) == pytest.approx(0.0, abs=1e-6)


def test_cvm_heading_term_turns_toward_the_goal():
    # Nothing in the way, in a room symmetric about the robot's heading line (y = 3): the CVM turns left
    # (w > 0) for a goal on the left, right by the same rate for the mirrored goal, and not at all for a
    # goal straight ahead; it drives on (v > 0) in all three.
    pose = jnp.array([1.0, 3.0, 0.0])

    def command(goal):
        spec = scene(goal=goal)
        v, w = COMMAND["cvm"](
            pose,
            jnp.float32(0.3),
            jnp.float32(0.0),
            scan_of(spec, pose),
            jnp.array(goal),
            CVMParams.default(),
            CFG,
        )
        return float(v), float(w)

    (v_left, w_left), (v_right, w_right), (v_ahead, w_ahead) = map(
        command, [(2.0, 5.5), (2.0, 0.5), (7.0, 3.0)]
    )
    assert w_left > 0.0 and v_left > 0.0 and v_right > 0.0 and v_ahead > 0.0
    assert w_right == pytest.approx(-w_left, abs=1e-5) and v_right == pytest.approx(v_left, abs=1e-5)
    assert abs(w_ahead) < 0.25 * w_left


# ---------------------------------------------------------------------------------------------
# Batching, parameters, end to end


@pytest.mark.parametrize("name", ["vfh", "cvm", "dwa"])
def test_command_vmaps_and_jits(name):
    poses = jnp.array([[1.0, 3.0, 0.0], [2.0, 2.0, 0.5], [3.5, 4.0, -1.0]])
    world = to_world(CLUTTER)
    scans = jax.vmap(lambda p: raycast(p, world, CFG))(poses)
    p = default_params(name)
    f = jax.jit(
        jax.vmap(
            lambda pose, scan: BASELINES[name].command(
                pose, jnp.float32(0.1), jnp.float32(0.0), scan, world.goal, p, CFG
            )
        )
    )
    v, w = f(poses, scans)
    assert v.shape == (3,) and w.shape == (3,)
    assert np.all(np.isfinite(np.asarray(v))) and np.all(np.isfinite(np.asarray(w)))
    one = COMMAND[name](
        poses[1], jnp.float32(0.1), jnp.float32(0.0), jax.tree.map(lambda a: a[1], scans), world.goal, p, CFG
    )
    assert float(one[0]) == pytest.approx(float(v[1]), abs=1e-6) and float(one[1]) == pytest.approx(
        float(w[1]), abs=1e-6
    )


def test_every_params_type_has_vmax_and_the_registry_covers_the_planners():
    assert planner.names()[:4] == ("tps", "vfh", "cvm", "dwa")
    for name in planner.names()[:4]:
        p = default_params(name)
        assert "Vmax" in type(p)._fields
        assert float(p.Vmax) == pytest.approx(0.33)
        assert set(gains_to_dict(p)) == set(type(p)._fields)
    assert isinstance(default_params("tps"), Gains)


def test_params_files_take_a_subset_and_are_validated(tmp_path):
    path = tmp_path / "dwa.json"
    path.write_text(json.dumps({"alpha": 2.0, "beta": 0.2}), encoding="utf-8")
    p = load_params("dwa", str(path))
    assert (
        float(p.alpha) == 2.0 and float(p.beta) == pytest.approx(0.2) and float(p.gamma) == pytest.approx(0.2)
    )
    assert float(p.dist_cap) == float(DWAParams.default().dist_cap)
    assert gains_to_dict(load_params("dwa", "paper"))["alpha"] == 2.0
    for bad, field in [
        ({"alhpa": 1.0}, "alhpa"),
        ({"L": 0.0}, "L"),
        ({"Tc": True}, "Tc"),
        ([], "(top level)"),
    ]:
        with pytest.raises(GainsError, match=r"cvm\.json: " + field.replace("(", r"\(").replace(")", r"\)")):
            params_from_dict("cvm", bad, "cvm.json")
    with pytest.raises(GainsError, match="no such preset or file"):
        load_params("vfh", "paper-dm")


def test_sim_config_refuses_an_unknown_planner():
    with pytest.raises(ValueError, match="unknown planner"):
        SimConfig.create(planner="astar")
    assert SimConfig().planner == "tps"


EMPTY = scene(start=(1.0, 3.0, 0.0), goal=(7.0, 3.0))
ONE_BOX = scene(
    obstacles=[[(3.6, 2.5), (4.4, 2.5), (4.4, 3.6), (3.6, 3.6)]], start=(1.0, 3.0, 0.0), goal=(7.0, 3.2)
)


@pytest.mark.parametrize("name", ["vfh", "cvm", "dwa"])
def test_baselines_reach_the_goal_in_an_empty_room_and_past_a_box(name):
    cfg = SimConfig.create(planner=name, max_time=45.0)
    res, _ = simulate(pack_worlds([EMPTY, ONE_BOX]), default_params(name), cfg)
    assert np.all(np.asarray(res.reached)), np.asarray(res.time_to_goal)
    assert not np.any(np.asarray(res.collided))
    # The empty room: at most a little slower than driving 5.9 m at top speed (the speed is saturated).
    assert float(res.time_to_goal[0]) <= 5.9 / 0.33 * 1.25 + 1.0
    assert float(res.path_length[0]) == pytest.approx(5.9, abs=0.3)
    # Past the box: longer than the straight line.
    assert float(res.path_length[1]) > 6.0
