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

from optimise.batches import place
from optimise.data import WorldSet, take
from optimise.gradient import GradientDescent
from optimise.methods import Method, RunSettings
from optimise.objective import hard_objective
from optimise.params import to_gains
from turnpoint_jax.files import atomic_write, atomic_write_text
from turnpoint_jax.gains_io import gains_to_dict, save_gains
from turnpoint_jax.turning_point import format_settings
from turnpoint_jax.types import SETTINGS, Gains, SimConfig, World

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


class Validation(NamedTuple):
    time: float  # [s]
    success: float
    collision: float


def _strong(tree):
    """Arrays as plain (strongly typed) device arrays, the form a restored checkpoint has."""
    return jax.tree.map(lambda x: jnp.asarray(np.asarray(x)), tree)


def settings_text(cfg: SimConfig) -> str | None:
    """The planner settings a run's gains file records (its ``"settings"``, as
    ``turning_point.format_settings`` writes them), None for the default settings: the gains then run
    with the settings they were tuned with."""
    values = cfg.settings()
    return None if values == SETTINGS["default"] else format_settings(values)


def make_method(settings: RunSettings) -> Method:
    if settings.method == "grad":
        return GradientDescent(settings)
    from optimise.blackbox import CMAES, RandomSearch  # evosax is imported there, when CMA-ES is asked for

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
        self._val_worlds, self._val_weight = place(val.worlds)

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
        save_gains(
            self.gains(prog.best_raw),
            self.folder / "gains.json",
            force=True,
            robot=self.s.robot,
            settings=settings_text(self.s.cfg),
        )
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
