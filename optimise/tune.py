"""The tuning loop: methods (gradient, CMA-ES, random search), validation, checkpoints, outputs.

A run optimises the raw parameter vector of ``optimise.params`` on minibatches of training worlds and
validates on a separate suite with the hard objective (mean time to goal with failures counted as the
horizon, success, collisions). Everything a step does is a function of (seed, step index, state): the
minibatch is drawn with ``fold_in(PRNGKey(seed), step)``, the method's state is saved exactly (numpy, in
an atomically replaced ``checkpoint.npz``), so a run that is killed and resumed ends bit-identical to one
that was not (wall time aside).

Outputs of method M in DIR (``DIR/M/``): ``gains.json`` (best on validation, a gains file for
``--gains``), ``history.csv``, ``run.json`` (the settings, compared on ``--resume``), ``checkpoint.npz``;
and ``DIR/learning_curve.png`` with every method found in DIR.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import sys
import time
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax
from jax.sharding import Mesh

from optimise.data import WorldSet, take
from optimise.objective import SurrogateConfig, hard_objective, surrogate_terms
from optimise.params import Space, to_gains
from turnpoint_jax.files import atomic_write, atomic_write_text
from turnpoint_jax.gains_io import gains_to_dict, save_gains
from turnpoint_jax.robots import DEFAULT_ROBOT
from turnpoint_jax.sharding import padded_size, replicate, shard_batch, world_mesh
from turnpoint_jax.types import Gains, SimConfig, World

METHODS = ("grad", "cmaes", "random")
HISTORY_COLUMNS = (
    "step",
    "rollouts",
    "train_loss",
    "val_time_s",
    "val_success",
    "val_collisions",
    "wall_time_s",
)
OUTPUT_FILES = ("gains.json", "history.csv", "run.json", "checkpoint.npz")
CURVE_FILE = "learning_curve.png"
CURVE_COLUMNS = ("rollouts", "val_time_s", "val_success", "wall_time_s")  # what the learning curve plots
_FORMAT = 1


def _place(tree: Any, mesh: Mesh | None = None) -> tuple[Any, jax.Array]:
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


@dataclasses.dataclass(frozen=True, kw_only=True)
class Hyper:
    """Method settings (saved in run.json and compared on resume)."""

    lr: float = 0.05  # [raw units] Adam peak learning rate
    warmup: int = 5  # steps of linear warm-up
    half_life: int = 100  # steps: the learning rate halves every this many steps after warm-up
    global_clip: float = 10.0  # optax clip_by_global_norm of the aggregated gradient
    world_clip: float = 3.0  # a world's gradient norm is cut to this times the minibatch median
    decay: float = 1.0  # backward pass: a step's influence on later costs fades by this factor per step
    state_clip: float = 10.0  # backward pass: cotangent of the robot's state cut to this norm per step
    smooth: float = 0.0  # [raw units] randomised smoothing: each world's gains perturbed by N(0, smooth^2)
    estimator: str = "pathwise"  # grad: pathwise, zeroth or blend (optimise.estimators)
    zo_samples: int = 4  # grad, zeroth and blend: antithetic pairs per world
    zo_sigma: float = 0.1  # [raw units] grad, zeroth and blend: the zeroth-order estimate's smoothing
    zo_shaping: str = "none"  # grad, zeroth and blend: weights of the differences (estimators.SHAPINGS)
    population: int = 8  # cmaes / random: candidates per step
    sigma: float = 0.3  # [raw units] cmaes initial step size
    random_range: float = 4.0  # random: candidates uniform in [-range, range] raw units
    val_every: int = 5  # validate every this many steps (and at step 0)
    checkpoint_every: int = 1  # checkpoint every this many steps


@dataclasses.dataclass(frozen=True, kw_only=True)
class RunSettings:
    """Everything that defines a run; two runs with equal settings compute the same steps."""

    method: str
    train: tuple[str, ...]
    val: tuple[str, ...]
    batch: int
    seed: int
    gains_name: str
    start: Gains  # start gains (the setting's Vmax)
    space: Space
    cfg: SimConfig
    scfg: SurrogateConfig
    hyper: Hyper
    robot: str = DEFAULT_ROBOT  # the robot profile tuned for (``--robot``)

    def to_json(self) -> dict[str, Any]:
        return {
            "format": _FORMAT,
            "method": self.method,
            "train": list(self.train),
            "val": list(self.val),
            "batch": self.batch,
            "seed": self.seed,
            "gains": self.gains_name,
            "start_gains": gains_to_dict(self.start),
            "tuned": {
                f: [lo, hi] for f, lo, hi in zip(self.space.fields, self.space.lo, self.space.hi, strict=True)
            },
            "robot": {
                "name": self.robot,
                "radius_m": self.cfg.robot.radius,
                "vmax_mps": float(self.start.Vmax),
            },
            "planner_settings": self.cfg.settings() if hasattr(self.cfg, "settings") else None,
            "max_time_s": self.cfg.rollout.max_time,
            "surrogate": dataclasses.asdict(self.scfg),
            "hyper": dataclasses.asdict(self.hyper),
        }


class Validation(NamedTuple):
    time: float  # [s]
    success: float
    collision: float


# ---------------------------------------------------------------------------------------------
# Jitted pieces. ``space``, ``cfg`` and ``scfg`` are static; gains, worlds and raw parameters traced.
# The public functions place their batch over the devices (``_place``) and call the jitted ones.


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
    (raw_p, worlds_p), weight = _place((raw_b, worlds), mesh)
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


def population_losses(raw_p, worlds: World, base: Gains, *, space, cfg, scfg, mesh=None):
    """(P,) mean surrogate over the worlds of each of P candidates (one batch of P x B rollouts).

    The P x B rollouts (candidate-major: row c * B + i is candidate c on world i) are split over the
    devices (``_place``); the padding rows are dropped before the means.
    """
    mesh = world_mesh() if mesh is None else mesh
    p, b = int(raw_p.shape[0]), int(worlds.start.shape[0])
    rows = np.repeat(np.asarray(raw_p), b, axis=0)
    tiled = jax.tree.map(lambda x: np.tile(np.asarray(x), (p,) + (1,) * (np.ndim(x) - 1)), worlds)
    (rows, tiled), _ = _place((rows, tiled), mesh)
    return _population_means(rows, tiled, replicate(base, mesh), p=p, b=b, space=space, cfg=cfg, scfg=scfg)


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
    (rows, tiled), _ = _place((np.asarray(raw_rows, np.float32), worlds), mesh)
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


def _strong(tree):
    """Arrays as plain (strongly typed) device arrays, the form a restored checkpoint has."""
    return jax.tree.map(lambda x: jnp.asarray(np.asarray(x)), tree)


# ---------------------------------------------------------------------------------------------
# Methods. Each keeps its whole state in a pytree of arrays (saved in the checkpoint).


class StepInfo(NamedTuple):
    loss: float  # [s] training loss of the step (see README: what each method reports)
    rollouts: int  # training rollouts the step spent


class Method:
    """Interface: ``init(raw0) -> state``, ``step(state, i, key, worlds) -> (state, info)``, ``params``."""

    def __init__(self, settings: RunSettings):
        self.s = settings
        self.static = {"space": settings.space, "cfg": settings.cfg, "scfg": settings.scfg}

    def init(self, raw0: np.ndarray) -> Any:
        raise NotImplementedError

    def step(self, state: Any, index: int, key: jax.Array, worlds: World) -> tuple[Any, StepInfo]:
        raise NotImplementedError

    def params(self, state: Any) -> np.ndarray:
        raise NotImplementedError


class GradientDescent(Method):
    """Adam (optax) on the pathwise gradient of the surrogate, per-world clipping, optional smoothing."""

    def __init__(self, settings: RunSettings):
        super().__init__(settings)
        h = settings.hyper
        schedule = optax.warmup_exponential_decay_schedule(
            init_value=0.0,
            peak_value=h.lr,
            warmup_steps=h.warmup,
            transition_steps=h.half_life,
            decay_rate=0.5,
        )
        self.opt = optax.chain(optax.clip_by_global_norm(h.global_clip), optax.adam(schedule))
        self._update = jax.jit(self._apply)

    def _apply(self, raw, opt_state, grad):
        updates, opt_state = self.opt.update(grad, opt_state, raw)
        return optax.apply_updates(raw, updates), opt_state

    def init(self, raw0):
        raw = jnp.asarray(raw0, jnp.float32)
        return {"raw": raw, "opt": self.opt.init(raw)}

    def step(self, state, index, key, worlds):
        if self.s.hyper.estimator != "pathwise":
            return self._estimated_step(state, key, worlds)
        b = worlds.start.shape[0]
        raw_b = jnp.broadcast_to(state["raw"], (b, state["raw"].shape[0]))
        if self.s.hyper.smooth > 0.0:
            noise = jax.random.normal(jax.random.fold_in(key, 1), raw_b.shape, raw_b.dtype)
            raw_b = raw_b + self.s.hyper.smooth * noise
        damping = jnp.asarray([self.s.hyper.decay, self.s.hyper.state_clip], jnp.float32)
        losses, grads = world_gradients(raw_b, worlds, self.s.start, damping, **self.static)
        grad, _ = aggregate(grads, self.s.hyper.world_clip)
        raw, opt = self._update(state["raw"], state["opt"], jnp.asarray(grad, jnp.float32))
        return {"raw": raw, "opt": opt}, StepInfo(float(np.mean(np.asarray(losses))), b)

    def _estimated_step(self, state, key, worlds):
        """A step on the zeroth-order or blended estimate (``optimise.estimators``)."""
        from optimise.estimators import estimate

        h = self.s.hyper
        est = estimate(
            h.estimator,
            np.asarray(state["raw"]),
            worlds,
            self.s.start,
            key=jax.random.fold_in(key, 4),
            damping=np.asarray([h.decay, h.state_clip], np.float32),
            world_clip=h.world_clip,
            samples=h.zo_samples,
            sigma=h.zo_sigma,
            shaping=h.zo_shaping,
            **self.static,
        )
        raw, opt = self._update(state["raw"], state["opt"], jnp.asarray(est.grad, jnp.float32))
        return {"raw": raw, "opt": opt}, StepInfo(float(np.mean(est.losses)), est.rollouts)

    def params(self, state):
        return np.asarray(state["raw"])


def make_method(settings: RunSettings) -> Method:
    if settings.method == "grad":
        return GradientDescent(settings)
    from optimise.blackbox import CMAES, RandomSearch

    return {"cmaes": CMAES, "random": RandomSearch}[settings.method](settings)


# ---------------------------------------------------------------------------------------------
# Checkpoints, history and outputs.


class RunError(ValueError):
    """A problem with a run's folder or its checkpoint; one line."""


class Progress(NamedTuple):
    """The host side of a run's state (besides the method's pytree)."""

    step: int  # steps done
    rollouts: int  # training rollouts spent
    wall: float  # [s] wall time spent (not part of the bit-identical state)
    history: list  # rows of HISTORY_COLUMNS
    best_raw: np.ndarray | None  # raw parameters of the best validation so far
    best: tuple | None  # (val time, success, collisions, step)


def _save_checkpoint(path: Path, method_state: Any, progress: Progress) -> None:
    leaves = [np.asarray(x) for x in jax.tree.leaves(method_state)]
    arrays = {f"state_{i}": a for i, a in enumerate(leaves)}
    arrays["history"] = np.asarray(progress.history, np.float64).reshape(-1, len(HISTORY_COLUMNS))
    arrays["counters"] = np.asarray([progress.step, progress.rollouts], np.int64)
    arrays["wall"] = np.asarray(progress.wall, np.float64)
    if progress.best_raw is not None:
        arrays["best_raw"] = np.asarray(progress.best_raw)
        arrays["best"] = np.asarray(progress.best, np.float64)

    def write(f):
        np.savez(f, **arrays)

    atomic_write(path, write, binary=True, force=True)


def _load_checkpoint(path: Path, template: Any) -> tuple[Any, Progress]:
    try:
        with open(path, "rb") as f, np.load(f, allow_pickle=False) as z:  # the file closes on any failure
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as e:  # a cut or damaged file
        raise RunError(f"{path}: cannot read the checkpoint ({e.__class__.__name__}: {e})") from None
    leaves, treedef = jax.tree.flatten(template)
    try:
        restored = [data[f"state_{i}"] for i in range(len(leaves))]
    except KeyError:
        raise RunError(f"{path}: the checkpoint does not match this method's state") from None
    for i, (a, t) in enumerate(zip(restored, leaves, strict=True)):
        if np.shape(a) != np.shape(t):
            raise RunError(f"{path}: state_{i}: shape {np.shape(a)} does not match {np.shape(t)}")
    state = jax.tree.unflatten(treedef, [jnp.asarray(a) for a in restored])
    # What _save_checkpoint writes besides the state: name -> (shape, None for any length).
    shapes = {"counters": (2,), "wall": (), "history": (None, len(HISTORY_COLUMNS))}
    if "best_raw" in data or "best" in data:
        shapes |= {"best_raw": (None,), "best": (4,)}
    for name, shape in shapes.items():
        a = data.get(name)
        ok = a is not None and a.ndim == len(shape) and np.issubdtype(a.dtype, np.number)
        if not ok or any(n is not None and n != m for n, m in zip(shape, a.shape, strict=True)):
            problem = "missing or malformed in the checkpoint (start again with --force)"
            raise RunError(f"{path}: {name}: {problem}")
    step, rollouts = (int(v) for v in data["counters"])
    best = tuple(float(v) for v in data["best"]) if "best" in data else None
    progress = Progress(
        step,
        rollouts,
        float(data["wall"]),
        [list(map(float, row)) for row in data["history"]],
        data.get("best_raw"),
        best,
    )
    return state, progress


def _cell(value: float, column: str) -> str:
    if not math.isfinite(value):
        return ""
    if column in ("step", "rollouts"):
        return str(int(value))
    return f"{value:.6g}" if column != "wall_time_s" else f"{value:.1f}"


def history_csv(rows: list) -> str:
    """The history as CSV text, one row per step; empty cells where a step was not validated."""
    lines = [",".join(HISTORY_COLUMNS)]
    for row in rows:
        lines.append(",".join(_cell(v, c) for v, c in zip(row, HISTORY_COLUMNS, strict=True)))
    return "\n".join(lines) + "\n"


def read_history(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """A history CSV as columns (NaN for empty cells).

    Raises:
        RunError: an unreadable file, a header without the columns the learning curve plots, or a row
            whose cells are not as many as the header's or not numbers.
    """
    try:
        lines = Path(path).read_text(encoding="utf-8").strip().splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise RunError(f"{path}: cannot read: {e}") from None
    header = lines[0].split(",") if lines else []
    missing = [c for c in CURVE_COLUMNS if c not in header]
    if missing:
        raise RunError(f"{path}: line 1: the header lacks the column {missing[0]!r}")
    cols: dict[str, list[float]] = {h: [] for h in header}
    for number, line in enumerate(lines[1:], start=2):
        cells = line.split(",")
        if len(cells) != len(header):
            raise RunError(f"{path}: line {number}: {len(cells)} cells, the header has {len(header)}")
        for h, v in zip(header, cells, strict=True):
            try:
                cols[h].append(float(v) if v else math.nan)
            except ValueError:
                raise RunError(f"{path}: line {number}: {h}: not a number: {v[:40]!r}") from None
    return {h: np.asarray(v, np.float64) for h, v in cols.items()}


def existing_outputs(folder: Path) -> list[Path]:
    return [folder / f for f in OUTPUT_FILES if (folder / f).exists()]


def _compare_settings(path: Path, saved: dict, current: dict) -> None:
    for key in current:
        if saved.get(key) != current[key]:
            raise RunError(
                f"{path}: {key}: the checkpointed run has {json.dumps(saved.get(key))}, this command "
                f"{json.dumps(current[key])} (resume with the same settings, or start again with --force)"
            )


# ---------------------------------------------------------------------------------------------
# The driver.


class Tuner:
    """One run of one method: ``run(steps)`` steps from the start or from the folder's checkpoint."""

    def __init__(self, settings: RunSettings, train: WorldSet, val: WorldSet, folder: Path):
        self.s = settings
        self.train = train
        self.val = val
        self.folder = folder
        self.method = make_method(settings)
        self.key = jax.random.PRNGKey(settings.seed)
        self._val_worlds, self._val_weight = _place(val.worlds)

    def gains(self, raw: np.ndarray) -> Gains:
        return to_gains(jnp.asarray(raw, jnp.float32), self.s.start, self.s.space)

    def validate(self, raw: np.ndarray) -> Validation:
        hard = hard_objective(self._val_worlds, self.gains(raw), self.s.cfg, weight=self._val_weight)
        return Validation(hard.time, hard.success, hard.collision)

    def minibatch(self, index: int) -> tuple[jax.Array, World]:
        key = jax.random.fold_in(self.key, index)
        n, b = self.train.size, self.s.batch
        if b >= n:
            rows = np.arange(n)
        else:
            rows = np.asarray(jax.random.choice(jax.random.fold_in(key, 0), n, (b,), replace=False))
        return key, take(self.train.worlds, rows)  # placed over the devices by the jitted pieces

    def start(self, raw0: np.ndarray, *, resume: bool) -> tuple[Any, Progress]:
        ckpt = self.folder / "checkpoint.npz"
        fresh = _strong(self.method.init(raw0))
        if resume and ckpt.exists():
            saved_path = self.folder / "run.json"
            try:
                saved = json.loads(saved_path.read_text(encoding="utf-8"))
            except (OSError, ValueError) as e:
                raise RunError(f"{saved_path}: cannot read the run's settings ({e})") from None
            if not isinstance(saved, dict):
                raise RunError(f"{saved_path}: (top level): expected an object of the run's settings")
            _compare_settings(saved_path, saved, self.s.to_json())
            return _load_checkpoint(ckpt, fresh)
        return fresh, Progress(0, 0, 0.0, [], None, None)

    def _record(self, progress: Progress, raw: np.ndarray, val: Validation) -> Progress:
        best, best_raw = progress.best, progress.best_raw
        if best is None or val.time < best[0]:
            best, best_raw = (val.time, val.success, val.collision, progress.step), np.array(raw)
        return progress._replace(best=best, best_raw=best_raw)

    def run(
        self,
        raw0: np.ndarray,
        steps: int,
        *,
        resume: bool = False,
        progress_bar: bool = False,
        on_step: Callable[[int], None] | None = None,
        time_budget: float | None = None,
    ) -> dict[str, Any]:
        """Run up to ``steps`` steps, checkpointing as it goes; write the outputs; return a summary.

        With ``time_budget`` [s], no step starts once the run's wall time (training and validation, over
        every resume) has reached it; the run then finishes as after its last step.
        """
        state, prog = self.start(raw0, resume=resume)
        if prog.step > steps:
            raise RunError(f"{self.folder}: the checkpoint is at step {prog.step}, past --steps {steps}")
        atomic_write_text(self.folder / "run.json", json.dumps(self.s.to_json(), indent=2) + "\n", force=True)
        h = self.s.hyper
        bar = None
        if progress_bar:
            from tqdm import tqdm

            total = steps if time_budget is None else None
            bar = tqdm(total=total, initial=prog.step, unit="step", dynamic_ncols=True, desc=self.s.method)
        last = None
        try:
            if prog.step == 0 and not prog.history:  # the start gains, before any step
                t0 = time.perf_counter()
                val = self.validate(self.method.params(state))
                prog = prog._replace(wall=prog.wall + time.perf_counter() - t0)
                prog = self._record(prog, self.method.params(state), val)
                prog.history.append([0, 0, math.nan, *val, prog.wall])
                _save_checkpoint(self.folder / "checkpoint.npz", state, prog)
            while prog.step < steps and (time_budget is None or prog.wall < time_budget):
                t0 = time.perf_counter()
                index = prog.step  # the step's randomness depends on its index alone
                key, worlds = self.minibatch(index)
                state, info = self.method.step(state, index, key, worlds)
                state = _strong(state)
                prog = prog._replace(step=prog.step + 1, rollouts=prog.rollouts + info.rollouts)
                val = None
                if prog.step % h.val_every == 0:
                    val = self.validate(self.method.params(state))
                    prog = self._record(prog, self.method.params(state), val)
                prog = prog._replace(wall=prog.wall + time.perf_counter() - t0)
                row = [prog.step, prog.rollouts, info.loss, *(val or (math.nan,) * 3), prog.wall]
                prog.history.append(row)
                spent = time_budget is not None and prog.wall >= time_budget
                if prog.step % h.checkpoint_every == 0 or prog.step == steps or spent:
                    _save_checkpoint(self.folder / "checkpoint.npz", state, prog)
                if bar is not None:
                    last = val or last
                    post = f"loss {info.loss:.2f} s"
                    if last is not None:
                        post += f", val {last.time:.2f} s, success {last.success:.2f}"
                    bar.set_postfix_str(post)
                    bar.update(1)
                if on_step is not None:
                    on_step(prog.step)
        finally:
            if bar is not None:
                bar.close()
        return self.finish(state, prog)

    def finish(self, state: Any, prog: Progress) -> dict[str, Any]:
        """Validate the final parameters if the schedule did not, write gains, history and the curve.

        The off-schedule validation is not put in the checkpoint, so a later --resume to more steps
        computes exactly what an uninterrupted run would.
        """
        history = [list(r) for r in prog.history]
        raw = self.method.params(state)
        if history and not math.isfinite(history[-1][3]):
            val = self.validate(raw)
            prog = self._record(prog, raw, val)
            history[-1][3:6] = list(val)
        save_gains(self.gains(prog.best_raw), self.folder / "gains.json", force=True, robot=self.s.robot)
        atomic_write_text(self.folder / "history.csv", history_csv(history), force=True)
        plot_curves(self.folder.parent)
        time_, success, collision, step = prog.best
        start = history[0]
        return {
            "folder": str(self.folder),
            "steps": prog.step,
            "rollouts": prog.rollouts,
            "wall_s": prog.wall,
            "start": {"time_s": start[3], "success": start[4], "collisions": start[5]},
            "best": {"time_s": time_, "success": success, "collisions": collision, "step": int(step)},
            "gains": gains_to_dict(self.gains(prog.best_raw)),
        }


def plot_curves(folder: Path) -> Path | None:
    """``folder/learning_curve.png``: validation time to goal and success against training rollouts, and
    validation time against wall time (the cost ``--time-budget`` bounds).

    One line per subfolder of ``folder`` that holds a ``history.csv`` (each method's DIR/METHOD/, and
    any other run copied beside them), labelled with the subfolder's name.
    """
    runs = []
    for path in sorted(folder.glob("*/history.csv")):
        try:
            runs.append((path.parent.name, read_history(path)))
        except RunError as e:  # another run's file: the curve leaves it out, this run's outputs stand
            print(f"warning: the learning curve leaves out {e}", file=sys.stderr)
    if not runs:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(16, 4))
    for name, h in runs:
        ok = np.isfinite(h["val_time_s"])
        ax1.plot(h["rollouts"][ok], h["val_time_s"][ok], marker="o", ms=3, label=name)
        ax2.plot(h["rollouts"][ok], h["val_success"][ok], marker="o", ms=3, label=name)
        ax3.plot(h["wall_time_s"][ok], h["val_time_s"][ok], marker="o", ms=3, label=name)
    ax1.set_xlabel("training rollouts spent")
    ax1.set_ylabel("validation time to goal [s] (failures = horizon)")
    ax2.set_xlabel("training rollouts spent")
    ax2.set_ylabel("validation success rate")
    ax3.set_xlabel("wall time [s] (training and validation)")
    ax3.set_ylabel("validation time to goal [s] (failures = horizon)")
    for ax in (ax1, ax2, ax3):
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    out = folder / CURVE_FILE

    def write(f):
        fig.savefig(f, format="png", dpi=110)

    atomic_write(out, write, binary=True, force=True)
    plt.close(fig)
    return out
