"""Figures of worlds and rollouts, after the paper's Figs. 14-15 (matplotlib, no pyplot).

Figures are built as ``matplotlib.figure.Figure`` objects with an Agg canvas, never through pyplot, so
nothing is registered in pyplot's global figure list and no GUI backend is touched. Colours are the
Okabe-Ito palette (safe for colour-blind readers); the speed colour map is viridis.
"""

from __future__ import annotations

import csv
import functools
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from cycler import cycler
from matplotlib import colormaps, rc_context
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon, Rectangle

from turnpoint_jax import lyapunov, planner
from turnpoint_jax.corners import extract_corners
from turnpoint_jax.files import atomic_write
from turnpoint_jax.geometry import safe_norm
from turnpoint_jax.raycast import raycast
from turnpoint_jax.results import (
    MODE_NAMES,
    distinct_turning_points,
    single_records,
    single_result,
    trajectory,
)
from turnpoint_jax.tps import plan
from turnpoint_jax.types import (
    MODE_LOCAL_MINIMUM,
    MODE_STRAIGHT,
    MODE_TURNING,
    Gains,
    Result,
    SimConfig,
    StepRecord,
)
from turnpoint_jax.velocity import next_linear_velocity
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


@styled
def rollout_figure(
    spec: WorldSpec,
    records: StepRecord,
    result: Result,
    cfg: SimConfig,
    gains: Gains,
    *,
    step: int | None = None,
    footprints: float | None = None,
) -> Figure:
    """The rollout figure (see ``plot_rollout``), not yet saved.

    Args:
        spec, records, result, cfg, gains: as for ``plot_rollout``.
        step: show the planner's view at this step of the rollout (negative: from the end) instead of
            the last scan: the scanning line, corners, free segments, robot, turning point with its DRC
            and the path to the next via position, recomputed for the recorded pose (``step_view``);
            the velocity profile marks its time.
        footprints: [s] draw the robot's disc along the path every this many seconds (the paper's
            "small circle array"); None: none.
    """
    res = single_result(result)
    traj = trajectory(records, cfg)
    vmax = float(np.asarray(gains.Vmax))
    rd = float(np.asarray(getattr(gains, "RD", np.nan)))  # baseline planners have no DRC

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

    if footprints is not None and footprints > 0 and len(traj.t):
        every = max(1, int(round(footprints / cfg.robot.dt)))
        for x, y, _ in traj.pose[::every]:
            ax.add_patch(
                Circle(
                    (x, y),
                    cfg.robot.radius,
                    fill=False,
                    edgecolor="#777777",
                    linewidth=0.5,
                    alpha=0.6,
                    zorder=3,
                )
            )
        handles.append(
            Line2D(
                [],
                [],
                color="#777777",
                marker="o",
                fillstyle="none",
                linestyle="none",
                label=f"robot every {every * cfg.robot.dt:g} s",
            )
        )
    view = None
    if step is not None:
        # The planner's view at the chosen step, recomputed for its recorded pose.
        view = record_step_view(spec, records, step, gains, cfg)
        handles += plot_step(ax, view, gains, cfg)
    else:
        # The last scan, from the final pose.
        noise_free = cfg.replace(range_noise_std=0.0)
        scan = raycast(np.asarray(res.final_pose, np.float32), padded_world(spec), noise_free)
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
        ax.add_patch(Circle((fx, fy), cfg.robot.radius, fill=False, edgecolor=BLACK, linewidth=1.0, zorder=6))
        ax.plot(
            [fx, fx + cfg.robot.radius * np.cos(fth)],
            [fy, fy + cfg.robot.radius * np.sin(fth)],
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
    axv.set_xlim(0.0, max(float(traj.t[-1]) + cfg.robot.dt if len(traj.t) else cfg.robot.dt, cfg.robot.dt))
    axv.set_ylim(0.0, 1.15 * max(vmax, float(traj.v_nv.max(initial=0.0)), float(traj.v.max(initial=0.0))))
    if view is not None:
        axv.axvline(view.t, color=BLACK, linewidth=0.9, label=f"step shown (t = {view.t:.2f} s)")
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
    *,
    step: int | None = None,
    footprints: float | None = None,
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
        step, footprints: as for ``rollout_figure``.
    """
    check_plot_path(path)
    fig = rollout_figure(spec, records, result, cfg, gains, step=step, footprints=footprints)
    save_figure(fig, path)


@styled
def lyapunov_figure(steps: lyapunov.LyapunovSteps, dt: float, title: str = "") -> Figure:
    """One rollout's Lyapunov check (``lyapunov.analyse`` of one world's records, arrays (T - 1,)):
    V over time with each rise marked by its cause, and each step's change of V split into the motion
    and the re-planning (symmetric log scale)."""
    if np.ndim(steps.v) != 1:
        raise ValueError("lyapunov_figure draws one rollout: analyse one world's records")
    run = np.flatnonzero(steps.counted)
    t = run * dt
    colours = dict(zip(lyapunov.CAUSES, PALETTE[1:], strict=False))
    fig = Figure(figsize=(9, 5.5), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    top.semilogy(t, steps.v[run] + 1e-9, color=BLUE, linewidth=1.2, label="V (Eq. 6)")
    for code, name in enumerate(lyapunov.CAUSES):
        at = run[steps.cause[run] == code]
        if at.size:
            top.plot(at * dt, steps.v[at] + 1e-9, "o", markersize=3, color=colours[name], label=name)
    top.set_ylabel("V at the step's start [m^2]")
    top.legend(loc="upper right", fontsize=8, ncols=2, title="rises of V by cause", title_fontsize=8)
    bottom.plot(t, steps.dv_motion[run], color=BLUE, linewidth=1.0, label="the motion")
    bottom.plot(t, steps.dv_replan[run], color=VERMILLION, linewidth=1.0, label="the re-planning")
    bottom.set_yscale("symlog", linthresh=1e-4)
    bottom.axhline(0.0, color=BLACK, linewidth=0.6)
    bottom.set_ylabel("change of V over the step [m^2]")
    bottom.set_xlabel("time t [s]")
    bottom.legend(loc="upper right", fontsize=8)
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    counts = lyapunov.summary(steps)
    share = counts["not_rising"] / max(counts["steps"], 1)
    fig.suptitle(f"{title}{': ' if title else ''}V falls or holds on {share:.1%} of {counts['steps']} steps")
    return fig


@styled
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


# ---------------------------------------------------------------------------------------------
# One step of the planner, recomputed for a recorded pose (the paper's Figs. 2-6 and 14-15).


class StepView(NamedTuple):
    """What the planner sees and decides at one pose, recomputed from the world (numpy arrays).

    The scan is noise-free (a rollout with range noise saw a slightly different one).
    """

    t: float  # [s] time of the step (0 for a free-standing pose)
    pose: np.ndarray  # (3,) [m, m, rad] robot pose
    scan_points: np.ndarray  # (K, 2) [m] end points of the beams (at maximum range where nothing returns)
    hit: np.ndarray  # (K,) bool, the beam returned a point
    groups: list  # [(n_i, 2)] [m] the points of each group of the scanning line, in scan order
    corners: np.ndarray  # (C, 2) [m] corner points (iterative end-point fit)
    free_segments: np.ndarray  # (F, 2, 2) [m] the two end points of each free segment
    free_width: np.ndarray  # (F,) [m] width of each free segment
    turning_point: np.ndarray  # (2,) [m] p_t (the goal in straight mode)
    via: np.ndarray  # (3,) [m, m, rad] next via pose p_nv (the DRC tangent point)
    mode: int  # MODE_STRAIGHT / MODE_TURNING / MODE_LOCAL_MINIMUM
    v_nv: float  # [m/s] next heading velocity


def padded_world(spec: WorldSpec):
    """``to_world(spec)`` at ``world.batch_capacities([spec])``: worlds of similar size then share the
    compiled scans of the figures (padding is masked out, so nothing else changes)."""
    seg, circ = batch_capacities([spec])
    return to_world(spec, segment_capacity=seg, circle_capacity=circ)


@functools.partial(jax.jit, static_argnames=("cfg",))
def _planner_view(pose, memory, world, gains, cfg):
    scan = raycast(pose, world, cfg)
    corners, groups = extract_corners(scan, cfg)
    return scan, corners, groups, plan(pose, memory, scan, world.goal, world.start[:2], gains, cfg)


@functools.partial(jax.jit, static_argnames=("cfg",))
def _scan_view(pose, world, cfg):
    scan = raycast(pose, world, cfg)
    return (scan, *extract_corners(scan, cfg))


def _free_segments(points: np.ndarray, start: np.ndarray, end: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """(F, 2, 2) gaps of the scanning line between consecutive groups, and at the edges of the view.

    A group's first point (not on the first beam) closes the gap on its right, opened by the previous
    group's last point or by the right edge beam at maximum range; the last group's last point (not on
    the last beam) opens a gap closed by the left edge beam (the paper's Steps A1-A2; docs/method-notes.md,
    table row 4).
    """
    k = len(points)
    starts, ends = np.flatnonzero(start), np.flatnonzero(end)
    segments = []
    for i, s in enumerate(starts):
        if s > 0:
            segments.append((points[ends[i - 1]] if i > 0 else edges[0], points[s]))
    if len(ends) and ends[-1] < k - 1:
        segments.append((points[ends[-1]], edges[1]))
    return np.asarray(segments, np.float64).reshape(-1, 2, 2)


def step_view(
    spec: WorldSpec,
    pose,
    gains: Gains,
    cfg: SimConfig,
    *,
    memory: int = 0,
    t: float = 0.0,
) -> StepView:
    """The scan, groups, corners, free segments and planner decision at ``pose``.

    Recomputed with ``raycast``, ``corners.extract_corners`` and ``tps.plan`` (the search and the via
    pose), exactly as the rollout's step computes them, but without range noise. For a planner without
    turning points (``Planner.turning_points`` false) the scan and its segmentation are the same and the
    decision is the straight line to the goal (``v_nv`` NaN), as its records hold.

    Args:
        spec: the world.
        pose: (3,) [m, m, rad] robot pose.
        gains: the gains (R_D and the velocity field).
        cfg: the configuration (scanner, segmentation, search budgets).
        memory: remembered local-minimum side (0 none, +1 left, -1 right), as the rollout carried it.
        t: [s] time of the step, for labels.
    """
    cfg = cfg.replace(range_noise_std=0.0, record=False)
    pose = jnp.asarray(pose, jnp.float32)
    gains = jax.tree.map(lambda g: jnp.asarray(g, jnp.float32), gains)
    world = padded_world(spec)
    if planner.get(getattr(cfg, "planner", "tps")).turning_points:
        scan, corners, groups, p = _planner_view(pose, jnp.int32(memory), world, gains, cfg)
        turning_point, via, mode, v_nv = p.turning_point, p.via, int(p.mode), float(p.v_nv)
    else:  # a baseline planner: the same scan and segmentation, no turning point (as its records hold)
        scan, corners, groups = _scan_view(pose, world, cfg)
        to_goal = np.asarray(spec.goal, np.float64) - np.asarray(pose[:2], np.float64)
        turning_point = np.asarray(spec.goal, np.float64)
        via = np.append(turning_point, math.atan2(to_goal[1], to_goal[0]))
        mode, v_nv = MODE_STRAIGHT, math.nan
    points = np.asarray(scan.points, np.float64)
    hit = np.asarray(scan.hit, bool)
    start, end = np.asarray(groups.start, bool), np.asarray(groups.end, bool)
    angles = np.asarray(scan.angles, np.float64)[[0, -1]]
    origin = np.asarray(pose[:2], np.float64)
    edges = origin + cfg.scanner.max_range * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    free = _free_segments(points, start, end, edges)
    return StepView(
        t=float(t),
        pose=np.asarray(pose, np.float64),
        scan_points=points,
        hit=hit,
        groups=[points[s : e + 1] for s, e in zip(np.flatnonzero(start), np.flatnonzero(end), strict=True)],
        corners=np.asarray(corners.points, np.float64)[np.asarray(corners.valid, bool)],
        free_segments=free,
        free_width=np.linalg.norm(free[:, 1] - free[:, 0], axis=-1),
        turning_point=np.asarray(turning_point, np.float64),
        via=np.asarray(via, np.float64),
        mode=mode,
        v_nv=v_nv,
    )


def record_step_view(
    spec: WorldSpec, records: StepRecord, step: int, gains: Gains, cfg: SimConfig
) -> StepView:
    """``step_view`` at step ``step`` of a recorded rollout (negative: from its last step).

    The planner's remembered local-minimum side is not recorded: it is the one of 0, +1, -1 whose
    recomputed turning point is the recorded one. The recorded turning point, via pose, mode and v_nv
    are what the view shows.

    Raises:
        IndexError: ``step`` is outside the steps the rollout ran.
    """
    traj = trajectory(records, cfg)
    n = len(traj.t)
    if not -n <= step < n:
        raise IndexError(f"step {step} is outside the {n} steps of the rollout")
    step %= n
    rec = single_records(records)
    index = np.flatnonzero(~np.asarray(rec.done, bool))[step]
    recorded_tp = np.asarray(rec.turning_point[index], np.float64)
    view = None
    for memory in (0, 1, -1):
        view = step_view(spec, traj.pose[step], gains, cfg, memory=memory, t=float(traj.t[step]))
        if view.mode == int(traj.mode[step]) and np.allclose(view.turning_point, recorded_tp, atol=1e-3):
            break
    return view._replace(
        turning_point=recorded_tp,
        via=np.asarray(rec.via[index], np.float64),
        mode=int(traj.mode[step]),
        v_nv=float(traj.v_nv[step]),
    )


FREE_COLOUR = SKY_BLUE  # free segments of the scanning line
CORNER_COLOUR = BLACK


def plot_step(ax: Axes, view: StepView, gains: Gains, cfg: SimConfig, *, legend: bool = False) -> list:
    """Draw one planner step on ``ax``: the scanning line, corners, free segments, robot and decision.

    Free segments wider than the robot's diameter are solid, narrower ones dotted. In turning and
    local-minimum mode the turning point is drawn with its DRC (radius ``gains.RD``) and the straight
    path to the DRC's tangent point (the via pose).

    Returns:
        Legend handles of what was drawn.
    """
    rd = float(np.asarray(getattr(gains, "RD", np.nan)))  # baseline planners have no DRC
    handles = []
    hits = view.scan_points[view.hit]
    if len(hits):
        ax.plot(hits[:, 0], hits[:, 1], ".", color=GREEN, markersize=2.5, zorder=5)
    for group in view.groups:
        ax.plot(group[:, 0], group[:, 1], color=GREEN, linewidth=0.9, zorder=5)
    handles.append(
        Line2D([], [], color=GREEN, marker=".", linewidth=0.9, label=f"scan at t = {view.t:.2f} s")
    )
    if len(view.corners):
        ax.plot(
            view.corners[:, 0],
            view.corners[:, 1],
            "o",
            markersize=3.5,
            markerfacecolor="white",
            markeredgecolor=CORNER_COLOUR,
            markeredgewidth=0.8,
            zorder=6,
        )
        handles.append(
            Line2D(
                [],
                [],
                marker="o",
                markerfacecolor="white",
                markeredgecolor=CORNER_COLOUR,
                linestyle="none",
                label="corners",
            )
        )
    wide = view.free_width > 2.0 * cfg.robot.radius
    for style, mask, label in (("-", wide, "free segment"), (":", ~wide, "free segment < robot diameter")):
        if mask.any():
            ax.add_collection(
                LineCollection(
                    view.free_segments[mask], colors=FREE_COLOUR, linewidths=2.0, linestyles=style, zorder=4
                )
            )
            handles.append(Line2D([], [], color=FREE_COLOUR, linewidth=2.0, linestyle=style, label=label))
    x, y, th = view.pose
    ax.add_patch(Circle((x, y), cfg.robot.radius, fill=False, edgecolor=BLACK, linewidth=1.2, zorder=7))
    ax.plot(
        [x, x + cfg.robot.radius * np.cos(th)],
        [y, y + cfg.robot.radius * np.sin(th)],
        color=BLACK,
        linewidth=1.2,
        zorder=7,
    )
    handles.append(Line2D([], [], color=BLACK, marker="o", fillstyle="none", linestyle="none", label="robot"))
    if view.mode != MODE_STRAIGHT:
        colour = ORANGE if view.mode == MODE_TURNING else PURPLE
        tx, ty = view.turning_point
        ax.add_patch(Circle((tx, ty), rd, fill=False, edgecolor=colour, linewidth=1.6, zorder=6))
        ax.plot([tx], [ty], "D" if view.mode == MODE_TURNING else "s", color=colour, markersize=6, zorder=7)
        handles.append(
            Line2D(
                [],
                [],
                color=colour,
                marker="D" if view.mode == MODE_TURNING else "s",
                linewidth=1.6,
                label=f"{MODE_NAMES[view.mode]} point p_t at the step + DRC",
            )
        )
    vx, vy, _ = view.via
    ax.plot([x, vx], [y, vy], color=BLUE, linestyle="--", linewidth=1.2, zorder=6)
    ax.plot([vx], [vy], "^", color=BLUE, markersize=5, zorder=7)
    handles.append(Line2D([], [], color=BLUE, marker="^", linestyle="--", label="next via position p_nv"))
    if legend:
        ax.legend(handles=handles, loc="best", fontsize=7)
    return handles


# ---------------------------------------------------------------------------------------------
# Velocity fields (the paper's section 5, Figs. 10b, 11b and 12).

FIELD_TITLES = {
    "arrival": "Eq. 8: slow start and arrival",
    "turning": "Eq. 9: turning point",
    "combined": "combined field (Eqs. 8-9)",
}
_FIELD_CELLS = 400  # grid cells along the longer side at most


def _field_points(world_or_points) -> tuple[WorldSpec | None, np.ndarray, np.ndarray]:
    if isinstance(world_or_points, WorldSpec):
        return (
            world_or_points,
            np.asarray(world_or_points.start[:2], float),
            np.asarray(world_or_points.goal, float),
        )
    start, goal = (np.asarray(p, float).reshape(-1)[:2] for p in world_or_points)
    return None, start, goal


def velocity_field(
    world_or_points,
    gains: Gains,
    turning_point=None,
    *,
    field: str = "combined",
    bounds=None,
    resolution: float = 0.05,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The next heading velocity v_nv over a grid of robot positions, from ``velocity.next_linear_velocity``.

    Args:
        world_or_points: a ``WorldSpec`` (its start p_i, goal p_g and bounds) or a pair ``(p_i, p_g)``.
        gains: the velocity-field gains (Vmax, Ki, Ka, Kg, Kd, Ktp, Kdc).
        turning_point: (2,) [m] p_t, for the ``"turning"`` and ``"combined"`` fields (None: no p_t).
        field: ``"arrival"`` (Eq. 8, no turning point), ``"turning"`` (Eq. 9 alone: p_i and p_g far away)
            or ``"combined"`` (both, as the robot uses it).
        bounds: (xmin, ymin, xmax, ymax) [m] of the grid (default: the world's, or a box 1 m around the
            points).
        resolution: [m] grid step (coarsened to at most 400 cells along the longer side).

    Returns:
        (xs (nx,), ys (ny,), v (ny, nx)) in [m], [m] and [m/s].
    """
    if field not in FIELD_TITLES:
        raise ValueError(f"unknown field {field!r} (known: {', '.join(FIELD_TITLES)})")
    spec, start, goal = _field_points(world_or_points)
    if field == "turning" and turning_point is None:
        raise ValueError("the 'turning' field needs a turning point")
    if bounds is None:
        if spec is not None:
            bounds = spec.bounds
        else:
            pts = np.stack(
                [start, goal] + ([np.asarray(turning_point, float)] if turning_point is not None else [])
            )
            bounds = (*(pts.min(axis=0) - 1.0), *(pts.max(axis=0) + 1.0))
    x0, y0, x1, y1 = (float(b) for b in bounds)
    step = max(float(resolution), max(x1 - x0, y1 - y0) / _FIELD_CELLS)
    xs = np.linspace(x0, x1, max(2, int(round((x1 - x0) / step)) + 1))
    ys = np.linspace(y0, y1, max(2, int(round((y1 - y0) / step)) + 1))
    grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    has_tp = turning_point is not None
    tp = jnp.asarray(turning_point if has_tp else (0.0, 0.0), jnp.float32)
    g = jax.tree.map(lambda a: jnp.asarray(a, jnp.float32), gains)
    pts = jnp.asarray(grid, jnp.float32)
    v = _field_on_grid(
        pts,
        jnp.asarray(start, jnp.float32),
        jnp.asarray(goal, jnp.float32),
        tp,
        g,
        field=field,
        has_tp=has_tp,
    )
    return xs, ys, np.asarray(v, np.float64).reshape(len(ys), len(xs))


@functools.partial(jax.jit, static_argnames=("field", "has_tp"))
def _field_on_grid(points, start, goal, tp, gains, *, field: str, has_tp: bool):
    """(N,) v_nv at (N, 2) robot positions: ``next_linear_velocity`` vmapped over the points."""
    far = jnp.inf

    def at(p):
        d_ci = far if field == "turning" else safe_norm(p - start)
        d_cg = far if field == "turning" else safe_norm(p - goal)
        d_ct = far if (field == "arrival" or not has_tp) else safe_norm(p - tp)
        return next_linear_velocity(d_ci, d_cg, d_ct, gains)

    return jax.vmap(at)(points)


@styled
def velocity_field_figure(
    world_or_points,
    gains: Gains,
    turning_point=None,
    *,
    fields: Sequence[str] | None = None,
    bounds=None,
    resolution: float = 0.05,
    normalise: bool = False,
    profile: bool = False,
) -> Figure:
    """Heat maps of the next heading velocity over the workspace (Figs. 10b, 11b and 12a).

    One panel per field, each an image with its colour bar and contours at 0.5, 0.9 and 0.99 Vmax; the
    start, goal, turning point with its DRC and, for a world, the obstacles are drawn on top.

    Args:
        world_or_points: a ``WorldSpec`` or a pair ``(p_i, p_g)`` of (2,) [m] points.
        gains: the velocity-field gains.
        turning_point: (2,) [m] p_t or None.
        fields: names from ``FIELD_TITLES`` (default: ``("arrival",)`` without a turning point, all
            three with one).
        bounds, resolution: as for ``velocity_field``.
        normalise: colour by v_nv / Vmax instead of m/s (the paper's "normalised linear velocity").
        profile: add a panel with each field along the straight line from p_i to p_g (Figs. 10a, 11a,
            12b).
    """
    if fields is None:
        fields = ("arrival",) if turning_point is None else tuple(FIELD_TITLES)
    fields = tuple(fields)
    if not fields:
        raise ValueError("no field to draw")
    spec, start, goal = _field_points(world_or_points)
    vmax = float(np.asarray(gains.Vmax))
    rd = float(np.asarray(gains.RD))
    scale = 1.0 / vmax if normalise else 1.0
    unit = "v_nv / Vmax [-]" if normalise else "v_nv [m/s]"
    panels = len(fields) + int(profile)
    fig = Figure(figsize=(4.6 * panels, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(1, panels))
    for ax, name in zip(axes, fields, strict=False):
        xs, ys, v = velocity_field(
            world_or_points, gains, turning_point, field=name, bounds=bounds, resolution=resolution
        )
        image = ax.imshow(
            v * scale,
            origin="lower",
            extent=(xs[0], xs[-1], ys[0], ys[-1]),
            cmap=SPEED_CMAP,
            vmin=0.0,
            vmax=vmax * scale,
            interpolation="bilinear",
            zorder=0,
        )
        levels = [f * vmax * scale for f in (0.5, 0.9, 0.99)]
        ax.contour(xs, ys, v * scale, levels=levels, colors="white", linewidths=0.6, alpha=0.8, zorder=1)
        fig.colorbar(image, ax=ax, label=unit, shrink=0.85)
        if spec is not None:
            plot_world(spec, ax)
            if bounds is not None:  # a zoom: the grid's extent, not the world's
                ax.set_xlim(xs[0], xs[-1])
                ax.set_ylim(ys[0], ys[-1])
        else:
            ax.plot(*start, "o", color=BLUE, markersize=7, label="start p_i", zorder=6)
            ax.plot(*goal, "*", color=VERMILLION, markersize=12, label="goal p_g", zorder=6)
            ax.set_xlim(xs[0], xs[-1])
            ax.set_ylim(ys[0], ys[-1])
            ax.set_aspect("equal")
            ax.set_xlabel("x [m]")
            ax.set_ylabel("y [m]")
        if turning_point is not None and name != "arrival":
            tx, ty = (float(c) for c in turning_point)
            ax.plot([tx], [ty], "D", color=ORANGE, markersize=6, zorder=6, label="turning point p_t")
            ax.add_patch(
                Circle((tx, ty), rd, fill=False, edgecolor=ORANGE, linestyle="--", linewidth=1.0, zorder=6)
            )
        ax.set_title(FIELD_TITLES[name])
        ax.legend(loc="lower left", fontsize=7, framealpha=0.85)
    if profile:
        ax = axes[-1]
        s = np.linspace(0.0, 1.0, 400)
        line = start[None] + s[:, None] * (goal - start)[None]
        dist = s * float(np.linalg.norm(goal - start))
        for name, colour, style in zip(fields, PALETTE, ("-", "--", "-."), strict=False):
            v = _field_along(line, start, goal, turning_point, gains, name)
            ax.plot(dist, v * scale, color=colour, linestyle=style, linewidth=1.6, label=FIELD_TITLES[name])
        ax.axhline(vmax * scale, color=BLACK, linestyle=":", linewidth=1.0, label="Vmax")
        ax.set_xlabel("distance from p_i along p_i p_g [m]")
        ax.set_ylabel(unit)
        ax.set_ylim(0.0, 1.1 * vmax * scale)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower center", fontsize=7)
        ax.set_title("profile along p_i p_g")
    return fig


def _field_along(points, start, goal, turning_point, gains, field) -> np.ndarray:
    far = np.inf
    d_ci = np.full(len(points), far) if field == "turning" else np.linalg.norm(points - start, axis=-1)
    d_cg = np.full(len(points), far) if field == "turning" else np.linalg.norm(points - goal, axis=-1)
    if field == "arrival" or turning_point is None:
        d_ct = np.full(len(points), far)
    else:
        d_ct = np.linalg.norm(points - np.asarray(turning_point, float), axis=-1)
    g = jax.tree.map(lambda a: jnp.asarray(a, jnp.float32), gains)
    v = next_linear_velocity(*(jnp.asarray(d, jnp.float32) for d in (d_ci, d_cg, d_ct)), g)
    return np.asarray(v, np.float64)


# ---------------------------------------------------------------------------------------------
# Suites: outcome rates and per-world distributions per planner, tuning curves, Tables 3-4.

OUTCOME_COLOURS = {"reached": GREEN, "collided": VERMILLION, "timed_out": ORANGE}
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


def _reports(reports) -> dict[str, Mapping]:
    """``{label: report}`` from one eval report or a mapping of them."""
    if isinstance(reports, Mapping) and "worlds" in reports:
        config = reports.get("config", {})
        label = config.get("planner") or config.get("gains") or "planner"
        return {str(label): reports}
    return {str(k): v for k, v in dict(reports).items()}


@styled
def suite_figure(
    reports, *, metrics: Sequence[str] = ("path_ratio", "time_to_goal_s"), title: str | None = None
) -> Figure:
    """Outcome rates and per-world distributions of an evaluation, one row of bars or boxes per planner.

    Left: the fractions of worlds reached, collided and timed out (stacked, with counts). Then one panel
    per metric of the rows in ``report["worlds"]`` (default: path / shortest path and time to goal, over
    the worlds where they are defined, i.e. the reached ones): a box plot with every world as a dot.

    Args:
        reports: an eval report dict (``turnpoint_jax.evaluate.evaluate``) or ``{planner label: report}``.
        metrics: keys of the world rows to show.
        title: figure title (default: none).
    """
    reports = _reports(reports)
    if not reports:
        raise ValueError("no report to draw")
    labels = list(reports)
    fig = Figure(figsize=(4.2 * (1 + len(metrics)), 1.2 + 0.55 * len(labels) + 1.2), layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(1, 1 + len(metrics), sharey=True))
    ypos = np.arange(len(labels))[::-1]

    ax = axes[0]
    left = np.zeros(len(labels))
    for key, colour in OUTCOME_COLOURS.items():
        rows = [reports[label]["worlds"] for label in labels]
        counts = np.array([sum(bool(r.get(key)) for r in rs) for rs in rows], float)
        totals = np.array([max(len(rs), 1) for rs in rows], float)
        frac = counts / totals
        ax.barh(
            ypos, frac, left=left, color=colour, edgecolor="white", height=0.6, label=key.replace("_", " ")
        )
        for y, l, f, c in zip(ypos, left, frac, counts, strict=True):
            if f >= 0.08:
                ax.text(l + f / 2, y, f"{int(c)}", ha="center", va="center", fontsize=7, color="white")
        left += frac
    ax.set_xlim(0.0, 1.0)
    ax.set_xlabel("fraction of worlds [-]")
    ax.set_title("outcomes")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=3, fontsize=7, frameon=False)

    rng = np.random.default_rng(0)  # jitter of the dots only
    for ax, metric in zip(axes[1:], metrics, strict=True):
        data = [
            np.array([float(r[metric]) for r in reports[label]["worlds"] if r.get(metric) is not None], float)
            for label in labels
        ]
        present = [i for i, d in enumerate(data) if len(d)]
        if present:
            _horizontal_boxplot(
                ax,
                [data[i] for i in present],
                positions=ypos[present],
                widths=0.5,
                manage_ticks=False,
                showfliers=False,
                medianprops={"color": BLACK},
                boxprops={"color": "#555555"},
                whiskerprops={"color": "#555555"},
                capprops={"color": "#555555"},
            )
        for i, d in enumerate(data):
            colour = PALETTE[i % len(PALETTE)]
            if len(d):
                ax.plot(
                    d,
                    ypos[i] + rng.uniform(-0.18, 0.18, len(d)),
                    "o",
                    color=colour,
                    alpha=0.6,
                    markersize=3,
                    zorder=3,
                )
            else:
                ax.text(
                    0.5,
                    ypos[i],
                    "no value",
                    transform=ax.get_yaxis_transform(),
                    ha="center",
                    va="center",
                    fontsize=7,
                    color="#555555",
                )
        ax.set_xlabel(METRIC_LABELS.get(metric, metric))
        ax.grid(True, axis="x", alpha=0.3)
        ax.set_title(f"{METRIC_LABELS.get(metric, metric).split(' [')[0]} (per world)")
    axes[0].set_yticks(ypos, [f"{label} (n={len(reports[label]['worlds'])})" for label in labels])
    axes[0].set_ylim(-0.6, len(labels) - 0.4)
    if title:
        fig.suptitle(title)
    return fig


def _horizontal_boxplot(ax: Axes, data, **kwargs) -> None:
    """``ax.boxplot`` with horizontal boxes, in the spelling of the installed matplotlib."""
    import inspect

    if "orientation" in inspect.signature(ax.boxplot).parameters:  # matplotlib >= 3.10
        ax.boxplot(data, orientation="horizontal", **kwargs)
    else:
        ax.boxplot(data, vert=False, **kwargs)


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


#: Tables 3-4 of the paper (its section 6): path length [m] and time [s] per experiment and method.
PAPER_TABLES: dict[str, dict[str, tuple[float, float]]] = {
    "paper_1a": {"paper: this method": (8.0, 25.5), "paper: CVM": (8.5, 27.0), "paper: VFH": (8.2, 27.3)},
    "paper_1b": {"paper: this method": (7.5, 23.4), "paper: CVM": (8.1, 25.0), "paper: VFH": (7.9, 25.4)},
    "paper_2a": {"paper: this method": (11.0, 34.6), "paper: CVM": (12.2, 36.5), "paper: VFH": (12.0, 36.8)},
    "paper_2b": {"paper: this method": (11.4, 35.8), "paper: CVM": (12.6, 38.2), "paper: VFH": (11.8, 38.7)},
}


@styled
def paper_tables_figure(reports, *, reference: Mapping[str, Mapping[str, tuple]] | None = None) -> Figure:
    """The paper's Tables 3-4 as bars, next to this code's runs of the same experiments.

    Two panels, path length [m] and time to goal [s], one group of bars per experiment: the paper's
    three methods (hatched) and each measured planner (solid). A run that did not reach the goal has no
    bar but an "x" at the axis.

    Args:
        reports: an eval report of ``builtin:paper`` or ``{planner label: report}``; worlds are matched by
            name with the keys of ``reference``.
        reference: ``{world: {method: (path [m], time [s])}}`` (default: ``PAPER_TABLES``).
    """
    reports = _reports(reports)
    reference = PAPER_TABLES if reference is None else reference
    worlds = list(reference)
    methods = list(dict.fromkeys(m for w in worlds for m in reference[w]))
    measured = list(reports)
    series = len(methods) + len(measured)
    width = 0.8 / max(series, 1)
    fig = Figure(figsize=(11.0, 4.6), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2)
    x = np.arange(len(worlds))
    for k, (ax, unit) in enumerate(zip(axes, ("path length [m]", "time to goal [s]"), strict=True)):
        for j, method in enumerate(methods):
            values = [reference[w].get(method, (np.nan, np.nan))[k] for w in worlds]
            ax.bar(
                x - 0.4 + (j + 0.5) * width,
                values,
                width,
                color="white",
                edgecolor=PALETTE[j % len(PALETTE)],
                hatch="///",
                linewidth=1.0,
                label=method,
            )
        for j, label in enumerate(measured):
            rows = {r["name"]: r for r in reports[label]["worlds"]}
            values, missing = [], []
            for i, w in enumerate(worlds):
                r = rows.get(w)
                ok = r is not None and r.get("reached") and r.get("time_to_goal_s") is not None
                values.append((r["path_length_m"] if k == 0 else r["time_to_goal_s"]) if ok else np.nan)
                if not ok:
                    missing.append(i)
            colour = PALETTE[(len(methods) + j) % len(PALETTE)]
            pos = x - 0.4 + (len(methods) + j + 0.5) * width
            ax.bar(pos, values, width, color=colour, label=label)
            if missing:
                ax.plot(pos[missing], np.zeros(len(missing)), "x", color=colour, markersize=7, clip_on=False)
        ax.set_xticks(x, worlds)
        ax.set_xlabel("experiment")
        ax.set_ylabel(unit)
        ax.grid(True, axis="y", alpha=0.3)
        ax.set_title(("Tables 3-4: " if k == 0 else "") + unit.split(" [")[0])
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(
        handles, labels, loc="outside lower center", ncol=min(len(labels), 4), fontsize=7.5, frameon=False
    )
    return fig


@styled
def compare_figure(
    spec: WorldSpec,
    tracks: Mapping[str, tuple[np.ndarray, str]],
    *,
    radius: float | None = None,
    titles: Mapping[str, str] | None = None,
) -> Figure:
    """Several planners' trajectories overlaid on one world (``turnpoint compare --plot``).

    Args:
        spec: the world.
        tracks: ``{planner: (xy, outcome)}``: (N, 2) [m] positions from start to final pose, and a short
            outcome text for the legend ("reached 25.3 s, 8.12 m").
        radius: [m] robot radius: a disc is drawn at each final position (None: a dot).
        titles: legend names of the planners (default: each registered planner's ``title``).
    """
    titles = {**{n: planner.get(n).title for n in planner.names()}, **(titles or {})}
    fig = Figure(figsize=(7.6, 7.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    plot_world(spec, ax)
    for i, (name, (xy, text)) in enumerate(tracks.items()):
        colour, dash = (
            planner.get(name).style if name in planner.names() else (PALETTE[i % len(PALETTE)], "-")
        )
        xy = np.asarray(xy, np.float64).reshape(-1, 2)
        label = f"{titles.get(name, name)}: {text}"
        ax.plot(xy[:, 0], xy[:, 1], color=colour, linestyle=dash, linewidth=2.0, zorder=4, label=label)
        if len(xy):
            end = xy[-1]
            if radius is not None:
                ax.add_patch(Circle(end, radius, fill=False, edgecolor=colour, linewidth=1.0, zorder=5))
            else:
                ax.plot([end[0]], [end[1]], marker="o", markersize=4, color=colour, zorder=5)
    ax.set_aspect("equal")
    ax.set_title(f"{spec.name}: planners on the same world, robot and scan")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=1, frameon=False)
    return fig
