"""What moving a stream's tail into a smaller batch saves: ``evaluate.run_worlds`` on the largest capacity
class of a generated suite (90 s horizon, the ``default`` gains, no shortest paths), with the tail move
(``evaluate.TAIL_MIN_SLOTS`` as shipped) and without it (the threshold out of reach), alternating in one
process after a first call of each has compiled its programs. Every call's per-world results are checked
bit for bit against the first call's.

    PYTHONPATH=. python benchmarks/stream_tail.py [SUITE] [--rounds N]

``docs/performance.md`` ("The tail of a stream") quotes what it printed.
"""

from __future__ import annotations

import argparse
import collections
import importlib
import time

import numpy as np

from turnpoint_jax.gains_io import load_gains
from turnpoint_jax.suites import resolve_suite
from turnpoint_jax.types import SimConfig
from turnpoint_jax.world import capacity_class

stream = importlib.import_module("turnpoint_jax.evaluate")  # the package's `evaluate` is the function


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("suite", nargs="?", default="random:512:seed=0")
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    specs = resolve_suite(args.suite).specs
    classes = collections.Counter(capacity_class(s) for s in specs)
    caps, count = classes.most_common(1)[0]
    chosen = [s for s in specs if capacity_class(s) == caps]
    gains, cfg = load_gains("default"), SimConfig.create(max_time=90.0)
    shipped = stream.TAIL_MIN_SLOTS
    print(f"{args.suite}: its largest class {caps} holds {count} of {len(specs)} worlds")

    def run(move: bool) -> tuple[float, dict, str]:
        stream.TAIL_MIN_SLOTS = shipped if move else 10**9
        sizes = []
        advance = stream.advance

        def counted(states, worlds, g, *, cfg):
            sizes.append(int(worlds.start.shape[0]))
            return advance(states, worlds, g, cfg=cfg)

        stream.advance = counted
        start = time.perf_counter()
        try:
            parts = stream.run_worlds(chosen, gains, cfg, capacities=caps)
            out = dict(pair for part in parts for pair in part)
        finally:
            stream.advance = advance
        seconds = time.perf_counter() - start
        batches = ", ".join(f"{n} x {b}" for b, n in sorted(collections.Counter(sizes).items(), reverse=True))
        return seconds, out, batches

    reference = None
    for label in ("compile", *(f"round {r + 1}" for r in range(args.rounds))):
        times = {}
        for move in (False, True) if label != "round 2" else (True, False):
            seconds, out, batches = run(move)
            reference = reference or out
            same = all(
                np.asarray(a).tobytes() == np.asarray(b).tobytes()
                for i in out
                for a, b in zip(out[i], reference[i], strict=True)
            )
            times[move] = seconds
            name = "tail moved" if move else "fixed batch"
            print(f"{label}: {name:11s} {seconds:6.1f} s  chunks (count x slots): {batches}  same: {same}")
        if label != "compile":
            print(f"{label}: tail moved / fixed batch = {times[True] / times[False]:.2f}")


if __name__ == "__main__":
    main()
