"""The tuners' batched rollouts: each world's surrogate and its gradient at a batch of parameter rows,
a population's mean losses, and the per-world cut of gradients; every batch placed over the devices.

``space``, ``cfg`` and ``scfg`` are static; gains, worlds and raw parameters traced. The public functions
place their batch over the devices (``place``) and call the jitted ones.
"""

from __future__ import annotations

import functools
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh

from optimise.objective import surrogate_terms
from optimise.params import Space, to_gains
from turnpoint_jax.sharding import padded_size, replicate, shard_batch, world_mesh
from turnpoint_jax.types import Gains, World


def place(tree: Any, mesh: Mesh | None = None) -> tuple[Any, jax.Array]:
    """A batch split over the devices for data-parallel work, padded to a multiple of their count.

    Every batch the tuner runs (the rows of a gradient step, the candidates x worlds of a population,
    the validation worlds) goes through here. Padding rows are copies of the last row, so they run like
    any other; ``weight`` keeps them out of every mean.

    Args:
      tree: pytree of arrays with a common leading axis B.
      mesh: the devices (default: ``sharding.world_mesh()``, this process's devices).

    Returns:
      (tree of leading size B' = ``padded_size(B)`` split over the mesh's world axis, weight (B',)
      float32: 1 for the B real rows, 0 for the padding), both placed alike. On one device B' = B.
    """
    mesh = world_mesh() if mesh is None else mesh
    b = int(np.shape(jax.tree.leaves(tree)[0])[0])
    weight = np.zeros(padded_size(b, mesh), np.float32)
    weight[:b] = 1.0
    return shard_batch(tree, mesh), shard_batch(weight, mesh)


def _batched_gains(raw_b: jax.Array, base: Gains, space: Space) -> Gains:
    return jax.vmap(lambda r: to_gains(r, base, space))(raw_b)


@functools.partial(jax.jit, static_argnames=("space", "cfg", "scfg"))
def placed_world_gradients(raw_b, worlds: World, weight, base: Gains, damping, *, space, cfg, scfg):
    """``world_gradients`` on a placed batch: the loss summed with ``weight`` (B,), so a padding row
    (weight 0) gets a zero gradient; the sum over the devices' shares is the one all-reduce."""

    def total(r):
        gains = _batched_gains(r, base, space)
        terms = surrogate_terms(worlds, gains, cfg, scfg, gains_batched=True, damping=damping)
        return jnp.sum(weight * terms.total), terms.total

    (_, losses), grads = jax.value_and_grad(total, has_aux=True)(raw_b)
    return losses, grads


def world_gradients(raw_b, worlds: World, base: Gains, damping, *, space, cfg, scfg, mesh=None):
    """Surrogate of each world and its gradient in that world's own raw parameters, data-parallel.

    The rows are split over the devices (``_place``; padded to a multiple of their count), each device
    differentiates its share, and the padding rows are dropped again.

    Args:
      raw_b: (B, D) raw parameters, one row per world (the same row repeated, or perturbed rows).
      worlds: (B, ...) worlds.
      base: gains of the untuned fields.
      damping: (2,) (decay per step, clip) of the backward pass through the state; (1, inf) is exact.
      mesh: the devices to split over (default: this process's devices).

    Returns:
      (losses (B,) [s], gradients (B, D) [s per raw unit]).
    """
    mesh = world_mesh() if mesh is None else mesh
    b = int(raw_b.shape[0])
    (raw_p, worlds_p), weight = place((raw_b, worlds), mesh)
    base, damping = replicate((base, jnp.asarray(damping)), mesh)
    losses, grads = placed_world_gradients(
        raw_p, worlds_p, weight, base, damping, space=space, cfg=cfg, scfg=scfg
    )
    if losses.shape[0] != b:
        losses, grads = losses[:b], grads[:b]
    return losses, grads


@functools.partial(jax.jit, static_argnames=("p", "b", "space", "cfg", "scfg"))
def _population_means(raw_rows, worlds: World, base: Gains, *, p, b, space, cfg, scfg):
    """(P,) per-candidate means over a placed batch of P x B rollouts; the padding rows after the first
    P x B are left out."""
    terms = surrogate_terms(worlds, _batched_gains(raw_rows, base, space), cfg, scfg, gains_batched=True)
    return terms.total[: p * b].reshape(p, b).mean(axis=1)


def _candidate_rows(raw_p, worlds: World) -> tuple[np.ndarray, World]:
    """Every one of P candidates on every one of B worlds, candidate-major: row c * B + i is candidate c
    on world i (host numpy)."""
    p, b = int(np.shape(raw_p)[0]), int(worlds.start.shape[0])
    rows = np.repeat(np.asarray(raw_p), b, axis=0)
    tiled = jax.tree.map(lambda x: np.tile(np.asarray(x), (p,) + (1,) * (np.ndim(x) - 1)), worlds)
    return rows, tiled


def population_losses(raw_p, worlds: World, base: Gains, *, space, cfg, scfg, mesh=None):
    """(P,) mean surrogate over the worlds of each of P candidates (one batch of P x B rollouts).

    The P x B rollouts (candidate-major: row c * B + i is candidate c on world i) are split over the
    devices (``place``); the padding rows are dropped before the means.
    """
    mesh = world_mesh() if mesh is None else mesh
    p, b = int(raw_p.shape[0]), int(worlds.start.shape[0])
    (rows, tiled), _ = place(_candidate_rows(raw_p, worlds), mesh)
    return _population_means(rows, tiled, replicate(base, mesh), p=p, b=b, space=space, cfg=cfg, scfg=scfg)


def candidate_losses(raw_p, worlds: World, base: Gains, *, space, cfg, scfg, mesh=None) -> np.ndarray:
    """(P, B) surrogate of each of P candidates on each of the B worlds (one batch of P x B rollouts,
    data-parallel): ``population_losses`` before its mean over the worlds."""
    p, b = int(np.shape(raw_p)[0]), int(worlds.start.shape[0])
    rows, tiled = _candidate_rows(raw_p, worlds)
    return row_losses(rows, tiled, base, space=space, cfg=cfg, scfg=scfg, mesh=mesh).reshape(p, b)


@functools.partial(jax.jit, static_argnames=("space", "cfg", "scfg"))
def _row_losses(raw_rows, worlds: World, base: Gains, *, space, cfg, scfg):
    return surrogate_terms(worlds, _batched_gains(raw_rows, base, space), cfg, scfg, gains_batched=True).total


def row_losses(raw_rows, worlds: World, base: Gains, *, space, cfg, scfg, mesh=None) -> np.ndarray:
    """(R,) surrogate of row r's raw parameters on row r's world (forward rollouts only), data-parallel.

    Args:
      raw_rows: (R, D) raw parameters, one row per rollout.
      worlds: (R, ...) the world of each row.
    """
    mesh = world_mesh() if mesh is None else mesh
    r = int(raw_rows.shape[0])
    (rows, tiled), _ = place((np.asarray(raw_rows, np.float32), worlds), mesh)
    losses = _row_losses(rows, tiled, replicate(base, mesh), space=space, cfg=cfg, scfg=scfg)
    return np.asarray(losses)[:r]


def aggregate(grads: np.ndarray, world_clip: float) -> tuple[np.ndarray, int]:
    """Mean of per-world gradients, each cut to ``world_clip`` times the median norm; non-finite dropped.

    Returns:
      (mean gradient (D,), number of worlds dropped for a non-finite gradient).
    """
    g, finite = clip_worlds(grads, world_clip)
    return g.sum(axis=0) / max(int(finite.sum()), 1), int((~finite).sum())


def clip_worlds(grads: np.ndarray, world_clip: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-world gradients (B, D), each cut to ``world_clip`` times the median norm of the finite ones.

    Returns:
      (the cut gradients, zero rows for the non-finite ones; (B,) bool, the finite rows).
    """
    grads = np.asarray(grads, np.float64)
    finite = np.all(np.isfinite(grads), axis=1)
    g = np.where(finite[:, None], grads, 0.0)
    norms = np.linalg.norm(g, axis=1)
    if finite.any():
        cap = world_clip * np.median(norms[finite])
        scale = np.where(norms > cap, cap / np.maximum(norms, 1e-30), 1.0)
        g = g * scale[:, None]
    return g, finite
