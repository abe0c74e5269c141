"""Evaluation of many worlds: a streaming batch, robot profiles, shortest paths, per-suite statistics.

Worlds stream through a batch of ``chunk`` slots packed to one capacity, so memory stays bounded however
many worlds there are, one compiled program serves them all, and a finished rollout's slot goes straight
to the next world. Worlds that carry a robot profile or a time limit in their ``meta`` (BARN) run with
that profile's radius, top speed and horizon.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from turnpoint_jax import planner
from turnpoint_jax.gains_io import gains_to_dict
from turnpoint_jax.metrics import suite_statistics
from turnpoint_jax.results import config_dict, summary, unbatch, world_row
from turnpoint_jax.robots import RobotProfile, load_robot, robot_names
from turnpoint_jax.rollout import advance, default_keys, init_states
from turnpoint_jax.rollout import results as batch_results
from turnpoint_jax.sharding import (
    device_summary,
    gather_results,
    process_share,
    replicate,
    shard_batch,
    world_mesh,
)
from turnpoint_jax.types import Gains, Result, SimConfig, SimState, World
from turnpoint_jax.world import (
    MAX_HORIZON,
    WorldError,
    WorldSpec,
    batch_capacities,
    capacity_class,
    pack_worlds,
)

DEFAULT_CHUNK = 256  # slots of the streaming batch
MIN_SLOTS = 2  # slots of the streaming batch at least (see run_worlds)
# The tail of a stream (no world left to start): once at most 1 / TAIL_FRACTION of the slots still run,
# the running rollouts move into a smaller batch, if the batch has at least TAIL_MIN_SLOTS slots per
# device (below that, fewer slots save little of a step's time and cost one more program).
TAIL_FRACTION = 4
TAIL_MIN_SLOTS = 64


@dataclasses.dataclass(frozen=True)
class Suite:
    """Worlds named together on the command line (a file, a folder, a built-in suite or a spec)."""

    label: str
    specs: tuple[WorldSpec, ...]


def robot_profile(spec: WorldSpec) -> RobotProfile | None:
    """The built-in robot a world asks for in ``meta["robot_profile"]`` (``turnpoint_jax.robots``), if any."""
    name = spec.meta.get("robot_profile")
    if name is None:
        return None
    known = robot_names()
    if name not in known:
        raise WorldError(
            spec.source, "meta.robot_profile", f"unknown robot profile {name!r} (known: {', '.join(known)})"
        )
    return load_robot(name)


def world_setting(spec: WorldSpec, cfg: SimConfig, gains: Gains) -> tuple[SimConfig, Gains]:
    """The configuration and gains one world runs with: its robot profile (which replaces the robot and
    the scanner, and sets Vmax) and its time limit applied."""
    profile = robot_profile(spec)
    if profile is not None:
        cfg, gains = profile.apply(cfg, gains)
    limit = spec.meta.get("time_limit_s")
    if limit is not None:
        number = isinstance(limit, int | float) and not isinstance(limit, bool)
        if not number or not cfg.robot.dt <= limit <= MAX_HORIZON:
            raise WorldError(
                spec.source,
                "meta.time_limit_s",
                f"expected seconds in [{cfg.robot.dt:g}, {MAX_HORIZON:g}], got {limit!r}",
            )
        cfg = cfg.replace(max_time=float(limit))
    return cfg, gains


class _Progress:
    """A progress bar on stderr (tqdm) with worlds/s and world-steps/s; silent when disabled."""

    def __init__(self, total: int, enabled: bool):
        self.bar = None
        self.steps = 0
        self.start = time.perf_counter()
        if enabled and total:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="world", file=sys.stderr, dynamic_ncols=True, smoothing=0.1)

    def update(self, worlds: int, steps: int) -> None:
        self.steps += steps
        if self.bar is not None:
            self.bar.update(worlds)
            elapsed = max(time.perf_counter() - self.start, 1e-9)
            self.bar.set_postfix_str(f"{self.steps / elapsed:,.0f} world-steps/s")

    def close(self) -> float:
        if self.bar is not None:
            self.bar.close()
        return time.perf_counter() - self.start


def slots_per_device(worlds: int, chunk: int, devices: int) -> int:
    """Slots each device runs for ``worlds`` worlds over ``devices`` devices: at most ``chunk``, enough
    for every device to hold its share of the worlds at once, and at least ``MIN_SLOTS``.

    Splitting a suite over more devices gives each fewer slots, not idle copies: a suite of 250 worlds
    runs 128 slots on each of two devices, not 256. A share is rounded up to a slot class (a power of
    two up to 16, then a multiple of 16), so that suites of nearby sizes run one compiled program: a
    class costs at most 15 idle slots beyond 16, and a doubling below.
    """
    share = -(-worlds // devices)
    slot_class = 1 << max(share - 1, 0).bit_length() if share <= 16 else -(-share // 16) * 16
    return max(MIN_SLOTS, min(chunk, slot_class))


def run_worlds(
    specs: Sequence[WorldSpec],
    gains: Gains,
    cfg: SimConfig,
    *,
    chunk: int = DEFAULT_CHUNK,
    slots: int | None = None,
    capacities: tuple[int, int] | None = None,
):
    """Stream worlds that share one configuration through a batch of ``chunk`` slots per device.

    ``capacities`` fixes the (segment, circle) capacities of the batch (default: the largest world's
    counts rounded up to a multiple of 16); ``evaluate`` passes each world's ``capacity_class``.

    ``slots`` fixes the slots per device (default ``slots_per_device`` of the worlds over this process's
    devices); the processes of a multi-process run pass the same value, computed over every device of the
    run, so that each process runs the same program (until its tail, which each process moves on its own).

    The batch runs ``rollout.chunk_steps`` steps at a time; each finished rollout hands its slot to the next
    world, so a long rollout does not hold up the others and nobody pays for the whole horizon. Once no
    world is left to start and few slots still run (``TAIL_FRACTION``, ``TAIL_MIN_SLOTS``), the running
    rollouts move, state and world, into a smaller batch (a power of two slots), so that the last long
    rollouts do not step a batch of finished ones. A world's rollout is the same in any slot, beside any
    neighbours and in any batch of two or more slots (steps are elementwise, finished states frozen).
    Yields lists of (index into ``specs``, unbatched ``Result``) as rollouts finish.
    """
    specs = list(specs)
    if not specs:
        return
    if capacities is None:
        seg_cap, circ_cap = batch_capacities(specs)
    else:
        seg_cap, circ_cap = capacities
    # Every device of this process (sharding.world_mesh) runs its share of the slots. A world's result
    # does not depend on the batch's size or on its neighbours, so it does not depend on the device
    # count either. Slots beyond the worlds idle from the start.
    mesh = world_mesh()
    # At least MIN_SLOTS: XLA compiles a batch of one differently (its size-1 axis folded away), which can
    # move a result by a float32 ulp; every batch of two or more gives the same bits.
    per_device = slots_per_device(len(specs), chunk, mesh.size) if slots is None else max(MIN_SLOTS, slots)
    size = mesh.size * per_device
    keys = shard_batch(default_keys(size), mesh)  # simulate's default keys
    gains = replicate(gains, mesh)

    def split(fresh: SimState) -> SimState:
        # Fresh states split over the devices as ``advance`` returns them: their constant leaves would
        # otherwise be replicated, and ``advance`` would compile a second time for its own outputs.
        return fresh if mesh.size == 1 else shard_batch(fresh, mesh)

    def pack(indices) -> World:
        chosen = [specs[max(i, 0)] for i in indices]  # an idle slot holds a copy of the first world
        worlds = pack_worlds(chosen, segment_capacity=seg_cap, circle_capacity=circ_cap)
        return jax.tree.map(np.array, worlds)

    first = min(size, len(specs))
    slot_world = list(range(first)) + [-1] * (size - first)  # the world in each slot (-1: idle)
    upcoming = first  # the next world to start
    host_worlds = pack(slot_world)  # numpy copy, rows replaced as slots are refilled
    worlds = shard_batch(host_worlds, mesh)
    states = split(init_states(worlds, keys, cfg=cfg))
    while any(i >= 0 for i in slot_world):
        states = advance(states, worlds, gains, cfg=cfg)
        done = np.asarray(states.done)
        finished = [s for s, i in enumerate(slot_world) if i >= 0 and done[s]]
        if finished:
            out = jax.tree.map(np.asarray, batch_results(states))
            yield [(slot_world[s], unbatch(out, s)) for s in finished]
        refill = []
        for s in finished:
            slot_world[s] = upcoming if upcoming < len(specs) else -1
            if slot_world[s] >= 0:
                refill.append(s)
                upcoming += 1
        running = [s for s, i in enumerate(slot_world) if i >= 0]
        if upcoming == len(specs) and not refill and running and per_device >= TAIL_MIN_SLOTS:
            # The tail: the running rollouts (and copies of the first in the new batch's idle slots) go on
            # in a batch of a power of two slots per device (few programs: 256, 64 and 16 slots for the
            # defaults); their states carry on unchanged. No world is left to start, so no fresh state (nor
            # its keys) is made in this stream again.
            smaller = max(MIN_SLOTS, 1 << (-(-len(running) // mesh.size) - 1).bit_length())
            if len(running) * TAIL_FRACTION <= size and smaller < per_device:
                per_device, size = smaller, mesh.size * smaller
                rows = np.asarray(running + [running[0]] * (size - len(running)))
                slot_world = [slot_world[s] for s in running] + [-1] * (size - len(running))
                host_worlds = jax.tree.map(lambda h, r=rows: h[r], host_worlds)
                worlds = shard_batch(host_worlds, mesh)
                states = shard_batch(jax.tree.map(lambda x, r=rows: np.asarray(x)[r], states), mesh)
                continue
        if refill:
            new = pack([slot_world[s] for s in refill])
            for host, fresh in zip(host_worlds, new, strict=True):
                host[refill] = fresh
            worlds = shard_batch(host_worlds, mesh)
            mask = np.zeros(size, bool)
            mask[refill] = True
            states = split(_restart(shard_batch(mask, mesh), init_states(worlds, keys, cfg=cfg), states))


@jax.jit
def _restart(mask, fresh: SimState, states: SimState) -> SimState:
    """Fresh states in the slots of ``mask``, the running ones elsewhere (fixed shapes: one compile)."""
    return jax.tree.map(
        lambda f, s: jnp.where(mask.reshape((-1,) + (1,) * (s.ndim - 1)), f, s), fresh, states
    )


def _journal_lengths(journal, futures: dict, *, wait: bool) -> None:
    """Save the shortest paths that have finished (all of them, as they finish, with ``wait``)."""
    from concurrent.futures import as_completed

    pending = {f: i for i, f in futures.items() if i not in journal.lengths}
    for n, f in enumerate(as_completed(pending) if wait else [f for f in pending if f.done()], start=1):
        journal.add_length(pending[f], f.result())
        if wait and n % 64 == 0:
            journal.commit()
    journal.commit()


_PROCESS_POOL_WORLDS = 256  # from this many worlds, shortest paths run in worker processes


def large_worlds_note(specs) -> str:
    """One line for worlds too large for the exact shortest path (``shortest_path.MAX_WALLS``)."""
    from turnpoint_jax.shortest_path import MAX_WALLS

    first = specs[0]
    return (
        f"{first.source}: walls: {len(first.segments())}, more than the {MAX_WALLS} the exact shortest path "
        f"takes; no shortest path for {len(specs)} world(s) of that size, so no path or time ratios for them"
    )


def shortest_path_pool(n: int):
    """Workers for the shortest paths (host numpy work that runs beside the JAX rollouts).

    Few worlds: one thread. Many: a process per core (started by spawn, which is safe beside JAX's
    threads), so the searches neither wait for the GIL nor for each other once the rollouts are done.
    """
    if n < _PROCESS_POOL_WORLDS:
        return ThreadPoolExecutor(max_workers=1)
    import multiprocessing
    import os
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(
        max_workers=os.cpu_count() or 1, mp_context=multiprocessing.get_context("spawn")
    )


def evaluate(
    suites: Sequence[Suite],
    gains: Gains,
    cfg: SimConfig,
    *,
    gains_name: str | None = None,
    chunk: int = DEFAULT_CHUNK,
    shortest: bool = True,
    progress: bool = False,
    journal=None,
    warn=None,
    shortest_lengths: dict[int, float] | None = None,
) -> tuple[dict[str, Any], dict[str, float | None]]:
    """Evaluate every world of every suite; the eval report with per-suite statistics, and timings.

    Args:
      suites: labelled groups of worlds.
      gains: the planner's parameters, ``Gains`` for the turning-point method (a world's robot profile may
        replace Vmax).
      cfg: the base configuration (a world's profile may replace radius and horizon).
      gains_name: preset name or file the gains came from, for the report.
      chunk: slots of the streaming batch (worlds run side by side).
      shortest: compute each world's true shortest path (in worker threads or processes, beside JAX).
      progress: show a progress bar on stderr.
      journal: an open ``turnpoint_jax.journal.EvalJournal``: what it holds is not recomputed, and every
        rollout and shortest path is saved to it as it finishes (one process only).
      warn: called with a one-line message for each world whose goal is unreachable for the robot.
      shortest_lengths: [m] true shortest paths already known, by index into the suites' worlds in
        order (a caller that evaluates the same worlds with several planners computes them once).

    Returns:
      (report, timing): ``{"gains", "config", "summary", "suites": {label: statistics}, "worlds": [rows]}``
      ("params" instead of "gains" for a baseline planner, ``cfg.planner``),
      where ``summary`` and each row keep the core eval schema and nothing depends on the machine's speed;
      and ``{"seconds", "worlds_per_s", "world_steps_per_s", "world_steps"}`` of this run (compilation
      included; ``world_steps``: the control steps its rollouts ran, all worlds together).

    Raises:
      TypeError: an item of ``suites`` that is not a ``Suite`` (wrap bare worlds as
        ``Suite("label", tuple(specs))``).
      ValueError: a suite without worlds (it would have no statistics).
    """
    for suite in suites:
        if not isinstance(suite, Suite):
            kind = type(suite).__name__
            raise TypeError(f"evaluate takes Suite items (a label and its worlds), got {kind}")
        if not suite.specs:
            raise ValueError(f"suite {suite.label!r} has no worlds")
    entries = [(suite.label, spec) for suite in suites for spec in suite.specs]
    settings: dict[tuple, list[int]] = {}
    for i, (_, spec) in enumerate(entries):
        c, g = world_setting(spec, cfg, gains)
        # Worlds run in batches of one capacity class: a world's result never depends on the others.
        settings.setdefault((c, float(g.Vmax), capacity_class(spec)), []).append(i)

    pool = shortest_path_pool(len(entries)) if shortest else None
    try:
        return _evaluate(
            entries,
            settings,
            pool,
            gains,
            cfg,
            gains_name=gains_name,
            chunk=chunk,
            progress=progress,
            journal=journal,
            warn=warn,
            known=shortest_lengths or {},
        )
    finally:
        if pool is not None:  # on an interrupt, queued searches are dropped rather than waited for
            pool.shutdown(wait=False, cancel_futures=True)


def _evaluate(
    entries, settings, pool, gains, cfg, *, gains_name, chunk, progress, journal=None, warn=None, known=None
):
    """``evaluate`` once the worlds are sorted by setting and the shortest-path workers exist."""
    # Over several processes (sharding.initialize) each runs its own share of the worlds; all then gather.
    owned = set(process_share(len(entries)))
    # Per device, over every device of the run: each process then runs the same program.
    slots = {key: slots_per_device(len(idx), chunk, jax.device_count()) for key, idx in settings.items()}
    settings = {key: [i for i in idx if i in owned] for key, idx in settings.items()}
    futures = {}
    if pool is not None:
        from turnpoint_jax.shortest_path import shortest_path_length, too_many_walls

        large = []
        for key, idx in settings.items():
            radius = key[0].robot.radius
            for i in idx:
                if too_many_walls(entries[i][1]):
                    large.append(i)
                elif (journal is None or i not in journal.lengths) and i not in (known or {}):
                    futures[i] = pool.submit(shortest_path_length, entries[i][1], radius)
        if large and warn is not None:
            warn(large_worlds_note([entries[i][1] for i in large]))

    bar = _Progress(len(owned), progress)
    results: dict[int, Result] = {}
    if journal is not None:  # saved by an interrupted run of the same inputs
        results.update((i, r) for i, r in journal.results.items() if i in owned)
        bar.update(len(results), 0)
    total_steps = 0
    for key, idx in settings.items():
        c, vmax, caps = key
        g = gains._replace(Vmax=np.float32(vmax))
        todo = [i for i in idx if i not in results]
        worlds = [entries[i][1] for i in todo]
        for part in run_worlds(worlds, g, c, chunk=chunk, slots=slots[key], capacities=caps):
            steps = sum(int(r.steps) for _, r in part)
            finished = [(todo[j], r) for j, r in part]
            results.update(finished)
            if journal is not None:
                journal.add_results(finished)
                _journal_lengths(journal, futures, wait=False)
            total_steps += steps
            bar.update(len(part), steps)
    elapsed = bar.close()
    if journal is not None:
        _journal_lengths(journal, futures, wait=True)
        lengths = {i: journal.lengths[i] for i in owned if i in journal.lengths}
    else:
        lengths = {i: f.result() for i, f in futures.items()}
    if warn is not None:
        for i in sorted(lengths):
            if math.isinf(lengths[i]):
                spec = entries[i][1]
                radius = world_setting(spec, cfg, gains)[0].robot.radius
                warn(
                    f"{spec.source}: goal: unreachable for the robot's disc (radius {radius:g} m); "
                    f"reported as not reached"
                )
    results, lengths = gather_results(results, lengths, len(entries))
    lengths = {**(known or {}), **lengths}

    rows = []
    for i, (label, spec) in enumerate(entries):
        c, g = world_setting(spec, cfg, gains)
        length = lengths.get(i)
        rows.append(world_row(spec, results[i], vmax=float(g.Vmax), shortest=length, suite=label))
    labels = list(dict.fromkeys(label for label, _ in entries))
    report = {
        planner.get(cfg.planner).params_key: gains_to_dict(gains),
        "config": config_dict(cfg, gains_name),
        "summary": summary(rows),
        "suites": {label: suite_statistics([r for r in rows if r["suite"] == label]) for label in labels},
        "worlds": rows,
    }
    report["config"]["devices"] = device_summary()
    timing = {
        "seconds": round(elapsed, 3),
        "worlds_per_s": round(len(entries) / elapsed, 2) if elapsed > 0 else None,
        "world_steps_per_s": round(total_steps / elapsed, 1) if elapsed > 0 else None,
        "world_steps": total_steps,
    }
    return report, timing
