"""What the exact shortest path costs per world, and against an earlier version of it.

Times ``shortest_path.shortest_path`` on every world of a suite for the paper's disc (0.25 m) and the
TurtleBot's (0.15 m). With ``--against FILE`` (an earlier ``turnpoint_jax/shortest_path.py``, for
example ``git show COMMIT:turnpoint_jax/shortest_path.py > /tmp/ref_shortest_path.py``) both versions
run on each world in turn, in one process, and every length and polyline is compared bit for bit.

    PYTHONPATH=. python benchmarks/shortest_path.py [SUITE ...] [--against FILE]

``docs/performance.md`` ("Shortest paths") quotes what it printed.
"""

from __future__ import annotations

import argparse
import importlib.util
import time

import numpy as np

from turnpoint_jax import shortest_path as current
from turnpoint_jax.suites import resolve_suite

RADII = (0.25, 0.15)  # [m] the paper's robot and the TurtleBot3 Burger


def _load(path: str):
    spec = importlib.util.spec_from_file_location("reference_shortest_path", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _timed(module, world, radius):
    start = time.perf_counter()
    path = module.shortest_path(world, radius)
    return path, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("suites", nargs="*", default=["random:128:seed=0"])
    parser.add_argument("--against", metavar="FILE", help="an earlier shortest_path.py to time and compare")
    parser.add_argument("--data", default=None, help="the benchmark data folder (for barn: and movingai:)")
    args = parser.parse_args()
    reference = _load(args.against) if args.against else None
    worlds = [w for s in args.suites for w in resolve_suite(s, data_dir=args.data).specs]
    now, before, same = [], [], 0
    for world in worlds:
        for radius in RADII:
            path, seconds = _timed(current, world, radius)
            now.append(seconds)
            if reference is not None:
                ref, ref_seconds = _timed(reference, world, radius)
                before.append(ref_seconds)
                same += int(
                    ref.length == path.length and ref.reachable == path.reachable
                    and np.array_equal(ref.points, path.points)
                )  # fmt: skip
    n = len(now)
    print(f"{' '.join(args.suites)}: {len(worlds)} worlds x {len(RADII)} radii = {n} paths")
    print(f"this version: {sum(now):.2f} s, median {1e3 * np.median(now):.1f} ms a path")
    if reference is not None:
        print(f"{args.against}: {sum(before):.2f} s, median {1e3 * np.median(before):.1f} ms a path")
        print(f"this version / the other = {sum(now) / sum(before):.3f}; bit for bit the same: {same} of {n}")


if __name__ == "__main__":
    main()
