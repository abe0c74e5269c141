"""What every figure shares: the colours and the style, the world drawing and the image files.

Figures are built as ``matplotlib.figure.Figure`` objects with an Agg canvas, never through pyplot, so
nothing is registered in pyplot's global figure list and no GUI backend is touched. Colours are the
Okabe-Ito palette (safe for colour-blind readers); the speed colour map is viridis.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from cycler import cycler
from matplotlib import rc_context
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon, Rectangle

from turnpoint_jax.files import atomic_write
from turnpoint_jax.world import WorldSpec, batch_capacities, to_world

# Okabe-Ito palette.
BLACK = "#000000"
ORANGE = "#E69F00"
SKY_BLUE = "#56B4E9"
GREEN = "#009E73"
YELLOW = "#F0E442"
BLUE = "#0072B2"
VERMILLION = "#D55E00"
PURPLE = "#CC79A7"
OBSTACLE_GREY = "#9a9a9a"
SPEED_CMAP = "viridis"
#: Okabe-Ito colours in the order that series (planners, curves) take them.
PALETTE = (BLUE, ORANGE, GREEN, VERMILLION, PURPLE, SKY_BLUE, BLACK, YELLOW)  # yellow last: faint on white
#: The one style of every figure of the package: matplotlib rcParams applied while a figure is built.
STYLE = {
    "axes.prop_cycle": cycler(color=PALETTE),
    "image.cmap": SPEED_CMAP,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "legend.fontsize": 7.5,
    "savefig.dpi": 130,
}


def styled(build):
    """Decorator: build a figure under ``STYLE`` (and leave matplotlib's global style alone)."""

    @functools.wraps(build)
    def wrapper(*args, **kwargs):
        with rc_context(STYLE):
            return build(*args, **kwargs)

    return wrapper


def supported_formats() -> set[str]:
    """File suffixes (without the dot) that ``plot_rollout`` can write.

    PGF is left out where its LaTeX engine (matplotlib's ``pgf.texsystem``, xelatex by default) is not on
    the PATH: matplotlib would fail only once the figure is drawn, after the work.
    """
    import shutil

    import matplotlib

    formats = set(FigureCanvasAgg(Figure()).get_supported_filetypes())
    if shutil.which(matplotlib.rcParams["pgf.texsystem"]) is None:
        formats.discard("pgf")
    return formats


def check_plot_path(path: str | os.PathLike) -> str:
    """The image format of ``path`` from its suffix.

    Raises:
        ValueError: no suffix, or one matplotlib cannot write.
    """
    suffix = Path(path).suffix.lower().lstrip(".")
    formats = supported_formats()
    if suffix not in formats:
        shown = suffix or "(none)"
        raise ValueError(
            f"{path}: unsupported image type {shown!r} (use one of {', '.join(sorted(formats))})"
        )
    return suffix


def save_figure(fig: Figure, path: str | os.PathLike, *, dpi: int = 130) -> None:
    """Save ``fig`` atomically: a temp file with the same suffix in the same folder, then a rename."""
    fmt = check_plot_path(path)
    atomic_write(path, lambda f: fig.savefig(f, format=fmt, dpi=dpi), binary=True, force=True)


def plot_world(spec: WorldSpec, ax: Axes, *, start_goal: bool = True) -> None:
    """Draw a world on ``ax``: bounds, filled polygons, walls, discs, and the start and goal markers."""
    x0, y0, x1, y1 = spec.bounds
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, edgecolor=BLACK, linewidth=1.5, zorder=2))
    for poly in spec.obstacles:
        ax.add_patch(
            Polygon(
                np.asarray(poly),
                closed=True,
                facecolor=OBSTACLE_GREY,
                edgecolor="#555555",
                linewidth=0.8,
                zorder=2,
            )
        )
    for cx, cy, r in np.asarray(spec.circles).reshape(-1, 3):
        ax.add_patch(
            Circle((cx, cy), r, facecolor=OBSTACLE_GREY, edgecolor="#555555", linewidth=0.8, zorder=2)
        )
    walls = np.asarray(spec.walls).reshape(-1, 2, 2)
    if len(walls):
        ax.add_collection(LineCollection(walls, colors="#555555", linewidths=2.5, capstyle="butt", zorder=2))
    if start_goal:
        sx, sy, sth = spec.start
        gx, gy = spec.goal
        ax.plot([sx], [sy], marker="o", markersize=8, color=BLUE, linestyle="none", zorder=6, label="start")
        ax.annotate(
            "",
            xy=(sx + 0.45 * np.cos(sth), sy + 0.45 * np.sin(sth)),
            xytext=(sx, sy),
            arrowprops={"arrowstyle": "->", "color": BLUE, "linewidth": 1.5},
            zorder=6,
        )
        ax.add_patch(
            Circle((gx, gy), spec.goal_radius, fill=False, edgecolor=VERMILLION, linewidth=1.0, zorder=6)
        )
        ax.plot(
            [gx], [gy], marker="*", markersize=13, color=VERMILLION, linestyle="none", zorder=6, label="goal"
        )
    pad = 0.02 * max(x1 - x0, y1 - y0)
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def draw_robot(ax: Axes, pose, radius: float, *, linewidth: float, zorder: int) -> None:
    """The robot's disc of ``radius`` [m] at ``pose`` (3,) [m, m, rad], with a line along its heading."""
    x, y, th = pose
    ax.add_patch(Circle((x, y), radius, fill=False, edgecolor=BLACK, linewidth=linewidth, zorder=zorder))
    ax.plot(
        [x, x + radius * np.cos(th)],
        [y, y + radius * np.sin(th)],
        color=BLACK,
        linewidth=linewidth,
        zorder=zorder,
    )


def padded_world(spec: WorldSpec):
    """``to_world(spec)`` at ``world.batch_capacities([spec])``: worlds of similar size then share the
    compiled scans of the figures (padding is masked out, so nothing else changes)."""
    seg, circ = batch_capacities([spec])
    return to_world(spec, segment_capacity=seg, circle_capacity=circ)


#: Axis labels of the columns of a report's world rows and of a tuning history.
METRIC_LABELS = {
    "path_ratio": "path / shortest path [-]",
    "time_ratio": "time / (shortest / Vmax) [-]",
    "time_to_goal_s": "time to goal [s]",
    "path_length_m": "path length [m]",
    "mean_speed_mps": "mean speed [m/s]",
    "speed_ratio": "mean speed / Vmax [-]",
    "min_clearance_m": "minimum clearance [m]",
    "val_time_to_goal": "validation time to goal [s]",
    "val_time_s": "validation time to goal [s] (failures: the horizon)",
    "val_success": "validation success rate [-]",
    "val_collisions": "validation collision rate [-]",
    "train_loss": "training loss [s]",
    "rollouts": "training rollouts [-]",
}


def labelled_reports(reports) -> dict[str, Mapping]:
    """``{label: report}`` from one eval report or a mapping of them."""
    if isinstance(reports, Mapping) and "worlds" in reports:
        config = reports.get("config", {})
        label = config.get("planner") or config.get("gains") or "planner"
        return {str(label): reports}
    return {str(k): v for k, v in dict(reports).items()}
