"""Fewer, larger capacity classes against today's: what makes a mixed suite fastest end to end, cold and warm.

``PYTHONPATH=. python benchmarks/capacity_classes.py [--repeats R] [--max-time S] [SUITE ...]``

``evaluate`` runs each world at its ``capacity_class`` (segments and circles rounded up to a power of two,
at least 64 and 16), so a world's result never depends on the worlds beside it; each class is one compiled
program. Coarser classes compile fewer programs and pad more (a padded wall or disc still costs its share
of every scan). Each policy below is a function of the world alone, so each keeps that guarantee:

- ``pow2``: today's classes.
- ``pow4``: segments rounded up to a power of four (64, 256, 1024, ...), circles as today.
- ``floor256``: today's classes with at least 256 segments and 32 circles (the generated rooms' sizes).
- ``suite-max``: one class for the whole run, the largest world's (a reference only: it makes a world's
  capacity depend on its company, which ``evaluate`` must not do).

Every policy runs the same suites twice, with the compilation cache off: cold (JAX's in-memory caches
dropped first, so the run compiles every program it needs, as a user's first call does) and warm (at once
again, every program compiled). The policies run in turn, ``R`` rounds (default 2, every other round in
the reverse order), in one process, without shortest paths; each line gives the number of programs
(classes), the cold and warm wall times, each as a ratio to ``pow2``'s in the same round, and how many
worlds' outcomes (reached, collided, timed out) differ from ``pow2``'s. Default runs: ``random:300:seed=0``
(six classes today), and a mix of the generators' smaller worlds with generated rooms.
"""

from __future__ import annotations

import argparse
import importlib
import time

import jax

from turnpoint_jax.gains_io import load_gains
from turnpoint_jax.suites import resolve_suites
from turnpoint_jax.types import SimConfig
from turnpoint_jax.world import MIN_SEGMENT_CAPACITY, capacity_class

ev = importlib.import_module("turnpoint_jax.evaluate")  # the module (the package exports a function)

SUITES = ("random:300:seed=0", "paperlike:32:seed=1 utrap:32:seed=1 gaps:32:seed=1 random:32:seed=1")


def _up(n: int, base: int, floor: int) -> int:
    c = floor
    while c < n:
        c *= base
    return c


def pow4(spec):
    return _up(len(spec.segments()), 4, MIN_SEGMENT_CAPACITY), capacity_class(spec)[1]


def floor256(spec):
    seg, circ = capacity_class(spec)
    return max(seg, 256), max(circ, 32)


POLICIES = {"pow2": capacity_class, "pow4": pow4, "floor256": floor256}


def _outcomes(report) -> list[tuple[bool, bool, bool]]:
    return [(w["reached"], w["collided"], w["timed_out"]) for w in report["worlds"]]


def run(args: list[str], rounds: int, max_time: float) -> None:
    jax.config.update("jax_enable_compilation_cache", False)
    suites = [ev.Suite(s.label, s.specs) for s in resolve_suites(args)]
    specs = [w for s in suites for w in s.specs]
    biggest = (
        max(capacity_class(w)[0] for w in specs),
        max(capacity_class(w)[1] for w in specs),
    )
    policies = {**POLICIES, "suite-max": lambda spec: biggest}
    gains, cfg = load_gains("default"), SimConfig.create(max_time=max_time)
    print(f"{' '.join(args)}: {len(specs)} worlds, horizon {max_time:g} s")
    for r in range(rounds):
        # Odd rounds run the policies in the other order; ratios are against pow2 of the same round.
        order = list(policies) if r % 2 == 0 else list(policies)[::-1]
        rows = {}
        for name in order:
            ev.capacity_class = policies[name]  # evaluate's own reference to the function
            jax.clear_caches()
            t = time.perf_counter()
            report, _ = ev.evaluate(suites, gains, cfg, shortest=False)
            cold = time.perf_counter() - t
            t = time.perf_counter()
            ev.evaluate(suites, gains, cfg, shortest=False)  # again, its programs now compiled
            warm = time.perf_counter() - t
            ev.capacity_class = capacity_class
            rows[name] = (len({policies[name](w) for w in specs}), cold, warm, _outcomes(report))
        _, cold0, warm0, outcomes0 = rows["pow2"]
        for name in order:
            classes, cold, warm, outcomes = rows[name]
            differ = sum(a != b for a, b in zip(outcomes, outcomes0, strict=True))
            print(
                f"  round {r + 1} {name:9s} {classes} programs  cold {cold:6.1f} s (x{cold / cold0:4.2f})  "
                f"warm {warm:6.1f} s (x{warm / warm0:4.2f})  outcomes differing from pow2's: {differ}",
                flush=True,
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("suites", nargs="*", help="world arguments of one run (default: the two runs above)")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--max-time", type=float, default=30.0)
    ns = parser.parse_args()
    for args in [ns.suites] if ns.suites else [s.split() for s in SUITES]:
        run(args, ns.repeats, ns.max_time)


if __name__ == "__main__":
    main()
