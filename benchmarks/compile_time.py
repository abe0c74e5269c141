"""How long one rollout program takes to compile, against the size of what it simulates: the default
configuration, a small scanner and search budget, a wider scanner, and per-step records. Each is traced,
lowered and compiled once for a batch of two worlds (``jax.jit(...).lower(...).compile()``), with no
compilation cache.

    JAX_ENABLE_COMPILATION_CACHE=false PYTHONPATH=. python benchmarks/compile_time.py

The README ("Development") quotes what it printed: the compile time of a test's program hardly depends
on its scene, so only fewer distinct programs make the test suite compile less.
"""

from __future__ import annotations

import importlib
import time

import jax.numpy as jnp

from turnpoint_jax.types import Gains, SimConfig
from turnpoint_jax.world import pack_worlds, world_from_dict

rollout = importlib.import_module("turnpoint_jax.rollout")  # the module (the package exports a function)

CONFIGS = {
    "default": SimConfig.create(max_time=5.0),
    "31 beams, 8 corners, 1 try": SimConfig.create(
        max_time=5.0,
        num_beams=31,
        max_corners=8,
        split_iterations=1,
        max_segment_tries=1,
        path_test_iterations=1,
    ),  # fmt: skip
    "61 beams": SimConfig.create(max_time=5.0, num_beams=61),
    "with records": SimConfig.create(max_time=5.0, record=True),
}


def timed_compile(jitted, *args, **kwargs) -> tuple[float, float]:
    """[s] (trace and lower, compile) of ``jitted`` for these arguments, outside any cache."""
    t0 = time.perf_counter()
    lowered = jitted.lower(*args, **kwargs)
    t1 = time.perf_counter()
    lowered.compile()
    return t1 - t0, time.perf_counter() - t1


def main() -> None:
    room = {"name": "r", "bounds": [0, 0, 6, 4], "goal": [5.0, 2.2], "start": [1.0, 1.0, 0.0]}
    world = world_from_dict({**room, "circles": [[3.0, 2.0, 0.3]]})
    worlds = pack_worlds([world, world])
    keys = rollout.default_keys(2)
    for name, cfg in CONFIGS.items():
        program = cfg if cfg.rollout.record else rollout.program_config(cfg)
        lower, compile_ = timed_compile(
            rollout._simulate,
            worlds,
            Gains.paper_dm(),
            keys,
            jnp.int32(cfg.num_steps),
            cfg=program,
            gains_batched=False,
        )
        print(f"{name}: trace and lower {lower:.2f} s, compile {compile_:.2f} s", flush=True)


if __name__ == "__main__":
    main()
