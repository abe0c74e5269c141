"""Memory of the tuner's gradient, from XLA's analysis of the compiled program (nothing is run).

    PYTHONPATH=. python benchmarks/gradient_memory.py [--worlds 256] [--steps 2400] [--no-remat-step]
        [--remat-chunk]

Compiles the tuner's per-world gradient (``optimise.batches.placed_world_gradients``: the surrogate of every
world differentiated in that world's raw gains, the backward pass clipped as ``turnpoint tune`` does) for a
batch of generated worlds (``random:N:seed=0``) and a horizon of ``--steps`` control steps, and prints
``compiled.memory_analysis()``: the temporaries XLA allocates, the arguments and the outputs. By default
each step is rematerialised (``optimise.objective.SurrogateConfig``); ``--no-remat-step`` keeps every
step's intermediates instead, ``--remat-chunk`` also rematerialises each chunk.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

from optimise.batches import placed_world_gradients
from optimise.objective import SurrogateConfig
from optimise.params import from_gains, make_space
from turnpoint_jax.suites import resolve_suite
from turnpoint_jax.types import Gains, SimConfig
from turnpoint_jax.world import pack_worlds


def gradient_memory(worlds: int, steps: int, remat_step: bool = True, remat_chunk: bool = False) -> dict:
    """XLA's memory analysis of the compiled gradient of ``worlds`` generated worlds over ``steps`` steps.

    Returns:
      {"worlds", "steps", "segments", "circles", "remat_step", "remat_chunk", "temp_gb", "argument_gb",
      "output_gb", "compile_s"}; sizes in GB (1e9 bytes).
    """
    specs = resolve_suite(f"random:{worlds}:seed=0").specs
    batch = jax.tree.map(jnp.asarray, pack_worlds(specs))
    cfg = SimConfig()
    cfg = cfg.replace(max_time=steps * cfg.robot.dt)
    scfg = SurrogateConfig(remat_step=remat_step, remat_chunk=remat_chunk)
    space = make_space(tune_rd=False, radius=cfg.robot.radius)
    base = Gains.paper_dm()
    raw = jnp.broadcast_to(jnp.asarray(from_gains(base, space), jnp.float32), (worlds, space.size))
    weight = jnp.ones((worlds,), jnp.float32)
    damping = jnp.asarray([1.0, 10.0], jnp.float32)
    t = time.perf_counter()
    compiled = placed_world_gradients.lower(
        raw, batch, weight, base, damping, space=space, cfg=cfg, scfg=scfg
    ).compile()
    seconds = time.perf_counter() - t
    m = compiled.memory_analysis()
    return {
        "worlds": worlds,
        "steps": steps,
        "segments": int(np.shape(batch.segments)[1]),
        "circles": int(np.shape(batch.circles)[1]),
        "remat_step": remat_step,
        "remat_chunk": remat_chunk,
        "temp_gb": round(m.temp_size_in_bytes / 1e9, 3),
        "argument_gb": round(m.argument_size_in_bytes / 1e9, 3),
        "output_gb": round(m.output_size_in_bytes / 1e9, 3),
        "compile_s": round(seconds, 1),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--worlds", type=int, default=256)
    p.add_argument("--steps", type=int, default=2400)
    p.add_argument("--no-remat-step", action="store_true", help="keep every step's intermediates")
    p.add_argument("--remat-chunk", action="store_true", help="also rematerialise each chunk")
    args = p.parse_args()
    remat = {"remat_step": not args.no_remat_step, "remat_chunk": args.remat_chunk}
    print(gradient_memory(args.worlds, args.steps, **remat))


if __name__ == "__main__":
    main()
