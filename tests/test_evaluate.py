"""Chunked evaluation: chunking does not change a world's result; robot profiles; CSV rows."""

import csv
import io
import math

import pytest

from turnpoint_jax.evaluate import Suite, evaluate, world_setting
from turnpoint_jax.gains_io import DEFAULT_GAINS, load_gains
from turnpoint_jax.results import worlds_csv
from turnpoint_jax.types import SimConfig
from turnpoint_jax.world import expand_world_args, world_from_dict

CFG = SimConfig.create(max_time=40.0)
GAINS = load_gains(DEFAULT_GAINS)


def room(name, goal_y):
    return world_from_dict(
        {
            "name": name,
            "bounds": [0, 0, 8, 6],
            "start": [1.0, 3.0],
            "goal": [7.0, goal_y],
            "obstacles": [[[3.8, 2.4], [4.4, 2.4], [4.4, 3.6], [3.8, 3.6]]],
        }
    )


SPECS = tuple(room(f"r{i}", 1.5 + 0.5 * i) for i in range(5))


def test_chunk_size_does_not_change_results():
    a, _ = evaluate([Suite("rooms", SPECS)], GAINS, CFG, chunk=2, shortest=False)
    # Four slots (the fifth world takes the first freed one): the batch size of the test below.
    b, _ = evaluate([Suite("rooms", SPECS)], GAINS, CFG, chunk=4, shortest=False)
    for ra, rb in zip(a["worlds"], b["worlds"], strict=True):
        assert ra["name"] == rb["name"] and ra["reached"] == rb["reached"]
        for key in ("path_length_m", "min_clearance_m", "time_to_goal_s"):
            if ra[key] is None:
                assert rb[key] is None
            else:
                assert ra[key] == pytest.approx(rb[key], abs=2e-4), key


def test_suites_are_reported_separately_and_ratios_use_the_shortest_path():
    suites = [
        Suite("rooms", SPECS[:2]),
        Suite("builtin:gaps", tuple(expand_world_args(["builtin:gaps"])[:1])),
    ]
    report, timing = evaluate(suites, GAINS, CFG, chunk=4)
    assert list(report["suites"]) == ["rooms", "builtin:gaps"]
    assert report["suites"]["rooms"]["n"] == 2
    for w in report["worlds"]:
        assert w["shortest_path_m"] is not None and w["shortest_path_m"] > 0
        if w["reached"]:
            # No path is shorter than the true shortest path to the edge of the goal disc (radius 0.1 m).
            assert w["path_length_m"] >= w["shortest_path_m"] - 0.1 - 1e-3
            assert w["path_ratio"] >= 1.0 - 1e-3
            assert w["path_ratio"] == pytest.approx(
                w["path_length_m"] / (w["shortest_path_m"] - 0.1), rel=1e-3
            )
    assert timing["world_steps_per_s"] > 0


def test_a_worlds_robot_profile_sets_radius_speed_and_horizon():
    spec = world_from_dict(
        {
            "name": "b",
            "bounds": [0, 0, 8, 6],
            "start": [1, 3],
            "goal": [7, 3],
            "meta": {"robot_profile": "jackal", "time_limit_s": 100.0},
        }
    )
    cfg, gains = world_setting(spec, CFG, GAINS)
    from turnpoint_jax.barn import BARN_ROBOT

    assert cfg.robot.radius == BARN_ROBOT["radius"] and cfg.rollout.max_time == 100.0
    assert float(gains.Vmax) == pytest.approx(BARN_ROBOT["v_max"])
    plain, _ = world_setting(SPECS[0], CFG, GAINS)
    assert plain == CFG


def test_csv_has_one_row_per_world_and_empty_cells_for_missing_values():
    rows = [
        {"name": "a", "reached": True, "time_to_goal_s": 3.5},
        {"name": "b", "reached": False, "time_to_goal_s": None, "extra": 1},
    ]
    parsed = list(csv.DictReader(io.StringIO(worlds_csv(rows))))
    assert [r["name"] for r in parsed] == ["a", "b"]
    assert parsed[1]["time_to_goal_s"] == "" and parsed[0]["extra"] == ""
    assert math.isclose(float(parsed[0]["time_to_goal_s"]), 3.5)


@pytest.mark.parametrize(
    "worlds, chunk, devices, expected",
    [
        (250, 256, 1, 256),  # the whole suite side by side (its slot class: a multiple of 16)
        (250, 256, 2, 128),  # halves, not a copy of the whole suite on each device
        (241, 256, 2, 128),  # a share of 121 runs in its class of 128
        (1000, 256, 2, 256),  # capped by the chunk: the rest stream through
        (1, 256, 4, 2),  # never fewer than two (a batch of one compiles differently)
        (3, 256, 1, 4),  # small suites: a power of two
        (5, 256, 1, 8),
        (16, 256, 1, 16),
        (17, 256, 1, 32),  # beyond 16: a multiple of 16
        (5, 3, 1, 3),  # a chunk below the class caps it
    ],
)
def test_slots_per_device_split_the_suite_over_the_devices(worlds, chunk, devices, expected):
    from turnpoint_jax.evaluate import slots_per_device

    assert slots_per_device(worlds, chunk, devices) == expected
    assert slots_per_device(worlds, chunk, devices) * devices >= min(worlds, chunk * devices)


def test_worlds_too_large_for_the_exact_shortest_path_are_left_unknown_and_said_once(monkeypatch):
    """A world with more walls than ``shortest_path.MAX_WALLS`` (lowered to 7 here: each room has 8, its
    bounds and its box) gets no shortest path, like ``--no-shortest``, with one warning naming the first;
    the exact path itself refuses it in one line instead of building a graph that grows with the square
    of its walls."""
    from turnpoint_jax import shortest_path

    monkeypatch.setattr(shortest_path, "MAX_WALLS", 7)
    with pytest.raises(ValueError, match=r"r0: 8 walls, more than the 7 the exact shortest path takes"):
        shortest_path.shortest_path(SPECS[0])
    said = []
    report, _ = evaluate([Suite("rooms", SPECS[:2])], GAINS, CFG, chunk=2, warn=said.append)
    assert all("shortest_path_m" not in w and "path_ratio" not in w for w in report["worlds"])
    assert len(said) == 1 and "walls: 8, more than the 7" in said[0] and "2 world(s)" in said[0], said
    assert all(w["reached"] for w in report["worlds"])  # the rollouts themselves are unchanged
    # compare's shortest paths (computed once for every planner) leave them out and say so the same way.
    from turnpoint_jax.compare import shortest_lengths

    said.clear()
    assert shortest_lengths([Suite("rooms", SPECS[:2])], CFG, GAINS, said.append) == {}
    assert len(said) == 1 and "walls: 8, more than the 7" in said[0] and "2 world(s)" in said[0], said
