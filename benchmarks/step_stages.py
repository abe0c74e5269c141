"""Where the navigation step's time goes: CPU time of each stage, in raycasts, on one batch of states.

    PYTHONPATH=. python benchmarks/step_stages.py [--worlds 4096] [--steps 60] [--repeats 5]

The bench's rooms (``turnpoint_jax.bench.box_worlds``, 64 segments, 181 beams) are driven ``--steps``
steps from their start with the paper-dm gains (some robots turning, some in local minima), then each
stage runs as its own ``jit(vmap(...))`` program on those states: the raycast, the corner extraction, the
turning-point search, B1 alone (for ``max_segment_tries`` candidates: its loop runs over the corners, so
which candidates it tests does not change its cost), the whole plan, the clearance brake, the full step,
and the full step with each planner margin off in turn (its cost is the difference) and with the paper
settings. It also prints the scans' valid corner counts, which set B1's work. Times are the
process's CPU time (``time.process_time``), best of ``--repeats`` interleaved rounds: a figure that stays
meaningful while other jobs share the cores, and that counts the work of every thread. Each is printed
in milliseconds per batch and in raycasts (the stage over the raycast, measured in the same rounds).
"""

from __future__ import annotations

import argparse
import importlib
import time

import jax
import jax.numpy as jnp
import numpy as np

from turnpoint_jax.bench import box_worlds
from turnpoint_jax.corners import extract_corners
from turnpoint_jax.raycast import raycast
from turnpoint_jax.tps import braked_speed, plan
from turnpoint_jax.turning_point import corner_distances, passages_too_narrow, search
from turnpoint_jax.types import PAPER_SETTINGS, Gains, SimConfig
from turnpoint_jax.world import pack_worlds

# ``turnpoint_jax.rollout`` the module (the package re-exports a function of the same name).
rollout = importlib.import_module("turnpoint_jax.rollout")


def stages(worlds: int, steps: int) -> dict:
    """{name: zero-argument callable} for every stage, all on the same batch of states."""
    cfg = SimConfig.create(chunk_steps=max(1, steps), max_time=40.0)
    gains = Gains.paper_dm()
    batch = pack_worlds(box_worlds(worlds, 15, 0))
    keys = jnp.broadcast_to(jax.random.PRNGKey(0), (worlds, 2))
    states = rollout.init_states(batch, keys, cfg=cfg)
    if steps:
        states = rollout.advance(states, batch, gains, cfg=cfg)

    def batched(f):
        return jax.jit(jax.vmap(f))

    scan_of = batched(lambda s, w: raycast(s.pose, w, cfg))
    scans = scan_of(states, batch)
    corners_of = batched(lambda sc: extract_corners(sc, cfg))
    corners, groups = corners_of(scans)
    search_of = batched(lambda s, w, sc, c, g: search(s.pose, w.goal, sc, c, g, s.planner.memory, gains, cfg))
    tries = jnp.zeros((worlds, cfg.search.max_segment_tries), jnp.int32)  # beam 0, passed on the left

    def b1(s, sc, c, beams):
        sides = jnp.ones_like(beams)
        return passages_too_narrow(s.pose, sc.points[beams], beams, sides, c, corner_distances(c), cfg)

    b1_of = batched(b1)
    plan_of = batched(lambda s, w, sc: plan(s.pose, s.planner.memory, sc, w.goal, w.start[:2], gains, cfg))
    brake_of = batched(lambda s, sc: braked_speed(s.robot, s.v, s.w, sc, gains.Vmax, cfg))
    out = {
        "raycast": lambda: scan_of(states, batch),
        "corners": lambda: corners_of(scans),
        "search": lambda: search_of(states, batch, scans, corners, groups),
        "B1": lambda: b1_of(states, scans, corners, tries),
        "plan": lambda: plan_of(states, batch, scans),
        "brake": lambda: brake_of(states, scans),
    }
    variants = {"step": cfg}
    for name, off in PAPER_SETTINGS.items():
        variants[f"step, {name} off"] = cfg.replace(**{name: off})
    variants["step, paper settings"] = cfg.with_settings("paper")
    for label, c in variants.items():
        step_of = batched(lambda s, w, c=c: rollout.step(s, w, gains, c)[0])
        out[label] = lambda f=step_of: f(states, batch)
    count = np.asarray(corners.valid.sum(-1))
    print(
        f"valid corners per scan: mean {count.mean():.1f}, 99th percentile {np.percentile(count, 99):.0f}, "
        f"at most {count.max()} of {cfg.search.max_corners}"
    )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", type=int, default=4096)
    parser.add_argument("--steps", type=int, default=60, help="steps driven before the states are timed")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    fns = stages(args.worlds, args.steps)
    for f in fns.values():  # compile everything first
        jax.block_until_ready(f())
    best = dict.fromkeys(fns, float("inf"))
    for _ in range(args.repeats):
        for name, f in fns.items():
            t = time.process_time()
            jax.block_until_ready(f())
            best[name] = min(best[name], time.process_time() - t)
    print(f"{args.worlds} worlds, {args.steps} steps in; CPU time, best of {args.repeats} interleaved rounds")
    for name, t in best.items():
        print(f"{name:34s} {t * 1e3:8.1f} ms  {t / best['raycast']:5.2f} raycasts")


if __name__ == "__main__":
    main()
