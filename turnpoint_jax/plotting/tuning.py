"""Tuning curves: columns of tuning histories against the rollouts spent, with their running best."""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from turnpoint_jax.plotting.common import METRIC_LABELS, PALETTE, styled


def _read_history(history, source: str) -> dict[str, np.ndarray]:
    """Columns of a history: a CSV file, a list of row dicts or a dict of columns (numbers, NaN if blank)."""
    if isinstance(history, str | os.PathLike):
        source = str(history)
        with open(history, newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
        if not rows:
            raise ValueError(f"{source}: no rows")
        history = rows
    if isinstance(history, Mapping):
        columns = {k: list(v) for k, v in history.items()}
    else:
        rows = list(history)
        keys = list(dict.fromkeys(k for r in rows for k in r))
        columns = {k: [r.get(k) for r in rows] for k in keys}

    def number(x) -> float:
        if x is None or (isinstance(x, str) and x.strip() == ""):
            return math.nan
        try:
            return float(x)
        except (TypeError, ValueError):
            return math.nan

    return {k: np.array([number(x) for x in v], float) for k, v in columns.items()}


#: History columns tried, in order, for the validation time to goal when ``y`` is not given.
VALIDATION_TIME_COLUMNS = ("val_time_to_goal", "val_time_s")


def _history_runs(history) -> list[tuple[str | None, str, dict[str, np.ndarray]]]:
    """``(label, source, columns)`` per run: one history, or ``{label: history}`` for several runs."""
    if (
        isinstance(history, Mapping)
        and history
        and all(isinstance(v, str | os.PathLike | Mapping) for v in history.values())
    ):
        runs = []
        for label, h in history.items():
            source = str(h) if isinstance(h, str | os.PathLike) else f"<history {label}>"
            runs.append((str(label), source, _read_history(h, source)))
        return runs
    source = str(history) if isinstance(history, str | os.PathLike) else "<history>"
    return [(None, source, _read_history(history, source))]


@styled
def learning_curve_figure(
    history,
    *,
    x: str = "rollouts",
    y: str | Sequence[str] | None = None,
    best: str = "min",
) -> Figure:
    """Tuning curves: columns of tuning histories against the rollouts spent, with their running best.

    Each curve is drawn with markers, and its running best (the best value so far, ``best`` = ``"min"``
    or ``"max"``) as a dashed step line; steps where a column is blank are skipped.

    Args:
        history: one history (a CSV file with a header row, a list of row dicts, or a dict of columns),
            or ``{label: history}`` for several runs on one axes (say, one per tuning method), each a
            CSV file or a dict of columns.
        x: the column on the horizontal axis.
        y: the column (or columns) on the vertical axis (default: the validation time to goal, the first
            of ``VALIDATION_TIME_COLUMNS`` that the first history has).
        best: which way is better, for the running best.

    Raises:
        ValueError: a column is missing (naming the file and its columns), or ``best`` is neither "min"
            nor "max".
    """
    if best not in ("min", "max"):
        raise ValueError(f"best must be 'min' or 'max', got {best!r}")
    runs = _history_runs(history)
    if y is None:
        first = runs[0][2]
        y = next((c for c in VALIDATION_TIME_COLUMNS if c in first), VALIDATION_TIME_COLUMNS[0])
    names = [y] if isinstance(y, str) else list(y)
    for _, source, cols in runs:
        for name in [x, *names]:
            if name not in cols:
                raise ValueError(f"{source}: no column {name!r} (columns: {', '.join(cols)})")
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    accumulate = np.fmin.accumulate if best == "min" else np.fmax.accumulate
    curves = [(run, name) for run in runs for name in names]
    for i, ((label, _, cols), name) in enumerate(curves):
        xs, ys = cols[x], cols[name]
        ok = np.isfinite(xs) & np.isfinite(ys)
        xs, ys = xs[ok], ys[ok]
        order = np.argsort(xs, kind="stable")
        xs, ys = xs[order], ys[order]
        colour = PALETTE[i % len(PALETTE)]
        text = name if label is None else (label if len(names) == 1 else f"{label}: {name}")
        ax.plot(xs, ys, "o-", color=colour, markersize=3.5, linewidth=1.0, alpha=0.8, label=text)
        if len(ys):
            ax.step(
                xs,
                accumulate(ys),
                where="post",
                color=colour,
                linewidth=1.8,
                linestyle="--",
                label=f"best so far ({text})",
            )
    ax.set_xlabel(METRIC_LABELS.get(x, x))
    ax.set_ylabel(METRIC_LABELS.get(names[0], names[0]) if len(names) == 1 else "value")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7.5)
    ax.set_title("tuning: " + ", ".join(names) + f" against {x}")
    return fig
