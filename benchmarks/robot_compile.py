"""What one more robot costs: the compile of its program (its radius, limits and scanner are static;
the horizon is traced) against the run time of 16 generated worlds with it.

    JAX_ENABLE_COMPILATION_CACHE=false PYTHONPATH=. python benchmarks/robot_compile.py

docs/architecture.md ("Compilation") records what it printed and the decision it supports.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from turnpoint_jax.gains_io import load_gains
from turnpoint_jax.generators import worlds_from_spec
from turnpoint_jax.robots import load_robot
from turnpoint_jax.rollout import advance, init_states
from turnpoint_jax.types import SimConfig
from turnpoint_jax.world import pack_worlds


def main() -> None:
    specs = worlds_from_spec("random:16:seed=3", validate=False)
    worlds = jax.tree.map(jnp.asarray, pack_worlds(specs))
    keys = jnp.broadcast_to(jax.random.PRNGKey(0), (len(specs), 2))
    for name in ("gimor", "jackal", "turtlebot3-burger"):
        cfg, gains = load_robot(name).apply(SimConfig.create(max_time=60.0), load_gains("default"))
        t0 = time.perf_counter()
        states = init_states(worlds, keys, cfg=cfg)
        step = advance.lower(states, worlds, gains, cfg=cfg).compile()
        t1 = time.perf_counter()
        chunks = 0
        while not bool(np.asarray(states.done).all()) and chunks < cfg.num_steps // cfg.rollout.chunk_steps:
            states = step(states, worlds, gains)
            chunks += 1
        jax.block_until_ready(states)
        t2 = time.perf_counter()
        print(
            f"{name}: compile {t1 - t0:.1f} s, {len(specs)} worlds run {t2 - t1:.1f} s "
            f"({chunks} chunks of {cfg.rollout.chunk_steps} steps)",
            flush=True,
        )


if __name__ == "__main__":
    main()
