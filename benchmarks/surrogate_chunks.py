"""What equal chunks save in compiling the tuner's gradient: the value and gradient of the surrogate of
``random:4:seed=0`` over 320 steps (16 s), traced, lowered and compiled with no compilation cache, as
``optimise.objective`` lays it out (7 equal chunks of 46 steps: one chunk body) and as it did before
(6 chunks of 50, then one of 20: a second copy of the step and its reverse pass). Each layout is timed
twice, alternating.

    JAX_ENABLE_COMPILATION_CACHE=false PYTHONPATH=. python benchmarks/surrogate_chunks.py

``optimise.objective.chunks`` quotes what it printed (its earlier layout differentiates the arrival sum
only, a smaller program than the whole surrogate: the comparison favours it).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from benchmarks.compile_time import timed_compile
from optimise import objective
from turnpoint_jax.rollout import default_keys, init_state
from turnpoint_jax.suites import resolve_suite
from turnpoint_jax.types import Gains, SimConfig
from turnpoint_jax.world import pack_worlds

CFG = SimConfig.create(max_time=16.0)  # 320 steps of 0.05 s
SCFG = objective.SurrogateConfig()  # chunks of at most 50


def _before(worlds, gains):
    """The mean surrogate with the earlier layout: full chunks of 50, then the 20 steps left."""
    states = jax.vmap(lambda w, k: init_state(w, k, CFG))(worlds, default_keys(worlds.start.shape[0]))
    zero = jnp.zeros((worlds.start.shape[0],), worlds.start.dtype)
    carry = objective._Carry(states, zero, zero)
    full, rest = divmod(CFG.num_steps, SCFG.chunk)

    def body(c):
        return objective._chunk(c, worlds, gains, None, SCFG.chunk, CFG, SCFG, None)

    carry, _ = jax.lax.scan(lambda c, _: (body(c), None), carry, None, length=full)
    carry = objective._chunk(carry, worlds, gains, None, rest, CFG, SCFG, None)
    return jnp.mean(carry.arrival)  # the running sums depend on every step of both bodies


def _now(worlds, gains):
    return jnp.mean(objective.surrogate(worlds, gains, CFG, SCFG))


def main() -> None:
    worlds = pack_worlds(resolve_suite("random:4:seed=0").specs)
    gains = Gains.paper_dm()
    print(f"{CFG.num_steps} steps: equal chunks {objective.chunks(CFG.num_steps, SCFG.chunk)} (count, size)")
    for _ in range(2):
        for name, f in (("equal chunks", _now), ("50s and a 20", _before)):
            program = jax.jit(jax.value_and_grad(lambda g, f=f: f(worlds, g)))
            lower, compile_ = timed_compile(program, gains)
            print(f"{name}: trace and lower {lower:.1f} s, compile {compile_:.1f} s", flush=True)


if __name__ == "__main__":
    main()
