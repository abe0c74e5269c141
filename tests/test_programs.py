"""Traced programs kept on disk (``turnpoint_jax/programs.py``): a kept program gives the plain call's
results without tracing the model again, a damaged file is one warning and a fresh trace, and what the
key cannot vouch for runs the plain way."""

from __future__ import annotations

import importlib
import shutil
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from turnpoint_jax import planner, programs
from turnpoint_jax.gains_io import DEFAULT_GAINS, load_gains
from turnpoint_jax.types import SimConfig
from turnpoint_jax.world import pack_worlds, world_from_dict

rollout = importlib.import_module("turnpoint_jax.rollout")

CFG = SimConfig.create(max_time=3.0)
GAINS = load_gains(DEFAULT_GAINS)
WORLDS = pack_worlds(
    [
        world_from_dict(
            {
                "name": "box",
                "bounds": [0.0, 0.0, 4.0, 3.0],
                "start": [0.5, 1.5, 0.0],
                "goal": [3.5, 1.6],
                "obstacles": [[[1.8, 1.2], [2.2, 1.2], [2.2, 1.9], [1.8, 1.9]]],
            }
        )
    ],
    segment_capacity=8,
    circle_capacity=1,
)


@pytest.fixture
def keeping(tmp_path):
    said: list[str] = []
    programs.enable(tmp_path, warn=said.append)
    yield tmp_path, said
    programs.enable(None)


def _traces() -> int:
    return sum(rollout.TRACE_COUNT.values())


def _same(a, b) -> None:
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_a_kept_program_gives_the_plain_results_without_tracing_again(keeping):
    folder, said = keeping
    programs.enable(None)
    plain, _ = rollout.simulate(WORLDS, GAINS, CFG)  # the plain jit, as the Python API runs it
    programs.enable(folder, warn=said.append)
    jax.clear_caches()  # as a new process would start: nothing traced in memory

    before = _traces()
    first, _ = rollout.simulate(WORLDS, GAINS, CFG)  # traced, exported and kept
    assert _traces() == before + 1
    (kept,) = folder.glob("*.jaxprogram")
    _same(first, plain)

    programs.enable(folder, warn=said.append)  # as a new process: nothing held in memory
    jax.clear_caches()
    again, _ = rollout.simulate(WORLDS, GAINS, CFG)
    assert _traces() == before + 1, "the kept program was traced again"
    _same(again, plain)

    kept.write_bytes(b"not a program")  # damaged: one warning, a fresh trace, the same results
    programs.enable(folder, warn=said.append)
    jax.clear_caches()
    repaired, _ = rollout.simulate(WORLDS, GAINS, CFG)
    assert _traces() == before + 2
    assert len(said) == 1 and said[0].startswith(f"traced program {kept}: cannot be read")
    _same(repaired, plain)
    assert kept.read_bytes() != b"not a program"  # written again, whole


def test_the_key_follows_what_shapes_the_trace():
    args = (jnp.zeros(3), np.int32(2))
    key = programs.program_key(rollout._simulate, args, {"cfg": CFG})
    assert key == programs.program_key(rollout._simulate, (jnp.ones(3), np.int32(5)), {"cfg": CFG})
    others = [
        programs.program_key(rollout._simulate, args, {"cfg": CFG.replace(max_time=4.0)}),
        programs.program_key(rollout._simulate, (jnp.zeros(4), np.int32(2)), {"cfg": CFG}),
        programs.program_key(rollout._simulate, (jnp.zeros(3, jnp.int32), np.int32(2)), {"cfg": CFG}),
        programs.program_key(rollout._simulate, (jnp.zeros(3), 2), {"cfg": CFG}),  # weakly typed
        programs.program_key(rollout._advance, args, {"cfg": CFG}),
    ]
    assert None not in others and len({key, *others}) == len(others) + 1


def test_what_the_key_cannot_vouch_for_runs_the_plain_way():
    class Opaque:  # its repr names an address, which says nothing about what it holds
        pass

    assert programs.program_key(rollout._simulate, (jnp.zeros(3),), {"thing": Opaque()}) is None
    seen = []

    @jax.jit
    def inside(x):
        seen.append(programs.program_key(rollout._simulate, (x,), {"cfg": CFG}))
        return x

    inside(jnp.zeros(3))
    assert seen == [None]  # a tracer: under jit, grad or vmap the call is traced with its caller


def test_the_source_hash_covers_every_source_file(tmp_path):
    package = Path(programs.__file__).resolve().parent
    copy = tmp_path / "turnpoint_jax"
    shutil.copytree(package, copy, ignore=shutil.ignore_patterns("__pycache__"))
    assert programs.tree_hash(copy) == programs.source_hash()
    rollout_py = copy / "rollout.py"
    rollout_py.write_bytes(rollout_py.read_bytes() + b"\n")  # one byte more
    changed = programs.tree_hash(copy)
    (copy / "robots" / "extra.py").write_text("")  # a new, empty file
    assert len({programs.source_hash(), changed, programs.tree_hash(copy)}) == 3


def test_code_from_outside_the_package_runs_the_plain_way(keeping):
    folder, said = keeping
    double = jax.jit(lambda x: 2.0 * x)  # defined here, in the tests: the source hash does not read it
    assert float(programs.call(double, (jnp.float32(2.0),), {})) == 4.0
    # A package function whose trace runs code from outside (a user's planner's act): the plain call.
    gains = jax.tree.map(lambda g: jnp.asarray(g, jnp.float32), GAINS)
    args = (WORLDS, gains, rollout.default_keys(1), jnp.int32(CFG.num_steps))
    statics = {"cfg": rollout.program_config(CFG), "gains_batched": False}
    outside, _ = programs.call(rollout._simulate, args, statics, uses=(double,))
    _same(outside, rollout._simulate(*args, **statics)[0])
    assert not list(folder.iterdir()) and not said  # nothing kept, nothing said
    # The built-in planners' code is the package's, so their rollouts are kept.
    for name in planner.names():
        assert programs._ours(planner.get(name).init) and programs._ours(planner.get(name).act), name
    assert not programs._ours(double) and not programs._ours(_same)
