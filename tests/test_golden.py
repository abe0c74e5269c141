"""Per-world results held bit for bit against a snapshot taken before the architecture changed.

``tests/data/golden_results.json`` was written by this file (``python tests/test_golden.py --write``) at
commit 14b882f, before the planner protocol, the observation step and the environment API (issue 22).
Every refactor since must leave each world's outcome, time, path, clearance and turning-point counts
exactly as they were, for every planner, under the default and the paper's margins. The worlds are the
paper's four experiments and a few generated ones of each kind, streamed as ``turnpoint eval`` streams
them, in one batch padded to the largest world's capacity class (one compiled program per case). The float32 figures are stored as the exact decimal of their value,
so equality here is equality of bits, with the JAX the snapshot was written with (``SNAPSHOT_JAX``);
under another JAX version the floats are held to 1e-5 and the rest exactly.

The larger recorded check (the shipped suites and a few hundred generated worlds through ``turnpoint
eval --csv`` for every planner and both settings) is described in docs/architecture.md.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

from turnpoint_jax.baselines import default_params
from turnpoint_jax.evaluate import run_worlds
from turnpoint_jax.gains_io import load_gains
from turnpoint_jax.generators import worlds_from_spec
from turnpoint_jax.types import Result, SimConfig
from turnpoint_jax.world import capacity_class, expand_world_args

SNAPSHOT = Path(__file__).parent / "data" / "golden_results.json"
SNAPSHOT_JAX = "0.10.2"  # the JAX (and jaxlib) the snapshot was written and held with

#: (planner, margins) pairs: the turning-point method under both settings; the baselines read no margin.
CASES = (("tps", "default"), ("tps", "paper"), ("vfh", "default"), ("cvm", "default"), ("dwa", "default"))
GENERATED = ("random:5:seed=3", "utrap:3:seed=4", "gaps:3:seed=5", "paperlike:3:seed=6")
MAX_TIME = 45.0  # [s] long enough for every paper world under the turning-point method


def _worlds():
    specs = expand_world_args(["builtin:paper"])
    for spec in GENERATED:
        specs += worlds_from_spec(spec, validate=False)
    return specs


def _config(planner: str, settings: str) -> SimConfig:
    return SimConfig.create(planner=planner, max_time=MAX_TIME).with_settings(settings)


def _results(planner: str, settings: str) -> list[dict]:
    specs = _worlds()
    params = load_gains("default") if planner == "tps" else default_params(planner)
    cfg = _config(planner, settings)
    # One batch at the largest world's capacity class: one compiled program per case.
    caps = tuple(max(c) for c in zip(*(capacity_class(s) for s in specs), strict=True))
    out: dict[int, Result] = {}
    for part in run_worlds(specs, params, cfg, capacities=caps):
        out.update(part)
    rows = []
    for i in range(len(specs)):
        r = out[i]
        row = {"world": specs[i].name}
        for name in Result._fields:
            value = np.asarray(getattr(r, name))
            row[name] = value.tolist()  # float32 -> the double of the same value: exact
        rows.append(row)
    return rows


def _key(planner: str, settings: str) -> str:
    return f"{planner}/{settings}"


@pytest.fixture(scope="module")
def snapshot():
    return json.loads(SNAPSHOT.read_text())


@pytest.mark.parametrize(("planner", "settings"), CASES, ids=[_key(*c) for c in CASES])
def test_per_world_results_are_those_of_the_snapshot(snapshot, planner, settings):
    expected = snapshot[_key(planner, settings)]
    got = _results(planner, settings)
    assert [r["world"] for r in got] == [r["world"] for r in expected]
    # Bit for bit with the JAX the snapshot was written with; another XLA may round the last bits of a
    # float differently (the lowest allowed JAX, .ci/floor, does), so there the floats agree to 1e-5
    # and every count and outcome exactly.
    exact = jax.__version__ == SNAPSHOT_JAX
    for g, e in zip(got, expected, strict=True):
        # Every field of the snapshot; fields added to Result since are new figures.
        for name in (k for k in e if k != "world"):
            where = f"{planner}/{settings} {e['world']}: {name} {g[name]} != {e[name]}"
            if exact or not isinstance(e[name], float):
                assert g[name] == e[name], where
            else:
                assert g[name] == pytest.approx(e[name], rel=1e-5, abs=1e-6), where


def test_the_snapshot_holds_what_a_result_held_then(snapshot):
    held = set(snapshot["tps/default"][0]) - {"world"}
    assert len(held) == 14 and held <= set(Result._fields)


def test_the_snapshot_spans_arrivals_collisions_and_turning_points(snapshot):
    """The snapshot can catch a change in each kind of outcome: it holds all three, and turning points."""
    tps = snapshot[_key("tps", "default")] + snapshot[_key("tps", "paper")]
    assert any(r["reached"] for r in tps) and any(r["turning_points"] > 0 for r in tps)
    every = [r for rows in snapshot.values() for r in rows]
    assert any(r["collided"] for r in every) and any(r["timed_out"] for r in every)


if __name__ == "__main__" and sys.argv[1:] == ["--write"]:
    data = {_key(*case): _results(*case) for case in CASES}
    tmp = SNAPSHOT.with_suffix(".tmp")
    tmp.parent.mkdir(parents=True, exist_ok=True)
    tmp.write_text(json.dumps(data, indent=1) + "\n")
    tmp.replace(SNAPSHOT)
    print(f"wrote {SNAPSHOT}")
