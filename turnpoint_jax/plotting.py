"""Figures of worlds and rollouts, after the paper's Figs. 14-15 (matplotlib, no pyplot).

Figures are built as ``matplotlib.figure.Figure`` objects with an Agg canvas, never through pyplot, so
nothing is registered in pyplot's global figure list and no GUI backend is touched. Colours are the
Okabe-Ito palette (safe for colour-blind readers); the speed colour map is viridis.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon, Rectangle

from turnpoint_jax.files import atomic_write
from turnpoint_jax.raycast import raycast
from turnpoint_jax.results import MODE_NAMES, distinct_turning_points, single_result, trajectory
from turnpoint_jax.types import MODE_LOCAL_MINIMUM, MODE_TURNING, Gains, Result, SimConfig, StepRecord
from turnpoint_jax.world import WorldSpec, to_world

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


def supported_formats() -> set[str]:
    """File suffixes (without the dot) that ``plot_rollout`` can write."""
    return set(FigureCanvasAgg(Figure()).get_supported_filetypes())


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


def _outcome_text(result: Result, vmax: float) -> str:
    if bool(result.reached):
        head = f"reached in {float(result.time_to_goal):.1f} s"
    elif bool(result.collided):
        head = f"collided at {float(result.time_to_goal):.1f} s"
    else:
        head = f"timed out at {float(result.time_to_goal):.1f} s"
    speed = float(result.mean_speed)
    path = float(result.path_length)
    return f"{head}, path {path:.2f} m, mean speed {speed:.3f} m/s ({speed / vmax:.2f} Vmax)"


def rollout_figure(
    spec: WorldSpec, records: StepRecord, result: Result, cfg: SimConfig, gains: Gains
) -> Figure:
    """The rollout figure (see ``plot_rollout``), not yet saved."""
    res = single_result(result)
    traj = trajectory(records, cfg)
    vmax = float(np.asarray(gains.Vmax))
    rd = float(np.asarray(gains.RD))

    fig = Figure(figsize=(13.0, 5.6), layout="constrained")
    FigureCanvasAgg(fig)
    ax, axv = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.35, 1.0]})

    plot_world(spec, ax)
    # Path coloured by speed, ending at the final pose.
    xy = np.concatenate([traj.pose[:, :2], np.asarray(res.final_pose, np.float64)[None, :2]])
    norm = Normalize(0.0, max(vmax, float(traj.v.max(initial=0.0))))
    if len(xy) >= 2:
        path = LineCollection(np.stack([xy[:-1], xy[1:]], axis=1), cmap=SPEED_CMAP, norm=norm, linewidths=2.2)
        path.set_array(traj.v if len(traj.v) else np.zeros(len(xy) - 1))
        path.set_zorder(4)
        ax.add_collection(path)
        fig.colorbar(path, ax=ax, label="speed v [m/s]", shrink=0.85, pad=0.01)
    handles = [
        Line2D([], [], color=BLUE, marker="o", linestyle="none", label="start"),
        Line2D([], [], color=VERMILLION, marker="*", markersize=11, linestyle="none", label="goal"),
        Line2D([], [], color=_cmap_mid(), linewidth=2.2, label="path (colour: speed)"),
    ]

    # Turning points and their dangerous-region circles.
    points = distinct_turning_points(traj)
    for _, x, y, mode in points:
        colour = ORANGE if mode == MODE_TURNING else PURPLE
        ax.add_patch(
            Circle((x, y), rd, fill=False, edgecolor=colour, linestyle="--", linewidth=0.8, zorder=3)
        )
    for mode, colour, marker in ((MODE_TURNING, ORANGE, "D"), (MODE_LOCAL_MINIMUM, PURPLE, "s")):
        pts = np.array([(x, y) for _, x, y, m in points if m == mode]).reshape(-1, 2)
        if len(pts):
            ax.plot(
                pts[:, 0], pts[:, 1], marker=marker, markersize=4.5, color=colour, linestyle="none", zorder=5
            )
            handles.append(
                Line2D(
                    [],
                    [],
                    color=colour,
                    marker=marker,
                    linestyle="--",
                    linewidth=0.8,
                    label=f"{MODE_NAMES[mode]} point + DRC (R_D = {rd:g} m)",
                )
            )

    # The last scan, from the final pose.
    scan = raycast(np.asarray(res.final_pose, np.float32), to_world(spec), cfg)
    hit = np.asarray(scan.hit)
    scan_pts = np.asarray(scan.points)[hit]
    if len(scan_pts):
        ax.plot(
            scan_pts[:, 0],
            scan_pts[:, 1],
            marker=".",
            markersize=2.5,
            color=GREEN,
            linestyle="none",
            zorder=5,
        )
        handles.append(Line2D([], [], color=GREEN, marker=".", linestyle="none", label="last scan"))
    fx, fy, fth = (float(v) for v in res.final_pose)
    ax.add_patch(Circle((fx, fy), cfg.radius, fill=False, edgecolor=BLACK, linewidth=1.0, zorder=6))
    ax.plot(
        [fx, fx + cfg.radius * np.cos(fth)],
        [fy, fy + cfg.radius * np.sin(fth)],
        color=BLACK,
        linewidth=1.0,
        zorder=6,
    )
    handles.append(
        Line2D([], [], color=BLACK, marker="o", fillstyle="none", linestyle="none", label="robot (end)")
    )
    ax.legend(
        handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3, fontsize=7.5, frameon=False
    )
    ax.set_title(f"{spec.name}: {_outcome_text(res, vmax)}", fontsize=10)

    # Velocity profile.
    axv.plot(traj.t, traj.v, color=BLUE, linewidth=1.6, label="v (applied)")
    axv.plot(
        traj.t, traj.v_nv, color=VERMILLION, linewidth=1.2, linestyle="--", label="v_nv (velocity field)"
    )
    axv.axhline(vmax, color=BLACK, linestyle=":", linewidth=1.0, label=f"Vmax = {vmax:g} m/s")
    shade = axv.get_xaxis_transform()
    for mode, colour in ((MODE_TURNING, ORANGE), (MODE_LOCAL_MINIMUM, PURPLE)):
        on = traj.mode == mode
        if on.any():
            axv.fill_between(
                traj.t,
                0.0,
                1.0,
                where=on,
                step="post",
                color=colour,
                alpha=0.15,
                linewidth=0,
                transform=shade,
                label=f"{MODE_NAMES[mode]} mode",
            )
    axv.set_xlabel("time t [s]")
    axv.set_ylabel("speed [m/s]")
    axv.set_xlim(0.0, max(float(traj.t[-1]) + cfg.dt if len(traj.t) else cfg.dt, cfg.dt))
    axv.set_ylim(0.0, 1.15 * max(vmax, float(traj.v_nv.max(initial=0.0)), float(traj.v.max(initial=0.0))))
    axv.grid(True, alpha=0.3)
    axv.legend(loc="lower center", fontsize=7.5, framealpha=0.85)
    axv.set_title("velocity profile", fontsize=10)
    return fig


def _cmap_mid() -> tuple:
    """Mid colour of the speed colour map (for the legend entry of the path)."""
    return colormaps[SPEED_CMAP](0.6)


def save_figure(fig: Figure, path: str | os.PathLike, *, dpi: int = 130) -> None:
    """Save ``fig`` atomically: a temp file with the same suffix in the same folder, then a rename."""
    fmt = check_plot_path(path)
    atomic_write(path, lambda f: fig.savefig(f, format=fmt, dpi=dpi), binary=True, force=True)


def plot_rollout(
    spec: WorldSpec,
    records: StepRecord,
    result: Result,
    cfg: SimConfig,
    gains: Gains,
    path: str | os.PathLike,
) -> None:
    """Figure of one recorded rollout, written atomically to ``path`` (format from its suffix).

    Left: the world, the path coloured by speed, the distinct turning points used with their DRCs (radius
    ``gains.RD``), and the last scan seen from the final pose. Right: v(t) and v_nv(t) with Vmax, with the
    turning and local-minimum periods shaded.

    Args:
        spec: the world.
        records: ``StepRecord`` of the rollout, (T, ...) or (1, T, ...) as ``simulate`` returns it.
        result: its ``Result``, unbatched or a batch of one.
        cfg: the configuration it ran with (``record=True``).
        gains: the gains it ran with.
        path: image file to write (overwritten).
    """
    check_plot_path(path)
    fig = rollout_figure(spec, records, result, cfg, gains)
    save_figure(fig, path)


def suite_grid_figure(
    specs: list[WorldSpec], records: StepRecord, results: Result, outcomes: list[str], *, columns: int = 4
) -> Figure:
    """A grid of worlds with their recorded trajectories; ``records`` and ``results`` are batched (B, ...)."""
    n = len(specs)
    cols = min(columns, n)
    rows = -(-n // cols)
    fig = Figure(figsize=(3.4 * cols, 3.0 * rows), layout="constrained")
    FigureCanvasAgg(fig)
    colour = {"reached": GREEN, "collided": VERMILLION, "timed out": ORANGE}
    for i, spec in enumerate(specs):
        ax = fig.add_subplot(rows, cols, i + 1)
        plot_world(spec, ax)
        done = np.asarray(records.done[i])
        pose = np.asarray(records.pose[i])[~done]
        final = np.asarray(results.final_pose[i])
        xy = np.vstack([pose[:, :2], final[None, :2]]) if len(pose) else final[None, :2]
        ax.plot(xy[:, 0], xy[:, 1], color=colour.get(outcomes[i], BLUE), linewidth=1.4, zorder=4)
        ax.set_title(f"{spec.name}: {outcomes[i]}", fontsize=8, color=colour.get(outcomes[i], BLACK))
        ax.set_aspect("equal")
        ax.tick_params(labelsize=6)
        ax.set_xlabel("x [m]", fontsize=7)
        ax.set_ylabel("y [m]", fontsize=7)
    return fig
