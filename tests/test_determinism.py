"""Same answer twice, whatever the batch: determinism, batch invariance (bit for bit), float64 agreement.

Worlds are streamed as ``evaluate`` streams them, in batches of one capacity class (``capacity_class``).
A reduced scanner (61 beams) keeps the compilations small; each batch size and capacity compiles once.
"""

from __future__ import annotations

import jax
import numpy as np
import pytest

from turnpoint_jax.evaluate import Suite, evaluate, run_worlds
from turnpoint_jax.generators import worlds_from_spec
from turnpoint_jax.rollout import simulate
from turnpoint_jax.types import Gains, Result, SimConfig
from turnpoint_jax.world import capacity_class, expand_world_args, pack_worlds, world_from_dict

CFG = SimConfig.create(num_beams=61, max_time=8.0)
GAINS = Gains.paper_dm()


@pytest.fixture(scope="module")
def pool():
    """Shipped worlds (capacity class (64, 16)) and dense generated ones (a larger class)."""
    specs = expand_world_args(["builtin:paper"]) + expand_world_args(["builtin:gaps"])[:2]
    return specs + worlds_from_spec("random:2:seed=21", validate=False)


def _results(specs, chunk: int, cfg: SimConfig = CFG, capacities=None) -> list[Result]:
    """Each world's ``Result``, streamed as ``evaluate`` streams them: in batches of one capacity class."""
    groups: dict[tuple[int, int], list[int]] = {}
    for i, spec in enumerate(specs):
        groups.setdefault(capacities or capacity_class(spec), []).append(i)
    out = {}
    for caps, idx in groups.items():
        for part in run_worlds([specs[i] for i in idx], GAINS, cfg, chunk=chunk, capacities=caps):
            out.update((idx[j], r) for j, r in part)
    assert sorted(out) == list(range(len(specs)))
    return [out[i] for i in range(len(specs))]


def _assert_identical(a: Result, b: Result, what: str) -> None:
    for name, x, y in zip(Result._fields, a, b, strict=True):
        x, y = np.asarray(x), np.asarray(y)
        assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), f"{what}: {name} {x!r} != {y!r}"


@pytest.fixture(scope="module")
def mixed(pool):
    """Every world of the pool streamed through 4 slots (each later world takes a freed slot)."""
    return _results(pool, chunk=4)


def test_the_pool_spans_several_capacity_classes(pool):
    assert len({capacity_class(s) for s in pool}) >= 2


def test_the_same_run_twice_is_bit_identical(pool, mixed):
    again = _results(pool, chunk=4)
    for spec, a, b in zip(pool, mixed, again, strict=True):
        _assert_identical(a, b, spec.name)


def test_a_world_alone_matches_the_world_in_a_mixed_batch(pool, mixed):
    """Alone (a batch of one) against inside the stream, for worlds of two capacity classes."""
    for k in (0, len(pool) - 1):
        (alone,) = _results([pool[k]], chunk=1)  # a batch of two slots, one idle (run_worlds.MIN_SLOTS)
        _assert_identical(alone, mixed[k], f"{pool[k].name} alone vs in the batch")


def test_position_batch_size_and_the_other_worlds_do_not_change_a_result(pool, mixed):
    """The pool reversed, after a world of a larger class, so each world sits in another slot."""
    big = worlds_from_spec("random:1:seed=3,density=0.2", validate=False)
    assert capacity_class(big[0]) not in {capacity_class(s) for s in pool}
    order = list(reversed(range(len(pool))))
    shuffled = _results(big + [pool[i] for i in order], chunk=4)[1:]
    for at, k in enumerate(order):
        _assert_identical(shuffled[at], mixed[k], f"{pool[k].name} at another position, among others")


def test_an_eval_row_does_not_depend_on_the_other_suites(pool):
    """The public guarantee: adding a suite to an eval leaves the rows of the others unchanged."""
    a = Suite("a", tuple(pool[:4]))
    b = Suite("b", tuple(pool[4:]))
    alone, _ = evaluate([a], GAINS, CFG, chunk=4, shortest=False)
    together, _ = evaluate([b, a], GAINS, CFG, chunk=4, shortest=False)
    assert together["worlds"][len(pool) - 4 :] == alone["worlds"]


def test_the_tail_of_a_stream_goes_on_in_a_smaller_batch_with_the_same_results(monkeypatch):
    """Once no world waits and few slots still run, ``run_worlds`` moves the running rollouts into a
    smaller batch. Eight empty rooms whose goals lie 0.3-2.4 m away (arrivals spread over the 8 s horizon,
    checked every 20 steps), streamed through 8 slots: with the thresholds lowered so that the batch goes
    8 -> 4 -> 2 slots, every result is the one of the stream that never moves, bit for bit."""
    import importlib

    from scenes import room

    stream = importlib.import_module("turnpoint_jax.evaluate")
    cfg = SimConfig.create(num_beams=61, max_time=8.0, chunk_steps=20)
    specs = [world_from_dict(room(f"goal_{i}", [1.0, 2.0, 0.0], [1.3 + 0.3 * i, 2.0])) for i in range(8)]
    assert len({capacity_class(s) for s in specs}) == 1
    batches: list[int] = []
    real = stream.advance

    def recorded(states, worlds, gains, *, cfg):
        batches.append(int(worlds.start.shape[0]))
        return real(states, worlds, gains, cfg=cfg)

    def results() -> list[Result]:
        batches.clear()
        out = dict(pair for part in run_worlds(specs, GAINS, cfg, chunk=8) for pair in part)
        return [out[i] for i in range(len(specs))]

    monkeypatch.setattr(stream, "advance", recorded)
    monkeypatch.setattr(stream, "TAIL_MIN_SLOTS", 10**6)  # never moves
    fixed = results()
    assert set(batches) == {8}
    monkeypatch.setattr(stream, "TAIL_MIN_SLOTS", 4)
    monkeypatch.setattr(stream, "TAIL_FRACTION", 2)
    moved = results()
    assert sorted(set(batches), reverse=True) == [8, 4, 2] and batches == sorted(batches, reverse=True)
    steps = sorted(int(r.steps) for r in fixed)
    assert all(bool(r.reached) for r in fixed) and len(set(steps)) == len(steps)  # arrivals spread out
    for spec, a, b in zip(specs, fixed, moved, strict=True):
        _assert_identical(a, b, f"{spec.name} after the move")


def test_another_padding_capacity_agrees_to_float32_tolerance(pool, mixed):
    """Padding is masked out, but another capacity is another compiled program: XLA may round a value
    differently in its last bit, and the closed loop amplifies that. Over 8 s the outcome and the step
    count stay the same and positions agree to a centimetre (measured: docs/reliability.md)."""
    wide = _results(pool, chunk=4, capacities=(512, 48))
    for spec, a, b in zip(pool, mixed, wide, strict=True):
        assert (bool(a.reached), bool(a.collided), int(a.steps)) == (
            bool(b.reached),
            bool(b.collided),
            int(b.steps),
        )
        assert abs(float(a.path_length) - float(b.path_length)) <= 1e-2, spec.name
        assert np.hypot(*(np.asarray(a.final_pose[:2]) - np.asarray(b.final_pose[:2]))) <= 1e-2, spec.name


def test_simulate_at_the_class_capacity_agrees_with_the_stream(pool, mixed):
    """The public one-shot ``simulate`` (chunks with an early exit) gives the streamed results."""
    caps = capacity_class(pool[0])
    idx = [i for i, s in enumerate(pool) if capacity_class(s) == caps]
    worlds = pack_worlds([pool[i] for i in idx], segment_capacity=caps[0], circle_capacity=caps[1])
    results, _ = simulate(worlds, GAINS, CFG)
    for at, i in enumerate(idx):
        one = Result(*(np.asarray(a)[at] for a in results))
        _assert_identical(one, mixed[i], f"{pool[i].name} simulate vs run_worlds")


# float32 against float64 (JAX_ENABLE_X64=1) on this pool over CFG's 8 s: the same outcomes and step
# counts, continuous results within these (docs/reliability.md has the measurement at 90 s).
X64_POSITION_TOLERANCE = 1e-3  # [m] final position and path length (measured: at most 1.4e-4)
X64_SPEED_TOLERANCE = 1e-4  # [m/s] (measured: at most 3.5e-6)


def test_float64_agrees_with_float32_to_the_documented_tolerance(pool, mixed):
    """The shipped worlds of the pool (one capacity class: one float64 compilation)."""
    shipped = [i for i, s in enumerate(pool) if capacity_class(s) == capacity_class(pool[0])]
    with jax.enable_x64(True):
        wide = _results([pool[i] for i in shipped], chunk=4)
    assert np.asarray(wide[0].path_length).dtype == np.float64
    for spec, a, b in zip([pool[i] for i in shipped], [mixed[i] for i in shipped], wide, strict=True):
        assert (bool(a.reached), bool(a.collided), int(a.steps)) == (
            bool(b.reached),
            bool(b.collided),
            int(b.steps),
        )
        assert abs(float(a.path_length) - float(b.path_length)) <= X64_POSITION_TOLERANCE, spec.name
        gap = np.hypot(*(np.asarray(a.final_pose[:2], np.float64) - np.asarray(b.final_pose[:2])))
        assert gap <= X64_POSITION_TOLERANCE, spec.name
        assert abs(float(a.mean_speed) - float(b.mean_speed)) <= X64_SPEED_TOLERANCE, spec.name
