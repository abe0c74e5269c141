"""Robot profiles: the built-in robots hold their datasheets' figures, a profile file is checked field by
field, and a scanner wider than 180 degrees is read over its front 180 at its own angular step.

Host-side only: nothing here compiles a rollout.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import turnpoint_jax as tp
from turnpoint_jax.barn import BARN_ROBOT
from turnpoint_jax.evaluate import world_setting
from turnpoint_jax.gains_io import load_gains, load_gains_robot
from turnpoint_jax.robots import DEFAULT_ROBOT, RobotError, load_robot, robot_from_dict, robot_names
from turnpoint_jax.world import WorldError, world_from_dict

MINE = {
    "name": "my-robot",
    "radius_m": 0.25,
    "v_max_mps": 0.33,
    "w_max_radps": 1.5,
    "a_max_mps2": 0.5,
    "alpha_max_radps2": 3.0,
    "dt_s": 0.05,
    "scanner": {"beams": 181, "fov_deg": 180.0, "max_range_m": 8.0, "range_noise_m": 0.0},
}
ROOM = {"name": "room", "bounds": [0.0, 0.0, 4.0, 3.0], "start": [0.6, 1.5], "goal": [3.4, 1.5]}


def test_the_built_in_robots_and_their_datasheets():
    assert robot_names()[0] == DEFAULT_ROBOT == "gimor"
    assert set(robot_names()) == {"gimor", "jackal", "turtlebot3-burger", "mp-500"}
    gimor = load_robot("gimor")
    # The paper's robot is this project's default configuration (section 6; METHOD.md section 9).
    assert gimor.robot == tp.Robot() and gimor.scanner == tp.Scanner() and gimor.v_max == 0.33
    assert gimor.gains == "default"
    # BARN's Jackal: the disc and top speed the BARN loader has always used.
    jackal = load_robot("jackal")
    assert jackal.robot.radius == BARN_ROBOT["radius"] and jackal.v_max == BARN_ROBOT["v_max"]
    assert jackal.gains == "barn"
    # The maker's TurtleBot3 Burger figures (0.22 m/s, 2.84 rad/s, LDS-01: 360 samples to 3.5 m, 1 cm).
    burger = load_robot("turtlebot3-burger")
    assert (burger.v_max, burger.robot.w_max) == (0.22, 2.84)
    assert burger.scanner.num_beams == 360 and burger.scanner.fov == pytest.approx(2 * math.pi)
    assert (burger.scanner.max_range, burger.scanner.range_noise_std) == (3.5, 0.01)
    assert burger.gains == "turtlebot3-burger" and load_gains_robot(burger.gains) == "turtlebot3-burger"
    # Neobotix MP-500: 1.5 m/s, 2.4 m/s^2, 270 degrees at 0.5 degree steps to 30 m; the disc around its
    # footprint (296 mm ahead of and 527 mm behind the origin, 592 mm wide).
    mp = load_robot("mp-500")
    assert (mp.v_max, mp.robot.a_max) == (1.5, 2.4)
    assert mp.robot.radius >= math.hypot(0.527, 0.296) and mp.robot.radius - math.hypot(0.527, 0.296) < 0.01
    assert mp.scanner.num_beams == 541 and math.degrees(mp.scanner.fov) == pytest.approx(270.0)


def test_a_robots_tuned_preset_loads_and_says_it_is_for_that_robot():
    for name in robot_names():
        profile = load_robot(name)
        if profile.gains is not None:
            gains = load_gains(profile.gains)
            assert load_gains_robot(profile.gains) == name
            assert float(gains.Vmax) == pytest.approx(profile.v_max)  # tuned at the robot's top speed


@pytest.mark.parametrize(
    ("name", "beams", "fov_deg"),
    [
        ("gimor", 181, 180.0),  # read whole
        ("turtlebot3-burger", 181, 180.0),  # 360 samples over a full circle: 1 degree steps
        ("mp-500", 361, 180.0),  # 541 beams over 270 degrees: 0.5 degree steps
    ],
)
def test_planners_read_the_front_180_degrees_at_the_scanners_step(name, beams, fov_deg):
    scanner, note = load_robot(name).planner_scanner()
    assert scanner.num_beams == beams and math.degrees(scanner.fov) == pytest.approx(fov_deg)
    assert (note is None) == (name == "gimor")
    if note:
        assert f"robot {name}: its scanner covers" in note and f"({beams} beams;" in note


def test_a_step_that_does_not_divide_180_degrees_keeps_whole_steps():
    # 20 beams over 190 degrees: 10 degree steps, 9 whole steps either side of the heading.
    profile = robot_from_dict({**MINE, "scanner": {"beams": 20, "fov_deg": 190.0, "max_range_m": 8.0}})
    scanner, _ = profile.planner_scanner()
    assert scanner.num_beams == 19 and math.degrees(scanner.fov) == pytest.approx(180.0)
    # 7 beams over 210 degrees: 35 degree steps, 2 whole steps either side (140 degrees).
    profile = robot_from_dict({**MINE, "scanner": {"beams": 7, "fov_deg": 210.0, "max_range_m": 8.0}})
    scanner, _ = profile.planner_scanner()
    assert scanner.num_beams == 5 and math.degrees(scanner.fov) == pytest.approx(140.0)


def test_apply_sets_the_robot_the_scan_and_vmax():
    burger = load_robot("turtlebot3-burger")
    cfg, gains = burger.apply(tp.SimConfig.create(max_time=20.0, side_guard=None), load_gains("default"))
    assert cfg.robot == burger.robot and cfg.scanner.num_beams == 181 and cfg.scanner.max_range == 3.5
    assert cfg.rollout.max_time == 20.0 and cfg.margins.side_guard is None  # the rest is kept
    assert gains.Vmax.dtype == np.float32 and float(gains.Vmax) == pytest.approx(0.22)
    assert float(gains.k1) == float(load_gains("default").k1)
    # The paper's robot changes nothing in the default configuration.
    cfg, gains = load_robot("gimor").apply(tp.SimConfig(), load_gains("default"))
    assert cfg == tp.SimConfig() and float(gains.Vmax) == pytest.approx(0.33)


def test_a_profile_survives_its_own_json():
    for name in robot_names():
        profile = load_robot(name)
        assert robot_from_dict(json.loads(json.dumps(profile.to_dict()))) == profile


def test_a_worlds_robot_profile_names_any_built_in_robot():
    spec = world_from_dict({**ROOM, "meta": {"robot_profile": "turtlebot3-burger"}}, source="w.json")
    cfg, gains = world_setting(spec, tp.SimConfig(), load_gains("default"))
    assert cfg.robot.radius == 0.15 and float(gains.Vmax) == pytest.approx(0.22)
    spec = world_from_dict({**ROOM, "meta": {"robot_profile": "tank"}}, source="w.json")
    with pytest.raises(
        WorldError, match=r"^w\.json: meta\.robot_profile: unknown robot profile 'tank' \(known: gimor"
    ):
        world_setting(spec, tp.SimConfig(), load_gains("default"))


@pytest.mark.parametrize(
    ("changes", "field", "problem"),
    [
        ({"radius_m": None}, "radius_m", "missing"),
        ({"radius_m": -0.1}, "radius_m", "expected a number > 0, got -0.1"),
        ({"radius_m": 50.0}, "radius_m", "expected at most 5, got 50.0"),
        ({"v_max_mps": "fast"}, "v_max_mps", "expected a finite number, got 'fast'"),
        ({"v_max_mps": 330.0}, "v_max_mps", "expected at most 50, got 330.0"),  # cm/s read as m/s
        ({"dt_s": 0.0}, "dt_s", "expected a number > 0, got 0.0"),
        ({"v_min_mps": 1.0}, "v_min_mps", "expected at most v_max_mps (0.33), got 1.0"),
        ({"name": "my robot"}, "name", "expected 1 to 64 letters, digits"),
        ({"wheels": 2}, "wheels", "unknown field (known: name, radius_m"),
        ({"gains": 3}, "gains", "expected a string, got 3"),
        ({"scanner": [181]}, "scanner", "expected an object, got [181]"),
        ({"scanner": {"beams": 181, "fov_deg": 180.0}}, "scanner.max_range_m", "missing"),
        ({"scanner": {**MINE["scanner"], "beams": True}}, "scanner.beams", "expected a whole number from 2"),
        ({"scanner": {**MINE["scanner"], "fov_deg": 400.0}}, "scanner.fov_deg", "expected at most 360"),
        (
            {"scanner": {**MINE["scanner"], "range_noise_m": -0.01}},
            "scanner.range_noise_m",
            "expected a number >= 0",
        ),
        ({"scanner": {**MINE["scanner"], "hz": 10}}, "scanner.hz", "unknown field (known: beams"),
    ],
    ids=lambda v: v if isinstance(v, str) else None,
)
def test_a_bad_profile_names_its_field(changes, field, problem):
    data = {k: v for k, v in {**MINE, **changes}.items() if v is not None}
    with pytest.raises(RobotError) as info:
        robot_from_dict(data, "robot.json")
    assert str(info.value).startswith(f"robot.json: {field}: {problem}"), info.value


def test_load_robot_reads_a_file_and_names_what_it_cannot(tmp_path):
    path = tmp_path / "mine.json"
    path.write_text(json.dumps(MINE))
    assert load_robot(path).robot == tp.Robot() and load_robot(str(path)).name == "my-robot"
    with pytest.raises(
        RobotError, match=r"^tank: \(robot\): no such robot profile or file \(built in: gimor, "
    ):
        load_robot("tank")
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(RobotError, match=r"bad\.json: \(json\): malformed JSON"):
        load_robot(tmp_path / "bad.json")
