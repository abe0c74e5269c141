"""``turnpoint bench``: a tiny run end to end, the report's layout, and its option checks."""

from __future__ import annotations

import json

import jax
import pytest

from turnpoint_jax.cli import main

# The gradient section compiles the tuner's reverse-mode rollout (tens of seconds); it is left out here.
TINY = [
    "bench",
    "--worlds",
    "8",
    "--steps",
    "5",
    "--repeats",
    "1",
    "--planners",
    "tps",
    "vfh",
    "--skip",
    "gradient",
]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    path = tmp_path_factory.mktemp("bench") / "bench.json"
    assert main([*TINY, "--json", str(path)]) == 0
    return json.loads(path.read_text())


def test_report_layout(report):
    assert {
        "sizes",
        "devices",
        "machine",
        "compile_s",
        "raycast",
        "step",
        "early_exit",
        "gradient",
        "numpy",
        "planners",
        "pipeline",
        "memory",
        "command",
    } <= set(report)
    assert report["sizes"] == {**report["sizes"], "worlds": 8, "steps": 5, "beams": 181, "segments": 64}
    devices = report["devices"]
    assert devices["count"] == len(jax.devices()) and devices["kind"] == jax.devices()[0].platform
    assert isinstance(devices["description"], str) and devices["description"]
    assert report["machine"]["cpu_count"] >= 1 and report["machine"]["platform"]
    # The test session's compilation cache (tests/conftest.py): the one the compile_s figures used.
    assert report["compilation_cache"] == jax.config.jax_compilation_cache_dir
    assert report["schema_version"] == 1
    assert report["command"].startswith("turnpoint bench --worlds 8 --steps 5")
    assert report["gradient"] == {**report["gradient"], "skipped": True, "available": False}


def test_figures_are_consistent(report):
    ray, step = report["raycast"], report["step"]
    assert ray["scans_per_s"] > 0 and step["world_steps_per_s"] > 0
    # Ray hits are scans x beams (each beam resolved to its nearest return or a miss); ray-segment tests
    # are scans x beams x segments.
    assert ray["ray_hits_per_s"] == pytest.approx(ray["scans_per_s"] * 181, rel=1e-3)
    assert report["numpy"]["raycast"]["ray_hits_per_s"] == pytest.approx(
        report["numpy"]["raycast"]["scans_per_s"] * 181, rel=1e-3
    )
    assert ray["ray_segment_tests_per_s"] == pytest.approx(ray["scans_per_s"] * 181 * 64, rel=1e-3)
    assert step["step_over_raycast"] == pytest.approx(
        ray["scans_per_s"] / step["world_steps_per_s"], rel=0.02
    )
    assert 0 < step["live_world_steps_per_s"] <= step["world_steps_per_s"] * 1.001
    npy = report["numpy"]
    assert npy["available"] and npy["raycast"]["scans_per_s"] > 0 and npy["step"]["world_steps_per_s"] > 0
    assert npy["jax_over_numpy"]["raycast"] == pytest.approx(
        ray["scans_per_s"] / npy["raycast"]["scans_per_s"], rel=0.02
    )
    assert set(report["planners"]) == {"tps", "vfh"}
    assert (
        report["planners"]["vfh"]["planner"] == "vfh" and report["planners"]["vfh"]["world_steps_per_s"] > 0
    )
    assert report["memory"]["peak_rss_mb"] > 0


def test_early_exit_stops_when_every_world_is_done(report):
    e = report["early_exit"]
    assert e["all_arrived"]
    # Every robot arrives by arrival_s; the loop stops at the first chunk boundary after that, while the
    # batch that cannot arrive pays for every chunk of the horizon.
    chunk_s = e["chunk_steps"] * 0.05
    assert e["chunks_arriving"] == pytest.approx(e["arrival_s"] / chunk_s, abs=1.01)
    assert e["chunks_running"] == e["horizon_chunks"] > e["chunks_arriving"]


def test_pipeline_runs_the_step_figures_world_steps(report):
    # evaluate over the same 8 worlds with a horizon of the 5 steps: none arrives or collides that soon
    # (the goal is 8 m away), so every world runs all 5 steps, 40 in all, and one world runs 5.
    p = report["pipeline"]
    assert p["worlds"] == 8 and p["world_steps"] == 8 * 5
    assert p["eval_over_step"] == pytest.approx(
        p["eval_world_steps_per_s"] / report["step"]["world_steps_per_s"], rel=0.02
    )
    # The rate is over the whole warm call (warm_s rounded to the millisecond).
    assert p["world_steps"] / p["eval_world_steps_per_s"] == pytest.approx(p["warm_s"], abs=6e-4)
    assert all(p[k] >= 0 for k in ("cold_s", "warm_s", "first_result_cold_s", "first_result_warm_s"))


def test_bad_options_are_one_line_errors(tmp_path, capsys):
    assert main(["bench", "--planners", "nope"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("turnpoint: error:") and "nope" in err and "\n" not in err
    assert main(["bench", "--skip", "raycast"]) == 2
    assert "raycast" in capsys.readouterr().err
    existing = tmp_path / "out.json"
    existing.write_text("{}")
    assert main(["bench", "--worlds", "2", "--json", str(existing)]) == 2
    assert "exists" in capsys.readouterr().err
    assert existing.read_text() == "{}"
