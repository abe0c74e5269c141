"""Throughput of the raycast and of the full navigation step on a batch of worlds (CPU or GPU).

    python benchmarks/bench_step.py [--worlds 4096] [--steps 200] [--boxes 15]

Each world is a 10 m x 8 m room with ``--boxes`` random 0.4 m boxes (4 + 4 * boxes wall segments, 64 by
default), 181 beams. Timings are best-of-N after compilation, with ``block_until_ready``; the step is
reported against the raycast measured in the same process (their ratio is what to compare across
machines).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import jax
import numpy as np

from turnpoint_jax import Gains, SimConfig, pack_worlds, simulate
from turnpoint_jax.raycast import raycast
from turnpoint_jax.world import world_from_dict


def box_worlds(n: int, boxes: int, seed: int = 0):
    """Rooms with random boxes (boxes may overlap one another; start and goal stay clear)."""
    rng = np.random.default_rng(seed)
    room = world_from_dict({"name": "room", "bounds": [0, 0, 10, 8], "start": [1, 4, 0], "goal": [9, 4]})
    specs = []
    for i in range(n):
        corners = rng.uniform([2.0, 1.0], [7.6, 6.6], size=(boxes, 2))
        obstacles = tuple(
            np.array([[x, y], [x + 0.4, y], [x + 0.4, y + 0.4], [x, y + 0.4]]) for x, y in corners
        )
        specs.append(dataclasses.replace(room, name=f"boxes_{i}", obstacles=obstacles))
    return specs


def best_of(fn, repeats: int) -> float:
    jax.block_until_ready(fn())
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", type=int, default=4096)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--boxes", type=int, default=15)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    worlds = pack_worlds(box_worlds(args.worlds, args.boxes))
    cfg = SimConfig(max_time=args.steps * SimConfig().dt, chunk_steps=args.steps)
    gains = Gains.paper_dm()
    scan = jax.jit(jax.vmap(lambda p, w: raycast(p, w, cfg).ranges))
    t_scan = best_of(lambda: scan(worlds.start, worlds), args.repeats * 3)
    t_sim = best_of(lambda: simulate(worlds, gains, cfg)[0], args.repeats)
    segments = worlds.segments.shape[1]
    scans = args.worlds / t_scan
    steps = args.worlds * cfg.num_steps / t_sim
    device = jax.devices()[0].device_kind
    tests = scans * cfg.num_beams * segments / 1e9
    print(f"device: {device}, {args.worlds} worlds, {cfg.num_beams} beams, {segments} segments")
    print(f"raycast: {scans:,.0f} scans/s, {tests:.2f} G ray-segment tests/s")
    print(f"full step ({cfg.num_steps} steps, every world running): {steps:,.0f} world-steps/s")
    print(f"step cost / raycast cost: {scans / steps:.2f}")


if __name__ == "__main__":
    main()
