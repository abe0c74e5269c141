"""Figures of one recorded rollout: the path, its turning points and speeds (Figs. 14-15), and its
Lyapunov check."""

from __future__ import annotations

import os

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle

from turnpoint_jax import lyapunov
from turnpoint_jax.plotting.common import (
    BLACK,
    BLUE,
    GREEN,
    ORANGE,
    PALETTE,
    PURPLE,
    SPEED_CMAP,
    VERMILLION,
    check_plot_path,
    draw_robot,
    padded_world,
    plot_world,
    save_figure,
    styled,
)
from turnpoint_jax.plotting.step import StepView, plot_step, record_step_view
from turnpoint_jax.raycast import raycast
from turnpoint_jax.results import MODE_NAMES, Trajectory, distinct_turning_points, single_result, trajectory
from turnpoint_jax.types import MODE_LOCAL_MINIMUM, MODE_TURNING, Gains, Result, SimConfig, StepRecord
from turnpoint_jax.world import WorldSpec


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
    handles = _draw_path(fig, ax, traj, res, vmax)
    handles += _draw_turning_points(ax, traj, rd)
    if footprints is not None and footprints > 0 and len(traj.t):
        handles += _draw_footprints(ax, traj, cfg, footprints)
    view = None
    if step is not None:
        # The planner's view at the chosen step, recomputed for its recorded pose.
        view = record_step_view(spec, records, step, gains, cfg)
        handles += plot_step(ax, view, gains, cfg)
    else:
        handles += _draw_last_scan(ax, spec, res, cfg)
    ax.legend(
        handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3, fontsize=7.5, frameon=False
    )
    ax.set_title(f"{spec.name}: {_outcome_text(res, vmax)}", fontsize=10)
    _draw_velocity_profile(axv, traj, cfg, vmax, view)
    return fig


def _draw_path(fig: Figure, ax: Axes, traj: Trajectory, res: Result, vmax: float) -> list:
    """The path coloured by speed, ending at the final pose, with its colour bar; the legend handles of
    the start, the goal and the path."""
    xy = np.concatenate([traj.pose[:, :2], np.asarray(res.final_pose, np.float64)[None, :2]])
    norm = Normalize(0.0, max(vmax, float(traj.v.max(initial=0.0))))
    if len(xy) >= 2:
        path = LineCollection(np.stack([xy[:-1], xy[1:]], axis=1), cmap=SPEED_CMAP, norm=norm, linewidths=2.2)
        path.set_array(traj.v if len(traj.v) else np.zeros(len(xy) - 1))
        path.set_zorder(4)
        ax.add_collection(path)
        fig.colorbar(path, ax=ax, label="speed v [m/s]", shrink=0.85, pad=0.01)
    return [
        Line2D([], [], color=BLUE, marker="o", linestyle="none", label="start"),
        Line2D([], [], color=VERMILLION, marker="*", markersize=11, linestyle="none", label="goal"),
        Line2D([], [], color=_cmap_mid(), linewidth=2.2, label="path (colour: speed)"),
    ]


def _draw_turning_points(ax: Axes, traj: Trajectory, rd: float) -> list:
    """The distinct turning points and local-minimum points with their DRCs (radius ``rd`` [m])."""
    handles = []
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
    return handles


def _draw_footprints(ax: Axes, traj: Trajectory, cfg: SimConfig, footprints: float) -> list:
    """The robot's disc along the path every ``footprints`` seconds (rounded to whole steps)."""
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
    return [
        Line2D(
            [],
            [],
            color="#777777",
            marker="o",
            fillstyle="none",
            linestyle="none",
            label=f"robot every {every * cfg.robot.dt:g} s",
        )
    ]


def _draw_last_scan(ax: Axes, spec: WorldSpec, res: Result, cfg: SimConfig) -> list:
    """The last scan (noise-free) and the robot, seen from the final pose."""
    handles = []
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
    draw_robot(ax, [float(v) for v in res.final_pose], cfg.robot.radius, linewidth=1.0, zorder=6)
    handles.append(
        Line2D([], [], color=BLACK, marker="o", fillstyle="none", linestyle="none", label="robot (end)")
    )
    return handles


def _draw_velocity_profile(
    axv: Axes, traj: Trajectory, cfg: SimConfig, vmax: float, view: StepView | None
) -> None:
    """v(t) and v_nv(t) with Vmax, the turning and local-minimum periods shaded, and the step shown."""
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


def _cmap_mid() -> tuple:
    """Mid colour of the speed colour map (for the legend entry of the path)."""
    return colormaps[SPEED_CMAP](0.6)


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
