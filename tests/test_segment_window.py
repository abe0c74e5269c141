"""The raycast's segment window (raycast.py, 'The segment window'): a world with more wall segments than
``segment_window`` is scanned against the blocks of segments near the scanner.

The expectations are independent of the window's code: the whole scan (the window as large as the world)
and a plain-numpy distance from the scanner to each segment.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from turnpoint_jax import raycast
from turnpoint_jax.gains_io import load_gains
from turnpoint_jax.movingai import grid_to_segments, spatial_order
from turnpoint_jax.rollout import simulate
from turnpoint_jax.types import SimConfig
from turnpoint_jax.world import pack_worlds, world_from_dict

CELL = 0.5  # [m]
RANGE = 2.5  # [m] a short scanner, so that a window of a few blocks holds every segment in range


def _grid(seed: int, size: int = 60, density: float = 0.12) -> np.ndarray:
    """(size, size) blocked cells: random isolated blocks, a clear 3-cell border band inside the outline."""
    rng = np.random.default_rng(seed)
    blocked = rng.random((size, size)) < density
    blocked[:3], blocked[-3:], blocked[:, :3], blocked[:, -3:] = False, False, False, False
    return blocked


def _spec(blocked: np.ndarray, name: str = "grid"):
    side = blocked.shape[0] * CELL
    walls = spatial_order(grid_to_segments(blocked, CELL, border=False))
    return world_from_dict({
        "name": name, "bounds": [0.0, 0.0, side, side], "start": [0.75, 0.75, 0.7],
        "goal": [side - 0.75, side - 0.75], "walls": walls.tolist(),
    })  # fmt: skip


def _free_poses(blocked: np.ndarray, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    free = np.argwhere(~blocked)
    cells = free[rng.choice(len(free), n, replace=False)]
    h = blocked.shape[0]
    xy = np.c_[(cells[:, 1] + 0.5) * CELL, (h - cells[:, 0] - 0.5) * CELL]
    return np.c_[xy, rng.uniform(-np.pi, np.pi, n)].astype(np.float32)


def _np_distance(pose, segments) -> np.ndarray:
    """Distance [m] from the pose's position to each segment (plain numpy, float64)."""
    p = np.asarray(pose[:2], np.float64)
    a, b = np.asarray(segments[:, 0], np.float64), np.asarray(segments[:, 1], np.float64)
    e = b - a
    u = np.clip(((p - a) * e).sum(1) / np.maximum((e * e).sum(1), 1e-300), 0.0, 1.0)
    return np.linalg.norm(p - (a + u[:, None] * e), axis=1)


@pytest.fixture(scope="module")
def scene():
    blocked = _grid(0)
    spec = _spec(blocked)
    world = jax.tree.map(lambda x: x[0], pack_worlds([spec]))
    poses = jnp.asarray(_free_poses(blocked, 48, seed=1))
    return blocked, spec, world, poses


def _scans(world, poses, window: int, max_range: float = RANGE):
    cfg = SimConfig.create(segment_window=window, max_range=max_range)
    scan = jax.vmap(lambda p: raycast.raycast(p, world, cfg).ranges)
    exact = jax.vmap(lambda p: raycast.window_exact(p, world, cfg))
    parts = jax.vmap(lambda p: raycast.window(p, world, cfg))
    return np.asarray(jax.jit(scan)(poses)), np.asarray(jax.jit(exact)(poses)), jax.jit(parts)(poses)


def test_a_world_within_the_window_is_scanned_whole(scene):
    _, _, world, poses = scene
    cfg = SimConfig.create(segment_window=world.segments.shape[0])
    segments, valid, radius = raycast.window(poses[0], world, cfg)
    assert segments is world.segments and valid is world.segment_valid and np.isinf(radius)


def test_the_window_holds_every_segment_nearer_than_its_radius_and_no_more_than_its_size(scene):
    _, spec, world, poses = scene
    n = int(world.segments.shape[0])
    for window in (128, 512):
        _, _, (segments, valid, radius) = _scans(world, poses, window)
        assert segments.shape == (len(poses), window, 2, 2)
        assert np.all(np.asarray(valid).sum(axis=1) > window - 64)  # full blocks, never an empty window
        for i, pose in enumerate(np.asarray(poses)):
            kept = np.asarray(segments[i])[np.asarray(valid[i])]
            d = _np_distance(pose, np.asarray(spec.segments()))
            must = np.asarray(spec.segments())[d < float(radius[i]) - 1e-5]
            as_rows = {tuple(np.round(s.ravel(), 5)) for s in kept}
            assert all(tuple(np.round(s.ravel(), 5)) in as_rows for s in must)
            assert len(kept) <= window < n


def test_the_scan_is_the_whole_scan_bit_for_bit_where_the_window_says_exact(scene):
    """Where every segment in range fits (a window of 512 segments, 8 blocks, against about 1000 in
    the world), every scan is exact; a window of 128 leaves some out, and still no scan it calls exact
    differs from the whole scan."""
    _, _, world, poses = scene
    whole, _, _ = _scans(world, poses, int(world.segments.shape[0]))
    wide, wide_exact, _ = _scans(world, poses, 512)
    assert wide_exact.all()
    np.testing.assert_array_equal(wide, whole)
    narrow, narrow_exact, (_, _, radius) = _scans(world, poses, 128)
    assert 0 < narrow_exact.sum() < len(poses)  # both cases occur: the check below is not vacuous
    np.testing.assert_array_equal(narrow[narrow_exact], whole[narrow_exact])
    # Any beam that returns inside the window's disc is exact, in every scan.
    inside = narrow < np.asarray(radius)[:, None]
    np.testing.assert_array_equal(narrow[inside], whole[inside])


def test_range_gradients_through_the_window_are_those_of_the_whole_scan(scene):
    _, _, world, poses = scene
    pose = poses[3]

    def total(p, window):
        cfg = SimConfig.create(segment_window=window, max_range=RANGE)
        return jnp.sum(raycast.raycast(p, world, cfg).ranges)

    whole = jax.grad(total)(pose, int(world.segments.shape[0]))
    windowed = jax.grad(total)(pose, 512)
    assert np.abs(np.asarray(whole)).max() > 0.1
    np.testing.assert_array_equal(np.asarray(windowed), np.asarray(whole))


def test_a_rollout_with_the_window_is_the_rollout_without_it():
    """A whole rollout: the window changes no step where every scan fits, so the final pose, the path, the
    clearance and every count are those of the whole scan, bit for bit."""
    worlds = pack_worlds([_spec(_grid(2), "a")])
    gains = load_gains("default")
    results = []
    for window in (int(worlds.segments.shape[1]), 512):
        cfg = SimConfig.create(segment_window=window, max_range=RANGE, max_time=15.0)
        results.append(simulate(worlds, gains, cfg)[0])
    whole, windowed = results
    assert float(whole.path_length[0]) > 3.0 and int(whole.turning_points[0]) > 0  # it drove and turned
    for a, b in zip(whole, windowed, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_spatial_order_keeps_the_segments_and_makes_blocks_compact():
    segments = grid_to_segments(_grid(4, size=64), CELL, border=False)
    ordered = spatial_order(segments)
    key = lambda s: sorted(map(tuple, s.reshape(len(s), 4).round(9)))  # noqa: E731
    assert key(ordered) == key(segments)

    def mean_block_diagonal(s, block=64):  # [m] of the bounding boxes of consecutive blocks
        s = s[: len(s) // block * block].reshape(-1, block * 2, 2)
        return float(np.mean(np.linalg.norm(s.max(1) - s.min(1), axis=1)))

    # The loader's order (rows, then columns) makes blocks that are strips across the 32 m map (29 m
    # measured); in spatial order they are about half as long (15 m).
    assert mean_block_diagonal(segments) > 25.0
    assert mean_block_diagonal(ordered) < 0.6 * mean_block_diagonal(segments)
    assert spatial_order(np.zeros((0, 2, 2))).shape == (0, 2, 2)


def test_segment_window_is_validated():
    """At least one block of 64: the window keeps whole blocks."""
    for bad in (0, 63, 100.0, True):
        with pytest.raises(ValueError, match="segment_window: expected a whole number >= 64"):
            SimConfig.create(segment_window=bad)
    assert SimConfig.create(segment_window=64).scanner.segment_window == 64
